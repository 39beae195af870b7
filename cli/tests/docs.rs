//! docs/cli.md is the program's own help, and `retarget -h` fits one screen.

use std::process::Command;

/// `mocap ARGS` printed to stdout.
fn help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(args)
        .output()
        .unwrap();
    assert!(out.status.success(), "{args:?}");
    String::from_utf8(out.stdout).unwrap()
}

/// docs/cli.md: every command's full help, as the program prints it.
fn reference() -> String {
    let mut out = String::from(
        "# Command-line reference\n\nGenerated from the program's own help (`mocap <command> --help`); \
         regenerate with `MOCAP_BLESS=1 cargo test -p cli docs_cli_md`.\n",
    );
    let block = |text: String| format!("\n```text\n{}\n```\n", text.trim_end());
    out.push_str(&format!("\n## `mocap`\n{}", block(help(&["--help"]))));
    let commands = [
        "demo",
        "inspect",
        "prepare",
        "retarget",
        "eval",
        "render",
        "train",
        "train-denoiser",
    ];
    let listed = help(&["--help"]);
    for command in commands {
        assert!(
            listed.contains(&format!("  {command} ")),
            "{command} is not listed"
        );
        let text = help(&[command, "--help"]);
        out.push_str(&format!("\n## `mocap {command}`\n{}", block(text)));
    }
    out
}

#[test]
fn docs_cli_md_is_the_programs_own_help() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/cli.md");
    let generated = reference();
    if std::env::var_os("MOCAP_BLESS").is_some() {
        std::fs::write(path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == generated,
        "docs/cli.md is stale: regenerate it with `MOCAP_BLESS=1 cargo test -p cli docs_cli_md`"
    );
}

#[test]
fn retargets_short_help_fits_one_screen() {
    let lines = help(&["retarget", "-h"]).lines().count();
    assert!(lines <= 24, "`mocap retarget -h` is {lines} lines");
}

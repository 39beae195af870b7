//! Writing output files safely: never half a file, never over an existing one unasked.

use std::path::Path;

use anyhow::{Context, bail};

/// Writes `bytes` to `path` through a temporary name and a rename, creating its folder. An
/// existing file is only replaced when `force` is set.
pub(crate) fn write_output(path: &Path, bytes: &[u8], force: bool) -> anyhow::Result<()> {
    if path.exists() && !force {
        bail!("{} exists; pass --force to replace it", path.display());
    }
    if let Some(folder) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(folder)
            .with_context(|| format!("cannot create the folder {}", folder.display()))?;
    }
    mocap_io::write_atomically(path, bytes).context("cannot write the output")
}

/// Prints a command's result to stdout. A reader that stops early (`mocap inspect ... | head`)
/// closes the pipe; that ends the output quietly instead of failing the command.
pub(crate) fn print_result(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(error) if error.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("cannot write to stdout"),
    }
}

//! `demo`, the README's main command, as a new user runs it (smaller: fewer epochs and
//! iterations, a shorter walk): every file it names exists and reads back, the table has the
//! rows the README names; then `retarget --model` with the demo's model runs each optimizer
//! option and does what its help says. Needs no motion capture.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{check_output, cli_ok};
use mocap_skeleton::{Ratios, symmetric_ratios};

/// The demo's bodies as its table titles them, with their ratios.
const BODIES: [(&str, [f64; 3]); 3] = [
    ("long-legs-short-arms", [0.8, 1.3, 1.0]),
    ("short-legs-long-arms", [1.3, 0.8, 1.0]),
    ("long-spine", [1.0, 1.0, 1.5]),
];

/// The eval table's rows, in order, as the README's `eval` entry names the stages.
const ROWS: [&str; 7] = [
    "copy",
    "baseline",
    "network",
    "network+opt",
    "output",
    "guide-only",
    "refined",
];

/// Every path under `dir` that `text` names (the demo's step lines end each with one).
fn named_files(text: &str, dir: &Path) -> Vec<PathBuf> {
    let prefix = dir.to_str().unwrap();
    let mut found: Vec<PathBuf> = text
        .split_whitespace()
        .filter(|w| w.starts_with(prefix))
        .map(|w| PathBuf::from(w.trim_end_matches([',', ';', ':', ')'])))
        .collect();
    found.sort();
    found.dedup();
    found
}

fn check_bvh_files(dir: &Path, named: &[PathBuf]) {
    let walk = dir.join("synthetic-walk.bvh");
    assert!(named.contains(&walk), "{named:?}");
    let walk_clip = mocap_skeleton::MappedClip::read(&walk, None).unwrap();
    assert_eq!(walk_clip.map.name, "canonical");
    for (name, [arms, legs, spine]) in BODIES {
        let ratios: Ratios = symmetric_ratios(arms, legs, spine);
        for file in [format!("{name}.bvh"), format!("{name}-baseline.bvh")] {
            let path = dir.join(&file);
            assert!(named.contains(&path), "the demo names {file}: {named:?}");
            // Read back through mocap-io, the target body's bones, the walk's frames.
            check_output(&walk, &path, &ratios);
        }
    }
}

fn check_table(table: &str) {
    for (name, [arms, legs, spine]) in BODIES {
        let ratios = symmetric_ratios(arms, legs, spine);
        let title = format!("{name} {ratios:?}");
        let at = table
            .find(&title)
            .unwrap_or_else(|| panic!("no table for {title}:\n{table}"));
        let rows: Vec<&str> = table[at..]
            .lines()
            .skip(2)
            .take(ROWS.len())
            .map(|l| l.split_whitespace().next().unwrap_or(""))
            .collect();
        assert_eq!(rows, ROWS, "{title}:\n{table}");
        for line in table[at..].lines().skip(2).take(ROWS.len()) {
            let values: Vec<f64> = line
                .split_whitespace()
                .skip(1)
                .filter(|v| *v != "/")
                .map(|v| v.parse().unwrap_or_else(|_| panic!("{line}")))
                .collect();
            assert_eq!(values.len(), 10, "{line}");
            assert!(values.iter().all(|v| v.is_finite()), "{line}");
        }
    }
}

fn check_pictures(dir: &Path, named: &[PathBuf]) {
    let (gif_path, html_path) = (dir.join("demo.gif"), dir.join("demo.html"));
    assert!(
        named.contains(&gif_path) && named.contains(&html_path),
        "{named:?}"
    );
    // The GIF decodes, frame after frame, with one panel per clip side by side.
    let file = std::fs::File::open(&gif_path).unwrap();
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(file).unwrap();
    let (width, height) = (decoder.width(), decoder.height());
    assert!(
        width > 4 * height / 2,
        "four panels side by side: {width} x {height}"
    );
    let mut frames = 0;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!(frame.buffer.len(), 4 * width as usize * height as usize);
        frames += 1;
    }
    assert!(frames > 10, "{frames} frames");
    // The page is self-contained: nothing loaded from elsewhere, the data inside.
    let page = std::fs::read_to_string(&html_path).unwrap();
    assert!(page.contains("<script"), "the page plays itself");
    for outside in ["src=\"http", "href=\"http", "<link", "import(", "fetch("] {
        assert!(!page.contains(outside), "the page loads {outside}");
    }
    for (name, _) in BODIES {
        assert!(page.contains(name), "the page shows {name}");
    }
}

#[test]
fn demo_writes_every_file_it_names_and_the_eval_table() {
    let dir = std::env::temp_dir().join(format!("mocap-cli-demo-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(["demo", "--out", dir.to_str().unwrap()])
        .args(["--epochs", "3", "--seconds", "5", "--iterations", "10"])
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    );
    assert!(out.status.success(), "{stderr}");
    let named = named_files(&format!("{stderr}\n{stdout}"), &dir);
    for path in &named {
        assert!(
            path.exists(),
            "the demo names {} but did not write it",
            path.display()
        );
    }
    check_bvh_files(&dir, &named);
    check_table(&stdout);
    check_pictures(&dir, &named);
    // Its dataset and model read back.
    let dataset = mocap_dataset::Dataset::open(&dir.join("dataset")).unwrap();
    assert_eq!(
        dataset.rows, 27,
        "the walk's window on the 27 training bodies"
    );
    let model = dir.join("small-model.safetensors");
    let checkpoint = mocap_nn::Checkpoint::load(&model).unwrap();
    assert!(
        checkpoint.stats.is_some(),
        "the model carries its feature statistics"
    );

    // A second demo into the same folder keeps the first unless --force.
    let again = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(["demo", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(1));

    optimizer_options_do_what_their_help_says(&dir.join("synthetic-walk.bvh"), &model, &dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The configuration file that sets what `flags` name, in the words of the fields they stand
/// for (`--solver cg` is `optimizer.solver = "cg"`).
fn config_of(flags: &[&str]) -> String {
    let (mut optimizer, mut output) = (String::new(), String::new());
    let mut rest = flags;
    while let [flag, tail @ ..] = rest {
        let mut value = || {
            let (v, more) = tail.split_first().expect("a value");
            rest = more;
            *v
        };
        match *flag {
            "--solver" => optimizer += &format!("solver = \"{}\"\n", value()),
            "--pose-weight" => optimizer += &format!("pose_weight = {}.0\n", value()),
            "--root" => output += &format!("root = \"{}\"\n", value()),
            "--posture-hz" => output += &format!("posture_hz = {}.0\n", value()),
            "--project-back" => {
                optimizer += "project_back = true\n";
                rest = tail;
            }
            "--source-trajectory" => {
                optimizer += "source_trajectory = true\n";
                rest = tail;
            }
            other => panic!("no field for {other}"),
        }
    }
    format!("[optimizer]\n{optimizer}[output]\n{output}")
}

/// `retarget --model` with each solver and start and trajectory reference: every one lowers
/// the objective; the paper's starts at the network's own answer, so the trajectory term
/// (held to that answer) starts at zero, while project back starts elsewhere, and the source
/// trajectory and the default (the baseline's path, its pose as the guide) hold the root to
/// another reference.
fn optimizer_options_do_what_their_help_says(walk: &Path, model: &Path, dir: &Path) {
    let out = dir.join("options.bvh");
    let config = dir.join("options.toml");
    let run = |flags: &[&str]| -> serde_json::Value {
        std::fs::write(&config, config_of(flags)).unwrap();
        let args = [
            &[
                "retarget",
                walk.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--force",
            ][..],
            &[
                "--legs",
                "1.2",
                "--model",
                model.to_str().unwrap(),
                "--iterations",
                "15",
                "--json",
                "--config",
                config.to_str().unwrap(),
            ],
        ]
        .concat();
        let report: serde_json::Value = serde_json::from_slice(&cli_ok(&args)).unwrap();
        check_output(walk, &out, &symmetric_ratios(1.0, 1.2, 1.0));
        report
    };
    let value = |r: &serde_json::Value, key: &str| r["optimizer"][key].as_f64().unwrap();
    // The hips' horizontal path in a written file.
    let hips = |path: &Path| -> Vec<(f64, f64)> {
        let clip = mocap_skeleton::MappedClip::read(path, None).unwrap();
        clip.positions_60fps()
            .iter()
            .map(|p| (p[0].x, p[0].z))
            .collect()
    };
    let default = run(&[]);
    let follows = hips(&out);
    for flags in [
        &["--solver", "cg"][..],
        &["--solver", "steepest-descent"],
        &["--solver", "adam"],
        &["--solver", "lbfgs"],
        &["--project-back"],
        &["--source-trajectory"],
        &[],
    ] {
        let report = if flags.is_empty() {
            default.clone()
        } else {
            run(flags)
        };
        let (before, after) = (
            value(&report, "objective_before"),
            value(&report, "objective_after"),
        );
        assert!(after < before, "{flags:?}: objective {before} -> {after}");
        if let ["--solver", solver] = flags {
            let method = report["method"].as_str().unwrap().to_lowercase();
            let name = solver.replace('-', "");
            assert!(method.contains(&name), "{flags:?}: {method}");
        }
    }
    // The paper's start and reference (`--root network`, no guide): the trajectory term
    // starts at zero, and there is no pose term.
    let paper = run(&["--root", "network", "--pose-weight", "0"]);
    assert!(value(&paper, "trajectory_term_before") < 1e-12, "{paper}");
    let project_back = run(&["--root", "network", "--project-back"]);
    assert!(
        value(&project_back, "trajectory_term_before") > 1e-9,
        "{project_back}"
    );
    let source = run(&["--root", "network", "--source-trajectory"]);
    assert!(value(&source, "trajectory_term_before") > 1e-9, "{source}");
    // Only the reference moved, not the start: the other terms start where the paper's do.
    for term in ["bone_term_before_cm2", "contact_term_before_cm2"] {
        let (a, b) = (value(&paper, term), value(&source, term));
        assert!(
            (a - b).abs() <= 1e-9 * a.abs().max(1.0),
            "{term}: {a} vs {b}"
        );
    }
    // The default is guided by the baseline's answer: its pose term falls, and its trajectory
    // term holds the root to the baseline's path, which the network's answer does not travel.
    let (pose_before, pose_after) = (
        value(&default, "pose_term_before_cm2"),
        value(&default, "pose_term_after_cm2"),
    );
    assert!(
        pose_after < pose_before,
        "pose {pose_before} -> {pose_after}"
    );
    assert!(
        value(&default, "trajectory_term_before") > 1e-9,
        "{default}"
    );
    assert!(
        value(&paper, "pose_term_after_cm2") > 0.0,
        "measured, weight 0"
    );

    // By default the hips travel the baseline's path (the scaled source's), the network
    // shaping the pose; with --root network (the paper's) they go their own way.
    let baseline_out = dir.join("root-baseline.bvh");
    cli_ok(&[
        "retarget",
        walk.to_str().unwrap(),
        "--out",
        baseline_out.to_str().unwrap(),
        "--force",
        "--legs",
        "1.2",
    ]);
    let baseline = hips(&baseline_out);
    run(&["--root", "network"]);
    let own = hips(&out);
    // (mean, worst) horizontal distance of the hips from the baseline's.
    let apart = |path: &[(f64, f64)]| {
        let d: Vec<f64> = path
            .iter()
            .zip(&baseline)
            .map(|(a, b)| (a.0 - b.0).hypot(a.1 - b.1))
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        (mean, d.iter().copied().fold(0.0, f64::max))
    };
    let (own_apart, source_apart) = (apart(&own), apart(&follows));
    // By default the output's posture under 12 Hz is the baseline's: its joints stand nearer
    // the baseline's than with the network's whole pose (`--posture-hz 0`). Measured: 0.02
    // against 5.9 cm.
    let joints = |path: &Path| {
        mocap_skeleton::MappedClip::read(path, None)
            .unwrap()
            .positions_60fps()
    };
    let from_baseline = |path: &Path| {
        let (a, b) = (joints(path), joints(&baseline_out));
        let pairs = a.iter().zip(&b).flat_map(|(p, q)| p.iter().zip(q));
        let count = pairs.clone().count() as f64;
        pairs.map(|(p, q)| (p - q).norm()).sum::<f64>() / count
    };
    run(&[]);
    let posed = from_baseline(&out);
    run(&["--posture-hz", "0"]);
    let whole = from_baseline(&out);
    assert!(
        posed < 0.5 * whole,
        "joints from the baseline's: {posed} cm by default, {whole} with --posture-hz 0"
    );
    // The path is the reference point's; the hips sway about it as the network's pose has
    // them, a few cm.
    assert!(
        source_apart.0 < 3.0 && source_apart.1 < 10.0 && source_apart.1 < 0.2 * own_apart.1,
        "hips from the baseline's path (mean, worst): {source_apart:?} cm by default, \
         {own_apart:?} with --root network"
    );
}

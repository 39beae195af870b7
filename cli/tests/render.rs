//! `render` on real clips: the GIF decodes with every frame, and the HTML page runs in
//! headless Chromium (Debian's `chromium`, which `.ci/run` installs): its script reads the
//! embedded data and draws figures.

mod common;
#[path = "../../tests/src/mocap_data.rs"]
mod mocap_data;

use std::path::Path;
use std::process::Command;

use common::cli_ok;

fn chromium(test: &str) -> Option<&'static str> {
    mocap_data::tool_runs(
        test,
        "chromium",
        &["--version"],
        "the page check needs Debian's chromium (apt-get install chromium; .ci/run installs it)",
    )
    .then_some("chromium")
}

/// Chromium as the machine's notes say it runs here: headless, no sandbox (root), no
/// background network, a fresh profile.
fn headless(profile: &Path) -> Command {
    let mut command = Command::new("chromium");
    command.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
    ]);
    command.arg(format!("--user-data-dir={}", profile.display()));
    command
}

#[test]
fn render_writes_a_gif_and_a_page_that_plays_in_chromium() {
    let Some(data) =
        mocap_data::mocap_data("render_writes_a_gif_and_a_page_that_plays_in_chromium")
    else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("mocap-cli-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let source = data.join("cmu21/content/walk.bvh");
    let long_legs = dir.join("long-legs.bvh");
    cli_ok(&[
        "retarget",
        source.to_str().unwrap(),
        "--out",
        long_legs.to_str().unwrap(),
        "--legs",
        "1.3",
        "--arms",
        "0.8",
    ]);
    let (gif_path, html_path) = (dir.join("walk.gif"), dir.join("walk.html"));
    let out = cli_ok(&[
        "render",
        source.to_str().unwrap(),
        long_legs.to_str().unwrap(),
        "--out",
        gif_path.to_str().unwrap(),
        "--out",
        html_path.to_str().unwrap(),
        "--seconds",
        "2",
    ]);
    let said = String::from_utf8(out).unwrap();
    assert!(said.contains("2 clips, 60 frames at 30 fps"), "{said}");

    // The GIF: two panels, 60 frames, each with figures drawn (not blank).
    let decoder = gif::DecodeOptions::new();
    let mut reader = decoder
        .read_info(std::fs::File::open(&gif_path).unwrap())
        .unwrap();
    assert_eq!((reader.width(), reader.height()), (640, 360));
    let mut frames = 0;
    while let Some(frame) = reader.read_next_frame().unwrap() {
        let inked = frame.buffer.iter().filter(|&&i| i != 0).count();
        assert!(
            inked > 500,
            "frame {frames} is nearly blank ({inked} pixels)"
        );
        frames += 1;
    }
    assert_eq!(frames, 60);

    let page = std::fs::read_to_string(&html_path).unwrap();
    assert!(
        !page.contains("src=\"http") && !page.contains("<link"),
        "the page loads nothing from outside"
    );
    let Some(_) = chromium("render_writes_a_gif_and_a_page_that_plays_in_chromium") else {
        return;
    };
    let url = format!("file://{}", html_path.display());
    let dom = headless(&dir.join("profile"))
        .args(["--virtual-time-budget=2000", "--dump-dom", &url])
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains(r#"data-ready="1" data-frames="60" data-tracks="2""#),
        "the page's script did not run to the end: {}",
        dom.lines()
            .find(|l| l.contains("<body"))
            .unwrap_or("(no body)")
    );
    let screenshot = dir.join("page.png");
    let status = headless(&dir.join("profile"))
        .args(["--window-size=1000,700", "--virtual-time-budget=2000"])
        .arg(format!("--screenshot={}", screenshot.display()))
        .arg(&url)
        .output()
        .unwrap()
        .status;
    assert!(status.success());
    // The bones are drawn in the page's blue and red.
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&screenshot).unwrap(),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut pixels).unwrap();
    let channels = info.color_type.samples();
    let coloured = |want: [u8; 3]| {
        pixels[..info.buffer_size()]
            .chunks_exact(channels)
            .filter(|p| (0..3).all(|c| (p[c] as i32 - want[c] as i32).abs() < 40))
            .count()
    };
    let (blue, red) = (coloured([40, 90, 200]), coloured([200, 60, 50]));
    assert!(
        blue > 200 && red > 200,
        "the screenshot shows no figures: {blue} blue, {red} red pixels"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

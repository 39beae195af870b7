//! `render --out trace.png`: one joint's speed over time, a panel per clip on one scale.
//! Capture noise, invisible in a still frame of a figure, is plain in a speed: 1 cm of jitter
//! at 60 fps is a speed that shakes by about a metre a second.

use mocap_skeleton::JOINT_NAMES;

use crate::canvas::{CENTRE, Canvas, FLOOR, RIGHT};
use crate::render::Track;

/// Width of the picture, and height of one clip's panel (pixels).
const WIDTH: usize = 720;
const PANEL_HEIGHT: usize = 110;
/// Room for the panel's number on the left, and above and below the line.
const LEFT_MARGIN: f64 = 28.0;
const PAD: f64 = 8.0;

/// The speed (cm/s) of `joint` between each of the first `shown` frames of a 60 fps clip.
fn speeds(track: &Track, joint: usize, shown: usize) -> Vec<f64> {
    track
        .positions
        .windows(2)
        .take(shown.saturating_sub(1))
        .map(|w| (w[1][joint] - w[0][joint]).norm() * 60.0)
        .collect()
}

/// A PNG of `joint`'s speed over the first `shown` frames of each track: panel `k` (numbered
/// from 1 at its left) is the k-th track, all on the scale of the fastest, whose speed in
/// cm/s is written at the first panel's right.
pub(crate) fn trace_png(tracks: &[Track], joint: usize, shown: usize) -> anyhow::Result<Vec<u8>> {
    let traces: Vec<Vec<f64>> = tracks.iter().map(|t| speeds(t, joint, shown)).collect();
    let top = traces.iter().flatten().fold(1.0f64, |a, &b| a.max(b));
    let steps = traces.iter().map(Vec::len).max().unwrap_or(0).max(2) - 1;
    let mut canvas = Canvas::new(WIDTH, tracks.len().max(1) * PANEL_HEIGHT);
    for (k, trace) in traces.iter().enumerate() {
        let floor = ((k + 1) * PANEL_HEIGHT) as f64 - PAD;
        let height = PANEL_HEIGHT as f64 - 2.0 * PAD;
        let x =
            |i: usize| LEFT_MARGIN + (WIDTH as f64 - LEFT_MARGIN - PAD) * i as f64 / steps as f64;
        let y = |v: f64| floor - height * v / top;
        canvas.line((LEFT_MARGIN, floor), (WIDTH as f64 - PAD, floor), FLOOR);
        canvas.text(6, k * PANEL_HEIGHT + 6, &format!("{}", k + 1), CENTRE);
        for (i, pair) in trace.windows(2).enumerate() {
            canvas.line((x(i), y(pair[0])), (x(i + 1), y(pair[1])), RIGHT);
        }
    }
    let label = format!("{top:.0}");
    canvas.text(WIDTH - 10 - 8 * label.len(), 4, &label, CENTRE);
    canvas.png()
}

/// The canonical joint named `name`, or an error that lists the names.
pub(crate) fn joint_named(name: &str) -> anyhow::Result<usize> {
    mocap_skeleton::canonical_index(name).ok_or_else(|| {
        anyhow::anyhow!(
            "--trace {name}: not a canonical joint; one of {}",
            JOINT_NAMES.join(", ")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_skeleton::{Body, nalgebra::Vector3};

    #[test]
    fn a_still_clip_draws_flat_and_a_moving_one_at_its_speed() {
        // A pose held still, and the same pose moving at 60 cm/s along x: the speeds are 0 and
        // 60, and the picture's scale is the faster.
        let pose = Body::reference().tpose();
        let still = Track {
            label: "still".into(),
            positions: vec![pose; 30],
            contacts: vec![[true; 4]; 30],
        };
        let moving = Track {
            label: "moving".into(),
            positions: (0..30)
                .map(|t| pose.map(|p| p + Vector3::new(t as f64, 0.0, 0.0)))
                .collect(),
            contacts: vec![[false; 4]; 30],
        };
        let hand = joint_named("RightHand").unwrap();
        assert!(speeds(&still, hand, 30).iter().all(|&v| v == 0.0));
        let fast = speeds(&moving, hand, 30);
        assert_eq!(fast.len(), 29);
        assert!(fast.iter().all(|&v| (v - 60.0).abs() < 1e-9), "{fast:?}");
        let png = trace_png(&[still, moving], hand, 30).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(
            joint_named("Tail")
                .unwrap_err()
                .to_string()
                .contains("RightHand")
        );
    }
}

//! One joint's speed over time, a panel per track on one scale. Capture noise, invisible in a
//! still frame of a figure, is plain in a speed: 1 cm of jitter at 60 fps is a speed that
//! shakes by about a metre a second.

use crate::canvas::{CENTRE, CHAR_WIDTH, Canvas, FLOOR, RIGHT, fitted};
use crate::error::RenderError;
use crate::track::{Track, check_tracks};

/// Width of the picture, and height of one track's panel (pixels).
const WIDTH: usize = 720;
const PANEL_HEIGHT: usize = 110;
/// Room for the panel's label above its line, and around the line.
const TOP: f64 = 22.0;
const PAD: f64 = 8.0;

/// The speed (cm/s) of `joint` between each of the first `shown` frames of a 60 fps track.
fn speeds(track: &Track, joint: usize, shown: usize) -> Vec<f64> {
    track
        .positions
        .windows(2)
        .take(shown.saturating_sub(1))
        .map(|w| (w[1][joint] - w[0][joint]).norm() * 60.0)
        .collect()
}

/// A PNG of canonical joint `joint`'s speed over the first `shown` frames of each track: a
/// panel per track, labelled with its caption, all on the scale of the fastest, whose speed in
/// cm/s is written at the top right.
pub fn trace_png(tracks: &[Track], joint: usize, shown: usize) -> Result<Vec<u8>, RenderError> {
    check_tracks(tracks)?;
    let traces: Vec<Vec<f64>> = tracks.iter().map(|t| speeds(t, joint, shown)).collect();
    let top = traces.iter().flatten().fold(1.0f64, |a, &b| a.max(b));
    let steps = traces.iter().map(Vec::len).max().unwrap_or(0).max(2) - 1;
    let mut canvas = Canvas::new(WIDTH, tracks.len() * PANEL_HEIGHT);
    let scale = format!("{top:.0} cm/s");
    let label_chars = (WIDTH - 24) / CHAR_WIDTH - scale.len() - 2;
    for (k, (trace, track)) in traces.iter().zip(tracks).enumerate() {
        let floor = ((k + 1) * PANEL_HEIGHT) as f64 - PAD;
        let height = PANEL_HEIGHT as f64 - TOP - PAD;
        let x = |i: usize| PAD + (WIDTH as f64 - 2.0 * PAD) * i as f64 / steps as f64;
        let y = |v: f64| floor - height * v / top;
        canvas.line((PAD, floor), (WIDTH as f64 - PAD, floor), FLOOR);
        canvas.text(
            8,
            k * PANEL_HEIGHT + 6,
            &fitted(&track.caption(), label_chars),
            CENTRE,
        );
        for (i, pair) in trace.windows(2).enumerate() {
            canvas.line((x(i), y(pair[0])), (x(i + 1), y(pair[1])), RIGHT);
        }
    }
    canvas.text(WIDTH - 8 - CHAR_WIDTH * scale.len(), 6, &scale, CENTRE);
    canvas.png()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_skeleton::nalgebra::Vector3;
    use mocap_skeleton::{Body, canonical_index};

    #[test]
    fn a_still_clip_draws_flat_and_a_moving_one_at_its_speed() {
        // A pose held still, and the same pose moving at 60 cm/s along x: the speeds are 0 and
        // 60, and the picture's scale is the faster.
        let pose = Body::reference().tpose();
        let still = Track::new("still", "", vec![pose; 30]);
        let moving = Track::new(
            "moving",
            "",
            (0..30)
                .map(|t| pose.map(|p| p + Vector3::new(t as f64, 0.0, 0.0)))
                .collect(),
        );
        let hand = canonical_index("RightHand").unwrap();
        assert!(speeds(&still, hand, 30).iter().all(|&v| v == 0.0));
        let fast = speeds(&moving, hand, 30);
        assert_eq!(fast.len(), 29);
        assert!(fast.iter().all(|&v| (v - 60.0).abs() < 1e-9), "{fast:?}");
        let png = trace_png(&[still, moving], hand, 30).unwrap();
        // Decoded: two panels; the still track's line lies on its floor, the moving one's at
        // the top of its panel, the fastest speed being the scale.
        let mut reader = png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .unwrap();
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert_eq!(
            (info.width, info.height),
            (WIDTH as u32, 2 * PANEL_HEIGHT as u32)
        );
        let red_rows = |panel: usize| -> Vec<usize> {
            let rows = panel * PANEL_HEIGHT..(panel + 1) * PANEL_HEIGHT;
            rows.filter(|&y| (0..WIDTH).any(|x| pixels[(y * WIDTH + x) * 3..][..3] == RIGHT))
                .collect()
        };
        let floor = |panel: usize| ((panel + 1) * PANEL_HEIGHT) as f64 - PAD;
        let height = PANEL_HEIGHT as f64 - TOP - PAD;
        let near = |rows: &[usize], at: f64| {
            !rows.is_empty() && rows.iter().all(|&y| (y as f64 - at).abs() <= 1.5)
        };
        assert!(near(&red_rows(0), floor(0)), "{:?}", red_rows(0));
        assert!(near(&red_rows(1), floor(1) - height), "{:?}", red_rows(1));
        assert!(trace_png(&[], hand, 30).is_err());
    }
}

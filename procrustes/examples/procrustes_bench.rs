//! Time of the paper's two-step scale and of Umeyama on 21 weighted points (a body's joints).
//!
//! ```text
//! cargo run --release -p mocap-procrustes --example procrustes_bench
//! ```

use std::time::Instant;

use mocap_procrustes::nalgebra::{Rotation3, Vector3};
use mocap_procrustes::{paper_scale, umeyama};

fn main() {
    // 21 points spread like a standing body (cm), a rotated, scaled, shifted copy, weights.
    let p: Vec<Vector3<f64>> = (0..21)
        .map(|i| {
            let i = i as f64;
            Vector3::new(20.0 * (i * 0.7).sin(), 8.0 * i, 15.0 * (i * 1.3).cos())
        })
        .collect();
    let rotation = Rotation3::from_euler_angles(0.05, 1.2, -0.1);
    let q: Vec<Vector3<f64>> = p
        .iter()
        .map(|x| 1.17 * (rotation * x) + Vector3::new(3.0, -2.0, 40.0))
        .collect();
    let w: Vec<f64> = (0..21).map(|i| 1.0 + (i % 4) as f64).collect();

    let runs = 200_000;
    let time = |run: &dyn Fn() -> f64| {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let start = Instant::now();
            for _ in 0..runs {
                std::hint::black_box(run());
            }
            best = best.min(start.elapsed().as_secs_f64() / runs as f64);
        }
        best * 1e6
    };
    let paper = time(&|| paper_scale(&p, &q, &w).expect("valid points").alpha);
    println!("paper_scale (rigid + alpha)  {paper:.3} us per call on 21 points");
    let closed_form = time(&|| umeyama(&p, &q, &w).expect("valid points").scale);
    println!("umeyama                      {closed_form:.3} us per call on 21 points");
}

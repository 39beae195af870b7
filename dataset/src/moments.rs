//! Training statistics that add up exactly: the same rows give the same means and deviations
//! in any order, whether prepared in one run or in shards read together.

use serde_json::{Value, json};

/// Values are summed in fixed point, in units of 2^-32 (and squares in units of 2^-32 of a
/// unit squared): integer sums do not depend on their order, floating-point sums do.
const FIXED_POINT: f64 = 4_294_967_296.0;

/// Per-channel sums of values and of their squares over rows of frames.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Moments {
    sum: Vec<i128>,
    squares: Vec<i128>,
    count: u64,
}

impl Moments {
    /// No frames yet, `channels` values each.
    pub fn new(channels: usize) -> Moments {
        Moments {
            sum: vec![0; channels],
            squares: vec![0; channels],
            count: 0,
        }
    }

    /// Adds one frame.
    ///
    /// # Panics
    /// When the frame has another number of channels.
    #[track_caller]
    pub fn add(&mut self, frame: &[f64]) {
        assert_eq!(frame.len(), self.sum.len(), "a frame of every channel");
        for (k, v) in frame.iter().enumerate() {
            self.sum[k] += (v * FIXED_POINT).round() as i128;
            self.squares[k] += (v * v * FIXED_POINT).round() as i128;
        }
        self.count += 1;
    }

    /// Adds another's frames.
    ///
    /// # Panics
    /// When the two have other numbers of channels.
    #[track_caller]
    pub fn merge(&mut self, other: &Moments) {
        assert_eq!(self.sum.len(), other.sum.len(), "the same channels");
        for k in 0..self.sum.len() {
            self.sum[k] += other.sum[k];
            self.squares[k] += other.squares[k];
        }
        self.count += other.count;
    }

    /// Frames added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Means and deviations, each deviation floored at 1e-3 of the largest (SPEC.md), so that
    /// constant channels (the reference point) standardize to zero, not to infinity.
    pub fn mean_and_deviation(&self) -> (Vec<f32>, Vec<f32>) {
        let n = self.count.max(1) as f64;
        let mean: Vec<f64> = self
            .sum
            .iter()
            .map(|&s| s as f64 / FIXED_POINT / n)
            .collect();
        let deviation: Vec<f64> = self
            .squares
            .iter()
            .zip(&mean)
            .map(|(&q, m)| (q as f64 / FIXED_POINT / n - m * m).max(0.0).sqrt())
            .collect();
        let floor = 1e-3 * deviation.iter().copied().fold(0.0, f64::max);
        (
            mean.iter().map(|&m| m as f32).collect(),
            deviation.iter().map(|&d| d.max(floor) as f32).collect(),
        )
    }

    /// As JSON: the count and the integer sums as decimal strings (JSON numbers would round
    /// them).
    pub fn to_json(&self) -> Value {
        let text = |v: &[i128]| v.iter().map(i128::to_string).collect::<Vec<_>>();
        json!({
            "frames": self.count,
            "fixed_point_scale": FIXED_POINT,
            "sum": text(&self.sum),
            "squares": text(&self.squares),
        })
    }

    /// Reads [`Moments::to_json`] back.
    pub fn from_json(value: &Value) -> Result<Moments, String> {
        if value["fixed_point_scale"].as_f64() != Some(FIXED_POINT) {
            return Err("moments in another fixed-point scale".into());
        }
        let numbers = |key: &str| -> Result<Vec<i128>, String> {
            value[key]
                .as_array()
                .ok_or(format!("no `{key}`"))?
                .iter()
                .map(|v| {
                    v.as_str()
                        .and_then(|s| s.parse().ok())
                        .ok_or(format!("`{key}` holds a value that is not an integer"))
                })
                .collect()
        };
        let (sum, squares) = (numbers("sum")?, numbers("squares")?);
        if sum.len() != squares.len() {
            return Err("sums and squares of other lengths".into());
        }
        Ok(Moments {
            sum,
            squares,
            count: value["frames"].as_u64().ok_or("no `frames`")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_do_not_depend_on_order_and_read_back() {
        let frames: Vec<[f64; 3]> = (0..100)
            .map(|i| {
                let t = f64::from(i);
                [t.sin() * 1e3, 1.0 / (t + 0.3), -t * 1e-7]
            })
            .collect();
        let mut forward = Moments::new(3);
        frames.iter().for_each(|f| forward.add(f));
        let (mut a, mut b) = (Moments::new(3), Moments::new(3));
        frames.iter().rev().step_by(2).for_each(|f| a.add(f));
        frames
            .iter()
            .rev()
            .skip(1)
            .step_by(2)
            .for_each(|f| b.add(f));
        b.merge(&a);
        assert_eq!(b, forward);
        assert_eq!(Moments::from_json(&forward.to_json()).unwrap(), forward);
        let (mean, deviation) = forward.mean_and_deviation();
        let exact = frames.iter().map(|f| f[0]).sum::<f64>() / 100.0;
        assert!(
            (f64::from(mean[0]) - exact).abs() < 1e-3,
            "{} {exact}",
            mean[0]
        );
        assert!(deviation.iter().all(|d| *d > 0.0));
    }
}

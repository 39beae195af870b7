//! A small seeded generator, written here so that a seed gives the same weights and the same
//! shuffles on every machine and with every version of every dependency.

/// xoshiro256** seeded through SplitMix64 (Blackman and Vigna).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    state: [u64; 4],
}

impl Rng {
    /// A generator for this seed; different seeds give unrelated streams.
    pub fn new(seed: u64) -> Rng {
        let mut mix = seed;
        let mut next = || {
            mix = mix.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = mix;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Rng {
            state: [next(), next(), next(), next()],
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [low, high).
    pub fn uniform_in(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.uniform()
    }

    /// Standard normal (Box-Muller; one of the pair is dropped to keep the state simple).
    pub fn normal(&mut self) -> f64 {
        let u = 1.0 - self.uniform(); // in (0, 1]: the logarithm stays finite
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// Two independent standard normals in single precision (Marsaglia's polar method: a
    /// point drawn uniformly in the unit disc, by rejection from its square, scaled), both
    /// coordinates from one 64-bit draw. Per normal it costs two thirds of a single-precision
    /// logarithm and no cosine, a fifth of [`Rng::normal`]'s time: denoising draws half a
    /// million a step.
    pub fn normal_pair_f32(&mut self) -> (f32, f32) {
        // 24 bits each, the float's precision: uniform in [-1, 1) on a grid of 2^-23.
        let coordinate = |bits: u64| (bits & 0xFF_FFFF) as f32 * (2.0 / (1u32 << 24) as f32) - 1.0;
        loop {
            let bits = self.next_u64();
            let (u, v) = (coordinate(bits >> 40), coordinate(bits >> 8));
            let s = u * u + v * v;
            // s = 0 has no direction (and a logarithm of minus infinity).
            if s < 1.0 && s > 0.0 {
                let scale = (-2.0 * s.ln() / s).sqrt();
                return (u * scale, v * scale);
            }
        }
    }

    /// Uniform below `bound` (Lemire's multiply; the bias is under 2^-40 for our sizes).
    pub fn below(&mut self, bound: usize) -> usize {
        (((self.next_u64() >> 32) * bound as u64) >> 32) as usize
    }

    /// A Fisher-Yates shuffle of `items`.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i + 1);
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_moments_are_right() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        assert!((0..100).all(|_| a.next_u64() == b.next_u64()));
        let mut rng = Rng::new(1);
        let n = 200_000;
        let samples: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        let mut counts = [0usize; 5];
        for _ in 0..50_000 {
            counts[rng.below(5)] += 1;
        }
        assert!(
            counts.iter().all(|&c| (c as f64 - 10_000.0).abs() < 400.0),
            "{counts:?}"
        );
    }

    #[test]
    fn normal_pairs_are_standard_and_uncorrelated() {
        let mut rng = Rng::new(5);
        let n = 200_000;
        let pairs: Vec<(f64, f64)> = (0..n)
            .map(|_| {
                let (a, b) = rng.normal_pair_f32();
                (f64::from(a), f64::from(b))
            })
            .collect();
        let moment = |f: &dyn Fn(&(f64, f64)) -> f64| pairs.iter().map(f).sum::<f64>() / n as f64;
        for (name, value, expected) in [
            ("mean of the first", moment(&|p| p.0), 0.0),
            ("mean of the second", moment(&|p| p.1), 0.0),
            ("variance of the first", moment(&|p| p.0 * p.0), 1.0),
            ("variance of the second", moment(&|p| p.1 * p.1), 1.0),
            ("correlation", moment(&|p| p.0 * p.1), 0.0),
            // A normal's fourth moment is 3: this tells a normal from other unit variances.
            ("fourth moment", moment(&|p| p.0.powi(4)), 3.0),
        ] {
            assert!((value - expected).abs() < 0.03, "{name}: {value}");
        }
        // Tails: P(|x| > 2) = 0.0455 for a normal.
        let beyond = pairs.iter().filter(|p| p.0.abs() > 2.0).count() as f64 / n as f64;
        assert!((beyond - 0.0455).abs() < 0.003, "{beyond}");
    }

    #[test]
    fn shuffle_is_a_permutation() {
        let mut items: Vec<usize> = (0..1000).collect();
        Rng::new(3).shuffle(&mut items);
        assert_ne!(items, (0..1000).collect::<Vec<_>>());
        items.sort_unstable();
        assert_eq!(items, (0..1000).collect::<Vec<_>>());
    }
}

//! Counter-based random numbers: SplitMix64's finaliser applied to a counter, so a draw depends
//! only on (seed, position) — the same stream on every machine, thread and run order. Used by the
//! torque noise of a run and by the random axes of a sweep.

/// SplitMix64 finaliser: a bijective mix of 64 bits.
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64's increment (2⁶⁴/φ, odd).
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The top 53 bits of `bits` as a uniform number in (0, 1) (never 0, so ln is finite).
pub fn unit_interval(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// Two independent normals of standard deviation `sigma` from two uniforms in (0, 1)
/// (Box–Muller), as (r cos 2πu₂, r sin 2πu₂) with r = σ√(−2 ln u₁) (libm's sine and cosine).
pub fn box_muller(u1: f64, u2: f64, sigma: f64) -> (f64, f64) {
    let [radius, angle] = polar(u1, u2);
    let r = radius * sigma;
    (r * angle.cos(), r * angle.sin())
}

/// The polar form [√(−2 ln u₁), 2πu₂] of a standard-normal pair (Box–Muller) from two uniforms
/// in (0, 1): the pair is (r cos θ, r sin θ), with the sine and cosine the caller picks.
pub fn polar(u1: f64, u2: f64) -> [f64; 2] {
    [(-2.0 * u1.ln()).sqrt(), 2.0 * std::f64::consts::PI * u2]
}

/// A stream of uniforms: draw k is `unit_interval(mix(seed + k·GOLDEN_GAMMA))`, k = 1, 2, ….
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stream {
    seed: u64,
    counter: u64,
}

impl Stream {
    /// The stream of `seed`, before its first draw.
    pub fn new(seed: u64) -> Self {
        Stream { seed, counter: 0 }
    }

    /// The next uniform in (0, 1).
    pub fn next_uniform(&mut self) -> f64 {
        self.counter += 1;
        unit_interval(mix(self
            .seed
            .wrapping_add(self.counter.wrapping_mul(GOLDEN_GAMMA))))
    }

    /// Two independent normals of standard deviation `sigma` ([0, 0] without a draw when
    /// `sigma` is 0).
    pub fn normal_pair(&mut self, sigma: f64) -> [f64; 2] {
        if sigma == 0.0 {
            return [0.0, 0.0];
        }
        let (u1, u2) = (self.next_uniform(), self.next_uniform());
        let (a, b) = box_muller(u1, u2, sigma);
        [a, b]
    }

    /// The polar form [r, θ] of the next standard-normal pair ([`polar`] of the next two
    /// uniforms): the pair is (r cos θ, r sin θ).
    pub fn polar_normal(&mut self) -> [f64; 2] {
        let (u1, u2) = (self.next_uniform(), self.next_uniform());
        polar(u1, u2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_is_uniform_and_normal_pairs_have_unit_variance() {
        let mut stream = Stream::new(7);
        let n = 200_000;
        let mean = (0..n).map(|_| stream.next_uniform()).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 3e-3, "mean {mean}");
        let mut sum_sq = 0.0;
        for _ in 0..n / 2 {
            let [a, b] = stream.normal_pair(2.0);
            sum_sq += a * a + b * b;
        }
        let variance = sum_sq / n as f64;
        assert!((variance - 4.0).abs() < 0.05, "variance {variance}");
    }

    /// The MPPI draw: the polar form with the model's sine and cosine is libm's Box–Muller
    /// pair of the same uniforms to a few ulps, and standard normal (variance, kurtosis, the
    /// two components uncorrelated).
    #[test]
    fn polar_pairs_with_the_models_trig_are_box_muller_pairs() {
        let (mut polar_stream, mut libm_stream) = (Stream::new(11), Stream::new(11));
        let n = 100_000;
        let (mut sum_sq, mut sum_4, mut sum_ab) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let [r, theta] = polar_stream.polar_normal();
            let (sin, cos) = crate::trig::sin_cos(theta);
            let (a, b) = (r * cos, r * sin);
            let [a_libm, b_libm] = libm_stream.normal_pair(1.0);
            for (ours, theirs) in [(a, a_libm), (b, b_libm)] {
                assert!(
                    (ours - theirs).abs() <= 4.0 * f64::EPSILON * r,
                    "{ours} vs {theirs}"
                );
            }
            sum_sq += a * a + b * b;
            sum_4 += a.powi(4) + b.powi(4);
            sum_ab += a * b;
        }
        let count = 2.0 * n as f64;
        let variance = sum_sq / count;
        let kurtosis = sum_4 / count / (variance * variance);
        assert!((variance - 1.0).abs() < 0.02, "variance {variance}");
        assert!((kurtosis - 3.0).abs() < 0.1, "kurtosis {kurtosis}");
        assert!(
            (sum_ab / n as f64).abs() < 0.02,
            "correlation {}",
            sum_ab / n as f64
        );
    }

    #[test]
    fn same_seed_same_stream_other_seed_other_stream() {
        let draw = |seed| {
            let mut s = Stream::new(seed);
            [s.next_uniform(), s.next_uniform()]
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
    }
}

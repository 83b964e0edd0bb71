//! A fast `sin_cos` for the hot path: Cody–Waite reduction by π/2 in three parts and the
//! FreeBSD msun kernels (k_sin.c, k_cos.c; |error| < 1 ulp on [−π/4, π/4]). Within ~1 ulp of
//! `f64::sin_cos` for |x| < 2¹⁹·π/2 (the continuous angles of a simulation stay far below);
//! larger or non-finite arguments fall back to the standard library.

// The constants are FreeBSD's, digit for digit, so they can be checked against the source.
#![allow(clippy::excessive_precision)]

/// π/2 split in three parts of 33 bits each (FreeBSD e_rem_pio2.c).
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
/// Largest |x| reduced here (k < 2¹⁹ keeps k·PIO2_i exact).
const REDUCTION_LIMIT: f64 = 823_549.6;
/// 1.5·2⁵²: adding and subtracting it rounds to the nearest integer (ties to even) without a
/// call to `round` (no SSE4.1 in the baseline x86-64 target); its low mantissa bits are then
/// that integer (FreeBSD e_rem_pio2.c's `toint`).
const TO_INTEGER: f64 = 6_755_399_441_055_744.0;
/// The sign bit of an f64.
const SIGN_BIT: u64 = 1 << 63;

const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

#[inline(always)]
fn kernel_sin(x: f64) -> f64 {
    // k_sin.c's split evaluation (two shorter chains instead of one Horner chain: less latency).
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x + v * (S1 + z * r)
}

#[inline(always)]
fn kernel_cos(x: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let one_minus = 1.0 - hz;
    one_minus + (((1.0 - one_minus) - hz) + z * r)
}

/// (sin x, cos x), like [`f64::sin_cos`] but faster in the simulation's range.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() >= REDUCTION_LIMIT {
        return x.sin_cos();
    }
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return (kernel_sin(x), kernel_cos(x));
    }
    let shifted = x * std::f64::consts::FRAC_2_PI + TO_INTEGER;
    let k = shifted - TO_INTEGER;
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let (s, c) = (kernel_sin(r), kernel_cos(r));
    match shifted.to_bits() & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// [`sin_cos`] of K angles at once, bit for bit the same values: the reduction is done on every
/// lane (k = 0 leaves |x| ≤ π/4 unchanged) and the quadrant is chosen by selects, with no
/// branch, so the compiler can pack the lanes into SIMD registers. Any lane out of the fast
/// range sends the whole call to the scalar path.
#[inline(always)]
pub fn sin_cos_array<const K: usize>(x: [f64; K]) -> ([f64; K], [f64; K]) {
    let mut sin = [0.0; K];
    let mut cos = [0.0; K];
    if !x.iter().all(|v| v.abs() < REDUCTION_LIMIT) {
        for i in 0..K {
            (sin[i], cos[i]) = sin_cos(x[i]);
        }
        return (sin, cos);
    }
    for i in 0..K {
        let shifted = x[i] * std::f64::consts::FRAC_2_PI + TO_INTEGER;
        let k = shifted - TO_INTEGER;
        let r = ((x[i] - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
        let (s, c) = (kernel_sin(r), kernel_cos(r));
        // Quadrant by bit masks (packs into SIMD; selects did not): odd quadrants swap sin
        // and cos and negate the new cos, quadrants 2 and 3 negate both.
        let quadrant = shifted.to_bits();
        let odd = (quadrant & 1).wrapping_neg();
        let negate = (quadrant & 2) << 62;
        let (s, c) = (s.to_bits(), c.to_bits());
        let a = (s & !odd) | (c & odd);
        let b = ((c & !odd) | (s & odd)) ^ (odd & SIGN_BIT);
        sin[i] = f64::from_bits(a ^ negate);
        cos[i] = f64::from_bits(b ^ negate);
    }
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_standard_library_to_about_one_ulp() {
        let mut worst: f64 = 0.0;
        let mut seed: u64 = 1;
        for i in 0..2_000_000 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            let scale = [1.0, 10.0, 1e3, 1e5][i % 4];
            let x = (2.0 * u - 1.0) * scale;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            let (sa, ca) = sin_cos_array([x]);
            assert_eq!((sa[0], ca[0]), (s, c), "x = {x}");
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst <= 3.0 * f64::EPSILON, "max error {worst:e}");
        // The lane-wise version gives the same bits, in range and out of it.
        let angles = [0.3, -0.7, 2.5, -3.9, 10.0, -1e5, 0.785, -0.785];
        let (s, c) = sin_cos_array(angles);
        for (i, &x) in angles.iter().enumerate() {
            assert_eq!((s[i], c[i]), sin_cos(x), "x = {x}");
        }
        let (s, c) = sin_cos_array([1e12, 0.5]);
        assert_eq!(((s[0], c[0]), (s[1], c[1])), (sin_cos(1e12), sin_cos(0.5)));
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert_eq!(sin_cos(1e12), 1e12_f64.sin_cos());
    }
}

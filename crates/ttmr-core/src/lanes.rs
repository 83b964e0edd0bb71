//! SIMD lanes (issue 16): [`Lanes`], L `f64` values of L vehicles that go through every
//! operation of the model together, one vehicle per lane.
//!
//! The model is written over [`Real`]; `Model<Lanes<L>>` ([`crate::model::Model::lanes`]) holds L
//! vehicles' constants (same layout, dynamics and swivel switch, their own parameters), and its
//! `state_derivative` at a state of `Lanes<L>` evaluates eqs (4), (11)–(13), (19) for all L at
//! once. Every lane operation is the `f64` operation of that lane (the same IEEE-754 add,
//! multiply, divide and square root, the same `crate::trig` sine and cosine), so lane i of the
//! result equals the scalar model of vehicle i bit for bit; the compiler packs the lanes into
//! SIMD registers (`[f64; L]` arithmetic, no intrinsics).
//!
//! Branches on a value become per-lane selects where the model has them on the state (the 2 × 2
//! solve's positive-definiteness test, clamps); [`Real::re`] is lane 0, which the model reads
//! only while it is built, where [`crate::model::Model::lanes`] checks that every lane takes the
//! same branch. Control laws are not lane code, with one exception: the computed-torque (and
//! ideal) inner loop, which has no branch on a value, runs in the lanes of MPPI samples
//! ([`crate::mppi`]).

use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use nalgebra::{SMatrix, SVector};
use num_traits::{One, Zero};

use crate::scalar::Real;
use crate::trig;

/// L vehicles' values of one quantity, lane i = vehicle i.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const L: usize>(pub [f64; L]);

impl<const L: usize> Lanes<L> {
    /// The same value in every lane.
    #[inline(always)]
    pub fn splat(value: f64) -> Self {
        Lanes([value; L])
    }

    /// Lane by lane f(x).
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = self.0;
        for v in &mut out {
            *v = f(*v);
        }
        Lanes(out)
    }

    /// Lane by lane f(a, b).
    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = self.0;
        for (v, o) in out.iter_mut().zip(other.0) {
            *v = f(*v, o);
        }
        Lanes(out)
    }
}

/// Lane `lane` of every component of a vector of lanes.
#[inline(always)]
pub fn lane<const L: usize, const N: usize>(
    vector: &SVector<Lanes<L>, N>,
    lane: usize,
) -> SVector<f64, N> {
    // Each value read where it lies. `map` takes every component by value: the compiler
    // stored each 64-byte component to the stack and read one lane back, a store-to-load
    // forwarding stall per component (30 % of the AVX-512 MPPI kernel's perf samples).
    SVector::from_fn(|k, _| vector[k].0[lane])
}

/// The vector of lanes whose lane i is `vectors[i]`.
pub fn pack<const L: usize, const N: usize>(
    vectors: &[SVector<f64, N>; L],
) -> SVector<Lanes<L>, N> {
    SVector::from_fn(|k, _| Lanes(std::array::from_fn(|i| vectors[i][k])))
}

impl<const L: usize> From<f64> for Lanes<L> {
    #[inline(always)]
    fn from(value: f64) -> Self {
        Lanes::splat(value)
    }
}

macro_rules! lane_operator {
    ($trait:ident, $method:ident, $assign:ident, $assign_method:ident, $op:tt) => {
        impl<const L: usize> $trait for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                self.zip(other, |a, b| a $op b)
            }
        }

        impl<const L: usize> $assign for Lanes<L> {
            #[inline(always)]
            fn $assign_method(&mut self, other: Self) {
                *self = *self $op other;
            }
        }
    };
}

lane_operator!(Add, add, AddAssign, add_assign, +);
lane_operator!(Sub, sub, SubAssign, sub_assign, -);
lane_operator!(Mul, mul, MulAssign, mul_assign, *);
lane_operator!(Div, div, DivAssign, div_assign, /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|v| -v)
    }
}

impl<const L: usize> Zero for Lanes<L> {
    #[inline(always)]
    fn zero() -> Self {
        Lanes::splat(0.0)
    }
    fn is_zero(&self) -> bool {
        self.0.iter().all(|&v| v == 0.0)
    }
}

impl<const L: usize> One for Lanes<L> {
    #[inline(always)]
    fn one() -> Self {
        Lanes::splat(1.0)
    }
}

impl<const L: usize> Sum for Lanes<L> {
    /// Lane by lane as `f64`'s `Sum` (which starts from −0.0).
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Lanes::splat(-0.0), |a, b| a + b)
    }
}

impl<const L: usize> Real for Lanes<L> {
    /// Lane 0 (read only while a lane model is built; see the module docs).
    #[inline(always)]
    fn re(self) -> f64 {
        self.0[0]
    }

    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (sin, cos) = trig::sin_cos_array(self.0);
        (Lanes(sin), Lanes(cos))
    }

    #[inline(always)]
    fn sin_cos_array<const K: usize>(x: [Self; K]) -> ([Self; K], [Self; K]) {
        let mut sin = [Lanes::zero(); K];
        let mut cos = [Lanes::zero(); K];
        for k in 0..K {
            (sin[k], cos[k]) = x[k].sin_cos();
        }
        (sin, cos)
    }

    #[inline(always)]
    fn sin_cos_std(self) -> (Self, Self) {
        (self.map(f64::sin), self.map(f64::cos))
    }

    /// Every lane `re` (the angle wraps of control laws, which are not lane code).
    #[inline(always)]
    fn with_re(self, re: f64) -> Self {
        Lanes::splat(re)
    }

    /// Each lane [`crate::reference::wrap`]ped, its bits: where every lane is within a period
    /// (fmod would return it), the two conditional shifts as selects that vectorise.
    #[inline(always)]
    fn wrap_angle(self) -> Self {
        use std::f64::consts::PI;
        if self.0.iter().all(|x| x.abs() < 2.0 * PI) {
            // `wrap`'s two branches exclude each other, so each tests the lane as given.
            Lanes(self.0.map(|a| {
                let above = if a > PI { a - 2.0 * PI } else { a };
                if a <= -PI {
                    a + 2.0 * PI
                } else {
                    above
                }
            }))
        } else {
            self.map(crate::reference::wrap)
        }
    }

    #[inline(always)]
    fn tanh(self) -> Self {
        self.map(f64::tanh)
    }

    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }

    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    #[inline]
    fn asin(self) -> Self {
        self.map(f64::asin)
    }

    #[inline]
    fn atan(self) -> Self {
        self.map(f64::atan)
    }

    #[inline(always)]
    fn clamp_to(self, lo: f64, hi: f64) -> Self {
        self.map(|v| v.clamp(lo, hi))
    }

    #[inline(always)]
    fn above_or(self, limit: f64, above: Self, otherwise: Self) -> Self {
        let mut out = otherwise.0;
        for ((v, x), a) in out.iter_mut().zip(self.0).zip(above.0) {
            if x > limit {
                *v = a;
            }
        }
        Lanes(out)
    }

    #[inline(always)]
    fn positive_or_nan(self, a: Self, b: Self) -> Self {
        let mut out = self.0;
        for ((v, a), b) in out.iter_mut().zip(a.0).zip(b.0) {
            if !(a > 0.0 && b > 0.0) {
                *v = f64::NAN;
            }
        }
        Lanes(out)
    }

    /// Cholesky in lanes, each lane nalgebra's `cholesky().solve()` of its `f64` matrix bit for
    /// bit (the same operations in the same order: the factor's column updates, the forward
    /// substitution, the back substitution's dot products from +0); a lane whose matrix is not
    /// positive definite (a pivot not > 0, where nalgebra gives `None`) gets NaN. Never `None`.
    #[inline(always)]
    fn solve_spd<const U: usize>(
        matrix: &SMatrix<Self, U, U>,
        rhs: &SVector<Self, U>,
    ) -> Option<SVector<Self, U>> {
        // The lower triangle of `factor` becomes L (M = L Lᵀ), as nalgebra's `new_internal`.
        let mut factor = *matrix;
        let mut definite = [true; L];
        for j in 0..U {
            for k in 0..j {
                let scale = -factor[(j, k)];
                for i in j..U {
                    factor[(i, j)] = scale * factor[(i, k)] + factor[(i, j)];
                }
            }
            let pivot = factor[(j, j)];
            for (ok, p) in definite.iter_mut().zip(pivot.0) {
                *ok &= p > 0.0;
            }
            let root = pivot.sqrt();
            factor[(j, j)] = root;
            for i in j + 1..U {
                factor[(i, j)] /= root;
            }
        }
        // L y = b, then Lᵀ x = y.
        let mut x = *rhs;
        for i in 0..U {
            let coefficient = x[i] / factor[(i, i)];
            x[i] = coefficient;
            for r in i + 1..U {
                x[r] = -coefficient * factor[(r, i)] + x[r];
            }
        }
        for i in (0..U).rev() {
            let mut dot = Lanes::splat(0.0);
            for k in i + 1..U {
                dot += factor[(k, i)] * x[k];
            }
            x[i] = (x[i] - dot) / factor[(i, i)];
        }
        for (i, ok) in definite.iter().enumerate() {
            if !ok {
                for v in x.iter_mut() {
                    v.0[i] = f64::NAN;
                }
            }
        }
        Some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lane by lane, `Lanes::solve_spd` against nalgebra's `f64` Cholesky solve (`None`:
    /// NaN) over `count` matrices M = A Aᵀ + δ I of U rows, lanes of 4, with badly scaled,
    /// nearly singular and indefinite ones among them; the number of indefinite lanes seen.
    fn solves_agree<const U: usize>(count: usize) -> usize {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut indefinite = 0;
        for n in 0..count {
            let mut matrices = [SMatrix::<f64, U, U>::zeros(); 4];
            let mut rhs = [SVector::<f64, U>::zeros(); 4];
            for (lane, (m, b)) in matrices.iter_mut().zip(&mut rhs).enumerate() {
                let a = SMatrix::<f64, U, U>::from_fn(|_, _| uniform());
                let scale = 10f64.powf(6.0 * uniform());
                let shift = match (n + lane) % 5 {
                    0 => -0.5,  // often indefinite
                    1 => 1e-12, // nearly singular
                    _ => 0.1,
                };
                *m = (a * a.transpose()) * scale
                    + SMatrix::<f64, U, U>::identity() * (shift * scale);
                *b = SVector::<f64, U>::from_fn(|_, _| 1e3 * uniform());
            }
            let packed = SMatrix::<Lanes<4>, U, U>::from_fn(|r, c| {
                Lanes(std::array::from_fn(|i| matrices[i][(r, c)]))
            });
            let packed_rhs =
                SVector::<Lanes<4>, U>::from_fn(|r, _| Lanes(std::array::from_fn(|i| rhs[i][r])));
            let solved = Lanes::solve_spd(&packed, &packed_rhs).expect("lanes never give None");
            for i in 0..4 {
                let expected = f64::solve_spd(&matrices[i], &rhs[i]);
                indefinite += usize::from(expected.is_none());
                let expected = expected.unwrap_or_else(|| SVector::repeat(f64::NAN));
                for r in 0..U {
                    let (got, want) = (solved[r].0[i], expected[r]);
                    assert!(
                        got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                        "U = {U}, matrix {n}, lane {i}, row {r}: {got:e} against {want:e}"
                    );
                }
            }
        }
        indefinite
    }

    #[test]
    fn the_solve_in_lanes_is_nalgebras_cholesky_bit_for_bit() {
        assert!(solves_agree::<2>(20_000) > 0);
        assert!(solves_agree::<3>(20_000) > 0);
        assert!(solves_agree::<4>(10_000) > 0);
        assert!(solves_agree::<6>(5_000) > 0);
    }

    #[test]
    fn every_lane_is_its_own_f64_operation() {
        let a = Lanes([0.3, -1.7, 2.5e-3, 7.0]);
        let b = Lanes([1.1, 0.2, -4.0, 3.0]);
        for i in 0..4 {
            let (x, y) = (a.0[i], b.0[i]);
            assert_eq!((a + b).0[i].to_bits(), (x + y).to_bits());
            assert_eq!((a - b).0[i].to_bits(), (x - y).to_bits());
            assert_eq!((a * b).0[i].to_bits(), (x * y).to_bits());
            assert_eq!((a / b).0[i].to_bits(), (x / y).to_bits());
            let (s, c) = (a * Lanes::splat(40.0)).sin_cos();
            let (s1, c1) = <f64 as Real>::sin_cos(x * 40.0);
            assert_eq!(
                (s.0[i].to_bits(), c.0[i].to_bits()),
                (s1.to_bits(), c1.to_bits())
            );
            assert_eq!(a.tanh().0[i].to_bits(), x.tanh().to_bits());
        }
        let nan = Lanes::<4>::one().positive_or_nan(a, b);
        assert_eq!(nan.0.map(f64::is_nan), [false, true, true, false]);
        let total: Lanes<4> = [a, b].into_iter().sum();
        assert_eq!(total, a + b);
        let zero: Lanes<2> = std::iter::empty().sum();
        let scalar_zero: f64 = std::iter::empty::<f64>().sum();
        assert_eq!(zero.0[0].to_bits(), scalar_zero.to_bits());
    }

    #[test]
    fn a_solve_that_fails_in_one_lane_is_nan_there_only() {
        let matrix = SMatrix::<Lanes<2>, 3, 3>::from_fn(|i, j| {
            let d = if i == j { 2.0 } else { 0.5 };
            Lanes([d, if i == j { -1.0 } else { 0.5 }])
        });
        let rhs = SVector::<Lanes<2>, 3>::repeat(Lanes([1.0, 1.0]));
        let x = Lanes::solve_spd(&matrix, &rhs).unwrap();
        let scalar = f64::solve_spd(&matrix.map(|v| v.0[0]), &rhs.map(|v| v.0[0])).unwrap();
        for k in 0..3 {
            assert_eq!(x[k].0[0], scalar[k]);
            assert!(x[k].0[1].is_nan());
        }
    }

    #[test]
    fn an_angle_wrapped_in_lanes_is_each_lane_s_wrap() {
        use crate::reference::wrap;
        use std::f64::consts::PI;
        // The edges of both branches and of the period, four ulps either side, and −0.0.
        let mut angles = vec![-0.0, 0.0];
        for edge in [PI, -PI, 2.0 * PI, -2.0 * PI] {
            for k in -4..=4_i64 {
                angles.push(f64::from_bits((edge.to_bits() as i64 + k) as u64));
            }
        }
        angles.extend((-2000..=2000).map(|i| f64::from(i) * 2.0 * PI / 1000.0 + 1e-3));
        // Groups within a period (the selects), then groups with one lane beyond it (fmod in
        // every lane), and NaN and infinities.
        for group in angles.chunks(8) {
            let mut lanes = Lanes([0.1; 8]);
            lanes.0[..group.len()].copy_from_slice(group);
            for (wrapped, angle) in lanes.wrap_angle().0.iter().zip(lanes.0) {
                assert_eq!(wrapped.to_bits(), wrap(angle).to_bits(), "wrap({angle:e})");
            }
        }
        let odd = Lanes([f64::NAN, 1e300, f64::INFINITY, -7.0, 3.0, -3.2, PI, -PI]);
        for (wrapped, angle) in odd.wrap_angle().0.iter().zip(odd.0) {
            assert_eq!(wrapped.to_bits(), wrap(angle).to_bits(), "wrap({angle:e})");
        }
        // A dual number keeps its derivative; f64 is `wrap`.
        let dual = crate::scalar::Dual::<1>::variable(7.0, 0).wrap_angle();
        assert_eq!((dual.re, dual.eps), (wrap(7.0), [1.0]));
        assert_eq!(Real::wrap_angle(-4.0_f64).to_bits(), wrap(-4.0).to_bits());
    }
}

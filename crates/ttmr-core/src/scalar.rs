//! The scalar the model is written over: [`Real`], implemented for `f64` (the simulation) and for
//! the forward-mode dual number [`Dual`] (exact derivatives, docs/derivatives.md).
//!
//! A dual number x + Σ ε_k ẋ_k carries the value and its derivatives along D seed directions;
//! every operation applies the chain rule. The real part of every operation is the `f64`
//! operation itself (same order, same rounding, the same `sin_cos` of `crate::trig`), so a
//! dual evaluation of the model reproduces the `f64` evaluation bit for bit in its real part.
//!
//! Why not the `num-dual` crate (0.16, which builds with nalgebra 0.35): its quotient is
//! a·(1/b) and its tanh is sinh/cosh, so its real parts differ from `f64` by an ulp, and its
//! derivative part is an `Option` tested at every operation. The model needs a handful of
//! operations; they are below, each with its derivative rule.

use std::fmt::Debug;
use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use nalgebra::{SMatrix, SVector};
use num_traits::{One, Zero};

use crate::trig;

/// The zero vector, built in place: nalgebra's `zeros()` fills a temporary through an
/// iterator and copies it out (a `memcpy` call per vector of lanes in the rollout kernels).
#[inline(always)]
pub(crate) fn zero_vector<S: Real, const N: usize>() -> SVector<S, N> {
    SVector::from_array_storage(nalgebra::ArrayStorage([[S::zero(); N]; 1]))
}

/// A real number the model can be evaluated in: `f64`, or a [`Dual`] carrying derivatives.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Zero
    + One
    + Sum
    + From<f64>
{
    /// The value (the real part).
    fn re(self) -> f64;

    /// (sin x, cos x) with `crate::trig::sin_cos` for the value.
    fn sin_cos(self) -> (Self, Self);

    /// (sin, cos) of K angles with `crate::trig::sin_cos_array` for the values.
    fn sin_cos_array<const K: usize>(x: [Self; K]) -> ([Self; K], [Self; K]);

    /// (sin x, cos x) with the standard library's `f64::sin_cos` for the value (where the
    /// `f64` code calls it).
    fn sin_cos_std(self) -> (Self, Self);

    /// The same derivatives with the value replaced by `re` (x − 2πk for an angle wrap: the
    /// value is the `f64` function's, the derivative 1).
    fn with_re(self, re: f64) -> Self;

    /// The angle x wrapped to (−π, π] by [`crate::reference::wrap`] (lane by lane for
    /// [`crate::lanes::Lanes`]; for dual numbers x − 2πk, the derivatives unchanged).
    #[inline(always)]
    fn wrap_angle(self) -> Self {
        self.with_re(crate::reference::wrap(self.re()))
    }

    /// tanh x.
    fn tanh(self) -> Self;

    /// |x| (derivative sign(x); at 0 that of x itself).
    fn abs(self) -> Self;

    /// √x.
    fn sqrt(self) -> Self;

    /// arcsin x, in [−π/2, π/2].
    fn asin(self) -> Self;

    /// arctan x, in (−π/2, π/2).
    fn atan(self) -> Self;

    /// x limited to [lo, hi] like [`f64::clamp`] (derivative 0 where limited; NaN passes).
    #[inline(always)]
    fn clamp_to(self, lo: f64, hi: f64) -> Self {
        if self.re() < lo {
            Self::from(lo)
        } else if self.re() > hi {
            Self::from(hi)
        } else {
            self
        }
    }

    /// `above` where x > limit, `otherwise` elsewhere (lane by lane for
    /// [`crate::lanes::Lanes`]): the wheel-speed test of [`crate::control::Limits::apply`].
    #[inline(always)]
    fn above_or(self, limit: f64, above: Self, otherwise: Self) -> Self {
        if self.re() > limit {
            above
        } else {
            otherwise
        }
    }

    /// x where a > 0 and b > 0, NaN elsewhere (lane by lane for [`crate::lanes::Lanes`]): the
    /// positive-definiteness test of the 2 × 2 solve of eq (19).
    #[inline(always)]
    fn positive_or_nan(self, a: Self, b: Self) -> Self {
        if a.re() > 0.0 && b.re() > 0.0 {
            self
        } else {
            Self::from(f64::NAN)
        }
    }

    /// x = M⁻¹ b for a symmetric positive definite M (Cholesky), `None` if M is not.
    fn solve_spd<const U: usize>(
        matrix: &SMatrix<Self, U, U>,
        rhs: &SVector<Self, U>,
    ) -> Option<SVector<Self, U>>;
}

impl Real for f64 {
    #[inline(always)]
    fn re(self) -> f64 {
        self
    }

    #[inline(always)]
    fn sin_cos(self) -> (f64, f64) {
        trig::sin_cos(self)
    }

    #[inline(always)]
    fn sin_cos_array<const K: usize>(x: [f64; K]) -> ([f64; K], [f64; K]) {
        trig::sin_cos_array(x)
    }

    #[inline(always)]
    fn sin_cos_std(self) -> (f64, f64) {
        f64::sin_cos(self)
    }

    #[inline(always)]
    fn with_re(self, re: f64) -> f64 {
        re
    }

    #[inline(always)]
    fn tanh(self) -> f64 {
        f64::tanh(self)
    }

    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }

    #[inline]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }

    #[inline]
    fn asin(self) -> f64 {
        f64::asin(self)
    }

    #[inline]
    fn atan(self) -> f64 {
        f64::atan(self)
    }

    #[inline(always)]
    fn clamp_to(self, lo: f64, hi: f64) -> f64 {
        self.clamp(lo, hi)
    }

    #[inline]
    fn solve_spd<const U: usize>(
        matrix: &SMatrix<f64, U, U>,
        rhs: &SVector<f64, U>,
    ) -> Option<SVector<f64, U>> {
        matrix.cholesky().map(|c| c.solve(rhs))
    }
}

/// A forward-mode dual number: value `re` and its derivatives `eps` along D seed directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const D: usize> {
    /// The value.
    pub re: f64,
    /// ∂value/∂seed_k, k = 0..D.
    pub eps: [f64; D],
}

impl<const D: usize> Dual<D> {
    /// A constant (every derivative zero).
    #[inline(always)]
    pub fn constant(re: f64) -> Self {
        Dual { re, eps: [0.0; D] }
    }

    /// The seed variable `k`: value `re`, ∂/∂seed_k = 1.
    #[inline]
    pub fn variable(re: f64, k: usize) -> Self {
        let mut eps = [0.0; D];
        eps[k] = 1.0;
        Dual { re, eps }
    }

    /// f(x) with f(re) = `value` and f'(re) = `slope` (the chain rule).
    #[inline(always)]
    fn chain(self, value: f64, slope: f64) -> Self {
        let mut eps = self.eps;
        for e in &mut eps {
            *e *= slope;
        }
        Dual { re: value, eps }
    }
}

impl<const D: usize> From<f64> for Dual<D> {
    #[inline(always)]
    fn from(re: f64) -> Self {
        Dual::constant(re)
    }
}

impl<const D: usize> Add for Dual<D> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, other: Self) -> Self {
        self += other;
        self
    }
}

impl<const D: usize> AddAssign for Dual<D> {
    #[inline(always)]
    fn add_assign(&mut self, other: Self) {
        self.re += other.re;
        for (e, o) in self.eps.iter_mut().zip(other.eps) {
            *e += o;
        }
    }
}

impl<const D: usize> Sub for Dual<D> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, other: Self) -> Self {
        self -= other;
        self
    }
}

impl<const D: usize> SubAssign for Dual<D> {
    #[inline(always)]
    fn sub_assign(&mut self, other: Self) {
        self.re -= other.re;
        for (e, o) in self.eps.iter_mut().zip(other.eps) {
            *e -= o;
        }
    }
}

impl<const D: usize> Mul for Dual<D> {
    type Output = Self;
    /// (ab)' = a'b + ab'.
    #[inline(always)]
    #[allow(clippy::suspicious_arithmetic_impl)] // the product rule
    fn mul(self, other: Self) -> Self {
        Dual {
            re: self.re * other.re,
            eps: std::array::from_fn(|k| self.eps[k] * other.re + self.re * other.eps[k]),
        }
    }
}

impl<const D: usize> MulAssign for Dual<D> {
    #[inline(always)]
    fn mul_assign(&mut self, other: Self) {
        *self = *self * other;
    }
}

impl<const D: usize> Div for Dual<D> {
    type Output = Self;
    /// (a/b)' = (a' − (a/b) b')/b, with the value a/b rounded as in `f64`.
    #[inline(always)]
    #[allow(clippy::suspicious_arithmetic_impl)] // the quotient rule
    fn div(self, other: Self) -> Self {
        let re = self.re / other.re;
        Dual {
            re,
            eps: std::array::from_fn(|k| (self.eps[k] - re * other.eps[k]) / other.re),
        }
    }
}

impl<const D: usize> DivAssign for Dual<D> {
    #[inline(always)]
    fn div_assign(&mut self, other: Self) {
        *self = *self / other;
    }
}

impl<const D: usize> Neg for Dual<D> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Dual {
            re: -self.re,
            eps: self.eps.map(|e| -e),
        }
    }
}

impl<const D: usize> Zero for Dual<D> {
    #[inline(always)]
    fn zero() -> Self {
        Dual::constant(0.0)
    }
    fn is_zero(&self) -> bool {
        self.re == 0.0 && self.eps.iter().all(|&e| e == 0.0)
    }
}

impl<const D: usize> One for Dual<D> {
    #[inline(always)]
    fn one() -> Self {
        Dual::constant(1.0)
    }
}

impl<const D: usize> Sum for Dual<D> {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Dual::constant(0.0), |a, b| a + b)
    }
}

impl<const D: usize> Real for Dual<D> {
    #[inline(always)]
    fn re(self) -> f64 {
        self.re
    }

    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = trig::sin_cos(self.re);
        (self.chain(s, c), self.chain(c, -s))
    }

    #[inline]
    fn sin_cos_array<const K: usize>(x: [Self; K]) -> ([Self; K], [Self; K]) {
        let (s, c) = trig::sin_cos_array(x.map(|v| v.re));
        (
            std::array::from_fn(|i| x[i].chain(s[i], c[i])),
            std::array::from_fn(|i| x[i].chain(c[i], -s[i])),
        )
    }

    #[inline]
    fn sin_cos_std(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }

    #[inline(always)]
    fn with_re(self, re: f64) -> Self {
        Dual { re, eps: self.eps }
    }

    #[inline]
    fn tanh(self) -> Self {
        let t = self.re.tanh();
        self.chain(t, 1.0 - t * t)
    }

    #[inline]
    fn abs(self) -> Self {
        if self.re.is_sign_negative() {
            -self
        } else {
            self
        }
    }

    #[inline]
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        self.chain(r, 0.5 / r)
    }

    #[inline]
    fn asin(self) -> Self {
        self.chain(self.re.asin(), 1.0 / (1.0 - self.re * self.re).sqrt())
    }

    #[inline]
    fn atan(self) -> Self {
        self.chain(self.re.atan(), 1.0 / (1.0 + self.re * self.re))
    }

    /// The value solved as in `f64` (same Cholesky), then M x' = b' − M' x for each seed.
    fn solve_spd<const U: usize>(
        matrix: &SMatrix<Self, U, U>,
        rhs: &SVector<Self, U>,
    ) -> Option<SVector<Self, U>> {
        let cholesky = matrix.map(|m| m.re).cholesky()?;
        let value = cholesky.solve(&rhs.map(|b| b.re));
        let mut x = value.map(Dual::constant);
        for k in 0..D {
            let mut tangent = SVector::<f64, U>::from_fn(|i, _| rhs[i].eps[k]);
            for i in 0..U {
                for j in 0..U {
                    tangent[i] -= matrix[(i, j)].eps[k] * value[j];
                }
            }
            let dx = cholesky.solve(&tangent);
            for i in 0..U {
                x[i].eps[k] = dx[i];
            }
        }
        Some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Derivatives of each operation against their closed forms, and f64 values bit for bit.
    #[test]
    fn operations_follow_the_chain_rule_with_f64_values() {
        let x = Dual::<2>::variable(0.7, 0);
        let y = Dual::<2>::variable(-1.3, 1);
        let q = x / y;
        assert_eq!(q.re, 0.7 / -1.3);
        assert!((q.eps[0] - 1.0 / -1.3).abs() < 1e-15);
        assert!((q.eps[1] + 0.7 / (1.3 * 1.3)).abs() < 1e-15);
        let p = x * y - x + y;
        assert_eq!(p.eps, [-1.3 - 1.0, 0.7 + 1.0]);
        let (s, c) = x.sin_cos();
        assert_eq!((s.re, c.re), trig::sin_cos(0.7));
        assert_eq!((s.eps[0], c.eps[0]), (c.re, -s.re));
        let t = y.tanh();
        assert_eq!(t.re, (-1.3f64).tanh());
        assert!((t.eps[1] - 1.0 / (1.3f64).cosh().powi(2)).abs() < 1e-15);
        let (sa, ca) = Dual::sin_cos_array([x, y, x * y]);
        let (s2, c2) = trig::sin_cos_array([0.7, -1.3, 0.7 * -1.3]);
        assert_eq!(sa.map(|v| v.re), s2);
        assert_eq!(ca.map(|v| v.re), c2);
        assert!((sa[2].eps[0] - c2[2] * -1.3).abs() < 1e-15);
        let r = x.sqrt();
        assert_eq!(r.re, 0.7f64.sqrt());
        assert!((r.eps[0] - 0.5 / 0.7f64.sqrt()).abs() < 1e-15);
        let a = (x - Dual::constant(0.2)).asin();
        assert_eq!(a.re, (0.7f64 - 0.2).asin());
        assert!((a.eps[0] - 1.0 / (1.0 - 0.25f64).sqrt()).abs() < 1e-14);
        let t = y.atan();
        assert_eq!(t.re, (-1.3f64).atan());
        assert!((t.eps[1] - 1.0 / (1.0 + 1.69)).abs() < 1e-15);
    }

    /// d(M⁻¹b)/dp = M⁻¹(b' − M' M⁻¹ b) against a finite difference, value as f64's Cholesky.
    #[test]
    fn spd_solve_differentiates_the_inverse() {
        let system = |p: Dual<1>| {
            let (one, half) = (Dual::from(1.0), Dual::from(0.5));
            let m = SMatrix::<Dual<1>, 3, 3>::new(
                Dual::from(4.0) + p,
                one,
                p * p,
                one,
                Dual::from(3.0),
                half,
                p * p,
                half,
                Dual::from(2.0) + p * p,
            );
            let b = SVector::<Dual<1>, 3>::new(p, one, Dual::from(-2.0) * p);
            (m, b)
        };
        let solve = |p: Dual<1>| {
            let (m, b) = system(p);
            Dual::solve_spd(&m, &b).expect("SPD")
        };
        let x = solve(Dual::variable(0.3, 0));
        let h = 1e-6;
        let (xp, xm) = (solve(Dual::from(0.3 + h)), solve(Dual::from(0.3 - h)));
        for i in 0..3 {
            let fd = (xp[i].re - xm[i].re) / (2.0 * h);
            assert!(
                (x[i].eps[0] - fd).abs() < 1e-8,
                "{i}: {} vs {fd}",
                x[i].eps[0]
            );
        }
        let (m, b) = system(Dual::variable(0.3, 0));
        let f = f64::solve_spd(&m.map(|v| v.re), &b.map(|v| v.re)).expect("SPD");
        assert_eq!(x.map(|v| v.re), f);
    }
}

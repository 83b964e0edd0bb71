//! ODE integrators for fixed-size states `y' = f(t, y)`, `y: SVector<f64, N>`.
//!
//! Two methods:
//!
//! * [`rk4_step`]: one step of the classic 4-stage Runge–Kutta method (order 4, fixed step).
//! * [`Dopri5`]: the Dormand–Prince 5(4) pair with Hairer's step-size control, FSAL, dense
//!   output of order 4 and event location, following the DOPRI5 code of Hairer & Wanner.
//!
//! Reference: Hairer, Nørsett & Wanner, *Solving Ordinary Differential Equations I: Nonstiff
//! Problems*, 2nd ed., Springer 1993, sec. II.4–II.6 (step-size control and the initial step
//! in II.4, dense output in II.6, the DOPRI5 code in the appendix).
//!
//! The state has a compile-time size `N`; a model may use fewer components than that
//! ("active dimension" [`Dopri5Settings::dim`]). The unused tail must stay zero with zero
//! derivative, and it is left out of every error norm so that padding a state does not
//! change the step sequence.
//!
//! Nothing here allocates on the heap while stepping: all stage vectors are `SVector`s on the
//! stack and the right-hand side is a generic `FnMut`, so a step costs only the stages
//! themselves. Errors (which carry a `String`) are the only allocation, on failure.
//!
//! ```
//! use nalgebra::SVector;
//! use ttmr_core::integrate::{Dopri5, Dopri5Settings};
//!
//! // y' = -y, y(0) = 1  =>  y(1) = e^-1
//! let mut f = |_t: f64, y: &SVector<f64, 1>| -y;
//! let mut dp = Dopri5::new(Dopri5Settings { rtol: 1e-10, atol: 1e-12, ..Default::default() })?;
//! let (y1, stats) = dp.integrate(&mut f, 0.0, &SVector::<f64, 1>::new(1.0), 1.0)?;
//! assert!((y1[0] - (-1.0f64).exp()).abs() < 1e-9);
//! assert_eq!(stats.fevals, 6 * (stats.accepted + stats.rejected) + 2);
//! # Ok::<(), ttmr_core::Error>(())
//! ```

pub mod dopri5;
pub mod rk4;

pub use dopri5::{Dopri5, Dopri5Settings};
pub use rk4::{rk4_step, rk4_step_from};

/// Counters of one integration (since the last [`Dopri5::reset`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected step attempts (all of them, including those before the first accepted step).
    pub rejected: u64,
    /// Evaluations of the right-hand side `f`.
    pub fevals: u64,
}

/// What one accepted step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Start of the step, s.
    pub t_old: f64,
    /// End of the step (the new current time), s.
    pub t: f64,
    /// Step size used, s (`t - t_old` up to rounding).
    pub h: f64,
    /// Scaled RMS error estimate of the step (`<= 1` for a controlled step; in fixed-step
    /// mode it is reported but not acted on, so it may exceed 1).
    pub err: f64,
    /// Attempts rejected before this step was accepted.
    pub rejected: u32,
}

/// Iteration cap of [`locate_event`]; Brent's method needs far fewer, this only bounds a
/// pathological `g` (NaN, discontinuous).
const LOCATE_MAX_ITER: usize = 200;

/// Finds a root of `g` in `[t_a, t_b]` by Brent's method, given `g_a = g(t_a)`, `g_b = g(t_b)`.
///
/// Meant for event functions evaluated through a dense output (for example
/// `|t| event(t, &stepper.dense(t))`): it needs no derivative, converges superlinearly on
/// the smooth interpolant and falls back to bisection whenever interpolation stalls.
///
/// Returns a time within `tol` (plus a few ulps of `t`) of a sign change of `g`. If `g_a` or
/// `g_b` is exactly zero, that endpoint is returned. If `g_a` and `g_b` have the same sign
/// (no bracketed root, a caller error), the endpoint with the smaller `|g|` is returned.
/// `t_b < t_a` is allowed.
pub fn locate_event<F: FnMut(f64) -> f64>(
    mut g: F,
    t_a: f64,
    t_b: f64,
    g_a: f64,
    g_b: f64,
    tol: f64,
) -> f64 {
    if g_a == 0.0 {
        return t_a;
    }
    if g_b == 0.0 {
        return t_b;
    }
    if (g_a > 0.0) == (g_b > 0.0) {
        return if g_a.abs() < g_b.abs() { t_a } else { t_b };
    }
    let tol = tol.abs();
    // Brent (1973), "zeroin": b is the best estimate, [b, c] brackets the root, a is the
    // previous b (for the secant / inverse quadratic step).
    let (mut a, mut b) = (t_a, t_b);
    let (mut fa, mut fb) = (g_a, g_b);
    let (mut c, mut fc) = (b, fb);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..LOCATE_MAX_ITER {
        if (fb > 0.0) == (fc > 0.0) {
            // The root is between a and b: restart the bracket from a.
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * tol;
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol1 || fb == 0.0 {
            return b;
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                // Secant step.
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                // Inverse quadratic interpolation.
                let qa = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qa * (qa - r) - (b - a) * (r - 1.0));
                q = (qa - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            // Accept the interpolation only if it falls well inside the bracket and shrinks
            // faster than bisection would; otherwise bisect.
            if 2.0 * p < (3.0 * xm * q - (tol1 * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(xm) };
        fb = g(b);
    }
    b
}

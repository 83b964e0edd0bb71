//! The classic 4-stage Runge–Kutta method (Hairer, Nørsett & Wanner, Solving ODEs I, sec. II.1).

use nalgebra::SVector;

use crate::scalar::Real;

/// Advances `y' = f(t, y)` by one classic RK4 step of size `h` from `(t, y)` and returns `y(t + h)`.
///
/// Fourth order, four evaluations of `f`, no error estimate and no allocation. `h` may be
/// negative (integration backwards in time).
pub fn rk4_step<const N: usize, S: Real, F>(
    f: &mut F,
    t: f64,
    y: &SVector<S, N>,
    h: f64,
) -> SVector<S, N>
where
    F: FnMut(f64, &SVector<S, N>) -> SVector<S, N>,
{
    let k1 = f(t, y);
    rk4_step_from(f, t, y, &k1, h)
}

/// [`rk4_step`] with the first stage k1 = f(t, y) already known (e.g. computed together with
/// the controller's observation at the start of the step): three evaluations of `f`.
pub fn rk4_step_from<const N: usize, S: Real, F>(
    f: &mut F,
    t: f64,
    y: &SVector<S, N>,
    k1: &SVector<S, N>,
    h: f64,
) -> SVector<S, N>
where
    F: FnMut(f64, &SVector<S, N>) -> SVector<S, N>,
{
    let half = 0.5 * h;
    let step = [S::from(half), S::from(h), S::from(h / 6.0)];
    rk4_stages(f, [t + half, t + h], y, k1, step)
}

/// Stages 2–4 of an RK4 step from k1, the step's constants [h/2, h, h/6] given in the scalar
/// (lanes take steps of their own length, `crate::simulation` lane runs) and `f` called at the
/// stage times [t + h/2, t + h]: what [`rk4_step_from`] computes, bit for bit.
#[inline]
pub(crate) fn rk4_stages<const N: usize, S: Real, F>(
    f: &mut F,
    [t_half, t_full]: [f64; 2],
    y: &SVector<S, N>,
    k1: &SVector<S, N>,
    [half, h, sixth]: [S; 3],
) -> SVector<S, N>
where
    F: FnMut(f64, &SVector<S, N>) -> SVector<S, N>,
{
    let k1 = *k1;
    let k2 = f(t_half, &(y + k1 * half));
    let k3 = f(t_half, &(y + k2 * half));
    let k4 = f(t_full, &(y + k3 * h));
    y + (k1 + (k2 + k3) * S::from(2.0) + k4) * sixth
}

//! The classic 4-stage Runge–Kutta method (Hairer, Nørsett & Wanner, Solving ODEs I, sec. II.1).

use nalgebra::SVector;

use crate::scalar::Real;

/// One classic RK4 step of `y' = f(t, y)` with `f` written as `|t, y| expression`: the body of
/// [`rk4_step`], [`rk4_step_from`] and [`rk4_stages`], and of kernels that must have the
/// right-hand side compiled inside them, where a closure would stay a function of its own (a
/// `#[target_feature]` kernel does not pass its instructions on to a closure it calls: the AVX2
/// rollouts of `crate::stepper`). The stages are one loop, so the expression is expanded once.
///
/// `rk4!(|t, y| f, t, y, h)`: a step of `h` from `(t, y)`.
/// `rk4!(|t, y| f, first, [t, t + h/2, t + h], y, [h/2, h, h/6])`: the general form, the step's
/// constants in the scalar (lanes take steps of their own length) and the first stage given
/// (`Some(k1)`) or evaluated at `t` (`None`).
macro_rules! rk4 {
    (|$time:ident, $at:ident| $f:expr, $t:expr, $y:expr, $h:expr) => {{
        let (t, y, h): (f64, &SVector<_, _>, f64) = ($t, $y, $h);
        let half = 0.5 * h;
        let lift = $crate::integrate::rk4::scalar_like;
        let steps = [lift(y, half), lift(y, h), lift(y, h / 6.0)];
        rk4!(|$time, $at| $f, None, [t, t + half, t + h], y, steps)
    }};
    (|$time:ident, $at:ident| $f:expr, $first:expr, $times:expr, $y:expr, $steps:expr) => {{
        let first: Option<SVector<_, _>> = $first;
        let [t, t_half, t_full]: [f64; 3] = $times;
        let y: &SVector<_, _> = $y;
        let [half, step, sixth] = $steps;
        let mut k = [$crate::scalar::zero_vector(); 4];
        if let Some(k1) = first {
            k[0] = k1;
        }
        for stage in usize::from(first.is_some())..4 {
            let ($time, $at) = match stage {
                0 => (t, *y),
                1 => (t_half, $crate::integrate::rk4::along(y, &k[0], half)),
                2 => (t_half, $crate::integrate::rk4::along(y, &k[1], half)),
                _ => (t_full, $crate::integrate::rk4::along(y, &k[2], step)),
            };
            let $at = &$at;
            k[stage] = $f;
        }
        $crate::integrate::rk4::combined(y, &k, sixth)
    }};
}
pub(crate) use rk4;

/// A stage's point `y + k·h` (for [`rk4!`]), component by component as nalgebra's `&y + k * h`
/// computes it (k_i·h, then y_i + that): the same bits. Always inlined, so that a
/// `#[target_feature]` kernel compiles it with its instruction set: nalgebra's `&Matrix +
/// Matrix` stayed a call there, compiled for the baseline (SSE2 adds of eight-lane vectors,
/// whose narrow stores the kernel then read back as wide loads).
#[inline(always)]
pub(crate) fn along<S: Real, const N: usize>(
    y: &SVector<S, N>,
    k: &SVector<S, N>,
    h: S,
) -> SVector<S, N> {
    let mut point = *y;
    for i in 0..N {
        point[i] = y[i] + k[i] * h;
    }
    point
}

/// The step's end `y + (k1 + (k2 + k3)·2 + k4)·sixth` (for [`rk4!`]), component by component
/// in nalgebra's order of operations (the same bits), always inlined like [`along`].
#[inline(always)]
pub(crate) fn combined<S: Real, const N: usize>(
    y: &SVector<S, N>,
    k: &[SVector<S, N>; 4],
    sixth: S,
) -> SVector<S, N> {
    let two = S::from(2.0);
    let mut end = *y;
    for i in 0..N {
        end[i] = y[i] + ((k[0][i] + (k[1][i] + k[2][i]) * two + k[3][i]) * sixth);
    }
    end
}

/// `value` in the scalar of `like` (for [`rk4!`], which names no type).
#[inline(always)]
pub(crate) fn scalar_like<S: Real, const N: usize>(_like: &SVector<S, N>, value: f64) -> S {
    S::from(value)
}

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
    rk4!(|time, at| f(time, at), t, y, h)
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
    rk4!(
        |time, at| f(time, at),
        Some(*k1),
        [t_half, t_half, t_full],
        y,
        [half, h, sixth]
    )
}

//! Convergence, accuracy and robustness tests of `ttmr_core::integrate`.
//!
//! Run with `--nocapture` to see the measured orders and the Arenstorf statistics.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{SMatrix, SVector};
use ttmr_core::integrate::*;
use ttmr_core::Error;

type V1 = SVector<f64, 1>;
type V2 = SVector<f64, 2>;
type V4 = SVector<f64, 4>;

#[path = "support/counting_allocator.rs"]
mod counting_allocator;
use counting_allocator::allocations_in;

// ---------------------------------------------------------------------------------------
// Test problems.

/// Damped rotation: y' = A y, A = [[-d, 1], [-1, -d]].
const DECAY: f64 = 0.1;

fn rot_decay(_t: f64, y: &V2) -> V2 {
    SMatrix::<f64, 2, 2>::new(-DECAY, 1.0, -1.0, -DECAY) * y
}

/// Exact solution of [`rot_decay`]: y(t) = e^{-d t} R(t) y0 with R(t) = [[c, s], [-s, c]].
fn rot_decay_exact(t: f64, y0: &V2) -> V2 {
    let (s, c) = t.sin_cos();
    SMatrix::<f64, 2, 2>::new(c, s, -s, c) * y0 * (-DECAY * t).exp()
}

const Y0: [f64; 2] = [1.0, 0.5];

fn y0() -> V2 {
    V2::new(Y0[0], Y0[1])
}

/// Observed orders log2(e_i / e_{i+1}) of errors at step sizes halved each time.
fn observed_orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// `[1.234e-5, ...]` for printing.
fn sci(values: &[f64]) -> String {
    let parts: Vec<String> = values.iter().map(|v| format!("{v:.3e}")).collect();
    format!("[{}]", parts.join(", "))
}

fn settings<const N: usize>(tol: f64) -> Dopri5Settings<N> {
    Dopri5Settings {
        rtol: tol,
        atol: tol,
        ..Default::default()
    }
}

// Arenstorf orbit (Hairer, Nørsett & Wanner, Solving ODEs I, sec. II.0, eq. 0.1).
const MU: f64 = 0.012277471;
const ARENSTORF_T: f64 = 17.065_216_560_157_962_558_891_720_624_9;
// Digits as printed in the book (more than f64 holds).
#[allow(clippy::excessive_precision)]
const ARENSTORF_Y0: [f64; 4] = [0.994, 0.0, 0.0, -2.001_585_106_379_082_522_405_378_622_24];

/// Arenstorf right-hand side on the first 4 components of any padded state.
fn arenstorf<const N: usize>(_t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
    let mu1 = 1.0 - MU;
    // r^3 as r^2 * sqrt(r^2), as in Hairer's driver, so the reference counts below apply.
    let r1 = (y[0] + MU).powi(2) + y[1].powi(2);
    let d1 = r1 * r1.sqrt();
    let r2 = (y[0] - mu1).powi(2) + y[1].powi(2);
    let d2 = r2 * r2.sqrt();
    let mut dy = SVector::<f64, N>::zeros();
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = y[0] + 2.0 * y[3] - mu1 * (y[0] + MU) / d1 - MU * (y[0] - mu1) / d2;
    dy[3] = y[1] - 2.0 * y[2] - mu1 * y[1] / d1 - MU * y[1] / d2;
    dy
}

fn arenstorf_y0<const N: usize>() -> SVector<f64, N> {
    let mut y = SVector::<f64, N>::zeros();
    for (i, v) in ARENSTORF_Y0.iter().enumerate() {
        y[i] = *v;
    }
    y
}

// ---------------------------------------------------------------------------------------
// 1. RK4 order.

fn rk4_error(n: usize, t_end: f64) -> f64 {
    let h = t_end / n as f64;
    let mut y = y0();
    let mut f = rot_decay;
    for i in 0..n {
        y = rk4_step(&mut f, i as f64 * h, &y, h);
    }
    (y - rot_decay_exact(t_end, &y0())).norm()
}

#[test]
fn rk4_global_error_is_order_4() {
    let errors: Vec<f64> = [20, 40, 80, 160, 320]
        .iter()
        .map(|&n| rk4_error(n, 5.0))
        .collect();
    let orders = observed_orders(&errors);
    println!(
        "RK4 errors {}\nRK4 observed orders {orders:.4?}",
        sci(&errors)
    );
    for p in orders {
        assert!((p - 4.0).abs() < 0.15, "observed RK4 order {p}");
    }
}

#[test]
fn rk4_matches_scalar_exponential() {
    // y' = λ y, y(1) = e^λ: the single step reproduces the degree-4 Taylor polynomial.
    let lambda = -0.7;
    let mut f = |_t: f64, y: &V1| y * lambda;
    let h = 0.1;
    let y1 = rk4_step(&mut f, 0.0, &V1::new(1.0), h);
    let z: f64 = lambda * h;
    let taylor = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
    assert!((y1[0] - taylor).abs() < 1e-15);
}

// ---------------------------------------------------------------------------------------
// 2. DP5 order (fixed step) and tolerance proportionality (adaptive).

fn dp5_fixed_error(n: usize, t_end: f64) -> f64 {
    let h = t_end / n as f64;
    let mut f = rot_decay;
    let mut dp = Dopri5::<2>::new(settings(1e-6)).unwrap();
    dp.reset(&mut f, 0.0, &y0()).unwrap();
    for _ in 0..n {
        dp.step_fixed(&mut f, h).unwrap();
    }
    assert!((dp.t() - t_end).abs() < 1e-12);
    (dp.y() - rot_decay_exact(dp.t(), &y0())).norm()
}

#[test]
fn dp5_fixed_step_global_error_is_order_5() {
    let errors: Vec<f64> = [10, 20, 40, 80]
        .iter()
        .map(|&n| dp5_fixed_error(n, 5.0))
        .collect();
    let orders = observed_orders(&errors);
    println!(
        "DP5 fixed-step errors {}\nDP5 observed orders {orders:.4?}",
        sci(&errors)
    );
    for p in orders {
        assert!((p - 5.0).abs() < 0.2, "observed DP5 order {p}");
    }
}

#[test]
fn dp5_adaptive_error_follows_tolerance() {
    let t_end = 10.0;
    let exact = rot_decay_exact(t_end, &y0());
    let scale = y0().norm();
    let mut previous = f64::INFINITY;
    for k in [4, 6, 8, 10, 12] {
        let tol = 10f64.powi(-k);
        let mut dp = Dopri5::<2>::new(settings(tol)).unwrap();
        let (y, stats) = dp.integrate(&mut rot_decay, 0.0, &y0(), t_end).unwrap();
        let err = (y - exact).norm();
        println!(
            "tol {tol:.0e}: global error {err:.3e} ({} accepted, {} rejected)",
            stats.accepted, stats.rejected
        );
        assert!(err < previous, "error did not decrease at tol {tol:e}");
        assert!(
            err < 10.0 * tol * scale,
            "error {err:e} too large for tol {tol:e}"
        );
        previous = err;
    }
}

/// Integrates 0 → t_end in control ticks of `tick` (h_max = tick), restarting at every tick
/// either from scratch (`reset`: f and the automatic first step again) or with the known
/// derivative and the carried step size (`restart`). Returns the end state and f-evaluations.
fn ticked(tol: f64, tick: f64, t_end: f64, carry: bool) -> (V2, u64) {
    let mut dp = Dopri5::<2>::new(Dopri5Settings {
        h_max: tick,
        ..settings(tol)
    })
    .unwrap();
    let (mut t, mut y, mut evaluations) = (0.0, y0(), 0);
    let ticks = (t_end / tick).round() as usize;
    for k in 1..=ticks {
        let t_next = k as f64 * tick;
        if carry {
            let dydt = rot_decay(t, &y);
            evaluations += 1;
            dp.restart(&mut rot_decay, t, &y, &dydt).unwrap();
        } else {
            dp.reset(&mut rot_decay, t, &y).unwrap();
        }
        while dp.t() < t_next {
            dp.step(&mut rot_decay, t_next).unwrap();
        }
        evaluations += dp.stats().fevals;
        (t, y) = (t_next, *dp.y());
    }
    (y, evaluations)
}

#[test]
fn dp5_restart_carries_the_step_size_and_stays_within_tolerance() {
    let t_end = 10.0;
    let exact = rot_decay_exact(t_end, &y0());
    for (tol, tick) in [(1e-6, 0.5), (1e-9, 0.5), (1e-9, 2.0)] {
        let (y_reset, n_reset) = ticked(tol, tick, t_end, false);
        let (y_carry, n_carry) = ticked(tol, tick, t_end, true);
        let (e_reset, e_carry) = ((y_reset - exact).norm(), (y_carry - exact).norm());
        println!(
            "tol {tol:.0e}, tick {tick} s: reset {n_reset} f-evals (error {e_reset:.2e}), \
             restart {n_carry} f-evals (error {e_carry:.2e})"
        );
        assert!(
            e_carry < 10.0 * tol,
            "restart error {e_carry:e} at tol {tol:e}"
        );
        // hinit costs one evaluation per tick and picks a small first step; carrying the
        // controller's proposal saves both.
        assert!(n_carry < n_reset, "{n_carry} >= {n_reset} evaluations");
    }
    // Before any step, restart with the true derivative is reset: the same steps, bit for bit.
    let mut a = Dopri5::<2>::new(settings(1e-8)).unwrap();
    let mut b = Dopri5::<2>::new(settings(1e-8)).unwrap();
    a.reset(&mut rot_decay, 0.0, &y0()).unwrap();
    b.restart(&mut rot_decay, 0.0, &y0(), &rot_decay(0.0, &y0()))
        .unwrap();
    for _ in 0..20 {
        a.step(&mut rot_decay, t_end).unwrap();
        b.step(&mut rot_decay, t_end).unwrap();
    }
    assert_eq!((a.t(), a.y()), (b.t(), b.y()));
}

// ---------------------------------------------------------------------------------------
// 3. Arenstorf orbit.

#[test]
fn dp5_arenstorf_orbit_returns_to_start() {
    let mut f = arenstorf::<4>;
    let mut dp = Dopri5::<4>::new(settings(1e-10)).unwrap();
    let y0 = arenstorf_y0::<4>();
    let (y, stats) = dp.integrate(&mut f, 0.0, &y0, ARENSTORF_T).unwrap();
    let pos_err = ((y[0] - y0[0]).powi(2) + (y[1] - y0[1]).powi(2)).sqrt();
    let full_err = (y - y0).norm();
    println!(
        "Arenstorf DP5 rtol=atol=1e-10: accepted {} rejected {} fevals {}; \
         return error position {pos_err:.3e}, full state {full_err:.3e}",
        stats.accepted, stats.rejected, stats.fevals
    );
    assert_eq!(dp.t(), ARENSTORF_T);
    assert!(pos_err < 1e-6, "position return error {pos_err:e}");
    assert!(
        stats.rejected > 0,
        "expected the controller to reject some steps here"
    );
    // FSAL: one f call at the start, one for the initial step guess, six per attempt.
    assert_eq!(stats.fevals, 6 * (stats.accepted + stats.rejected) + 2);
}

#[test]
fn dp5_matches_hairer_dopri5_step_counts() {
    // (tol, accepted, rejected, fevals, y[0] at T) from Hairer's DOPCOR/HINIT logic compiled
    // with gfortran (uround = 2.22e-16, no stiffness test) on the same problem. Hairer's own
    // NREJCT leaves out rejections before the first accepted step (2 at every tol here);
    // ours counts them.
    let reference = [
        (1e-6, 139, 25, 986, 0.994_076_235_413_793_1),
        (1e-8, 338, 23, 2168, 0.993_999_759_841_720_4),
        (1e-10, 841, 2, 5060, 0.993_999_994_324_569_8),
    ];
    for (tol, accepted, rejected, fevals, y_end) in reference {
        let mut dp = Dopri5::<4>::new(settings(tol)).unwrap();
        let (y, stats) = dp
            .integrate(&mut arenstorf::<4>, 0.0, &arenstorf_y0(), ARENSTORF_T)
            .unwrap();
        assert_eq!(
            stats,
            Stats {
                accepted,
                rejected,
                fevals
            },
            "tol {tol:e}"
        );
        assert!(
            (y[0] - y_end).abs() < 1e-13,
            "tol {tol:e}: y0(T) = {:.16e}",
            y[0]
        );
    }
}

#[test]
fn dp5_padded_state_takes_identical_steps() {
    // The same orbit in a 6-component state with a zero tail and dim = 4 must be bit-for-bit
    // the 4-component run: the error norms ignore the tail.
    let mut dp4 = Dopri5::<4>::new(settings(1e-8)).unwrap();
    let (y4, s4) = dp4
        .integrate(&mut arenstorf::<4>, 0.0, &arenstorf_y0(), ARENSTORF_T)
        .unwrap();
    let mut dp6 = Dopri5::<6>::new(Dopri5Settings {
        dim: 4,
        ..settings(1e-8)
    })
    .unwrap();
    let (y6, s6) = dp6
        .integrate(&mut arenstorf::<6>, 0.0, &arenstorf_y0(), ARENSTORF_T)
        .unwrap();
    assert_eq!(s4, s6);
    for i in 0..4 {
        assert_eq!(y4[i], y6[i]);
    }
    assert_eq!((y6[4], y6[5]), (0.0, 0.0));
    // With dim = 6 the RMS divides by 6: a different (looser) norm and other step counts.
    let mut dp6_all = Dopri5::<6>::new(settings(1e-8)).unwrap();
    let (_, s6_all) = dp6_all
        .integrate(&mut arenstorf::<6>, 0.0, &arenstorf_y0(), ARENSTORF_T)
        .unwrap();
    assert_ne!(s4, s6_all);
}

#[test]
fn dp5_controller_respects_limits() {
    let h_max = 0.05;
    let mut f = arenstorf::<4>;
    let mut dp = Dopri5::<4>::new(Dopri5Settings {
        h_max,
        ..settings(1e-9)
    })
    .unwrap();
    dp.reset(&mut f, 0.0, &arenstorf_y0()).unwrap();
    let mut run_to = |dp: &mut Dopri5<4>, t_limit: f64| {
        while dp.t() < t_limit {
            let t_before = dp.t();
            let info = dp.step(&mut f, t_limit).unwrap();
            assert_eq!(info.t_old, t_before);
            assert!(info.t <= t_limit && info.h <= h_max * 1.01 && info.err <= 1.0);
            assert!(dp.h_next() <= h_max);
            if info.rejected > 0 {
                assert!(dp.h_next() <= info.h, "h grew after a rejection");
            }
        }
        assert_eq!(dp.t(), t_limit, "step must land exactly on t_limit");
    };
    run_to(&mut dp, 0.3);
    run_to(&mut dp, 1.0);
    // A 1e-13 s step (below h_min) to land on a close t_limit must not shrink the step size
    // the controller had chosen, or the next step would fail with "underflow".
    let (h_before, accepted_before) = (dp.h_next(), dp.stats().accepted);
    run_to(&mut dp, 1.0 + 1e-13);
    assert_eq!(dp.stats().accepted, accepted_before + 1);
    assert!(
        dp.h_next() >= 0.5 * h_before,
        "h {} -> {}",
        h_before,
        dp.h_next()
    );
    run_to(&mut dp, 5.0);
    run_to(&mut dp, ARENSTORF_T);
    assert!(
        dp.step(&mut f, dp.t()).is_err(),
        "t_limit == t must be refused"
    );
}

#[test]
fn dp5_rejections_never_grow_the_next_step() {
    // A tight tolerance on the orbit forces rejections near the close approaches.
    let mut f = arenstorf::<4>;
    let mut dp = Dopri5::<4>::new(settings(1e-6)).unwrap();
    dp.reset(&mut f, 0.0, &arenstorf_y0()).unwrap();
    let mut rejections = 0;
    while dp.t() < ARENSTORF_T {
        let info = dp.step(&mut f, ARENSTORF_T).unwrap();
        if info.rejected > 0 && dp.t() < ARENSTORF_T {
            rejections += 1;
            assert!(dp.h_next() <= info.h);
        }
    }
    assert!(rejections > 0);
}

// ---------------------------------------------------------------------------------------
// 4. Dense output.

#[test]
fn dense_output_is_exact_at_ends_and_accurate_inside() {
    let tol = 1e-8;
    let mut f = rot_decay;
    let mut dp = Dopri5::<2>::new(settings(tol)).unwrap();
    dp.reset(&mut f, 0.0, &y0()).unwrap();
    let mut worst_ratio: f64 = 0.0;
    while dp.t() < 10.0 {
        let y_old = *dp.y();
        let info = dp.step(&mut f, 10.0).unwrap();
        assert_eq!(dp.dense(info.t_old), y_old);
        assert_eq!(dp.dense(info.t), *dp.y());
        // Interpolation error alone: compare with the exact flow from the step's start.
        let mid = 0.5 * (info.t_old + info.t);
        let local = rot_decay_exact(mid - info.t_old, &y_old);
        let sk = tol + tol * y_old.amax();
        worst_ratio = worst_ratio.max((dp.dense(mid) - local).amax() / sk);
    }
    println!("dense output: worst midpoint error / (atol + rtol |y|) = {worst_ratio:.3}");
    assert!(
        worst_ratio < 1.0,
        "dense output error {worst_ratio} x tolerance"
    );
}

#[test]
fn dense_output_is_order_4() {
    // Local midpoint error of the interpolant ~ h^5 (order 4): halve h, expect ~32x less.
    let errors: Vec<f64> = [0.4, 0.2, 0.1, 0.05]
        .iter()
        .map(|&h| {
            let mut f = rot_decay;
            let mut dp = Dopri5::<2>::new(settings(1e-6)).unwrap();
            dp.reset(&mut f, 0.0, &y0()).unwrap();
            dp.step_fixed(&mut f, h).unwrap();
            (dp.dense(0.5 * h) - rot_decay_exact(0.5 * h, &y0())).norm()
        })
        .collect();
    let orders = observed_orders(&errors);
    println!(
        "dense midpoint local errors {}, local orders {orders:.3?}",
        sci(&errors)
    );
    for p in orders {
        assert!(
            (p - 5.0).abs() < 0.3,
            "dense output local order {p} (expected 5 = 4 + 1)"
        );
    }
}

// ---------------------------------------------------------------------------------------
// 5. Event location.

#[test]
fn event_first_zero_of_cosine() {
    // y = (cos t, -sin t) solves y0' = y1, y1' = -y0.
    let mut f = |_t: f64, y: &V2| V2::new(y[1], -y[0]);
    let mut dp = Dopri5::<2>::new(settings(1e-12)).unwrap();
    dp.reset(&mut f, 0.0, &V2::new(1.0, 0.0)).unwrap();
    let mut found = None;
    while found.is_none() && dp.t() < 10.0 {
        dp.step(&mut f, 10.0).unwrap();
        found = dp.find_event(|_t, y| y[0]);
    }
    let t_event = found.expect("no zero of cos t found in [0, 10]");
    println!("event at {t_event:.15}, error {:.3e}", t_event - FRAC_PI_2);
    assert!((t_event - FRAC_PI_2).abs() < 1e-10);
    // Only one step brackets it.
    assert!(dp.t_old() < t_event && t_event <= dp.t());
    dp.step(&mut f, 10.0).unwrap();
    assert_eq!(dp.find_event(|_t, y| y[0]), None);
}

#[test]
fn locate_event_brent() {
    let mut calls = 0;
    let t = locate_event(
        |t| {
            calls += 1;
            t.cos()
        },
        1.0,
        2.0,
        1f64.cos(),
        2f64.cos(),
        1e-13,
    );
    assert!((t - FRAC_PI_2).abs() < 1e-13, "{t}");
    assert!(calls < 15, "{calls} evaluations");
    // Reversed bracket, a flat high-order root, and exact zeros at the ends.
    let g = |t: f64| (t - 0.3).powi(5);
    let t = locate_event(g, 1.0, 0.0, g(1.0), g(0.0), 1e-12);
    assert!((t - 0.3).abs() < 1e-11, "{t}");
    assert_eq!(locate_event(|t| t, 0.0, 1.0, 0.0, 1.0, 1e-12), 0.0);
    assert_eq!(locate_event(|t| t - 1.0, 0.0, 1.0, -1.0, 0.0, 1e-12), 1.0);
    // No sign change: the endpoint with smaller |g|.
    assert_eq!(locate_event(|t| t + 1.0, 0.0, 1.0, 1.0, 2.0, 1e-12), 0.0);
    // A NaN-producing g terminates.
    let t = locate_event(|_| f64::NAN, 0.0, 1.0, -1.0, 1.0, 1e-12);
    assert!((0.0..=1.0).contains(&t) || t.is_nan());
}

// ---------------------------------------------------------------------------------------
// 6. Failures.

fn simulation_reason(err: Error) -> (f64, String) {
    match err {
        Error::Simulation { t, reason } => (t, reason),
        other => panic!("expected a simulation error, got {other:?}"),
    }
}

#[test]
fn nan_rhs_is_non_finite_error() {
    let mut f = |_t: f64, _y: &V2| V2::new(f64::NAN, 0.0);
    let mut dp = Dopri5::<2>::new(settings(1e-6)).unwrap();
    let (_, reason) = simulation_reason(dp.integrate(&mut f, 0.0, &y0(), 1.0).unwrap_err());
    assert!(reason.contains("non-finite"), "{reason}");

    // NaN only from t = 0.5 on: fails there, after shrinking h, still saying why.
    let mut g = |t: f64, y: &V2| if t > 0.5 { V2::new(f64::NAN, 0.0) } else { -y };
    let (t, reason) = simulation_reason(dp.integrate(&mut g, 0.0, &y0(), 1.0).unwrap_err());
    println!("NaN from t = 0.5: {reason} at t = {t}");
    assert!(reason.contains("non-finite"), "{reason}");
    assert!((t - 0.5).abs() < 1e-6, "failed at t = {t}");

    // Non-finite initial state.
    let (_, reason) = simulation_reason(
        dp.integrate(&mut rot_decay, 0.0, &V2::new(f64::INFINITY, 0.0), 1.0)
            .unwrap_err(),
    );
    assert!(reason.contains("non-finite"), "{reason}");
}

#[test]
fn singular_rhs_fails_cleanly() {
    // y' = 1 / (1 - t), y = -ln(1 - t): blows up at t = 1.
    let mut f = |t: f64, _y: &V1| V1::new(1.0 / (1.0 - t));
    let mut dp = Dopri5::<1>::new(settings(1e-8)).unwrap();
    let err = dp.integrate(&mut f, 0.0, &V1::new(0.0), 2.0).unwrap_err();
    let msg = err.to_string();
    let (t, reason) = simulation_reason(err);
    println!("1/(1-t): {msg} ({} f calls)", dp.stats().fevals);
    assert!(
        reason.contains("underflow") || reason.contains("non-finite"),
        "{reason}"
    );
    assert!(t < 1.0 && t > 0.999, "failed at t = {t}");
    assert!(dp.stats().fevals < 100_000);
}

#[test]
fn max_steps_and_bad_settings() {
    let mut dp = Dopri5::<4>::new(Dopri5Settings {
        max_steps: 50,
        ..settings(1e-10)
    })
    .unwrap();
    let (_, reason) = simulation_reason(
        dp.integrate(&mut arenstorf::<4>, 0.0, &arenstorf_y0(), ARENSTORF_T)
            .unwrap_err(),
    );
    assert!(reason.contains("too many steps"), "{reason}");
    assert_eq!(dp.stats().accepted + dp.stats().rejected, 50);

    for bad in [
        Dopri5Settings::<2> {
            rtol: -1.0,
            ..Default::default()
        },
        Dopri5Settings::<2> {
            atol: 0.0,
            ..Default::default()
        },
        Dopri5Settings::<2> {
            h_max: 0.0,
            ..Default::default()
        },
        Dopri5Settings::<2> {
            safety: 1.5,
            ..Default::default()
        },
        Dopri5Settings::<2> {
            dim: 3,
            ..Default::default()
        },
        Dopri5Settings::<2> {
            dim: 0,
            ..Default::default()
        },
        Dopri5Settings::<2> {
            h_init: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(
            matches!(Dopri5::new(bad), Err(Error::InvalidParameter { .. })),
            "{bad:?}"
        );
    }
    // Stepping before reset is an error, not a panic.
    let mut dp = Dopri5::<2>::new(Dopri5Settings::default()).unwrap();
    assert!(dp.step(&mut rot_decay, 1.0).is_err());
    assert!(dp.step_fixed(&mut rot_decay, 0.1).is_err());
}

// ---------------------------------------------------------------------------------------
// 7. FSAL function-evaluation count.

#[test]
fn fsal_counts_six_evaluations_per_attempt() {
    // Smooth decay with a given first step: no rejections, 1 + 6 per step.
    let mut f = |_t: f64, y: &V1| -y;
    let mut dp = Dopri5::<1>::new(Dopri5Settings {
        h_init: 0.01,
        ..settings(1e-6)
    })
    .unwrap();
    let (_, stats) = dp.integrate(&mut f, 0.0, &V1::new(1.0), 5.0).unwrap();
    println!("decay, h_init given: {stats:?}");
    assert_eq!(stats.rejected, 0);
    assert_eq!(stats.fevals, 6 * stats.accepted + 1);

    // Automatic first step: one more call (hinit's Euler probe).
    let mut calls = 0u64;
    let mut g = |_t: f64, y: &V1| {
        calls += 1;
        -y
    };
    let (_, stats) = dp.integrate(&mut g, 0.0, &V1::new(1.0), 5.0).unwrap();
    assert_eq!(stats.fevals, calls, "fevals must count every call");
    let mut dp = Dopri5::<1>::new(settings(1e-6)).unwrap();
    let (_, stats) = dp
        .integrate(&mut |_t: f64, y: &V1| -y, 0.0, &V1::new(1.0), 5.0)
        .unwrap();
    assert_eq!(stats.fevals, 6 * (stats.accepted + stats.rejected) + 2);
}

// ---------------------------------------------------------------------------------------
// No heap allocation in the step paths.

#[test]
fn steps_do_not_allocate() {
    let mut f = arenstorf::<4>;
    let mut dp = Dopri5::<4>::new(settings(1e-9)).unwrap();
    let y0: V4 = arenstorf_y0();
    let mut y = y0;
    let n = allocations_in(|| {
        dp.reset(&mut f, 0.0, &y0).unwrap();
        while dp.t() < ARENSTORF_T {
            dp.step(&mut f, ARENSTORF_T).unwrap();
            let _ = dp.dense(0.5 * (dp.t_old() + dp.t()));
            let _ = dp.find_event(|_t, y| y[1]);
        }
        dp.step_fixed(&mut f, 1e-3).unwrap();
        for i in 0..100 {
            y = rk4_step(&mut f, i as f64 * 1e-3, &y, 1e-3);
        }
    });
    assert!(dp.stats().rejected > 0);
    assert_eq!(n, 0, "{n} heap allocations while stepping");
    // The counter works: a Vec is seen.
    assert_eq!(
        allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))),
        1
    );
}

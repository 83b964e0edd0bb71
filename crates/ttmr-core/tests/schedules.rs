//! Open-loop torque schedules under DP5 integrate from one change of the input to the next: the
//! input is a function of time, piecewise constant, so the integrator is restarted only at a
//! tick where the sampled schedule changes; its steps pass the ticks in between, and each tick's
//! state is the dense output there. So the steps do not depend on the control period: only the
//! ticks' own evaluations (the decision, τ̄_d for the record) do.

use ttmr_core::simulation::Record;
use ttmr_core::{EventKind, Scenario, Simulation};

/// The paper-fixed-casters vehicle from rest under `segments`, DP5 at `rtol` (atol = rtol/100)
/// with ticks of `dt`, recorded at 10 Hz (every tick if that is slower).
fn scheduled(segments: &str, dt: f64, rtol: f64, t_end: f64, extra: &str) -> Record {
    let rate = (1.0 / dt).min(10.0);
    let text = format!(
        "[vehicle]\npreset = \"paper-fixed-casters\"\n[integrator]\nmethod = \"dopri5\"\n\
         dt = {dt}\nrtol = {rtol:e}\natol = {:e}\n[control]\ntype = \"torque-schedule\"\n\
         segments = [{segments}]\n[stop]\nt_end = {t_end}\n[output]\nrate_hz = {rate}\n{extra}",
        rtol / 100.0
    );
    Simulation::new(&Scenario::from_toml_str(&text).unwrap())
        .unwrap()
        .run()
        .unwrap()
}

/// The recorded state columns of the last sample.
fn last_state(record: &Record) -> Vec<f64> {
    [
        "t", "x_n", "y_n", "theta_n", "theta_q", "psi_1", "psi_2", "v_q", "omega_q",
    ]
    .iter()
    .map(|c| *record.column(c).unwrap().last().unwrap())
    .collect()
}

/// Right-hand-side evaluations of the integration alone: the total less one per tick (each
/// tick's decision evaluates the model once at its state).
fn integration_evaluations(record: &Record) -> u64 {
    record.summary.rhs_evaluations - record.summary.ticks
}

const GENTLE_TURN: &str = "{ until = 4.0, tau = [2.0, 2.2] }";

#[test]
fn a_held_input_takes_the_same_steps_whatever_the_control_period() {
    let one = scheduled(GENTLE_TURN, 4.0, 1e-6, 4.0, "");
    let final_state = last_state(&one);
    assert_eq!(final_state[0], 4.0);
    for dt in [0.1, 0.01, 0.001] {
        let record = scheduled(GENTLE_TURN, dt, 1e-6, 4.0, "");
        // Bit for bit: the same steps, t_end reached by the same last step.
        assert_eq!(last_state(&record), final_state, "dt = {dt}");
        assert_eq!(
            integration_evaluations(&record),
            integration_evaluations(&one),
            "dt = {dt}"
        );
    }
    // Restarted at every tick of 1 ms, the run took ≥ 7 evaluations a tick (28,001); held,
    // the 4,000 ticks cost one each and the integration a few hundred.
    let fine = scheduled(GENTLE_TURN, 0.001, 1e-6, 4.0, "");
    assert!(
        integration_evaluations(&fine) < 600,
        "{}",
        integration_evaluations(&fine)
    );
}

#[test]
fn the_states_between_steps_are_as_accurate_as_the_steps() {
    // Every 10 Hz sample of the tolerance 1e-6 run is dense output between steps; against a
    // run at 1e-12 (also dense output, of much shorter steps) the pose agrees to the tolerance.
    let coarse = scheduled(GENTLE_TURN, 0.1, 1e-6, 4.0, "");
    let tight = scheduled(GENTLE_TURN, 0.1, 1e-12, 4.0, "");
    assert_eq!(coarse.len(), tight.len());
    let mut worst: f64 = 0.0;
    for column in ["x_n", "y_n", "theta_n", "theta_q", "v_q", "omega_q"] {
        let (a, b) = (
            coarse.column(column).unwrap(),
            tight.column(column).unwrap(),
        );
        for (p, q) in a.iter().zip(b) {
            worst = worst.max((p - q).abs());
        }
    }
    assert!(worst < 1e-5, "max state difference {worst:e}");
    assert!(worst > 0.0);
}

#[test]
fn a_schedule_change_between_ticks_takes_effect_at_the_next_tick() {
    // Zero-order hold of the sampled schedule: a piece that ends at 1.005 s or at 1.001 s is
    // seen first by the tick at 1.01 s, in both cases, so the two runs are the same bit for bit.
    let late = scheduled(
        "{ until = 1.005, tau = [2.0, 2.2] }, { until = 3.0, tau = [3.0, 1.0] }",
        0.01,
        1e-8,
        3.0,
        "",
    );
    let early = scheduled(
        "{ until = 1.001, tau = [2.0, 2.2] }, { until = 3.0, tau = [3.0, 1.0] }",
        0.01,
        1e-8,
        3.0,
        "",
    );
    assert_eq!(last_state(&late), last_state(&early));
    // Taking effect at 1.0 s instead (one tick earlier) is a different motion.
    let sooner = scheduled(
        "{ until = 1.0, tau = [2.0, 2.2] }, { until = 3.0, tau = [3.0, 1.0] }",
        0.01,
        1e-8,
        3.0,
        "",
    );
    let (a, b) = (last_state(&late), last_state(&sooner));
    assert!((a[4] - b[4]).abs() > 1e-4, "theta_q {} vs {}", a[4], b[4]);
    // And the change restarts the integration there: the same change at 1.01 s, a tick of
    // both grids, integrated by ticks of 10 ms or of 1 ms, takes the same steps.
    let fine = scheduled(
        "{ until = 1.01, tau = [2.0, 2.2] }, { until = 3.0, tau = [3.0, 1.0] }",
        0.001,
        1e-8,
        3.0,
        "",
    );
    assert_eq!(last_state(&late), last_state(&fine));
    assert_eq!(
        integration_evaluations(&late),
        integration_evaluations(&fine)
    );
}

/// Pushing the trailer (reversing open loop): it jackknifes after ≈ 4.7 s.
const PUSHING: &str = "{ until = 10.0, tau = [-4.0, -4.4] }";

#[test]
fn a_jackknife_is_located_in_the_step_whatever_the_tick() {
    let times: Vec<(f64, f64, f64)> = [1.0, 0.1, 0.01]
        .iter()
        .map(|&dt| {
            let record = scheduled(PUSHING, dt, 1e-10, 10.0, "");
            let event = record.summary.events.first().expect("a jackknife");
            let EventKind::Jackknife { hitch_angle, .. } = event.kind;
            // The run ends at the event, its last sample there.
            assert_eq!(record.summary.t_reached, event.t);
            assert_eq!(*record.column("t").unwrap().last().unwrap(), event.t);
            (event.t, hitch_angle, record.summary.max_abs_hitch_angle)
        })
        .collect();
    // The same steps, the same step holding the crossing: the same time, bit for bit.
    for &(t, angle, max) in &times {
        assert_eq!(t, times[0].0);
        assert!(
            (angle.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
            "{angle}"
        );
        assert_eq!(max, angle.abs());
    }
    assert!(times[0].0 > 4.0 && times[0].0 < 5.5, "{}", times[0].0);
    // Against RK4 at 1 µs (tests/jackknife.rs: within 1e-9 s of the crossing).
    let text = format!(
        "[vehicle]\npreset = \"paper-fixed-casters\"\n[integrator]\nmethod = \"rk4\"\ndt = 1e-6\n\
         [control]\ntype = \"torque-schedule\"\nsegments = [{PUSHING}]\n\
         [stop]\nt_end = 10.0\n[output]\nrate_hz = 10.0\n"
    );
    let rk4 = Simulation::new(&Scenario::from_toml_str(&text).unwrap())
        .unwrap()
        .run()
        .unwrap();
    let t_rk4 = rk4.summary.events[0].t;
    assert!(
        (times[0].0 - t_rk4).abs() < 1e-7,
        "DP5 {} s, RK4 1 µs {t_rk4} s",
        times[0].0
    );
}

#[test]
fn torque_noise_is_drawn_every_tick_so_it_restarts_every_tick() {
    // Noise makes the input change at every tick: each tick is its own integration (at least
    // one step of six evaluations, the first stage given).
    let noisy = scheduled(
        GENTLE_TURN,
        0.01,
        1e-6,
        4.0,
        "[disturbance]\ntorque_noise = 0.01\nseed = 3\n",
    );
    assert!(
        integration_evaluations(&noisy) >= 6 * 400,
        "{}",
        integration_evaluations(&noisy)
    );
    // A bias is constant: held.
    let biased = scheduled(
        GENTLE_TURN,
        0.01,
        1e-6,
        4.0,
        "[disturbance]\ntorque_bias = [0.1, -0.1]\n",
    );
    assert!(integration_evaluations(&biased) < 600);
}

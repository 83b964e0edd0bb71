//! Exact derivatives (docs/derivatives.md) against finite differences of the model itself: the
//! Jacobians A = ∂f/∂x, B = ∂f/∂u at random states of every variant and layout (chains of 2 and
//! 3 trailers, with and without friction and the swivel term), the parameter Jacobian for every
//! vehicle key, and the dual evaluation's value bit for bit against the f64 one.

use nalgebra::{DMatrix, Vector2};
use ttmr_core::model::parameter_keys;
use ttmr_core::vehicle::{Layout, Trailer, Vehicle};
use ttmr_core::{Dynamics, Model, State};

/// Deterministic pseudo-random numbers in [lo, hi).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A random vehicle of the given trailer layouts (a chain if more than one).
fn vehicle(layouts: &[Layout], rng: &mut Lcg, friction: bool) -> Vehicle {
    let mut v = Vehicle::paper(layouts[0]);
    v.trailers = layouts.iter().map(|&l| Trailer::paper(l)).collect();
    let r = &mut v.robot;
    r.hitch_offset = rng.uniform(0.1, 0.8);
    r.com_offset = rng.uniform(-0.2, 0.2);
    r.body_mass = rng.uniform(5.0, 40.0);
    r.wheel_spin_inertia = rng.uniform(0.0, 0.05);
    for t in &mut v.trailers {
        t.hitch_to_axle = rng.uniform(0.3, 1.2);
        t.hitch_offset = rng.uniform(0.2, 0.8);
        t.com_offset = rng.uniform(-0.3, 0.6);
        t.body_mass = rng.uniform(5.0, 60.0);
        t.caster.mass = rng.uniform(0.1, 3.0);
        t.caster.trail = rng.uniform(0.02, 0.1);
        if friction {
            t.caster.rolling_resistance = 2.0;
            t.caster.rolling_resistance_coulomb = 0.5;
            t.caster.swivel_friction = 0.05;
        }
    }
    if friction {
        v.robot.wheel_friction = 0.3;
    }
    v
}

/// A random state of `model`: any pose and caster angles, hitch angles within ±1.2 rad, speeds
/// within ±1.5 m/s and ±2 rad/s.
fn state(model: &Model, rng: &mut Lcg) -> Vec<f64> {
    let layout = model.layout();
    let mut y = vec![0.0; layout.len()];
    for (k, value) in y.iter_mut().enumerate() {
        *value = if k < 2 {
            rng.uniform(-5.0, 5.0)
        } else if k < layout.first_speed {
            rng.uniform(-3.0, 3.0)
        } else {
            rng.uniform(-1.5, 1.5)
        };
    }
    // Hitch angles within ±1.2 rad of the previous body.
    let mut previous = y[ttmr_core::state::THETA_Q];
    for i in 0..layout.trailers {
        let index = layout.theta_trailer(i);
        y[index] = previous + rng.uniform(-1.2, 1.2);
        previous = y[index];
    }
    y
}

fn derivative(model: &Model, y: &[f64], u: &Vector2<f64>) -> Vec<f64> {
    let mut full = State::zeros();
    full.as_mut_slice()[..y.len()].copy_from_slice(y);
    model.state_derivative(&full, u).as_slice()[..y.len()].to_vec()
}

/// Central differences of f with respect to (x, u) at relative step `step`, n × (n + 2).
fn central(model: &Model, y: &[f64], u: &Vector2<f64>, step: f64) -> DMatrix<f64> {
    let n = y.len();
    let mut jacobian = DMatrix::zeros(n, n + 2);
    for j in 0..n + 2 {
        let value = if j < n { y[j] } else { u[j - n] };
        let h = step * value.abs().max(1.0);
        let at = |delta: f64| {
            let (mut yy, mut uu) = (y.to_vec(), *u);
            if j < n {
                yy[j] += delta;
            } else {
                uu[j - n] += delta;
            }
            derivative(model, &yy, &uu)
        };
        let (plus, minus) = (at(h), at(-h));
        for i in 0..n {
            jacobian[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
    jacobian
}

/// Richardson extrapolation of central differences: (4 D(h/2) − D(h)) / 3.
fn richardson(model: &Model, y: &[f64], u: &Vector2<f64>, step: f64) -> DMatrix<f64> {
    (central(model, y, u, step / 2.0) * 4.0 - central(model, y, u, step)) / 3.0
}

/// [A B] of the exact Jacobians, checked: f bit for bit against `state_derivative`.
fn exact(model: &Model, y: &[f64], u: &Vector2<f64>) -> DMatrix<f64> {
    let j = model.jacobians(y, u).expect("jacobians");
    assert_eq!(
        j.derivative,
        derivative(model, y, u),
        "dual value differs from f64"
    );
    let n = y.len();
    let mut ab = DMatrix::zeros(n, n + 2);
    ab.view_mut((0, 0), (n, n)).copy_from(&j.state);
    ab.view_mut((0, n), (n, 2)).copy_from(&j.input);
    ab
}

fn relative(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / a.amax().max(1.0)
}

/// Coulomb rolling resistance is tanh(s / 1 mm/s): within a few mm/s of rest its curvature is
/// ~1e6 and no finite difference resolves it; such states are left out of the comparison.
fn near_coulomb_kink(model: &Model, y: &[f64]) -> bool {
    let mut full = State::zeros();
    full.as_mut_slice()[..y.len()].copy_from_slice(y);
    let layout = model.layout();
    if model.vehicle().trailers[0]
        .caster
        .rolling_resistance_coulomb
        == 0.0
    {
        return false;
    }
    // The caster's rolling speed is the kingpin velocity along the wheel heading Ψ.
    let directions = model.rolling_directions(&full, false);
    (0..layout.casters).any(|j| {
        let psi = y[layout.first_psi + j];
        (directions[j] - psi).sin().abs() < 0.05 || (directions[j] - psi).cos().abs() < 0.05
    })
}

#[test]
fn jacobians_match_finite_differences_for_every_variant_and_layout() {
    let mut rng = Lcg(11);
    let layouts: [&[Layout]; 5] = [
        &[Layout::FixedCasters],
        &[Layout::FourCasters],
        &[Layout::FourCastersFree],
        &[Layout::FixedCasters, Layout::FourCasters],
        &[
            Layout::FourCasters,
            Layout::FixedCasters,
            Layout::FourCastersFree,
        ],
    ];
    let mut worst_central: f64 = 0.0;
    let mut worst_richardson: f64 = 0.0;
    let mut cases = 0;
    for layout in layouts {
        for dynamics in [Dynamics::Paper, Dynamics::Exact, Dynamics::Kinematic] {
            let free = layout.contains(&Layout::FourCastersFree);
            if dynamics == Dynamics::Kinematic && free {
                continue; // no kinematic model of a free trailer
            }
            for swivel in [true, false] {
                for friction in [false, true] {
                    let mut done = 0;
                    while done < 25 {
                        let vehicle = vehicle(layout, &mut rng, friction);
                        let model = Model::new(vehicle, dynamics, swivel.into()).expect("model");
                        let y = state(&model, &mut rng);
                        if friction && near_coulomb_kink(&model, &y) {
                            continue;
                        }
                        let u = Vector2::new(rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0));
                        let u = if dynamics == Dynamics::Kinematic {
                            u / 8.0
                        } else {
                            u
                        };
                        let ab = exact(&model, &y, &u);
                        let c = relative(&ab, &central(&model, &y, &u, 1e-6));
                        let r = relative(&ab, &richardson(&model, &y, &u, 2e-4));
                        assert!(c <= 1e-6, "{layout:?} {dynamics:?}: central {c:e}");
                        assert!(r <= 1e-8, "{layout:?} {dynamics:?}: Richardson {r:e}");
                        worst_central = worst_central.max(c);
                        worst_richardson = worst_richardson.max(r);
                        done += 1;
                        cases += 1;
                    }
                }
            }
        }
    }
    assert!(cases >= 1000, "{cases} cases");
    println!("{cases} states: worst relative difference central {worst_central:e}, Richardson {worst_richardson:e}");
}

#[test]
fn a_wrong_entry_is_caught_by_the_comparison() {
    // The comparison above can fail: a 1e-4 relative error in one entry of A exceeds it.
    let mut rng = Lcg(3);
    let model = Model::new(
        vehicle(&[Layout::FourCasters], &mut rng, false),
        Dynamics::Exact,
        true.into(),
    )
    .unwrap();
    let y = state(&model, &mut rng);
    let u = Vector2::new(3.0, -2.0);
    let mut ab = exact(&model, &y, &u);
    let (i, j) = ab.iamax_full();
    ab[(i, j)] *= 1.0 + 1e-4;
    assert!(relative(&ab, &central(&model, &y, &u, 1e-6)) > 1e-6);
}

/// The model of `vehicle` with the parameter at `key` set to `value`.
fn perturbed(model: &Model, key: &str, value: f64) -> Model {
    let mut v = model.vehicle().clone();
    let parsed = ttmr_core::model::parse_parameter(&v, key).unwrap();
    let mut fields = match parsed.trailer {
        None => toml::Value::try_from(&v.robot).unwrap(),
        Some(i) => toml::Value::try_from(&v.trailers[i]).unwrap(),
    };
    let mut slot = &mut fields;
    for part in parsed.field.split('.') {
        slot = slot.get_mut(part).unwrap();
    }
    *slot = toml::Value::Float(value);
    match parsed.trailer {
        None => v.robot = fields.try_into().unwrap(),
        Some(i) => v.trailers[i] = fields.try_into().unwrap(),
    }
    Model::new(v, model.dynamics(), model.swivel_disturbance().into()).unwrap()
}

fn value_of(model: &Model, key: &str) -> f64 {
    let v = model.vehicle();
    let parsed = ttmr_core::model::parse_parameter(v, key).unwrap();
    let fields = match parsed.trailer {
        None => toml::Value::try_from(&v.robot).unwrap(),
        Some(i) => toml::Value::try_from(&v.trailers[i]).unwrap(),
    };
    let mut slot = &fields;
    for part in parsed.field.split('.') {
        slot = slot.get(part).unwrap();
    }
    slot.as_float().unwrap()
}

#[test]
fn parameter_jacobian_matches_finite_differences_for_every_key() {
    let mut rng = Lcg(5);
    let mut worst: f64 = 0.0;
    let mut columns = 0;
    for (layout, dynamics) in [
        (&[Layout::FixedCasters][..], Dynamics::Exact),
        (&[Layout::FourCastersFree][..], Dynamics::Exact),
        (&[Layout::FourCasters][..], Dynamics::Paper),
        (
            &[Layout::FixedCasters, Layout::FourCasters][..],
            Dynamics::Paper,
        ),
    ] {
        let mut v = vehicle(layout, &mut rng, true);
        // Coulomb resistance off (its kink at rest), viscous terms on.
        for t in &mut v.trailers {
            t.caster.rolling_resistance_coulomb = 0.0;
        }
        let model = Model::new(v, dynamics, true.into()).unwrap();
        let y = state(&model, &mut rng);
        let u = Vector2::new(4.0, -1.0);
        let keys = parameter_keys(model.vehicle());
        let refs: Vec<&str> = keys.iter().map(String::as_str).collect();
        let jacobian = model.parameter_jacobian(&y, &u, &refs).unwrap();
        assert_eq!(jacobian.ncols(), keys.len());
        let mut nonzero = 0;
        for (k, key) in keys.iter().enumerate() {
            let value = value_of(&model, key);
            let h = 1e-6 * value.abs().max(1e-2);
            // One-sided where the parameter sits at 0 (friction): no negative values allowed.
            let (lo, hi) = if value - h < 0.0 {
                (value, value + h)
            } else {
                (value - h, value + h)
            };
            let f_hi = derivative(&perturbed(&model, key, hi), &y, &u);
            let f_lo = derivative(&perturbed(&model, key, lo), &y, &u);
            let scale = jacobian.column(k).amax().max(1.0);
            for i in 0..y.len() {
                let fd = (f_hi[i] - f_lo[i]) / (hi - lo);
                let error = (jacobian[(i, k)] - fd).abs() / scale;
                let tolerance = if lo == value { 1e-4 } else { 1e-6 };
                assert!(
                    error <= tolerance,
                    "{key} row {i}: {} vs {fd}",
                    jacobian[(i, k)]
                );
                worst = worst.max(error);
            }
            if jacobian.column(k).amax() > 0.0 {
                nonzero += 1;
            }
            columns += 1;
        }
        assert!(nonzero >= 15, "{nonzero} parameters with an effect");
    }
    println!("{columns} parameter columns: worst relative difference {worst:e}");
}

// ---------------------------------------------------------------------------------------
// Steps and runs.

use ttmr_core::control::{InnerLoop, InnerSettings};
use ttmr_core::scenario::Scenario;
use ttmr_core::stepper::{Input, Stepper, StepperSettings};
use ttmr_core::Simulation;

/// The state after one `Stepper::step` of `dt` from `y` holding `input`.
fn stepped(stepper: &Stepper, y: &[f64], dt: f64, input: Input) -> Vec<f64> {
    let mut s = stepper.clone();
    s.set_state(y).unwrap();
    s.step(dt, input).unwrap();
    s.state().to_vec()
}

#[test]
fn step_jacobians_match_finite_differences_of_a_step() {
    let mut rng = Lcg(17);
    let dt = 1e-3;
    let mut worst: f64 = 0.0;
    let mut cases = 0;
    for layout in [
        Layout::FixedCasters,
        Layout::FourCasters,
        Layout::FourCastersFree,
    ] {
        for dynamics in [Dynamics::Paper, Dynamics::Exact, Dynamics::Kinematic] {
            if dynamics == Dynamics::Kinematic && layout == Layout::FourCastersFree {
                continue;
            }
            for kind in [InnerLoop::Ideal, InnerLoop::Pi, InnerLoop::ComputedTorque] {
                for torque in [true, false] {
                    if torque && dynamics == Dynamics::Kinematic {
                        continue;
                    }
                    let settings = StepperSettings {
                        inner: InnerSettings {
                            kind,
                            max_torque: 1e3,
                            ..InnerSettings::default()
                        },
                        ..StepperSettings::default()
                    };
                    let vehicle = vehicle(&[layout], &mut rng, false);
                    let stepper = Stepper::new(vehicle, dynamics, settings).unwrap();
                    let model = stepper.model().clone();
                    let y = state(&model, &mut rng);
                    let layout_of = model.layout();
                    let (v, w) = (y[layout_of.v_q()], y[layout_of.omega_q()]);
                    // Commands near the current speeds keep the inner loop off its torque
                    // limit (a clamped torque has a zero derivative, not a finite difference's).
                    let values = if torque {
                        [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)]
                    } else {
                        [(v + 0.002).clamp(-1.4, 1.4), (w - 0.002).clamp(-1.4, 1.4)]
                    };
                    let make = |values: [f64; 2]| {
                        if torque {
                            Input::Torque(values)
                        } else {
                            Input::Velocity(values)
                        }
                    };
                    let mut at = stepper.clone();
                    at.set_state(&y).unwrap();
                    let jac = at.step_jacobians(dt, make(values)).unwrap();
                    assert_eq!(jac.state, stepped(&stepper, &y, dt, make(values)), "value");
                    let n = y.len();
                    let mut fd = DMatrix::zeros(n, n + 2);
                    for j in 0..n + 2 {
                        let value = if j < n { y[j] } else { values[j - n] };
                        let h = 1e-6 * value.abs().max(1.0);
                        let run = |delta: f64| {
                            let (mut yy, mut uu) = (y.clone(), values);
                            if j < n {
                                yy[j] += delta;
                            } else {
                                uu[j - n] += delta;
                            }
                            stepped(&stepper, &yy, dt, make(uu))
                        };
                        let (plus, minus) = (run(h), run(-h));
                        for i in 0..n {
                            fd[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
                        }
                    }
                    let mut ab = DMatrix::zeros(n, n + 2);
                    ab.view_mut((0, 0), (n, n)).copy_from(&jac.state_jacobian);
                    ab.view_mut((0, n), (n, 2)).copy_from(&jac.input_jacobian);
                    let error = relative(&ab, &fd);
                    assert!(
                        error <= 1e-6,
                        "{layout:?} {dynamics:?} {kind:?} torque={torque}: {error:e}"
                    );
                    // The input really acts (a zero column would compare equal to nothing).
                    assert!(jac.input_jacobian.amax() > 0.0);
                    worst = worst.max(error);
                    cases += 1;
                }
            }
        }
    }
    println!("{cases} steps: worst relative difference {worst:e}");
}

/// The paper's sharp-turn run (four casters, Kanayama, RK4) for `t_end` s with the PI inner
/// loop: the ideal loop computes its torques from the plant itself, which makes the speeds (and
/// so the whole run) independent of the masses. Its first 12 s are straight (no yaw: the yaw
/// inertias have no effect there); the first corner follows.
fn sharp_turns(t_end: f64, values: &[(&str, f64)]) -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/paper-sharp-turns.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let mut overrides = vec![
        ("stop.t_end".to_string(), toml::Value::Float(t_end)),
        (
            "control.inner".to_string(),
            toml::Value::String("pi".into()),
        ),
    ];
    for (key, value) in values {
        overrides.push((key.to_string(), toml::Value::Float(*value)));
    }
    Scenario::from_toml_str(&text)
        .unwrap()
        .with_values(&overrides)
        .unwrap()
}

/// Scenario values as `(key, value)` pairs.
type Values<'a> = &'a [(&'a str, f64)];

/// The scenario's run sensitivities against central differences of whole runs with each key
/// perturbed by 1e-5 relative: the dual run reproduces the run's values, and every ∂x(t)/∂p
/// agrees with the difference to `tolerance` relative to its largest entry.
fn assert_run_sensitivities(make: &dyn Fn(Values) -> Scenario, keys: Values, tolerance: f64) {
    let names: Vec<&str> = keys.iter().map(|k| k.0).collect();
    let simulation = Simulation::new(&make(&[])).unwrap();
    let sensitivities = simulation.sensitivities(&names).unwrap();
    let record = simulation.run().unwrap();
    let layout = simulation.model().layout().clone();
    let state_names = layout.names();
    assert_eq!(sensitivities.times.len(), record.len());
    // The dual run's values are the run's (to the rounding of its t_next − t steps).
    for (i, name) in state_names.iter().enumerate() {
        let column = record.column(name).unwrap();
        for (k, value) in column.iter().enumerate() {
            let dual = sensitivities.states[k * layout.len() + i];
            assert!(
                (dual - value).abs() <= 1e-9 * value.abs().max(1.0),
                "{name} at {k}"
            );
        }
    }
    for (j, (key, value)) in keys.iter().enumerate() {
        let h = 1e-5 * value;
        let run = |v: f64| Simulation::new(&make(&[(key, v)])).unwrap().run().unwrap();
        let (plus, minus) = (run(value + h), run(value - h));
        let mut scale: f64 = 0.0;
        let mut error: f64 = 0.0;
        for (i, name) in state_names.iter().enumerate() {
            let (p, m) = (plus.column(name).unwrap(), minus.column(name).unwrap());
            for k in 0..record.len() {
                let fd = (p[k] - m[k]) / (2.0 * h);
                let exact = sensitivities.values[(k * layout.len() + i) * keys.len() + j];
                scale = scale.max(exact.abs());
                error = error.max((exact - fd).abs());
            }
        }
        assert!(scale > 0.0, "{key} has no effect");
        let relative = error / scale;
        assert!(
            relative <= tolerance,
            "{key}: relative difference {relative:e} (scale {scale:e})"
        );
        println!("{key}: max |dx/dp| {scale:.3e}, relative difference to FD {relative:.2e}");
    }
}

#[test]
fn run_sensitivities_match_finite_differences_of_whole_runs() {
    // 20 s: the straight and the first corner.
    // Keys the controller and the initial placement do not read, so a perturbed scenario
    // perturbs the plant alone.
    let keys = [
        ("vehicle.trailer.body_mass", 150.0),
        (
            "vehicle.trailer.body_inertia",
            150.0 * (0.985f64 * 0.985 + 0.8 * 0.8) / 12.0,
        ),
        ("vehicle.trailer.caster.trail", 0.04),
        ("vehicle.trailer.caster.mass", 2.5),
        ("vehicle.robot.body_mass", 50.0),
    ];
    assert_run_sensitivities(&|values| sharp_turns(20.0, values), &keys, 1e-5);
}

/// The reversing controllers carry derivatives too: the hitch-angle cascade (its steady hitch
/// angle through atan and asin) and the LQR (its gain held, the error state differentiated)
/// backing the four-caster trailer into the dock of reverse-parking.toml, 15 s of it.
#[test]
fn run_sensitivities_of_the_reversing_controllers_match_finite_differences() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/reverse-parking.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let keys = [
        ("vehicle.trailer.body_mass", 150.0),
        ("vehicle.trailer.caster.trail", 0.04),
    ];
    for (kind, inner) in [("hitch-cascade", "pi"), ("lqr", "computed-torque")] {
        let make = |values: &[(&str, f64)]| {
            let mut overrides = vec![
                ("stop.t_end".to_string(), toml::Value::Float(15.0)),
                ("control.type".to_string(), toml::Value::String(kind.into())),
                (
                    "control.inner".to_string(),
                    toml::Value::String(inner.into()),
                ),
            ];
            for (key, value) in values {
                overrides.push((key.to_string(), toml::Value::Float(*value)));
            }
            Scenario::from_toml_str(&text)
                .unwrap()
                .with_values(&overrides)
                .unwrap()
        };
        println!("{kind}, {inner}:");
        assert_run_sensitivities(&make, &keys, 1e-5);
    }
}

/// The 10 s sharp-turn scenario: its simulation (for the reference), a stepper of it, the
/// initial state and the state's names.
fn sharp_turns_stepper() -> (Simulation, Stepper, Vec<f64>, Vec<String>) {
    let scenario = sharp_turns(10.0, &[]);
    let simulation = Simulation::new(&scenario).unwrap();
    let stepper = Stepper::from_scenario(&scenario).unwrap();
    let y0 = stepper.state().to_vec();
    let names = stepper.model().layout().names();
    (simulation, stepper, y0, names)
}

/// Keys are grouped into dual passes of 8, one pass of 14, or chunks of 8 by their number; x_n
/// and y_n pass through open-loop rollouts unseeded. The derivatives do not depend on either.
#[test]
fn sensitivities_do_not_depend_on_how_the_keys_are_grouped() {
    let (simulation, stepper, y0, names) = sharp_turns_stepper();
    let reference = simulation.reference().unwrap();
    let gains = ttmr_core::kanayama::KanayamaGains::default();
    let track = ttmr_core::control::Track::Robot;
    let parameters = [
        "vehicle.trailer.body_mass",
        "vehicle.trailer.body_inertia",
        "vehicle.trailer.hitch_to_axle",
        "vehicle.robot.hitch_offset",
        "vehicle.robot.body_mass",
    ];
    let mut keys: Vec<String> = parameters.iter().map(|k| k.to_string()).collect();
    keys.extend(names.iter().map(|n| format!("initial.{n}")));
    let horizon = 2.0;
    let closed_loop = |keys: &[&str]| {
        stepper
            .tracking_sensitivities(&y0, reference, gains, track, horizon, keys)
            .unwrap()
    };
    let commands = [ttmr_core::stepper::Segment {
        until: horizon,
        input: Input::Torque([0.4, 0.1]),
    }];
    let open_loop = |keys: &[&str]| {
        stepper
            .sensitivities(&y0, &commands, horizon, keys)
            .unwrap()
    };
    // Seeded: 15 closed loop (chunks of 8), 13 open loop, 12 and 10 (one pass of 14), 1 (of 8).
    for (count, roll) in [
        (keys.len(), &closed_loop as &dyn Fn(&[&str]) -> _),
        (keys.len(), &open_loop),
        (12, &closed_loop),
        (12, &open_loop),
    ] {
        let all: Vec<&str> = keys[..count].iter().map(String::as_str).collect();
        let grouped = roll(&all);
        for (j, key) in all.iter().enumerate() {
            let one = roll(&[key]);
            assert_eq!(one.states, grouped.states);
            for row in 0..one.values.len() {
                assert_eq!(
                    one.values[row],
                    grouped.values[row * count + j],
                    "{key}, row {row}, {count} keys"
                );
            }
        }
    }
    // Open loop, x_n and y_n translate the trajectory; closed loop, the controller steers back.
    let n = names.len();
    let (open, closed) = (open_loop(&["initial.x_n"]), closed_loop(&["initial.x_n"]));
    let last = open.times.len() - 1;
    for i in 0..n {
        assert_eq!(open.values[last * n + i], f64::from(u8::from(i == 0)));
    }
    let pulled = closed.values[last * n];
    assert!(
        (pulled - 1.0).abs() > 1e-3,
        "∂x_n/∂x_n(0) closed loop: {pulled}"
    );
    let h = 1e-6;
    let end = |dx: f64| {
        let mut y = y0.clone();
        y[0] += dx;
        let mut t = ttmr_core::stepper::Trajectory::new();
        stepper
            .track(&y, reference, gains, track, horizon, &mut t)
            .unwrap();
        t.last_state().unwrap()[0]
    };
    let fd = (end(h) - end(-h)) / (2.0 * h);
    assert!((fd - pulled).abs() <= 1e-5, "{fd} vs {pulled}");
}

#[test]
fn initial_state_sensitivities_match_finite_differences_of_tracking_rollouts() {
    let (simulation, stepper, y0, names) = sharp_turns_stepper();
    let reference = simulation.reference().unwrap();
    let keys: Vec<String> = ["theta_q", "theta_n", "psi_1", "v_q"]
        .iter()
        .map(|n| format!("initial.{n}"))
        .chain(["vehicle.trailer.hitch_to_axle".to_string()])
        .collect();
    let refs: Vec<&str> = keys.iter().map(String::as_str).collect();
    let gains = ttmr_core::kanayama::KanayamaGains::default();
    let track = ttmr_core::control::Track::Robot;
    assert_eq!(stepper.settings().inner.kind, InnerLoop::Pi);
    let horizon = 5.0;
    let s = stepper
        .tracking_sensitivities(&y0, reference, gains, track, horizon, &refs)
        .unwrap();
    let mut trajectory = ttmr_core::stepper::Trajectory::new();
    stepper
        .track(&y0, reference, gains, track, horizon, &mut trajectory)
        .unwrap();
    let n = y0.len();
    for (k, state) in trajectory.states().enumerate() {
        assert_eq!(
            &s.states[k * n..(k + 1) * n],
            state,
            "sample {k} bit for bit"
        );
    }
    for (j, key) in keys.iter().enumerate().take(4) {
        let index = names
            .iter()
            .position(|n| *n == key["initial.".len()..])
            .unwrap();
        let h = 1e-6;
        let run = |delta: f64| {
            let mut y = y0.clone();
            y[index] += delta;
            let mut t = ttmr_core::stepper::Trajectory::new();
            stepper
                .track(&y, reference, gains, track, horizon, &mut t)
                .unwrap();
            t.states().map(|s| s.to_vec()).collect::<Vec<_>>()
        };
        let (plus, minus) = (run(h), run(-h));
        let (mut scale, mut error): (f64, f64) = (0.0, 0.0);
        for k in 0..plus.len() {
            let exact = s.at(k);
            for i in 0..n {
                let fd = (plus[k][i] - minus[k][i]) / (2.0 * h);
                scale = scale.max(exact[(i, j)].abs());
                error = error.max((exact[(i, j)] - fd).abs());
            }
        }
        assert!(error / scale <= 1e-5, "{key}: {:e}", error / scale);
    }
    // At t = 0 the initial-state columns are the identity, the parameter's is zero.
    let first = s.at(0);
    assert_eq!(
        first[(names.iter().position(|n| n == "theta_q").unwrap(), 0)],
        1.0
    );
    assert_eq!(first.column(4).amax(), 0.0);
}

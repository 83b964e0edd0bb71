//! Parameter identification (docs/fit.md): logs made by ttmr from a known vehicle, with noise,
//! are fitted from a guess 30 % off, and the known parameters are recovered within two standard
//! errors; the standard errors shrink as 1/√N; outliers are absorbed by the Huber loss; what a
//! log cannot determine is reported as not identifiable.

use std::ops::ControlFlow;

use ttmr_core::fit::{
    default_noise, Fit, FitParameter, FitReport, FitSettings, Log, Loss, DEFAULT_NOISE,
};
use ttmr_core::random::Stream;
use ttmr_core::{Scenario, Simulation};

/// The hidden vehicle: the paper's robot and trailer with rolling resistance, exact model, a
/// controller at 100 Hz driving the sharp-turn path (turns, stops at corners), logged at 100 Hz.
fn truth(layout: &str, t_end: f64) -> Scenario {
    truth_on(layout, t_end, SHARP_TURNS)
}

/// The paper's irregular path with sharp turns: corners, accelerations and braking.
const SHARP_TURNS: &str = r#"type = "waypoints"
speed = 0.6
accel = 0.4
points = [[0.0, 0.0], [6.0, 0.0], [9.0, 4.0], [5.0, 7.0], [5.0, 12.0], [-2.0, 10.0], [-4.0, 4.0], [1.0, 3.0]]
corner_radius = 0.6"#;

fn truth_on(layout: &str, t_end: f64, reference: &str) -> Scenario {
    let preset = if layout == "fixed-casters" {
        "paper-fixed-casters"
    } else {
        "paper-four-casters"
    };
    let text = format!(
        r#"
[vehicle]
preset = "{preset}"
[vehicle.trailer]
body_mass = 120.0
body_inertia = 15.0
[vehicle.trailer.caster]
trail = 0.05
rolling_resistance = 20.0
[vehicle.robot]
hitch_offset = 0.45
[model]
dynamics = "exact"
[integrator]
method = "rk4"
dt = 0.01
[control]
type = "kanayama"
inner = "computed-torque"
bandwidth = 10.0
[reference]
{reference}
[output]
rate_hz = 100.0
[stop]
t_end = {t_end}
"#
    );
    Scenario::from_toml_str(&text).unwrap()
}

/// The keys fitted and how far off the guess is.
const KEYS: [(&str, f64); 5] = [
    ("vehicle.trailer.body_mass", 1.3),
    ("vehicle.trailer.body_inertia", 0.7),
    ("vehicle.trailer.caster.trail", 1.3),
    ("vehicle.trailer.caster.rolling_resistance", 0.7),
    ("vehicle.robot.hitch_offset", 1.3),
];

/// A log of `scenario`'s run with Gaussian noise on the pose (1 cm, 0.5°) and the hitch angle
/// (0.5°), and `outliers` of the samples' x_q 1 m off.
fn field_log(scenario: &Scenario, seed: u64, outliers: f64) -> Log {
    let record = Simulation::new(scenario).unwrap().run().unwrap();
    let mut noise = Stream::new(seed);
    let degree = 0.5f64.to_radians();
    let mut names = vec!["t".to_string()];
    let mut data = vec![record.column("t").unwrap().to_vec()];
    for (name, sigma) in [
        ("x_q", 0.01),
        ("y_q", 0.01),
        ("theta_q", degree),
        ("hitch_angle", degree),
        ("tau_1", 0.0),
        ("tau_2", 0.0),
    ] {
        let mut column = record.column(name).unwrap().to_vec();
        for value in &mut column {
            if sigma > 0.0 {
                *value += noise.normal_pair(sigma)[0];
            }
            if name == "x_q" && noise.next_uniform() < outliers {
                *value += 1.0;
            }
        }
        names.push(name.into());
        data.push(column);
    }
    Log::from_columns("log", names, data).unwrap()
}

fn guess(scenario: &Scenario) -> Scenario {
    let record = Simulation::new(scenario).unwrap();
    let vehicle = record.model().vehicle().clone();
    let values: Vec<(String, toml::Value)> = KEYS
        .iter()
        .map(|(key, factor)| {
            let parsed = ttmr_core::model::parse_parameter(&vehicle, key).unwrap();
            let value = ttmr_core::model::parameter_value(&vehicle, &parsed).unwrap();
            (key.to_string(), toml::Value::Float(value * factor))
        })
        .collect();
    scenario.with_values(&values).unwrap()
}

fn noise() -> Vec<(String, f64)> {
    let degree = 0.5f64.to_radians();
    vec![
        ("x_q".into(), 0.01),
        ("y_q".into(), 0.01),
        ("theta_q".into(), degree),
        ("hitch_angle".into(), degree),
    ]
}

fn fit(scenario: &Scenario, log: Log, loss: Loss) -> FitReport {
    fit_logs(scenario, vec![log], loss)
}

fn fit_logs(scenario: &Scenario, logs: Vec<Log>, loss: Loss) -> FitReport {
    let settings = FitSettings {
        loss,
        ..FitSettings::default()
    };
    fit_with(scenario, logs, settings)
}

fn fit_with(scenario: &Scenario, logs: Vec<Log>, settings: FitSettings) -> FitReport {
    let parameters = KEYS
        .iter()
        .map(|(key, _)| FitParameter {
            key: key.to_string(),
            lower: Some(0.0),
            upper: None,
        })
        .collect();
    let fit = Fit::new(guess(scenario), logs, parameters, &noise(), settings).unwrap();
    fit.run(&mut |_| ControlFlow::Continue(())).unwrap()
}

fn true_values(scenario: &Scenario) -> Vec<f64> {
    let vehicle = Simulation::new(scenario).unwrap().model().vehicle().clone();
    KEYS.iter()
        .map(|(key, _)| {
            let parsed = ttmr_core::model::parse_parameter(&vehicle, key).unwrap();
            ttmr_core::model::parameter_value(&vehicle, &parsed).unwrap()
        })
        .collect()
}

fn assert_recovered(report: &FitReport, truth: &[f64]) {
    println!(
        "{} iterations, converged {}, cost {} → {}, residual scale {}, {:?}",
        report.iterations,
        report.converged,
        report.initial_cost,
        report.cost,
        report.residual_scale,
        report.warnings
    );
    for (j, key) in report.keys.iter().enumerate() {
        let (estimate, se) = (report.estimates[j], report.standard_errors[j]);
        println!(
            "{key}: true {} guess {} estimate {estimate} ± {se} ({:.2} se)",
            truth[j],
            report.initial[j],
            (estimate - truth[j]) / se
        );
        assert!(report.identifiable[j], "{key}: {:?}", report.warnings);
        assert!(
            (estimate - truth[j]).abs() <= 2.0 * se,
            "{key}: {estimate} ± {se}"
        );
    }
    assert!(report.converged, "{:?}", report.warnings);
}

#[test]
fn recovers_a_four_caster_trailer_from_a_noisy_log() {
    let scenario = truth("four-casters", 30.0);
    let report = fit(&scenario, field_log(&scenario, 3, 0.0), Loss::Squares);
    assert_recovered(&report, &true_values(&scenario));
    // The noise levels given are the log's: the residual scale is 1.
    assert!(
        (report.residual_scale - 1.0).abs() < 0.05,
        "{}",
        report.residual_scale
    );
    // The fitted scenario carries the estimates.
    let fitted = Simulation::new(&report.fitted).unwrap();
    let mass = fitted.model().vehicle().trailers[0].body_mass;
    assert_eq!(mass, report.estimates[0]);
}

#[test]
fn recovers_a_fixed_caster_trailer_and_errors_shrink_as_one_over_root_n() {
    let scenario = truth("fixed-casters", 20.0);
    let one = fit_logs(
        &scenario,
        vec![field_log(&scenario, 21, 0.0)],
        Loss::Squares,
    );
    // Four logs of the run, each with its own noise: four times the samples.
    let logs = (31..35)
        .map(|seed| field_log(&scenario, seed, 0.0))
        .collect();
    let four = fit_logs(&scenario, logs, Loss::Squares);
    assert_recovered(&one, &true_values(&scenario));
    assert_recovered(&four, &true_values(&scenario));
    for j in 0..KEYS.len() {
        let ratio = one.standard_errors[j] / four.standard_errors[j];
        println!("{}: se ratio {ratio}", one.keys[j]);
        assert!((1.8..2.2).contains(&ratio), "{}: {ratio}", one.keys[j]);
    }
}

#[test]
fn huber_loss_absorbs_outliers() {
    let scenario = truth("fixed-casters", 20.0);
    // 1 % of x_q samples 1 m off.
    let log = field_log(&scenario, 5, 0.01);
    let report = fit(&scenario, log, Loss::Huber);
    assert_recovered(&report, &true_values(&scenario));
}

#[test]
fn what_a_straight_run_cannot_determine_is_reported_as_such() {
    let text = r#"
[vehicle]
preset = "paper-four-casters"
[model]
dynamics = "exact"
[integrator]
method = "rk4"
dt = 0.01
[control]
type = "kanayama"
inner = "computed-torque"
[reference]
type = "line"
speed = 0.5
accel = 0.25
[output]
rate_hz = 100.0
[stop]
t_end = 10.0
"#;
    let scenario = Scenario::from_toml_str(text).unwrap();
    let log = field_log(&scenario, 1, 0.0);
    let parameters = [
        "vehicle.trailer.body_mass",
        "vehicle.trailer.caster.yaw_inertia",
    ]
    .iter()
    .map(|key| FitParameter {
        key: key.to_string(),
        lower: Some(0.0),
        upper: None,
    })
    .collect();
    let fit = Fit::new(
        scenario,
        vec![log],
        parameters,
        &noise(),
        FitSettings::default(),
    )
    .unwrap();
    let report = fit.run(&mut |_| ControlFlow::Continue(())).unwrap();
    println!("{:?} {:?}", report.standard_errors, report.warnings);
    assert!(report.identifiable[0], "{:?}", report.warnings);
    assert!(!report.identifiable[1]);
    let warning = report
        .warnings
        .iter()
        .find(|w| w.contains("caster.yaw_inertia"))
        .unwrap();
    assert!(
        warning.contains("not identifiable") && warning.contains("swivel"),
        "{warning}"
    );
}

#[test]
fn without_noise_a_fit_takes_the_default_sigmas_of_the_signals_the_logs_have() {
    // 1 cm and 0.5°, as docs/fit.md says, bit for bit the radians Python's math.radians gives.
    let sigma = |name: &str| DEFAULT_NOISE.iter().find(|(n, _)| *n == name).unwrap().1;
    assert_eq!((sigma("x_q"), sigma("y_q")), (0.01, 0.01));
    assert_eq!(sigma("theta_q"), 0.5f64.to_radians());
    assert_eq!(sigma("hitch_angle"), 0.5f64.to_radians());
    let log = |names: &[&str]| {
        Log::from_columns(
            "log",
            std::iter::once("t")
                .chain(names.iter().copied())
                .map(String::from)
                .collect(),
            vec![vec![0.0, 0.1]; names.len() + 1],
        )
        .unwrap()
    };
    // In DEFAULT_NOISE's order, whichever log has the signal; other columns take no default.
    let noise = default_noise(&[log(&["hitch_angle", "v_q"]), log(&["y_q", "psi_1"])]).unwrap();
    assert_eq!(
        noise,
        vec![
            ("y_q".to_string(), 0.01),
            ("hitch_angle".to_string(), 0.5f64.to_radians())
        ]
    );
    // A fit file without [noise] whose log has none of them: the error names the key and the
    // defaults, located in the fit file.
    let loader = |path: &str| match path {
        "base.toml" => Ok(truth("fixed-casters", 1.0).to_toml_string().unwrap()),
        "log.csv" => Ok("t,v_q,tau_1,tau_2\n0,0,0,0\n0.1,0,0,0\n".to_string()),
        other => Err(std::io::Error::other(format!("no file {other}"))),
    };
    let text = "base = \"base.toml\"\nlogs = [\"log.csv\"]\n\n[[parameters]]\n\
                key = \"vehicle.trailer.body_mass\"\n";
    let Err(e) = Fit::from_toml_str(text, "fit.toml", &loader) else {
        panic!("a fit with no signal to compare");
    };
    let e = e.to_string();
    assert!(
        e.starts_with(
            "fit.toml: noise = (none given): no log has a signal with a default σ \
             (x_q, y_q, theta_q, hitch_angle): name the logged signals"
        ),
        "{e}"
    );
    // The same file with a pose column is a fit of that column at its default σ.
    let loader = |path: &str| match path {
        "log.csv" => Ok("t,x_q,tau_1,tau_2\n0,0,0,0\n0.1,0,0,0\n".to_string()),
        other => loader(other),
    };
    Fit::from_toml_str(text, "fit.toml", &loader).expect("x_q at its default σ");
}

#[test]
fn bad_fits_are_refused_with_the_key_and_what_was_expected() {
    let scenario = truth("fixed-casters", 2.0);
    let log = || field_log(&scenario, 1, 0.0);
    let one = |key: &str, lower: Option<f64>, upper: Option<f64>| {
        vec![FitParameter {
            key: key.into(),
            lower,
            upper,
        }]
    };
    let error = |parameters, noise: &[(String, f64)], log: Log| {
        Fit::new(
            scenario.clone(),
            vec![log],
            parameters,
            noise,
            FitSettings::default(),
        )
        .unwrap_err()
        .to_string()
    };
    let e = error(one("vehicle.trailer.layout", None, None), &noise(), log());
    assert!(e.starts_with("parameters[0].key = "), "{e}");
    assert!(e.contains("vehicle.trailer.body_mass"), "{e}");
    let e = error(
        one("vehicle.trailer.body_mass", Some(200.0), None),
        &noise(),
        log(),
    );
    assert!(
        e.starts_with("parameters[0].lower = 200: the bounds [200, none] exclude"),
        "{e}"
    );
    let e = error(
        one("vehicle.trailer.body_mass", None, None),
        &[("x_ref".into(), 0.01)],
        log(),
    );
    assert!(e.starts_with("noise.x_ref = 0.01: names no signal"), "{e}");
    let e = error(
        one("vehicle.trailer.body_mass", None, None),
        &[("x_q".into(), 0.0)],
        log(),
    );
    assert!(e.contains("must be > 0"), "{e}");
    let mut unknown = log();
    unknown.names[0] = "x_robot".into();
    let e = error(
        one("vehicle.trailer.body_mass", None, None),
        &noise(),
        unknown,
    );
    assert!(e.starts_with("log: unknown column x_robot"), "{e}");
    let mut no_inputs = log();
    no_inputs.names[4] = "psi_1".into();
    no_inputs.names[5] = "psi_2".into();
    let e = error(
        one("vehicle.trailer.body_mass", None, None),
        &noise(),
        no_inputs,
    );
    assert!(e.contains("the log has no inputs"), "{e}");
}

#[test]
fn replaying_a_runs_logged_torques_reproduces_it() {
    use ttmr_core::stepper::{Input, Stepper, Trajectory};
    let scenario = truth("four-casters", 4.0);
    let record = Simulation::new(&scenario).unwrap().run().unwrap();
    let stepper = Stepper::from_scenario(&scenario).unwrap();
    let t = record.column("t").unwrap();
    let (a, b) = (
        record.column("tau_1").unwrap(),
        record.column("tau_2").unwrap(),
    );
    let inputs: Vec<Input> = (0..t.len() - 1)
        .map(|k| Input::Torque([a[k], b[k]]))
        .collect();
    let mut trajectory = Trajectory::new();
    stepper
        .replay(stepper.state(), t, &inputs, &mut trajectory)
        .unwrap();
    let x_n = record.column("x_n").unwrap();
    assert_eq!(trajectory.len(), t.len());
    for k in 0..t.len() {
        assert_eq!(trajectory.time(k), t[k]);
        assert!((trajectory.state(k)[0] - x_n[k]).abs() < 1e-12, "{k}");
    }
}

#[test]
fn replay_sensitivities_agree_with_finite_differences() {
    use ttmr_core::stepper::{Input, Stepper, Trajectory};
    let scenario = truth("four-casters", 2.0);
    let record = Simulation::new(&scenario).unwrap().run().unwrap();
    let stepper = Stepper::from_scenario(&scenario).unwrap();
    let t = record.column("t").unwrap();
    let (a, b) = (
        record.column("tau_1").unwrap(),
        record.column("tau_2").unwrap(),
    );
    let inputs: Vec<Input> = (0..t.len() - 1)
        .map(|k| Input::Torque([a[k], b[k]]))
        .collect();
    let names = stepper.model().layout().names();
    let keys: Vec<String> = names.iter().map(|n| format!("initial.{n}")).collect();
    let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
    let mut x0 = stepper.state().to_vec();
    x0[names.len() - 2] = 0.3; // moving
    let sens = stepper
        .replay_sensitivities(&x0, t, &inputs, &keys)
        .unwrap();
    let n = names.len();
    let last = t.len() - 1;
    let mut trajectory = Trajectory::new();
    for (j, name) in names.iter().enumerate() {
        let h = 1e-6;
        let mut plus = x0.clone();
        plus[j] += h;
        stepper.replay(&plus, t, &inputs, &mut trajectory).unwrap();
        let up = trajectory.last_state().unwrap().to_vec();
        let mut minus = x0.clone();
        minus[j] -= h;
        stepper.replay(&minus, t, &inputs, &mut trajectory).unwrap();
        let down = trajectory.last_state().unwrap().to_vec();
        for i in 0..n {
            let fd = (up[i] - down[i]) / (2.0 * h);
            let exact = sens.values[(last * n + i) * n + j];
            assert!(
                (fd - exact).abs() < 1e-5 * (1.0 + fd.abs()),
                "∂{}/∂{name}: {fd} vs {exact}",
                names[i]
            );
        }
    }
}

#[test]
fn replay_parameter_sensitivities_agree_with_finite_differences() {
    use std::sync::Arc;
    use ttmr_core::model::{parameter_value, parse_parameter, with_parameter_values};
    use ttmr_core::stepper::{Input, Stepper, Trajectory};
    use ttmr_core::{Model, Swivel};
    let scenario = truth("four-casters", 2.0);
    let record = Simulation::new(&scenario).unwrap().run().unwrap();
    let stepper = Stepper::from_scenario(&scenario).unwrap();
    let t = record.column("t").unwrap();
    let (a, b) = (
        record.column("tau_1").unwrap(),
        record.column("tau_2").unwrap(),
    );
    let inputs: Vec<Input> = (0..t.len() - 1)
        .map(|k| Input::Torque([a[k], b[k]]))
        .collect();
    let names = stepper.model().layout().names();
    let keys: Vec<&str> = KEYS.iter().map(|(k, _)| *k).collect();
    let x0 = stepper.state().to_vec();
    let sens = stepper
        .replay_sensitivities(&x0, t, &inputs, &keys)
        .unwrap();
    let n = names.len();
    let p = keys.len();
    let last = t.len() - 1;
    let mut trajectory = Trajectory::new();
    let model = stepper.model();
    let vehicle = model.vehicle();
    for (j, key) in keys.iter().enumerate() {
        let parsed = parse_parameter(vehicle, key).unwrap();
        let value = parameter_value(vehicle, &parsed).unwrap();
        let h = 1e-6 * value.abs().max(1.0);
        let end = |v: f64, trajectory: &mut Trajectory| {
            let changed =
                with_parameter_values(vehicle, std::slice::from_ref(&parsed), &[v]).unwrap();
            let m = Model::new(
                changed,
                model.dynamics(),
                Swivel::from(model.swivel_disturbance()),
            )
            .unwrap();
            let s = Stepper::from_model(Arc::new(m), stepper.settings()).unwrap();
            s.replay(&x0, t, &inputs, trajectory).unwrap();
            trajectory.last_state().unwrap().to_vec()
        };
        let up = end(value + h, &mut trajectory);
        let down = end(value - h, &mut trajectory);
        for i in 0..n {
            let fd = (up[i] - down[i]) / (2.0 * h);
            let exact = sens.values[(last * n + i) * p + j];
            assert!(
                (fd - exact).abs() < 1e-5 * (1.0 + fd.abs()),
                "∂{}/∂{key}: {fd} vs {exact}",
                names[i]
            );
        }
    }
}

#[test]
fn mixed_seed_chunks_agree_with_separate_ones() {
    use ttmr_core::stepper::{Input, Stepper};
    let scenario = truth("four-casters", 2.0);
    let record = Simulation::new(&scenario).unwrap().run().unwrap();
    let stepper = Stepper::from_scenario(&scenario).unwrap();
    let t = record.column("t").unwrap();
    let (a, b) = (
        record.column("tau_1").unwrap(),
        record.column("tau_2").unwrap(),
    );
    let inputs: Vec<Input> = (0..t.len() - 1)
        .map(|k| Input::Torque([a[k], b[k]]))
        .collect();
    let names = stepper.model().layout().names();
    let mut keys: Vec<String> = KEYS.iter().map(|(k, _)| k.to_string()).collect();
    keys.extend(names.iter().map(|n| format!("initial.{n}")));
    let all: Vec<&str> = keys.iter().map(String::as_str).collect();
    let x0 = stepper.state().to_vec();
    let mixed = stepper
        .replay_sensitivities(&x0, &t[100..], &inputs[100..], &all)
        .unwrap();
    let n = names.len();
    let p = all.len();
    for (j, key) in all.iter().enumerate() {
        let one = stepper
            .replay_sensitivities(&x0, &t[100..], &inputs[100..], &[key])
            .unwrap();
        for row in 0..one.values.len() {
            assert_eq!(
                one.values[row],
                mixed.values[row * p + j],
                "{key} row {row} (n = {n})"
            );
        }
    }
}

#[test]
fn without_noise_the_parameters_are_recovered_to_a_thousandth() {
    let scenario = truth("fixed-casters", 30.0);
    let record = Simulation::new(&scenario).unwrap().run().unwrap();
    let mut names = vec!["t".to_string()];
    let mut data = vec![record.column("t").unwrap().to_vec()];
    for name in ["x_q", "y_q", "theta_q", "hitch_angle", "tau_1", "tau_2"] {
        names.push(name.into());
        data.push(record.column(name).unwrap().to_vec());
    }
    let log = Log::from_columns("log", names, data).unwrap();
    let report = fit(&scenario, log.clone(), Loss::Squares);
    // The cost falls towards zero: convergence is judged against the noise the fit was given
    // (a relative test is never met), and the second-order correction keeps the steps from
    // crawling (without it: not converged after 100 iterations).
    assert!(report.converged, "{:?}", report.warnings);
    assert!(report.iterations <= 25, "{} iterations", report.iterations);
    // A tighter tolerance takes it on towards the exact parameters: the Jacobian is exact and
    // the residual zero. (Measured: 48 iterations, the trail within 1e-7; the last steps are
    // still linear along the body_mass–trail valley, docs/fit.md, Limits.)
    let settings = FitSettings {
        tolerance: 1e-14,
        ..FitSettings::default()
    };
    let exact = fit_with(&scenario, vec![log], settings);
    assert!(exact.converged, "{:?}", exact.warnings);
    assert!(
        exact.iterations <= 60,
        "{} iterations after {}",
        exact.iterations,
        report.iterations
    );
    for (j, truth) in true_values(&scenario).iter().enumerate() {
        let relative = (exact.estimates[j] - truth).abs() / truth;
        assert!(relative < 1e-6, "{}: {}", exact.keys[j], exact.estimates[j]);
    }
    for (j, truth) in true_values(&scenario).iter().enumerate() {
        let relative = (report.estimates[j] - truth).abs() / truth;
        assert!(
            relative < 1e-3,
            "{}: {} vs {truth}",
            report.keys[j],
            report.estimates[j]
        );
    }
}

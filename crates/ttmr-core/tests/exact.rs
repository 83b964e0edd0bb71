//! The exact model (issue "Exact dynamics"): energy, dissipation, agreement with the paper model
//! in the massless-caster limit, the free-yaw four-caster trailer and chains of trailers.

mod common;

use common::*;
use nalgebra::Vector2;
use ttmr_core::energy::kinetic_energy;
use ttmr_core::kinematics::{steady_circle_hitch_angle, steady_circle_radius_of_n};
use ttmr_core::{Dynamics, Layout, Model, Scenario, Simulation, State, Swivel, Vehicle};

fn spinning_state(model: &Model) -> State {
    let l = model.layout();
    let mut y = State::zeros();
    let mut heading = 0.0;
    for i in 0..l.trailers {
        heading += 0.3;
        y[l.theta_trailer(i)] = heading;
    }
    for j in 0..l.casters {
        y[l.first_psi + j] = 0.9 + 0.6 * j as f64;
    }
    y[l.v_q()] = 0.6;
    y[l.omega_q()] = 1.2;
    for k in 2..l.speeds {
        y[l.first_speed + k] = -0.5;
    }
    y
}

fn energy_drift(model: &Model, t_end: f64) -> (f64, bool) {
    let y0 = spinning_state(model);
    let e0 = kinetic_energy(model, &active(model, &y0));
    let mut worst: f64 = 0.0;
    let mut previous = e0;
    let mut increased = false;
    integrate(model, &y0, t_end, 1e-12, |_, y| {
        let e = kinetic_energy(model, &active(model, y));
        worst = worst.max(((e - e0) / e0).abs());
        increased |= e > previous * (1.0 + 1e-11);
        previous = e;
    });
    (worst, increased)
}

#[test]
fn exact_kinetic_energy_is_conserved_for_every_layout_and_chain() {
    let cases: Vec<(String, Vehicle)> = vec![
        ("fixed-casters".into(), Vehicle::paper(Layout::FixedCasters)),
        ("four-casters".into(), Vehicle::paper(Layout::FourCasters)),
        (
            "four-casters-free".into(),
            Vehicle::paper(Layout::FourCastersFree),
        ),
        ("chain of 1".into(), chain(&[Layout::FixedCasters])),
        (
            "chain of 2".into(),
            chain(&[Layout::FixedCasters, Layout::FourCastersFree]),
        ),
        (
            "chain of 3".into(),
            chain(&[
                Layout::FourCasters,
                Layout::FixedCasters,
                Layout::FourCastersFree,
            ]),
        ),
    ];
    for (name, vehicle) in cases {
        let m = Model::new(vehicle, Dynamics::Exact, Swivel::Modelled).expect("model");
        let (drift, _) = energy_drift(&m, 20.0);
        println!("exact, {name}: max relative energy drift over 20 s = {drift:.3e}");
        assert!(drift < 1e-10, "{name}: {drift:e}");
    }
}

#[test]
fn friction_never_increases_kinetic_energy() {
    for layout in [
        Layout::FixedCasters,
        Layout::FourCasters,
        Layout::FourCastersFree,
    ] {
        let mut vehicle = Vehicle::paper(layout);
        vehicle.robot.wheel_friction = 0.05;
        let caster = &mut vehicle.trailers[0].caster;
        caster.rolling_resistance = 20.0;
        caster.rolling_resistance_coulomb = 2.0;
        caster.swivel_friction = 0.5;
        let m = Model::new(vehicle, Dynamics::Exact, Swivel::Modelled).expect("model");
        let y0 = spinning_state(&m);
        let e0 = kinetic_energy(&m, &active(&m, &y0));
        let (_, increased) = energy_drift(&m, 10.0);
        let end = integrate(&m, &y0, 10.0, 1e-10, |_, _| {});
        let e1 = kinetic_energy(&m, &active(&m, &end));
        println!("{layout:?} with friction: energy {e0:.4} J -> {e1:.4} J in 10 s");
        assert!(!increased, "{layout:?}: energy increased");
        assert!(e1 < 0.5 * e0);
    }
}

#[test]
fn exact_equals_paper_when_casters_are_massless() {
    let mut rng = Rng(11);
    let mut worst: f64 = 0.0;
    for layout in [Layout::FixedCasters, Layout::FourCasters] {
        let mut vehicle = Vehicle::paper(layout);
        let t = &mut vehicle.trailers[0];
        t.caster.mass = 0.0;
        t.caster.spin_inertia = 0.0;
        t.caster.yaw_inertia = 0.0;
        t.fixed_wheel_spin_inertia = 0.0; // the paper carries no fixed-wheel spin inertia
        let exact = Model::new(vehicle.clone(), Dynamics::Exact, Swivel::Modelled).expect("exact");
        let paper = Model::new(vehicle, Dynamics::Paper, Swivel::Modelled).expect("paper");
        for _ in 0..200 {
            let y = random_state(&exact, &mut rng);
            let s = active(&exact, &y);
            let (a, b) = (
                exact.terms(&s, &Vector2::zeros()).unwrap(),
                paper.terms(&s, &Vector2::zeros()).unwrap(),
            );
            let m_a = &a.mass_matrix + &a.swivel_mass_matrix;
            let m_b = &b.mass_matrix + &b.swivel_mass_matrix;
            let n_a = &a.bias + &a.swivel_bias;
            let n_b = &b.bias + &b.swivel_bias;
            worst = worst
                .max((m_a - m_b).abs().max())
                .max((n_a - n_b).abs().max());
        }
    }
    println!("massless casters: max |exact − paper| over M̄ and n̄v = {worst:.3e}");
    assert!(worst < 1e-12);
    // ... and with mass the two differ (the test can fail).
    let exact = model(Layout::FixedCasters, Dynamics::Exact, true);
    let paper = model(Layout::FixedCasters, Dynamics::Paper, true);
    let y = spinning_state(&exact);
    let (a, b) = (
        exact.terms(&active(&exact, &y), &Vector2::zeros()).unwrap(),
        paper.terms(&active(&paper, &y), &Vector2::zeros()).unwrap(),
    );
    assert!((&a.swivel_bias - &b.swivel_bias).abs().max() > 0.1);
}

/// A velocity-schedule run of the free four-caster trailer behind a robot held at (v, ω).
fn free_trailer_run(
    v: f64,
    omega: f64,
    rolling_resistance: f64,
    hitch_angle: f64,
    t_end: f64,
) -> ttmr_core::Record {
    let text = format!(
        r#"
[vehicle]
preset = "paper-four-casters-free"
[vehicle.trailer.caster]
rolling_resistance = {rolling_resistance}
[model]
dynamics = "exact"
[integrator]
method = "dopri5"
dt = 0.01
rtol = 1e-10
atol = 1e-12
[control]
type = "velocity-schedule"
inner = "ideal"
max_torque = 1e6
max_wheel_speed = 100.0
segments = [{{ until = {t_end}, v = [{v}, {omega}] }}]
[initial]
hitch_angle = {hitch_angle}
v_q = {v}
omega_q = {omega}
omega_n = [{omega}]
[stop]
t_end = {t_end}
jackknife_angle = 3.0
[output]
rate_hz = 10.0
"#
    );
    let scenario = Scenario::from_toml_str(&text).expect("scenario");
    Simulation::new(&scenario)
        .expect("simulation")
        .run()
        .expect("run")
}

#[test]
fn free_trailer_skew_persists_without_dissipation_and_decays_with_rolling_resistance() {
    let ideal = free_trailer_run(1.0, 0.0, 0.0, 0.3, 20.0);
    let hitch = ideal.column("hitch_angle").unwrap();
    let last = hitch[hitch.len() - 1];
    println!("free trailer, c_rr = 0: hitch angle 0.3 -> {last:.6} rad after 20 s");
    assert!((last - 0.3).abs() < 1e-3, "{last}");
    let damped = free_trailer_run(1.0, 0.0, 20.0, 0.3, 20.0);
    let hitch = damped.column("hitch_angle").unwrap();
    let last = hitch[hitch.len() - 1];
    println!("free trailer, c_rr = 20 N·s/m: hitch angle 0.3 -> {last:.6} rad after 20 s");
    assert!(last.abs() < 0.03, "{last}");
}

/// Net moment about the hitch p, in steady rotation about the centre O, of the external forces on
/// trailer + casters minus their inertial forces (d'Alembert); its root in the hitch angle is the
/// steady state. Written from scratch (rigid rotation about O), not from the model. Each caster
/// wheel runs tangent to its own circle, (c − O)·e_Ψ = 0; the ground's lateral force on it is
/// exactly its centripetal m a (free swivel: moment about the kingpin), so the caster masses
/// drop out and only the rolling resistance −c_rr v_c along e_Ψ remains.
fn moment_about_hitch(vehicle: &Vehicle, radius: f64, omega: f64, hitch_angle: f64) -> f64 {
    let robot = &vehicle.robot;
    let t = &vehicle.trailers[0];
    let cross = |a: Vector2<f64>, b: Vector2<f64>| a.x * b.y - a.y * b.x;
    // Robot: q at (0, −R) heading +x, turning left about O = (0, 0).
    let q = Vector2::new(0.0, -radius);
    let p = q - Vector2::new(robot.hitch_offset, 0.0);
    let e_n = Vector2::new(hitch_angle.cos(), hitch_angle.sin());
    let e_perp = Vector2::new(-e_n.y, e_n.x);
    let n = p - e_n * t.hitch_to_axle;
    let mut moment = 0.0;
    // Trailer body (COM at n + r_ncm e_n), centripetal acceleration −Ω² r: inertial force −m a.
    let com = n + e_n * t.com_offset;
    moment += cross(com - p, com * (omega * omega * t.body_mass));
    for (a, b) in t.caster_positions() {
        let k = n + e_n * a + e_perp * b;
        let r_k = k.norm();
        let radial = k / r_k;
        let tangential = Vector2::new(-radial.y, radial.x);
        let lean = (t.caster.trail / r_k).asin(); // (k − O)·e_Ψ = d
        let heading = tangential * lean.cos() + radial * lean.sin();
        let centre = k - heading * t.caster.trail;
        let speed = omega * centre.norm();
        moment += cross(centre - p, -heading * (t.caster.rolling_resistance * speed));
    }
    moment
}

#[test]
fn free_trailer_steady_circle_matches_yaw_moment_balance_about_the_hitch() {
    let (radius, speed) = (3.0, 0.5);
    let omega = speed / radius;
    let record = free_trailer_run(speed, omega, 20.0, 0.0, 60.0);
    let hitch = record.column("hitch_angle").unwrap();
    let simulated = hitch[hitch.len() - 1];
    let mut vehicle = Vehicle::paper(Layout::FourCastersFree);
    vehicle.trailers[0].caster.rolling_resistance = 20.0;
    // Bisection on the independent moment balance.
    let (mut lo, mut hi) = (-1.5, 0.5);
    let f = |a: f64| moment_about_hitch(&vehicle, radius, omega, a);
    assert!(f(lo) * f(hi) < 0.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(lo) * f(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let balance = 0.5 * (lo + hi);
    let no_slip = steady_circle_hitch_angle(radius, 0.5, 0.75);
    println!("free trailer on R = {radius} m: simulated {simulated:.8}, moment balance {balance:.8}, no-slip-at-n value {no_slip:.6} rad");
    assert!(
        (simulated - balance).abs() < 1e-5,
        "{simulated} vs {balance}"
    );
}

#[test]
fn two_trailer_chain_on_a_steady_circle_matches_the_closed_form_recursion() {
    let vehicle = chain(&[Layout::FixedCasters, Layout::FourCasters]);
    let m = Model::new(vehicle.clone(), Dynamics::Kinematic, Swivel::Modelled).expect("model");
    let l = m.layout().clone();
    let radius = 6.0;
    let input = Vector2::new(0.5, 0.5 / radius);
    let y0 = State::zeros();
    let y = settle(&m, &y0, &input, 200.0);
    let first = y[l.theta_trailer(0)] - y[3];
    let second = y[l.theta_trailer(1)] - y[l.theta_trailer(0)];
    let r1 = steady_circle_radius_of_n(
        radius,
        vehicle.robot.hitch_offset,
        vehicle.trailers[0].hitch_to_axle,
    );
    let expect_first = steady_circle_hitch_angle(
        radius,
        vehicle.robot.hitch_offset,
        vehicle.trailers[0].hitch_to_axle,
    );
    let expect_second = steady_circle_hitch_angle(
        r1,
        vehicle.trailers[1].hitch_offset,
        vehicle.trailers[1].hitch_to_axle,
    );
    println!("chain on R = {radius}: hitch 1 {first:.10} (closed {expect_first:.10}), hitch 2 {second:.10} (closed {expect_second:.10}), R_n1 = {r1:.6}");
    assert!((first - expect_first).abs() < 1e-9);
    assert!((second - expect_second).abs() < 1e-9);
    // Its point n runs on the predicted radius: distance of n2 from the centre (0, R).
    let poses = ttmr_core::kinematics::poses(&vehicle, &l, &active(&m, &y));
    let r2 = steady_circle_radius_of_n(
        r1,
        vehicle.trailers[1].hitch_offset,
        vehicle.trailers[1].hitch_to_axle,
    );
    // The robot started at q = (r_pn + r_qp, 0) heading +x, so its circle is centred R above.
    let q0 = Vector2::new(
        vehicle.trailers[0].hitch_to_axle + vehicle.robot.hitch_offset,
        0.0,
    );
    let n2 = poses.trailers[1].position;
    let distance = (n2 - (q0 + Vector2::new(0.0, radius))).norm();
    assert!((distance - r2).abs() < 1e-8, "{distance} vs {r2}");
}

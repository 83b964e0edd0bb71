//! Physics of the core model: energy, the skew property of n̄, constraints, swivel rates and
//! closed-form steady states (issue "Core model").

mod common;

use common::*;
use nalgebra::{SMatrix, Vector2};
use ttmr_core::energy::kinetic_energy;
use ttmr_core::kinematics::{
    caster_contact_velocity, constraint_rows, poses, s_matrix, steady_circle_hitch_angle,
    swivel_rate, trailer_velocity_map, velocity_from_wheel_rates, wheel_rates_from_velocity,
};
use ttmr_core::{Dynamics, Layout, Model, State, Swivel, Vehicle};

const LAYOUTS: [Layout; 2] = [Layout::FixedCasters, Layout::FourCasters];

fn max_energy_drift(model: &Model, y0: &State, t_end: f64, tol: f64) -> f64 {
    let e0 = kinetic_energy(model, &active(model, y0));
    let mut worst: f64 = 0.0;
    integrate(model, y0, t_end, tol, |_, y| {
        let e = kinetic_energy(model, &active(model, y));
        worst = worst.max(((e - e0) / e0).abs());
    });
    worst
}

fn turning_state(model: &Model) -> State {
    let l = model.layout();
    let mut y = State::zeros();
    y[2] = 0.4; // θ_n: hitch angle 0.4 rad
    for j in 0..l.casters {
        y[l.first_psi + j] = 1.0 + 0.7 * j as f64; // casters badly misaligned: they must swing
    }
    y[l.v_q()] = 0.5;
    y[l.omega_q()] = 1.5;
    y
}

#[test]
fn kinetic_energy_is_conserved_without_input_when_swivel_disturbance_is_off() {
    for layout in LAYOUTS {
        let m = model(layout, Dynamics::Paper, false);
        let drift = max_energy_drift(&m, &turning_state(&m), 20.0, 1e-12);
        println!(
            "paper, swivel off, {layout:?}: max relative energy drift over 20 s = {drift:.3e}"
        );
        assert!(drift < 1e-9, "{layout:?}: drift {drift:e}");
    }
}

#[test]
fn paper_swivel_disturbance_is_not_energy_consistent() {
    // The paper adds only the centripetal τ̄_d (Ψ̈ neglected) to a model that lumps the caster
    // mass at the kingpin: its energy drifts (MODEL-NOTES: about 2 % in 20 s).
    let m = model(Layout::FixedCasters, Dynamics::Paper, true);
    let drift = max_energy_drift(&m, &turning_state(&m), 20.0, 1e-12);
    println!("paper, swivel on, fixed-casters: max relative energy drift over 20 s = {drift:.3e}");
    assert!(
        drift > 1e-3,
        "the paper's τ̄_d should visibly break energy conservation, drift {drift:e}"
    );
}

#[test]
fn n_bar_makes_mass_matrix_derivative_skew() {
    // vᵀ(dM̄/dt − 2 n̄)v = 0, with dM̄/dt by central difference along ξ̇ (and Ψ̇).
    let mut rng = Rng(42);
    let mut worst: f64 = 0.0;
    for (layout, dynamics) in [
        (Layout::FixedCasters, Dynamics::Paper),
        (Layout::FourCasters, Dynamics::Paper),
        (Layout::FixedCasters, Dynamics::Exact),
        (Layout::FourCasters, Dynamics::Exact),
        (Layout::FourCastersFree, Dynamics::Exact),
    ] {
        let m = model(layout, dynamics, true);
        for _ in 0..1000 {
            let y = random_state(&m, &mut rng);
            let zero = Vector2::zeros();
            let rate = m.state_derivative(&y, &zero);
            let mut direction = rate;
            let l = m.layout();
            for k in 0..l.speeds {
                direction[l.first_speed + k] = 0.0; // move along the configuration only
            }
            let eps = 1e-6;
            let total_mass = |s: &State| {
                let t = m.terms(&active(&m, s), &zero).expect("terms");
                t.mass_matrix + t.swivel_mass_matrix
            };
            let dm = (total_mass(&(y + direction * eps)) - total_mass(&(y - direction * eps)))
                / (2.0 * eps);
            let t = m.terms(&active(&m, &y), &zero).expect("terms");
            let bias = if dynamics == Dynamics::Exact {
                &t.bias + &t.swivel_bias
            } else {
                t.bias.clone()
            };
            let v = nalgebra::DVector::from_iterator(
                l.speeds,
                (0..l.speeds).map(|k| y[l.first_speed + k]),
            );
            let quadratic = (v.transpose() * &dm * &v)[0];
            let residual = quadratic - 2.0 * v.dot(&bias);
            let scale = 1.0 + quadratic.abs();
            worst = worst.max(residual.abs() / scale);
        }
    }
    println!("max |vᵀ(dM̄/dt − 2n̄)v| / (1 + |vᵀ dM̄/dt v|) over 5000 states = {worst:.3e}");
    assert!(worst < 1e-6, "{worst:e}");
}

#[test]
fn constraint_rows_annihilate_s() {
    let mut rng = Rng(7);
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        let (tn, tq) = (rng.range(-4.0, 4.0), rng.range(-4.0, 4.0));
        let (r_qp, r_pn) = (rng.range(0.1, 2.0), rng.range(0.1, 2.0));
        let product: SMatrix<f64, 2, 2> =
            constraint_rows(tn, tq, r_qp, r_pn) * s_matrix(tn, tq, r_qp, r_pn);
        worst = worst.max(product.abs().max());
    }
    println!("max |L S| = {worst:.3e}");
    assert!(worst < 1e-14);
    // The printed row 1 of eq (3) is not annihilated by S.
    let (tn, tq): (f64, f64) = (0.7, 0.1);
    let printed = nalgebra::RowVector4::new(tn.cos(), tn.sin(), 0.0, (tn - tq).sin() * 0.5);
    assert!((printed * s_matrix(tn, tq, 0.5, 0.75)).abs().max() > 0.1);
}

#[test]
fn wheel_map_inverts_and_trailer_map_has_determinant_minus_r_qp_over_r_pn() {
    let robot = Vehicle::paper(Layout::FixedCasters).robot;
    let v = Vector2::new(0.7, -1.3);
    let rates = wheel_rates_from_velocity(&robot, v);
    assert!((velocity_from_wheel_rates(&robot, rates) - v).norm() < 1e-15);
    // Left wheel (h1) is slower in a left turn.
    let turn = wheel_rates_from_velocity(&robot, Vector2::new(1.0, 1.0));
    assert!(turn[0] < turn[1]);
    for angle in [-1.0, 0.0, 0.3, 2.0] {
        let det = trailer_velocity_map(angle, 0.5, 0.75).determinant();
        assert!((det + 0.5 / 0.75).abs() < 1e-15, "{det}");
    }
}

#[test]
fn contacts_do_not_slip_along_trajectories() {
    // Fixed-wheel, caster and robot contacts have zero lateral velocity along simulated
    // trajectories; the velocities come from the closed forms of eqs (4), (6)–(10), not from the
    // chain propagation the model uses.
    for (layout, dynamics) in [
        (Layout::FixedCasters, Dynamics::Paper),
        (Layout::FourCasters, Dynamics::Paper),
        (Layout::FixedCasters, Dynamics::Exact),
        (Layout::FourCasters, Dynamics::Exact),
    ] {
        let m = model(layout, dynamics, true);
        let vehicle = m.vehicle().clone();
        let trailer = &vehicle.trailers[0];
        let l = m.layout().clone();
        let mut worst: f64 = 0.0;
        integrate(&m, &turning_state(&m), 5.0, 1e-10, |_, y| {
            let rate = m.state_derivative(y, &Vector2::zeros());
            let (tn, tq) = (y[2], y[3]);
            let v = Vector2::new(y[l.v_q()], y[l.omega_q()]);
            let xi_dot = s_matrix(tn, tq, vehicle.robot.hitch_offset, trailer.hitch_to_axle) * v;
            for k in 0..4 {
                worst = worst.max((xi_dot[k] - rate[k]).abs());
            }
            let v_n = Vector2::new(xi_dot[0], xi_dot[1]);
            // Trailer axle at n: no lateral velocity.
            worst = worst.max(v_n.dot(&Vector2::new(-tn.sin(), tn.cos())).abs());
            // Robot at q: q̇ = ṅ + r_pn θ̇_n e_n⊥ + r_qp θ̇_q e_q⊥, lateral part zero.
            let e_n_perp = Vector2::new(-tn.sin(), tn.cos());
            let e_q_perp = Vector2::new(-tq.sin(), tq.cos());
            let q_dot = v_n
                + e_n_perp * (trailer.hitch_to_axle * xi_dot[2])
                + e_q_perp * (vehicle.robot.hitch_offset * xi_dot[3]);
            worst = worst.max(q_dot.dot(&e_q_perp).abs());
            for (j, kingpin) in trailer.caster_positions().enumerate() {
                let psi = y[l.first_psi + j];
                let contact = caster_contact_velocity(
                    kingpin,
                    trailer.caster.trail,
                    psi,
                    rate[l.first_psi + j],
                    tn,
                    xi_dot[2],
                    v_n,
                );
                worst = worst.max(contact.dot(&Vector2::new(-psi.sin(), psi.cos())).abs());
            }
        });
        println!("{layout:?} {dynamics:?}: max lateral contact velocity = {worst:.3e} m/s");
        assert!(worst < 1e-12, "{worst:e}");
    }
}

#[test]
fn swivel_rate_matches_closed_form_and_contact_geometry() {
    let mut rng = Rng(3);
    for layout in LAYOUTS {
        let m = model(layout, Dynamics::Paper, true);
        let vehicle = m.vehicle().clone();
        let trailer = &vehicle.trailers[0];
        let l = m.layout().clone();
        let (mut worst_closed, mut worst_fd): (f64, f64) = (0.0, 0.0);
        for _ in 0..200 {
            let y = random_state(&m, &mut rng);
            let rate = m.state_derivative(&y, &Vector2::zeros());
            let v = Vector2::new(y[l.v_q()], y[l.omega_q()]);
            // Kingpin velocity by central difference of the pose geometry along the motion.
            let eps = 1e-6;
            let plus = poses(&vehicle, &l, &active(&m, &(y + rate * eps)));
            let minus = poses(&vehicle, &l, &active(&m, &(y - rate * eps)));
            for (j, kingpin) in trailer.caster_positions().enumerate() {
                let psi = y[l.first_psi + j];
                let closed = swivel_rate(
                    kingpin,
                    trailer.caster.trail,
                    psi,
                    y[2],
                    y[2] - y[3],
                    v,
                    vehicle.robot.hitch_offset,
                    trailer.hitch_to_axle,
                );
                let model_rate = rate[l.first_psi + j];
                worst_closed = worst_closed.max((closed - model_rate).abs() / (1.0 + closed.abs()));
                let k_dot = (plus.kingpins[j] - minus.kingpins[j]) / (2.0 * eps);
                let fd = k_dot.dot(&Vector2::new(-psi.sin(), psi.cos())) / trailer.caster.trail;
                worst_fd = worst_fd.max((fd - model_rate).abs() / (1.0 + fd.abs()));
            }
        }
        println!("{layout:?}: swivel rate vs closed form {worst_closed:.2e}, vs finite difference {worst_fd:.2e}");
        assert!(worst_closed < 1e-12 && worst_fd < 1e-7);
    }
}

#[test]
fn steady_circle_hitch_angle_matches_closed_form() {
    let expected = -0.053186475;
    assert!((steady_circle_hitch_angle(23.5, 0.5, 0.75) - expected).abs() < 5e-10);
    for layout in LAYOUTS {
        let m = Model::new(
            Vehicle::paper(layout),
            Dynamics::Kinematic,
            Swivel::Modelled,
        )
        .expect("model");
        let speed = 0.5;
        let input = Vector2::new(speed, speed / 23.5);
        let mut y = State::zeros();
        y[2] = 0.2; // start off the steady angle
        let end = settle(&m, &y, &input, 120.0);
        y = end;
        let hitch = y[2] - y[3];
        println!(
            "{layout:?}: hitch angle after 120 s on R = 23.5 m: {hitch:.12} (closed form {:.12})",
            steady_circle_hitch_angle(23.5, 0.5, 0.75)
        );
        assert!((hitch - expected).abs() < 1e-9, "{hitch}");
    }
}

//! Kinetic energy from the velocities of the bodies (eq 17), computed directly from the state
//! with rigid-body velocity formulas, independently of the mass matrix: the check of every
//! conservation test, and the energy column of the record.

use nalgebra::Vector2;

use crate::model::{Dynamics, Model};

fn cross_z(omega: f64, r: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-omega * r.y, omega * r.x)
}

fn unit(angle: f64) -> Vector2<f64> {
    Vector2::new(angle.cos(), angle.sin())
}

/// T = Σ ½ m|v|² + ½ I ω² over the bodies of `model`'s variant at `state` (layout order):
/// robot body, driving wheels (yaw and spin), trailer bodies, fixed wheels (spin only in the
/// exact variant), and casters — a kingpin point mass (paper, or swivel disturbance off) or the
/// wheel at its centre with spin and yaw inertia (exact). Kinematic models use the paper's bodies.
pub fn kinetic_energy(model: &Model, state: &[f64]) -> f64 {
    let vehicle = model.vehicle();
    let layout = model.layout();
    let exact = model.dynamics() == Dynamics::Exact;
    let wheels_at_centre = exact && model.swivel_disturbance();
    let robot = &vehicle.robot;
    let v_q = state[layout.v_q()];
    let omega_q = state[layout.omega_q()];
    let theta_q = state[crate::state::THETA_Q];
    let e_q = unit(theta_q);
    let v_q_vec = e_q * v_q;

    let mut energy = 0.0;
    // Robot body and driving wheels.
    let e_perp_q = Vector2::new(-e_q.y, e_q.x);
    let v_body = v_q_vec + cross_z(omega_q, e_q * robot.com_offset);
    energy += 0.5 * robot.body_mass * v_body.norm_squared();
    energy += 0.5 * (robot.body_inertia + 2.0 * robot.wheel_yaw_inertia) * omega_q * omega_q;
    for side in [1.0, -1.0] {
        let v_wheel = v_q_vec + cross_z(omega_q, e_perp_q * (side * robot.wheel_separation / 2.0));
        energy += 0.5 * robot.wheel_mass * v_wheel.norm_squared();
        let spin = v_wheel.dot(&e_q) / robot.wheel_radius;
        energy += 0.5 * robot.wheel_spin_inertia * spin * spin;
    }

    // Trailers, walking the hitches.
    let mut previous_origin_velocity = v_q_vec;
    let mut previous_heading = e_q;
    let mut previous_rate = omega_q;
    let mut hitch_back = robot.hitch_offset;
    let mut psi_index = layout.first_psi;
    let mut free_index = layout.first_speed + 2;
    for (i, trailer) in vehicle.trailers.iter().enumerate() {
        let theta = state[layout.theta_trailer(i)];
        let e_n = unit(theta);
        let e_perp = Vector2::new(-e_n.y, e_n.x);
        let v_p = previous_origin_velocity + cross_z(previous_rate, -previous_heading * hitch_back);
        let omega = if trailer.layout.constrains_lateral_slip_at_n() {
            v_p.dot(&e_perp) / trailer.hitch_to_axle
        } else {
            let w = state[free_index];
            free_index += 1;
            w
        };
        let v_n = v_p + cross_z(omega, -e_n * trailer.hitch_to_axle);
        let v_com = v_n + cross_z(omega, e_n * trailer.com_offset);
        energy += 0.5 * trailer.body_mass * v_com.norm_squared();
        energy += 0.5 * trailer.body_inertia * omega * omega;
        if trailer.layout.has_fixed_wheels() {
            for side in [1.0, -1.0] {
                let v_wheel = v_n + cross_z(omega, e_perp * (side * trailer.width / 2.0));
                energy += 0.5 * trailer.fixed_wheel_mass * v_wheel.norm_squared();
                energy += 0.5 * trailer.fixed_wheel_yaw_inertia * omega * omega;
                if exact {
                    let spin = v_wheel.dot(&e_n) / trailer.fixed_wheel_radius;
                    energy += 0.5 * trailer.fixed_wheel_spin_inertia * spin * spin;
                }
            }
        }
        let caster = &trailer.caster;
        for (a, b) in trailer.caster_positions() {
            let v_k = v_n + cross_z(omega, e_n * a + e_perp * b);
            let psi = state[psi_index];
            psi_index += 1;
            if wheels_at_centre {
                let e_psi = unit(psi);
                let e_psi_perp = Vector2::new(-e_psi.y, e_psi.x);
                let psi_dot = v_k.dot(&e_psi_perp) / caster.trail;
                let v_centre = v_k + cross_z(psi_dot, -e_psi * caster.trail);
                let spin = v_centre.dot(&e_psi) / caster.wheel_radius;
                energy += 0.5 * caster.mass * v_centre.norm_squared()
                    + 0.5 * caster.yaw_inertia * psi_dot * psi_dot
                    + 0.5 * caster.spin_inertia * spin * spin;
            } else {
                energy += 0.5 * caster.mass * v_k.norm_squared();
            }
        }
        previous_origin_velocity = v_n;
        previous_heading = e_n;
        previous_rate = omega;
        hitch_back = vehicle
            .trailers
            .get(i + 1)
            .map(|t| t.hitch_offset)
            .unwrap_or(0.0);
    }
    energy
}

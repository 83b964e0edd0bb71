//! The one state builder: a vehicle placed by the robot's pose, its hitch angles and speeds, with
//! the free trailers' yaw rates and the caster headings filled in consistently (state layout of
//! [`crate::state`]).

use crate::model::Model;
use crate::state::{State, THETA_Q, X_N, Y_N};

/// How the caster headings Ψ_i of a placed vehicle are chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CasterHeadings<'a> {
    /// Each caster aligned with its kingpin's velocity (at rest: trailing, reversed when
    /// `backwards`).
    Rolling {
        /// Whether a caster at rest trails as if the vehicle backed up.
        backwards: bool,
    },
    /// Given world headings Ψ_i, rad, one per caster.
    Given(&'a [f64]),
}

/// Where and how fast a vehicle is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement<'a> {
    /// [x_q, y_q, θ_q] of the robot, m and rad.
    pub robot_pose: [f64; 3],
    /// Hitch angles Δθ_i = θ_n,i − θ_(i−1) along the chain, rad (missing ones are 0).
    pub hitch_angles: &'a [f64],
    /// [v_q, ω_q], m/s and rad/s.
    pub speeds: [f64; 2],
    /// ω_n of the free-yaw trailers in chain order, rad/s (missing ones: as if n did not slip).
    pub trailer_yaw_rates: &'a [f64],
    /// The caster headings.
    pub casters: CasterHeadings<'a>,
}

/// The state of `model`'s vehicle placed as `placement` says (lengths are the caller's to check:
/// extra hitch angles, yaw rates or caster headings are ignored, missing ones take the defaults).
pub fn place(model: &Model, placement: &Placement<'_>) -> State {
    let layout = model.layout();
    let vehicle = model.vehicle();
    let [x_q, y_q, theta_q] = placement.robot_pose;
    let mut y = State::zeros();
    y[THETA_Q] = theta_q;
    let mut heading = theta_q;
    for i in 0..layout.trailers {
        heading += placement.hitch_angles.get(i).copied().unwrap_or(0.0);
        y[layout.theta_trailer(i)] = heading;
    }
    // n of the first trailer from q: n = q − r_qp e_q − r_pn e_n.
    let theta_n = y[layout.theta_trailer(0)];
    let r_qp = vehicle.robot.hitch_offset;
    let r_pn = vehicle.trailers[0].hitch_to_axle;
    y[X_N] = x_q - r_qp * theta_q.cos() - r_pn * theta_n.cos();
    y[Y_N] = y_q - r_qp * theta_q.sin() - r_pn * theta_n.sin();
    y[layout.v_q()] = placement.speeds[0];
    y[layout.omega_q()] = placement.speeds[1];
    let natural = model.no_slip_trailer_rates(&y);
    let mut free_index = 0;
    for (i, rate) in natural.iter().enumerate().take(layout.trailers) {
        if let Some(column) = layout.free_yaw_column(i) {
            y[layout.first_speed + column] = placement
                .trailer_yaw_rates
                .get(free_index)
                .copied()
                .unwrap_or(*rate);
            free_index += 1;
        }
    }
    let psi = layout.first_psi..layout.first_psi + layout.casters;
    match placement.casters {
        CasterHeadings::Given(headings) => {
            for (slot, heading) in y.as_mut_slice()[psi].iter_mut().zip(headings) {
                *slot = *heading;
            }
        }
        CasterHeadings::Rolling { backwards } => {
            let headings = model.rolling_directions(&y, backwards);
            y.as_mut_slice()[psi].copy_from_slice(&headings[..layout.casters]);
        }
    }
    y
}

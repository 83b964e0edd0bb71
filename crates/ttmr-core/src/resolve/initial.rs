//! `[initial]` → the state a run starts from.

use crate::energy::kinetic_energy;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::placement::{place, CasterHeadings, Placement};
use crate::reference::Reference;
use crate::scenario::Scenario;
use crate::state::State;
use crate::tick::worst_hitch;
use crate::validate::{check, MAX_MAGNITUDE};

/// The initial state: the tracked body (the robot, or trailer `tracked_trailer`'s n) on the
/// reference at rest unless `[initial]` says otherwise; casters aligned with their rolling
/// direction.
pub(super) fn initial_state(
    scenario: &Scenario,
    model: &Model,
    reference: Option<&Reference>,
    tracked_trailer: Option<usize>,
) -> Result<State> {
    let init = &scenario.initial;
    let vehicle = model.vehicle();
    let layout = model.layout();
    let finite = |field: &str, v: Option<f64>| -> Result<Option<f64>> {
        v.map(|x| {
            check(format_args!("initial.{field}"), x, "must be finite", |_| {
                true
            })
        })
        .transpose()
    };
    let hitch_angles: Vec<f64> = match (&init.hitch_angle, &init.hitch_angles) {
        (Some(_), Some(_)) => {
            return Err(Error::scenario(
                "initial: give hitch_angle (one trailer) or hitch_angles (a chain), not both",
            ))
        }
        (Some(a), None) => vec![*a],
        (None, Some(list)) => list.clone(),
        (None, None) => vec![],
    };
    if hitch_angles.len() > layout.trailers {
        return Err(Error::invalid(
            "initial.hitch_angles",
            format!("{hitch_angles:?}"),
            format!("at most one angle per trailer ({})", layout.trailers),
        ));
    }
    if hitch_angles
        .iter()
        .any(|a| !a.is_finite() || a.abs() > MAX_MAGNITUDE)
    {
        return Err(Error::invalid(
            "initial.hitch_angles",
            format!("{hitch_angles:?}"),
            "must be finite",
        ));
    }
    let hitch = |i: usize| hitch_angles.get(i).copied().unwrap_or(0.0);
    let start = reference.map(|r| r.sample(0.0));
    let (x_q, y_q, theta_q);
    let trailer_first = tracked_trailer.is_some()
        && init.x_q.is_none()
        && init.y_q.is_none()
        && init.theta_q.is_none();
    if let (true, Some(s), Some(tracked)) = (trailer_first, start, tracked_trailer) {
        // The tracked trailer's n on the reference, θ_n = θ_r, the bodies ahead of it walked
        // back to the robot: n_{i−1} = n_i + r_pn,i e_i + a_i e_{i−1}.
        let (mut x, mut y, mut theta) = (s.x, s.y, s.theta);
        for i in (0..=tracked).rev() {
            let ahead = theta - hitch(i);
            let r_pn = vehicle.trailers[i].hitch_to_axle;
            let offset = if i == 0 {
                vehicle.robot.hitch_offset
            } else {
                vehicle.trailers[i].hitch_offset
            };
            x = x + r_pn * theta.cos() + offset * ahead.cos();
            y = y + r_pn * theta.sin() + offset * ahead.sin();
            theta = ahead;
        }
        (x_q, y_q, theta_q) = (x, y, theta);
    } else {
        let s = start.unwrap_or_default();
        x_q = finite("x_q", init.x_q)?.unwrap_or(s.x);
        y_q = finite("y_q", init.y_q)?.unwrap_or(s.y);
        theta_q = finite("theta_q", init.theta_q)?.unwrap_or(s.theta);
    }
    let v_q = finite("v_q", init.v_q)?.unwrap_or(0.0);
    let omega_q = finite("omega_q", init.omega_q)?.unwrap_or(0.0);
    // Free trailers: ω_n as if n did not slip, unless given.
    let given_omega_n = init.omega_n.clone().unwrap_or_default();
    for rate in &given_omega_n {
        check("initial.omega_n", *rate, "must be finite (rad/s)", |_| true)?;
    }
    let free_count = layout.free_yaw.iter().filter(|f| **f).count();
    if given_omega_n.len() > free_count {
        return Err(Error::invalid(
            "initial.omega_n",
            format!("{given_omega_n:?}"),
            format!("the vehicle has {free_count} free-yaw trailer(s)"),
        ));
    }
    let casters = match &init.psi {
        Some(psi) => {
            if psi.len() != layout.casters {
                return Err(Error::invalid(
                    "initial.psi",
                    format!("{psi:?}"),
                    format!("needs one heading per caster ({})", layout.casters),
                ));
            }
            if psi
                .iter()
                .any(|p| !p.is_finite() || p.abs() > MAX_MAGNITUDE)
            {
                return Err(Error::invalid(
                    "initial.psi",
                    format!("{psi:?}"),
                    "must be finite",
                ));
            }
            CasterHeadings::Given(psi)
        }
        None => CasterHeadings::Rolling {
            backwards: v_q < 0.0 || (v_q == 0.0 && start.map(|s| s.speed < 0.0).unwrap_or(false)),
        },
    };
    Ok(place(
        model,
        &Placement {
            robot_pose: [x_q, y_q, theta_q],
            hitch_angles: &hitch_angles,
            speeds: [v_q, omega_q],
            trailer_yaw_rates: &given_omega_n,
            casters,
        },
    ))
}

/// The start of a run must be one the run can take: no hitch at or beyond the jackknife angle
/// (the run would end before it began: refused, naming the key), and a finite kinetic energy and
/// state derivative (parameters or speeds whose products overflow are refused here, before a
/// tick).
pub(super) fn check_start(model: &Model, initial: &State, jackknife_angle: f64) -> Result<()> {
    let layout = model.layout();
    let (trailer, angle) = worst_hitch(initial, layout);
    if angle.abs() >= jackknife_angle {
        let field = if layout.trailers == 1 {
            "initial.hitch_angle".to_string()
        } else {
            format!("initial.hitch_angles[{}]", trailer - 1)
        };
        return Err(Error::invalid(
            field,
            angle,
            format!(
                "the hitch angle at the start must be below stop.jackknife_angle = \
                 {jackknife_angle} rad (the run would start jackknifed)"
            ),
        ));
    }
    let state = &initial.as_slice()[..layout.len()];
    let energy = kinetic_energy(model, state);
    let derivative = model.state_derivative(initial, &nalgebra::Vector2::zeros());
    if !energy.is_finite() || !derivative.iter().all(|v| v.is_finite()) {
        return Err(Error::invalid(
            "initial",
            format!("kinetic energy {energy:e} J"),
            "the vehicle's dynamics are not finite at the start: a parameter or an initial \
             speed is too large (or too small) for the model",
        ));
    }
    Ok(())
}

//! `ttmr check`: the scenario with its defaults written out, as TOML that `ttmr run` accepts.
//!
//! Filled from the core: the whole vehicle (every robot, trailer and caster key, from the
//! preset and the overrides), `[model]`, `[integrator]`, `[output]`, `[disturbance]` (plain
//! structs with defaults), the Kanayama gains, `track`, `inner`, the command limits, the
//! inner-loop gains and torque limit that apply, `stop.t_end`, `stop.jackknife_angle` and the
//! initial state the simulation starts from. Kept as written: the reference's optional keys
//! (docs/scenario.md lists their defaults).

use ttmr_core::kanayama::KanayamaGains;
use ttmr_core::kinematics::poses;
use ttmr_core::scenario::{ControlKind, InitialSpec, InnerLoop, VehicleSpec};
use ttmr_core::vehicle::{RobotOverrides, TrailerOverrides};
use ttmr_core::{Error, Scenario, Simulation};

/// A full parameter struct cannot fail to convert to its partial form (same keys); if it ever
/// did, the message says so.
fn conversion(e: serde_json::Error) -> Error {
    Error::scenario(format!("cannot write the vehicle out: {e}"))
}

/// The scenario with every default the core exposes filled in.
pub fn resolved(scenario: &Scenario, simulation: &Simulation) -> Result<Scenario, Error> {
    let mut out = scenario.clone();

    // The nominal vehicle (the plant may carry a [disturbance] payload on top of it).
    let vehicle = scenario.vehicle.build()?;
    let trailers = vehicle
        .trailers
        .iter()
        .map(|t| serde_json::to_value(t).and_then(serde_json::from_value))
        .collect::<Result<Vec<TrailerOverrides>, _>>()
        .map_err(conversion)?;
    let robot: RobotOverrides = serde_json::to_value(&vehicle.robot)
        .and_then(serde_json::from_value)
        .map_err(conversion)?;
    let chain = trailers.len() > 1 || scenario.vehicle.trailers.is_some();
    out.vehicle = VehicleSpec {
        preset: scenario.vehicle.preset.clone(),
        robot: Some(robot),
        trailer: if chain {
            None
        } else {
            trailers.first().cloned()
        },
        trailers: if chain { Some(trailers) } else { None },
    };

    let control = &mut out.control;
    if control.kind == ControlKind::Kanayama {
        let gains = KanayamaGains::default();
        control.k_x.get_or_insert(gains.k_x);
        control.k_y.get_or_insert(gains.k_y);
        control.k_theta.get_or_insert(gains.k_theta);
        control.track.get_or_insert_with(Default::default);
    }
    // The limits and inner-loop settings the run uses, each key only where it applies.
    let (limits, inner) = (simulation.limits(), simulation.inner_settings());
    if control.kind != ControlKind::TorqueSchedule {
        control.inner.get_or_insert(inner.kind);
        control.max_speed.get_or_insert(limits.max_speed);
        control.max_yaw_rate.get_or_insert(limits.max_yaw_rate);
        control
            .max_wheel_speed
            .get_or_insert(limits.max_wheel_speed);
        match inner.kind {
            InnerLoop::ComputedTorque => {
                control.bandwidth.get_or_insert(inner.bandwidth);
                control
                    .compensate_swivel
                    .get_or_insert(inner.compensate_swivel);
            }
            InnerLoop::Pi => {
                control.kp.get_or_insert(inner.kp);
                control.ki.get_or_insert(inner.ki);
            }
            InnerLoop::Ideal => {}
        }
    }
    if inner.max_torque.is_finite() {
        control.max_torque.get_or_insert(inner.max_torque);
    }
    out.stop
        .jackknife_angle
        .get_or_insert(simulation.jackknife_angle());

    out.initial = initial(simulation);
    out.stop.t_end = Some(simulation.t_end());
    out.disturbance = Some(scenario.disturbance.unwrap_or_default());
    Ok(out)
}

/// The initial state the simulation starts from, in `[initial]` keys.
fn initial(simulation: &Simulation) -> InitialSpec {
    let model = simulation.model();
    let layout = model.layout();
    let state = simulation.initial_state();
    let pose = poses(model.vehicle(), layout, state);
    let mut hitch_angles = Vec::new();
    let mut front = pose.robot.heading;
    for trailer in &pose.trailers {
        hitch_angles.push(trailer.heading - front);
        front = trailer.heading;
    }
    let omega_n: Vec<f64> = (0..layout.trailers)
        .filter_map(|i| layout.free_yaw_column(i))
        .map(|column| state[layout.first_speed + column])
        .collect();
    let chain = layout.trailers > 1;
    InitialSpec {
        x_q: Some(pose.robot.position.x),
        y_q: Some(pose.robot.position.y),
        theta_q: Some(pose.robot.heading),
        hitch_angle: if chain {
            None
        } else {
            hitch_angles.first().copied()
        },
        hitch_angles: if chain { Some(hitch_angles) } else { None },
        psi: Some(state[layout.first_psi..layout.first_psi + layout.casters].to_vec()),
        v_q: Some(state[layout.v_q()]),
        omega_q: Some(state[layout.omega_q()]),
        omega_n: (!omega_n.is_empty()).then_some(omega_n),
    }
}

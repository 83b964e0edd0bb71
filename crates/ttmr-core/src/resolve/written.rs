//! A resolved scenario written out as a scenario: every default the run uses filled in, as TOML
//! that `ttmr run` accepts (what `ttmr check` prints).
//!
//! Filled: the whole vehicle (every robot, trailer and caster key, from the preset and the
//! overrides), `[model]`, `[integrator]`, `[output]`, `[disturbance]` (plain structs with
//! defaults), the Kanayama gains, `track`, the cascade's gains, the LQR's weights and the MPPI settings, `inner`, the command limits, the inner-loop gains and
//! torque limit that apply, `stop.t_end`, `stop.jackknife_angle` and the initial state the run
//! starts from. Kept as written: the reference's optional keys (docs/scenario.md lists their
//! defaults).

use crate::control::{Command, InnerLoop};
use crate::error::Result;
use crate::kanayama::KanayamaGains;
use crate::kinematics::poses;
use crate::scenario::{ControlSpec, InitialSpec, LoopSpec, Scenario, VehicleSpec};

use super::Resolved;

/// The scenario with every default the core exposes filled in.
pub fn written_out(scenario: &Scenario, resolved: &Resolved) -> Result<Scenario> {
    let mut out = scenario.clone();

    // The nominal vehicle (the plant may carry a [disturbance] payload on top of it).
    let vehicle = scenario.vehicle.build()?;
    let chain = vehicle.trailers.len() > 1 || scenario.vehicle.trailers.is_some();
    out.vehicle = VehicleSpec::every_key(&vehicle, scenario.vehicle.preset.clone(), chain)?;

    // The limits and inner-loop settings the run uses, each key only where it applies.
    let (limits, inner) = (&resolved.controller.limits, &resolved.controller.inner);
    let gains = KanayamaGains::default();
    let fill_loop = |control_loop: &mut LoopSpec| {
        control_loop.inner.get_or_insert(inner.kind);
        control_loop.max_speed.get_or_insert(limits.max_speed);
        control_loop.max_yaw_rate.get_or_insert(limits.max_yaw_rate);
        control_loop
            .max_wheel_speed
            .get_or_insert(limits.max_wheel_speed);
        match inner.kind {
            InnerLoop::ComputedTorque => {
                control_loop.bandwidth.get_or_insert(inner.bandwidth);
                control_loop
                    .compensate_swivel
                    .get_or_insert(inner.compensate_swivel);
            }
            InnerLoop::Pi => {
                control_loop.kp.get_or_insert(inner.kp);
                control_loop.ki.get_or_insert(inner.ki);
            }
            InnerLoop::Ideal => {}
        }
        if inner.max_torque.is_finite() {
            control_loop.max_torque.get_or_insert(inner.max_torque);
        }
    };
    match &mut out.control {
        ControlSpec::Kanayama {
            k_x,
            k_y,
            k_theta,
            track,
            control_loop,
        } => {
            k_x.get_or_insert(gains.k_x);
            k_y.get_or_insert(gains.k_y);
            k_theta.get_or_insert(gains.k_theta);
            track.get_or_insert_with(Default::default);
            fill_loop(control_loop);
        }
        ControlSpec::VelocitySchedule { control_loop, .. } => fill_loop(control_loop),
        ControlSpec::HitchCascade {
            k_x,
            k_y,
            k_theta,
            hitch_gain,
            max_hitch_angle,
            control_loop,
        } => {
            if let Command::HitchCascade(used) = &resolved.controller.command {
                k_x.get_or_insert(used.path.k_x);
                k_y.get_or_insert(used.path.k_y);
                k_theta.get_or_insert(used.path.k_theta);
                hitch_gain.get_or_insert(used.hitch_gain);
                max_hitch_angle.get_or_insert(used.max_hitch_angle);
            }
            fill_loop(control_loop);
        }
        ControlSpec::Lqr {
            q_position,
            q_heading,
            q_hitch,
            r_speed,
            r_yaw_rate,
            max_hitch_angle,
            control_loop,
        } => {
            if let Command::Lqr { weights, .. } = &resolved.controller.command {
                q_position.get_or_insert(weights.position);
                q_heading.get_or_insert(weights.heading);
                q_hitch.get_or_insert(weights.hitch);
                r_speed.get_or_insert(weights.speed);
                r_yaw_rate.get_or_insert(weights.yaw_rate);
                max_hitch_angle.get_or_insert(weights.max_hitch_angle);
            }
            fill_loop(control_loop);
        }
        ControlSpec::Mppi {
            samples,
            horizon,
            step,
            temperature,
            noise,
            noise_correlation,
            seed,
            q_position,
            q_heading,
            q_hitch,
            collision_cost,
            terminal_weight,
            smoothing,
            max_hitch_angle,
            control_loop,
            ..
        } => {
            if let Some(used) = &resolved.planner {
                samples.get_or_insert(used.samples as u64);
                horizon.get_or_insert(used.horizon);
                step.get_or_insert(used.step);
                temperature.get_or_insert(used.temperature);
                noise.get_or_insert(used.noise);
                noise_correlation.get_or_insert(used.correlation);
                seed.get_or_insert(used.seed);
                q_position.get_or_insert(used.position);
                q_heading.get_or_insert(used.heading);
                q_hitch.get_or_insert(used.hitch);
                collision_cost.get_or_insert(used.collision);
                terminal_weight.get_or_insert(used.terminal);
                smoothing.get_or_insert(used.smoothing);
                max_hitch_angle.get_or_insert(used.max_hitch_angle);
            }
            fill_loop(control_loop);
        }
        ControlSpec::TorqueSchedule { max_torque, .. } => {
            if inner.max_torque.is_finite() {
                max_torque.get_or_insert(inner.max_torque);
            }
        }
    }
    out.stop
        .jackknife_angle
        .get_or_insert(resolved.stop.jackknife_angle);

    out.initial = initial(resolved);
    out.stop.t_end = Some(resolved.stop.t_end);
    out.disturbance = Some(scenario.disturbance.unwrap_or_default());
    Ok(out)
}

/// The initial state the simulation starts from, in `[initial]` keys.
fn initial(resolved: &Resolved) -> InitialSpec {
    let model = &resolved.plant;
    let layout = model.layout();
    let state = &resolved.initial.as_slice()[..layout.len()];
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

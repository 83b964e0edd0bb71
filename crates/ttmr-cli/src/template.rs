//! `ttmr new`: a commented template scenario that `ttmr run` accepts as is. The vehicle keys are
//! written from the chosen preset, so their commented values are the preset's own.

use std::fmt::Write as _;

use ttmr_core::control::{InnerSettings, Limits};
use ttmr_core::kanayama::KanayamaGains;
use ttmr_core::resolve::StopRules;
use ttmr_core::scenario::{IntegratorSpec, VehicleSpec};
use ttmr_core::{Error, Scenario, Vehicle};

/// What each vehicle key is: (table, key, symbol and unit).
const VEHICLE_KEYS: &[(&str, &str, &str)] = &[
    ("robot", "body_mass", "m_B, kg"),
    (
        "robot",
        "com_offset",
        "r_qcm, m: q to the body's centre of mass",
    ),
    ("robot", "body_inertia", "I_q^z, kg·m²"),
    ("robot", "wheel_mass", "m_h, kg (one driving wheel)"),
    ("robot", "wheel_radius", "ρ_h, m"),
    ("robot", "wheel_separation", "w_q, m"),
    ("robot", "wheel_spin_inertia", "I_h^y, kg·m²"),
    ("robot", "wheel_yaw_inertia", "I_h^z, kg·m²"),
    (
        "robot",
        "hitch_offset",
        "r_qp, m: q back to the hitch p (> 0)",
    ),
    ("robot", "wheel_friction", "N·m·s, viscous, per wheel"),
    ("robot", "length", "m, outline"),
    ("robot", "width", "m, outline"),
    (
        "trailer",
        "layout",
        "fixed-casters | four-casters | four-casters-free",
    ),
    ("trailer", "body_mass", "m_n, kg"),
    (
        "trailer",
        "com_offset",
        "r_ncm, m: n forward to the centre of mass",
    ),
    ("trailer", "body_inertia", "I_n^z, kg·m²"),
    (
        "trailer",
        "hitch_offset",
        "m, chains only: previous n back to this hitch",
    ),
    (
        "trailer",
        "hitch_to_axle",
        "r_pn, m: hitch p back to n (> 0)",
    ),
    ("trailer", "length", "l, m: caster x-position"),
    ("trailer", "width", "w_n, m: wheel and caster track"),
    ("trailer", "fixed_wheel_mass", "m_w, kg"),
    ("trailer", "fixed_wheel_yaw_inertia", "I_w^z, kg·m²"),
    ("trailer", "fixed_wheel_radius", "ρ_w, m"),
    (
        "trailer",
        "fixed_wheel_spin_inertia",
        "I_w^y, kg·m² (exact dynamics)",
    ),
    ("trailer", "body_length", "m, outline"),
    ("trailer", "body_width", "m, outline"),
    ("caster", "mass", "m_cw, kg"),
    ("caster", "trail", "d_cw, m: kingpin to wheel centre (> 0)"),
    ("caster", "height", "h_cw, m"),
    ("caster", "wheel_radius", "ρ_cw, m"),
    ("caster", "spin_inertia", "I_cw^y, kg·m²"),
    ("caster", "yaw_inertia", "I_cw^z, kg·m²"),
    ("caster", "rolling_resistance", "c_rr, N·s/m"),
    ("caster", "rolling_resistance_coulomb", "N"),
    ("caster", "swivel_friction", "c_kp, N·m·s"),
];

/// Appends `line` as a comment, with `note` aligned after it.
fn commented(out: &mut String, line: &str, note: &str) {
    if note.is_empty() {
        let _ = writeln!(out, "# {line}");
    } else {
        let _ = writeln!(out, "# {line:<33} # {note}");
    }
}

/// The preset's robot, trailer and caster keys as commented override tables.
fn vehicle_tables(preset: &str) -> Result<String, Error> {
    let vehicle = Vehicle::preset(preset)?;
    let spec = VehicleSpec::every_key(&vehicle, None, false)?;
    let text = Scenario {
        vehicle: spec,
        ..Default::default()
    }
    .to_toml_string()?;
    let mut out = String::new();
    let mut table = "";
    for line in text.lines() {
        if let Some(header) = line.strip_prefix('[') {
            table = header.trim_end_matches(']');
            if table.starts_with("vehicle.") {
                out.push_str("#\n");
                commented(&mut out, line, "");
            }
            continue;
        }
        let short = table.rsplit('.').next().unwrap_or(table);
        if !table.starts_with("vehicle.") || line.trim().is_empty() {
            continue;
        }
        let key = line.split('=').next().unwrap_or("").trim();
        let note = VEHICLE_KEYS
            .iter()
            .find(|(t, k, _)| *t == short && *k == key)
            .map(|(_, _, note)| *note)
            .unwrap_or("");
        commented(&mut out, line, note);
    }
    Ok(out)
}

/// The template scenario for `preset` (one of [`Vehicle::PRESETS`]).
pub fn template(preset: &str) -> Result<String, Error> {
    let vehicle = Vehicle::preset(preset)?;
    let casters = vehicle.caster_count();
    let gains = KanayamaGains::default();
    let mut psi_line = String::new();
    commented(
        &mut psi_line,
        &format!("psi = [{}]", vec!["0.0"; casters].join(", ")),
        "rad: world heading of each caster",
    );
    let presets = Vehicle::PRESETS.join(" | ");
    let tables = vehicle_tables(preset)?;
    let mut omega_n_line = String::new();
    if vehicle
        .trailers
        .iter()
        .any(|t| !t.layout.constrains_lateral_slip_at_n())
    {
        commented(
            &mut omega_n_line,
            "omega_n = [0.0]",
            "rad/s: trailer yaw rate (default: as if n did not slip)",
        );
    }
    let mut gain_lines = String::new();
    for (key, value, note) in [
        ("k_x", gains.k_x, "K_x, 1/s"),
        ("k_y", gains.k_y, "K_y, 1/m²"),
        ("k_theta", gains.k_theta, "K_θ, 1/m"),
    ] {
        commented(&mut gain_lines, &format!("{key} = {value:?}"), note);
    }
    // Every default below is the core's (`Default` impls): one source for the template, `ttmr
    // check` and the runs.
    let (limits, inner) = (Limits::default(), InnerSettings::default());
    let mut limit_lines = String::new();
    for (key, value, note) in [
        (
            "max_speed",
            limits.max_speed,
            "m/s: saturation of the commanded |v|",
        ),
        (
            "max_yaw_rate",
            limits.max_yaw_rate,
            "rad/s: saturation of the commanded |ω|",
        ),
        (
            "max_wheel_speed",
            limits.max_wheel_speed,
            "rad/s: saturation of each commanded wheel speed",
        ),
        ("max_torque", inner.max_torque, "N·m: motor torque limit"),
        (
            "bandwidth",
            inner.bandwidth,
            "1/s (inner = \"computed-torque\" only)",
        ),
    ] {
        commented(&mut limit_lines, &format!("{key} = {value:?}"), note);
    }
    commented(
        &mut limit_lines,
        &format!("compensate_swivel = {}", inner.compensate_swivel),
        "cancel τ̄_d (inner = \"computed-torque\" only)",
    );
    for (key, value, note) in [
        ("kp", inner.kp, "N·m·s/rad (inner = \"pi\" only)"),
        ("ki", inner.ki, "N·m/rad (inner = \"pi\" only)"),
    ] {
        commented(&mut limit_lines, &format!("{key} = {value:?}"), note);
    }
    let integrator = IntegratorSpec::default();
    let mut tolerance_lines = String::new();
    commented(
        &mut tolerance_lines,
        &format!("rtol = {:?}", integrator.rtol),
        "dopri5 relative tolerance",
    );
    commented(
        &mut tolerance_lines,
        &format!("atol = {:?}", integrator.atol),
        "dopri5 absolute tolerance",
    );
    let jackknife_line = format!(
        "# jackknife_angle = {:?}  # rad: |Δθ| beyond it stops the run with an event\n",
        StopRules::DEFAULT_JACKKNIFE_ANGLE
    );
    Ok(format!(
        r#"# A ttmr scenario: the robot tows one trailer around a 10 m circle under Kanayama tracking.
# Made by `ttmr new --preset {preset}`; every section and key is described in docs/scenario.md.
# Commented keys show their defaults: uncomment one to change it. Unknown keys are errors.
# Run it with `ttmr run THIS_FILE.toml` (results in out/<name>/).

# name = "my-scenario"              # output folder and summary name (default: the file stem)
description = "Kanayama tracking of a 10 m circle"

[vehicle]
preset = "{preset}"   # {presets}
# Any key of the tables below overrides the preset (the values shown are the preset's).
{tables}
[model]
dynamics = "paper"                  # paper | exact | kinematic
swivel_disturbance = true           # model the casters' swivel disturbance τ̄_d

[integrator]
method = "rk4"                      # rk4 (fixed step) | dopri5 (adaptive)
dt = 0.001                          # s: RK4 step, DP5 maximum step and control period
{tolerance_lines}
[control]
type = "kanayama"                   # kanayama | hitch-cascade | lqr | mppi | torque-schedule | velocity-schedule
track = "robot"                     # robot | trailer (for reversing): the body that follows the reference
inner = "ideal"                     # ideal | pi | computed-torque
{gain_lines}{limit_lines}# Open loop instead (no [reference] needed), this table becomes:
# type = "torque-schedule"
# segments = [{{ until = 3.0, tau = [2.0, 2.0] }}, {{ until = 5.0, tau = [1.8, 2.2] }}]
# Backing up a chain by its last trailer's path (docs/reversing.md; no `track`, reverse = true):
# type = "hitch-cascade"            # keys hitch_gain (1/s), max_hitch_angle (rad), k_x, k_y, k_theta
# type = "lqr"                      # keys q_position, q_heading, q_hitch, r_speed, r_yaw_rate, max_hitch_angle
# Sampling-based MPC with obstacles (docs/mppi.md):
# type = "mppi"                     # keys samples, horizon, step, temperature, noise, obstacles, …

[reference]
type = "circle"                     # circle | waypoints | figure-eight | lane-change | line | reverse-line | csv
radius = 10.0                       # m
speed = 0.5                         # m/s
accel = 0.25                        # m/s²: ramp from rest (0: start at speed)
direction = "left"                  # left | right
# start = [0.0, 0.0]                # m: start point
# heading = 0.0                     # rad: start heading
# reverse = false                   # true: back along the path, trailer first (not for reverse-line)

[initial]
# Default: the tracked body on the reference at rest, casters aligned with their rolling direction.
# x_q = 0.0                         # m
# y_q = 0.0                         # m
# theta_q = 0.0                     # rad
# hitch_angle = 0.0                 # rad: Δθ = θ_n − θ_q
{psi_line}# v_q = 0.0                         # m/s
# omega_q = 0.0                     # rad/s
{omega_n_line}
[stop]
t_end = 30.0                        # s
{jackknife_line}
[output]
rate_hz = 20.0                      # samples per second (1/rate_hz a multiple of dt)

# [disturbance]                     # plant–model mismatch and noise
# torque_noise = 0.0                # N·m: standard deviation per wheel and control tick
# torque_bias = [0.0, 0.0]          # N·m: [left, right]
# wheel_radius_mismatch = 0.0       # the controller's ρ_h is ρ_h (1 + this)
# payload_mass = 0.0                # kg on the (first) trailer, plant only
# payload_offset = 0.0              # m ahead of n
# seed = 0                          # of the noise
"#,
    ))
}

//! Scenario files (TOML, documented in docs/scenario.md): the vehicle (a preset plus overrides),
//! the model, the integrator, the controller, the reference, the initial state, when to stop and
//! what to record. Parsing a string is all the core does: reading files is the front ends' job
//! (a CSV reference is loaded through the `loader` passed to [`Scenario::resolve`]).

use serde::{Deserialize, Serialize};

use crate::model::Dynamics;
use crate::vehicle::{RobotOverrides, Trailer, TrailerOverrides, Vehicle};
use crate::{Error, Result};

/// A whole scenario. Every section has defaults; unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name used for the output folder and the summary (default: the file stem).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// What the scenario shows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// `[vehicle]`.
    #[serde(default)]
    pub vehicle: VehicleSpec,
    /// `[model]`.
    #[serde(default)]
    pub model: ModelSpec,
    /// `[integrator]`.
    #[serde(default)]
    pub integrator: IntegratorSpec,
    /// `[control]`.
    #[serde(default)]
    pub control: ControlSpec,
    /// `[reference]` (none for open-loop runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceSpec>,
    /// `[initial]`.
    #[serde(default)]
    pub initial: InitialSpec,
    /// `[stop]`.
    #[serde(default)]
    pub stop: StopSpec,
    /// `[output]`.
    #[serde(default)]
    pub output: OutputSpec,
    /// `[disturbance]`: plant–model mismatch and noise for uncertainty studies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<DisturbanceSpec>,
}

/// `[vehicle]`: a preset, then overrides of any of its keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// `paper-fixed-casters` (default), `paper-four-casters` or `paper-four-casters-free`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// `[vehicle.robot]` overrides.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<RobotOverrides>,
    /// `[vehicle.trailer]`: the one-trailer form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trailer: Option<TrailerOverrides>,
    /// `[[vehicle.trailers]]`: a chain, first trailer first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trailers: Option<Vec<TrailerOverrides>>,
}

impl VehicleSpec {
    /// The vehicle: the preset with every override applied, validated.
    pub fn build(&self) -> Result<Vehicle> {
        let preset = self.preset.as_deref().unwrap_or("paper-fixed-casters");
        let mut vehicle = Vehicle::preset(preset)?;
        let preset_layout = vehicle.trailers[0].layout;
        if let Some(robot) = &self.robot {
            robot.apply_to(&mut vehicle.robot);
        }
        let overrides: Vec<TrailerOverrides> =
            match (&self.trailer, &self.trailers) {
                (Some(_), Some(_)) => return Err(Error::scenario(
                    "vehicle: give either [vehicle.trailer] (one trailer) or [[vehicle.trailers]] \
                     (a chain), not both",
                )),
                (Some(one), None) => vec![one.clone()],
                (None, Some(chain)) => chain.clone(),
                (None, None) => vec![TrailerOverrides::default()],
            };
        if overrides.is_empty() {
            return Err(Error::invalid(
                "vehicle.trailers",
                "[]",
                "at least one trailer is needed",
            ));
        }
        vehicle.trailers = overrides
            .iter()
            .map(|o| {
                let mut trailer = Trailer::paper(o.layout.unwrap_or(preset_layout));
                o.apply_to(&mut trailer);
                trailer
            })
            .collect();
        vehicle.validate()?;
        Ok(vehicle)
    }
}

/// `[model]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSpec {
    /// `paper`, `exact` or `kinematic`.
    pub dynamics: Dynamics,
    /// Whether the casters' swivel effect τ̄_d is modelled.
    pub swivel_disturbance: bool,
}

impl Default for ModelSpec {
    fn default() -> Self {
        ModelSpec {
            dynamics: Dynamics::Paper,
            swivel_disturbance: true,
        }
    }
}

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Classic fourth-order Runge–Kutta with fixed step `dt`.
    #[default]
    Rk4,
    /// Dormand–Prince 5(4), adaptive, at most `dt` per step.
    Dopri5,
}

/// `[integrator]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorSpec {
    /// `rk4` or `dopri5`.
    pub method: Method,
    /// RK4 step and DP5 maximum step; also the control period, s.
    pub dt: f64,
    /// DP5 relative tolerance.
    pub rtol: f64,
    /// DP5 absolute tolerance.
    pub atol: f64,
}

impl Default for IntegratorSpec {
    fn default() -> Self {
        IntegratorSpec {
            method: Method::Rk4,
            dt: 1e-3,
            rtol: 1e-8,
            atol: 1e-10,
        }
    }
}

/// Controller type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControlKind {
    /// Kanayama tracking of the reference, then an inner loop to torques.
    #[default]
    Kanayama,
    /// Open loop: piecewise-constant wheel torques.
    TorqueSchedule,
    /// Piecewise-constant (v_q, ω_q) through the inner loop.
    VelocitySchedule,
}

/// Which body Kanayama tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Track {
    /// The robot's q and θ_q.
    #[default]
    Robot,
    /// The (first) trailer's n and θ_n; the robot command inverts eq (4).
    Trailer,
}

/// Inner loop from commanded (v_c, ω_c) to wheel torques.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InnerLoop {
    /// Inverse dynamics that reaches the command in one control period (full τ̄_d compensation).
    #[default]
    Ideal,
    /// PI on each wheel's speed.
    Pi,
    /// Computed torque: M̄ (bandwidth (v_c − v)) + n̄v (+ τ̄_d if `compensate_swivel`).
    ComputedTorque,
}

/// One piece of a schedule: holds until `until` (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSegment {
    /// End of the piece, s.
    pub until: f64,
    /// Torques [τ_left, τ_right], N·m (torque-schedule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau: Option<[f64; 2]>,
    /// Velocity [v_q, ω_q] in m/s and rad/s (velocity-schedule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v: Option<[f64; 2]>,
}

/// `[control]`: one flat table; keys that do not apply to `type` are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// `kanayama`, `torque-schedule` or `velocity-schedule`.
    #[serde(rename = "type", default)]
    pub kind: ControlKind,
    /// Kanayama K_x, 1/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_x: Option<f64>,
    /// Kanayama K_y, 1/m².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_y: Option<f64>,
    /// Kanayama K_θ, 1/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_theta: Option<f64>,
    /// `robot` or `trailer`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track: Option<Track>,
    /// Saturation of the commanded |v_q|, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_speed: Option<f64>,
    /// Saturation of the commanded |ω_q|, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_yaw_rate: Option<f64>,
    /// Saturation of the commanded wheel speeds |φ̇|, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_wheel_speed: Option<f64>,
    /// `ideal`, `pi` or `computed-torque`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inner: Option<InnerLoop>,
    /// Computed-torque bandwidth, 1/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth: Option<f64>,
    /// Whether computed torque also cancels τ̄_d.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compensate_swivel: Option<bool>,
    /// PI proportional gain on wheel speed, N·m·s/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kp: Option<f64>,
    /// PI integral gain on wheel speed, N·m/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ki: Option<f64>,
    /// Motor torque limit |τ_i|, N·m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_torque: Option<f64>,
    /// Schedule pieces (torque-schedule, velocity-schedule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Vec<ScheduleSegment>>,
}

/// Reference type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceKind {
    /// A circle.
    #[default]
    Circle,
    /// A polyline with rounded corners.
    Waypoints,
    /// Two tangent circles.
    FigureEight,
    /// An S-curve between two straight lanes.
    LaneChange,
    /// A straight line.
    Line,
    /// A straight line driven backwards (pushing the trailer).
    ReverseLine,
    /// Samples from a CSV file (t, x, y and optionally theta, v, omega).
    Csv,
}

/// Turning direction of a circle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    /// Counter-clockwise.
    #[default]
    Left,
    /// Clockwise.
    Right,
}

/// `[reference]`: one flat table; keys that do not apply to `type` are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// The kind of reference.
    #[serde(rename = "type", default)]
    pub kind: ReferenceKind,
    /// Start point [x, y] of the path, m (default [0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<[f64; 2]>,
    /// Start heading, rad (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<f64>,
    /// Cruise speed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Acceleration from rest to `speed`, m/s² (0: start at speed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel: Option<f64>,
    /// Circle / figure-eight radius, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Circle direction: `left` or `right`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<Direction>,
    /// Waypoints [[x, y], ...], m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<[f64; 2]>>,
    /// Corner smoothing radius of a waypoint path, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_radius: Option<f64>,
    /// Whether the waypoint path closes back on its first point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closed: Option<bool>,
    /// Lane change: straight lead-in, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lead: Option<f64>,
    /// Lane change: longitudinal length of the S-curve, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    /// Lane change: lateral offset, m (left positive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
    /// CSV file (relative to the scenario file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// CSV rows, filled by [`Scenario::resolve`] (not written by users).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows: Option<Vec<Vec<f64>>>,
}

/// `[initial]`: defaults put the tracked body on the reference at rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// x of q, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_q: Option<f64>,
    /// y of q, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_q: Option<f64>,
    /// θ_q, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_q: Option<f64>,
    /// Δθ = θ_n − θ_q of the first trailer, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hitch_angle: Option<f64>,
    /// Hitch angles of a chain, each relative to the body in front, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hitch_angles: Option<Vec<f64>>,
    /// Caster headings Ψ_i (world), rad; default: aligned with each caster's rolling direction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub psi: Option<Vec<f64>>,
    /// v_q, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_q: Option<f64>,
    /// ω_q, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega_q: Option<f64>,
    /// ω_n of free-yaw trailers, rad/s (default: as if n did not slip).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega_n: Option<Vec<f64>>,
}

/// `[stop]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct StopSpec {
    /// End time, s (default: end of the schedule, else 20 s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// |Δθ| beyond which the run stops with a jackknife event, rad (default π/2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jackknife_angle: Option<f64>,
}

/// `[output]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Recorded samples per second (1/rate_hz must be a multiple of dt).
    pub rate_hz: f64,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { rate_hz: 50.0 }
    }
}

/// `[disturbance]`: differences between the controller's model and the plant, and noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// Standard deviation of additive white torque noise on each wheel, N·m (per control tick).
    pub torque_noise: f64,
    /// Additive torque bias [left, right], N·m.
    pub torque_bias: [f64; 2],
    /// Relative error of the controller's wheel radius: ρ_model = ρ (1 + mismatch).
    pub wheel_radius_mismatch: f64,
    /// Extra payload on the (first) trailer, kg (plant only).
    pub payload_mass: f64,
    /// Forward offset of the payload from n, m.
    pub payload_offset: f64,
    /// Seed of the noise stream.
    pub seed: u64,
}

/// Reads a scenario the way every front end does: parses `text` (read from `source`, used in
/// error locations as `source:line:column`), names it `default_name` unless it has a name,
/// loads what it references through `loader` (paths as written; the front end resolves them
/// relative to the file) and builds the [`crate::Simulation`], every error located in the text.
pub fn load(
    text: &str,
    source: &str,
    default_name: &str,
    loader: &dyn Fn(&str) -> std::io::Result<String>,
) -> Result<(Scenario, crate::Simulation)> {
    let mut scenario = Scenario::from_toml_str(text).map_err(|e| e.locate(text, source))?;
    if scenario.name.is_none() {
        scenario.name = Some(default_name.to_string());
    }
    scenario
        .resolve(loader)
        .map_err(|e| e.locate(text, source))?;
    let simulation = crate::Simulation::new(&scenario).map_err(|e| e.locate(text, source))?;
    Ok((scenario, simulation))
}

/// Byte offset → "line:column" (1-based).
pub fn line_column(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map(|i| before[i + 1..].chars().count())
        .unwrap_or(before.chars().count())
        + 1;
    format!("{line}:{column}")
}

/// Finds the span of a dotted key (e.g. `vehicle.trailer.caster.trail`, `vehicle.trailers[1].width`)
/// in TOML text, for error messages.
pub fn locate_key(text: &str, dotted: &str) -> Option<String> {
    use toml::de::{DeTable, DeValue};
    let document = DeTable::parse(text).ok()?;
    let mut table = document.get_ref();
    let mut span = None;
    let parts: Vec<&str> = dotted.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let (name, index) = match part.find('[') {
            Some(open) => (
                &part[..open],
                part[open + 1..part.len() - 1].parse::<usize>().ok(),
            ),
            None => (*part, None),
        };
        let (key, value) = table.iter().find(|(k, _)| k.get_ref() == name)?;
        span = Some(key.span());
        let mut value = value.get_ref();
        if let (Some(index), DeValue::Array(items)) = (index, value) {
            value = items.get(index)?.get_ref();
        }
        match value {
            DeValue::Table(inner) if i + 1 < parts.len() => table = inner,
            _ if i + 1 < parts.len() => return None,
            _ => {}
        }
    }
    span.map(|s| line_column(text, s.start))
}

impl Scenario {
    /// Parses TOML text. Malformed TOML, unknown keys and wrong types are errors with line:column.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        toml::from_str::<Scenario>(text)
            .map_err(|e| crate::messages::toml_error::<Scenario>(text, &e))
    }

    /// The scenario as TOML text (round-trips through [`Scenario::from_toml_str`]).
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::scenario(format!("cannot write TOML: {e}")))
    }

    /// Loads what the scenario refers to (a CSV reference) through `loader`, which maps a path as
    /// written in the file to its text; the front end resolves it relative to the scenario file.
    pub fn resolve(&mut self, loader: &dyn Fn(&str) -> std::io::Result<String>) -> Result<()> {
        let Some(reference) = &mut self.reference else {
            return Ok(());
        };
        if reference.kind != ReferenceKind::Csv || reference.rows.is_some() {
            return Ok(());
        }
        let Some(file) = reference.file.clone() else {
            return Err(Error::scenario(
                "reference: type = \"csv\" needs file = \"path.csv\"",
            ));
        };
        let text = loader(&file).map_err(|e| {
            Error::invalid(
                "reference.file",
                format!("{file:?}"),
                format!("cannot be read: {e}"),
            )
        })?;
        reference.rows =
            Some(parse_reference_csv(&text).map_err(|message| {
                Error::invalid("reference.file", format!("{file:?}"), message)
            })?);
        Ok(())
    }

    /// The name, or `fallback` (e.g. the file stem).
    pub fn name_or<'a>(&'a self, fallback: &'a str) -> &'a str {
        self.name.as_deref().unwrap_or(fallback)
    }
}

/// Parses a reference CSV with a header naming t, x, y and optionally theta, v, omega; returns
/// rows [t, x, y, theta, v, omega] with NaN for absent columns.
pub fn parse_reference_csv(text: &str) -> std::result::Result<Vec<Vec<f64>>, String> {
    use crate::input::{excerpt, MAX_CSV_ROWS};
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err("is empty".into());
    };
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_lowercase()).collect();
    let column = |name: &str| names.iter().position(|n| n == name);
    let (Some(t), Some(x), Some(y)) = (column("t"), column("x"), column("y")) else {
        return Err(format!(
            "header \"{}\" must name the columns t, x, y (and optionally theta, v, omega)",
            excerpt(header)
        ));
    };
    let optional = [column("theta"), column("v"), column("omega")];
    let mut rows = Vec::new();
    for (number, line) in lines {
        if rows.len() == MAX_CSV_ROWS {
            return Err(format!(
                "has more than {MAX_CSV_ROWS} rows, the most a reference CSV may have (line {})",
                number + 1
            ));
        }
        let cells: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        let get = |i: usize| -> std::result::Result<f64, String> {
            let cell = cells.get(i).copied().unwrap_or("");
            cell.parse::<f64>()
                .map_err(|_| format!("line {}: \"{}\" is not a number", number + 1, excerpt(cell)))
        };
        let mut row = vec![get(t)?, get(x)?, get(y)?];
        for c in optional {
            row.push(match c {
                Some(i) => get(i)?,
                None => f64::NAN,
            });
        }
        rows.push(row);
    }
    Ok(rows)
}

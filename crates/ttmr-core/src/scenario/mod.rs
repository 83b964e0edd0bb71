//! Scenario files (TOML, documented in docs/scenario.md): the vehicle (a preset plus overrides),
//! the model, the integrator, the controller, the reference, the initial state, when to stop and
//! what to record. Parsing a string is all the core does: reading files is the front ends' job
//! (a CSV reference is loaded through the `loader` passed to [`Scenario::resolve`]).

mod control;
pub(crate) mod exact;
mod overrides;
mod reference;

use serde::{Deserialize, Serialize};

pub use control::{ControlKind, ControlSpec, LoopSpec, ScheduleSegment};
pub use overrides::{parse_override, set_dotted};
pub use reference::{Motion, ReferenceKind, ReferenceSpec};

pub use crate::control::{InnerLoop, Track};
use crate::error::{Error, Result};
use crate::input::{invalid_utf8_message, utf8_position};
pub use crate::location::{line_column, locate_key};
use crate::model::Dynamics;
pub use crate::reference::Direction;
use crate::vehicle::{RobotOverrides, Trailer, TrailerOverrides, Vehicle};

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
    /// The spec that sets every key of `vehicle` (a preset's values written out), naming
    /// `preset`; a `chain` is written as `[[vehicle.trailers]]`, else as `[vehicle.trailer]`.
    pub fn every_key(vehicle: &Vehicle, preset: Option<String>, chain: bool) -> Result<Self> {
        // A full parameter struct converts to its partial form (same keys); if it ever did
        // not, the message says so.
        fn partial<T: Serialize, P: serde::de::DeserializeOwned>(full: &T) -> Result<P> {
            let failed = |e: &dyn std::fmt::Display| {
                Error::scenario(format!("cannot write the vehicle out: {e}"))
            };
            toml::Value::try_from(full)
                .map_err(|e| failed(&e))?
                .try_into()
                .map_err(|e| failed(&e))
        }
        let robot: RobotOverrides = partial(&vehicle.robot)?;
        let trailers = vehicle
            .trailers
            .iter()
            .map(partial)
            .collect::<Result<Vec<TrailerOverrides>>>()?;
        Ok(VehicleSpec {
            preset,
            robot: Some(robot),
            trailer: if chain {
                None
            } else {
                trailers.first().cloned()
            },
            trailers: if chain { Some(trailers) } else { None },
        })
    }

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
    /// Most control ticks a run may take (default 10⁸: ⌈t_end/dt⌉ above it is refused before
    /// the run starts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_ticks: Option<u64>,
}

/// `[output]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Recorded samples per second (1/rate_hz must be a multiple of dt).
    pub rate_hz: f64,
    /// Most samples a run may record (default 2·10⁶, about 0.5 GB for the widest record; more
    /// is refused before the run starts).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_samples: Option<u64>,
    /// Whether `ttmr run` writes the animated replay page `replay.html` (default true).
    #[serde(skip_serializing_if = "is_true")]
    pub replay: bool,
    /// Whether `ttmr run` writes `run.mcap` for Foxglove (default false).
    #[serde(skip_serializing_if = "is_false")]
    pub mcap: bool,
    /// Whether `ttmr run` also writes `trajectory.parquet` (default false).
    #[serde(skip_serializing_if = "is_false")]
    pub parquet: bool,
    /// Width of the figures for print, m (0.0889 m = 3.5 in, one IEEE column; 8 pt text at that
    /// width); None: 820 px screen figures.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub figure_width: Option<f64>,
    /// Whether the figures carry the scenario's name as a title (default true).
    #[serde(skip_serializing_if = "is_true")]
    pub figure_title: bool,
    /// The files each figure is written as: a list of `"svg"`, `"pdf"`, `"png"` (default
    /// `["svg"]`; `[]` writes no figures).
    #[serde(skip_serializing_if = "FigureFormats::is_default")]
    pub figures: FigureFormats,
    /// Resolution of PNG figures, dots per inch of the figure's size (default 300; a screen
    /// figure is 820 CSS px = 8.54 in wide, a print figure `figure_width` wide).
    #[serde(skip_serializing_if = "is_default_dpi")]
    pub figure_dpi: f64,
}

/// The default PNG resolution, dots per inch.
pub const DEFAULT_FIGURE_DPI: f64 = 300.0;

fn is_default_dpi(dpi: &f64) -> bool {
    *dpi == DEFAULT_FIGURE_DPI
}

/// A figure file format of `[output] figures`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FigureFormat {
    /// Scalable vector graphics, written by ttmr itself.
    Svg,
    /// PDF with the text's font embedded, converted from the SVG.
    Pdf,
    /// PNG raster at `figure_dpi`, rendered from the SVG.
    Png,
}

impl FigureFormat {
    /// Every format, in the order files are written.
    pub const ALL: [FigureFormat; 3] = [FigureFormat::Svg, FigureFormat::Pdf, FigureFormat::Png];

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            FigureFormat::Svg => "svg",
            FigureFormat::Pdf => "pdf",
            FigureFormat::Png => "png",
        }
    }
}

/// The set of formats `[output] figures` asks for, read from a list such as `["svg", "pdf"]`
/// (each at most once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FigureFormats {
    /// Whether each of [`FigureFormat::ALL`] is written.
    pub wanted: [bool; 3],
}

impl FigureFormats {
    /// `["svg"]`.
    pub const SVG: FigureFormats = FigureFormats {
        wanted: [true, false, false],
    };

    /// The set of `formats` (a repeated format is an error).
    pub fn of(formats: &[FigureFormat]) -> Result<FigureFormats, String> {
        let mut wanted = [false; 3];
        for &format in formats {
            let slot = &mut wanted[format as usize];
            if *slot {
                return Err(format!("`{}` is listed twice", format.extension()));
            }
            *slot = true;
        }
        Ok(FigureFormats { wanted })
    }

    /// Whether `format` is written.
    pub fn contains(self, format: FigureFormat) -> bool {
        self.wanted[format as usize]
    }

    /// The formats written, in the order of [`FigureFormat::ALL`].
    pub fn iter(self) -> impl Iterator<Item = FigureFormat> {
        FigureFormat::ALL
            .into_iter()
            .filter(move |&f| self.contains(f))
    }

    fn is_default(&self) -> bool {
        *self == FigureFormats::SVG
    }
}

impl Default for FigureFormats {
    fn default() -> Self {
        FigureFormats::SVG
    }
}

impl Serialize for FigureFormats {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.iter())
    }
}

impl<'de> Deserialize<'de> for FigureFormats {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let formats = Vec::<FigureFormat>::deserialize(deserializer)?;
        FigureFormats::of(&formats).map_err(serde::de::Error::custom)
    }
}

/// Whether a flag is at its default, false (it is then left out of written scenarios).
fn is_false(flag: &bool) -> bool {
    !*flag
}

/// Whether a flag is at its default, true (it is then left out of written scenarios).
fn is_true(flag: &bool) -> bool {
    *flag
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            rate_hz: 50.0,
            max_samples: None,
            replay: true,
            mcap: false,
            parquet: false,
            figure_width: None,
            figure_title: true,
            figures: FigureFormats::SVG,
            figure_dpi: DEFAULT_FIGURE_DPI,
        }
    }
}

/// `[disturbance]`: differences between the controller's model and the plant, and noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// Standard deviation of additive white torque noise on each wheel, N·m (per control tick).
    pub torque_noise: f64,
    /// Additive torque bias [left, right], N·m.
    #[serde(deserialize_with = "exact::pair")]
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

/// The message of a key that does not apply to a section's `type`, starting with the dotted key
/// (which [`Scenario::from_toml_str`] locates in the text).
fn does_not_apply(section: &str, key: &str, kind: &str, allowed: &[&str]) -> String {
    format!(
        "{section}.{key} does not apply to type {kind:?} (its keys: {})",
        allowed.join(", ")
    )
}

/// The serde (TOML) spelling of a unit enum value.
fn serde_name<T: Serialize>(value: &T) -> String {
    match toml::Value::try_from(value) {
        Ok(toml::Value::String(s)) => s,
        _ => String::new(),
    }
}

/// Where a message that starts with a dotted key of `[control]` or `[reference]` (a key that
/// does not apply) points in `text`.
fn key_location(text: &str, message: &str) -> Option<String> {
    let key = message.split_whitespace().next()?;
    (key.starts_with("control.") || key.starts_with("reference."))
        .then(|| locate_key(text, key))
        .flatten()
}

impl Scenario {
    /// Parses TOML text. Malformed TOML, unknown keys and wrong types are errors with line:column.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        toml::from_str::<Scenario>(text).map_err(|e| {
            let error = crate::messages::toml_error::<Scenario>(text, &e);
            match (error, key_location(text, e.message())) {
                // A key that does not apply to its section's type: point at the key.
                (Error::Scenario { message, .. }, Some(location)) => Error::Scenario {
                    location: Some(location),
                    message,
                },
                (error, _) => error,
            }
        })
    }

    /// The scenario as TOML text (round-trips through [`Scenario::from_toml_str`]).
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::scenario(format!("cannot write TOML: {e}")))
    }

    /// Loads what the scenario refers to (a CSV reference) through `loader`, which maps a path as
    /// written in the file to its text; the front end resolves it relative to the scenario file.
    pub fn resolve(&mut self, loader: &dyn Fn(&str) -> std::io::Result<String>) -> Result<()> {
        let Some(ReferenceSpec::Csv { file, rows, .. }) = &mut self.reference else {
            return Ok(());
        };
        if rows.is_some() {
            return Ok(());
        }
        let Some(file) = file.as_ref().map(String::clone) else {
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
        *rows =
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

/// `bytes` as text, or an error at the first invalid byte: `source:line:column: invalid UTF-8
/// (byte 0xff at byte offset 12); the file must be UTF-8 text`.
pub fn decode_utf8(bytes: Vec<u8>, source: &str) -> Result<String> {
    String::from_utf8(bytes).map_err(|e| {
        let bytes = e.as_bytes();
        let offset = e.utf8_error().valid_up_to();
        Error::Scenario {
            location: Some(format!("{source}:{}", utf8_position(bytes, offset))),
            message: invalid_utf8_message(bytes, offset),
        }
    })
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

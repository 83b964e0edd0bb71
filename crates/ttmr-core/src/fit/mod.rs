//! Parameter identification from logged runs (docs/fit.md): the vehicle parameters named by
//! their scenario keys are fitted to logs of wheel inputs and measured signals by
//! Levenberg–Marquardt on the simulation error with multiple shooting.
//!
//! - Each log is cut into segments of `segment` seconds (and at gaps). Each segment is a replay
//!   of the logged inputs, held from sample to sample ([`Stepper::replay`]), from its own
//!   initial state, which is fitted too. A continuity residual ties a segment's end to the next
//!   segment's start, so a long or unstable log still converges.
//! - The residual of signal s at sample k is (h_s(x(t_k)) − y_s,k)/σ_s: the logged value
//!   against the model's, in units of the signal's noise σ_s; angles are compared on the
//!   circle. With `loss = "huber"` each residual beyond `huber` σ counts linearly.
//! - The Jacobian is exact: trajectory sensitivities ∂x(t)/∂p and ∂x(t)/∂x(t_0) by dual numbers
//!   through the replay ([`Stepper::replay_sensitivities`]).
//! - Bounds are kept by reparametrization (p = lo + (hi − lo)/(1 + e^(−u)), or an exponential
//!   for one bound). Standard errors come from the Gauss–Newton covariance of the parameters
//!   (the segment states marginalized out) scaled by the residual variance; a parameter the
//!   logs do not determine is reported as not identifiable, with the excitation that would.
//!
//! The solver is this module's own, not a crate's: the normal equations are assembled from
//! each segment's block of the Jacobian without forming the Jacobian (24,000 rows × 300
//! unknowns for a minute at 100 Hz), the Huber weights enter as iteratively reweighted least
//! squares, and the covariance needs the same blocks.

mod kkt;
mod log;

use std::ops::ControlFlow;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

pub use log::{Log, TORQUE_COLUMNS, WHEEL_SPEED_COLUMNS};

/// A log as named columns of samples: (names, one column per name), what
/// [`Fit::from_toml_str_with`] takes from a front end that reads a log format itself.
pub type LogColumns = (Vec<String>, Vec<Vec<f64>>);

use kkt::Kkt;

use crate::error::{Error, Result};
use crate::input::{bytes, MAX_CSV_BYTES, MAX_TOML_BYTES};
use crate::messages::toml_error;
use crate::model::{
    parameter_value, parse_parameter, with_parameter_values, Dynamics, Model, ParameterKey, Swivel,
};
use crate::scenario::Scenario;
use crate::simulation::columns;
use crate::state::{StateLayout, THETA_Q, X_N, Y_N};
use crate::stepper::{Input, Stepper, StepperSettings, Trajectory};
use crate::vehicle::Vehicle;

/// Continuity defects below this (state units: m, rad, m/s, rad/s) count as met.
const CONTINUITY_TOLERANCE: f64 = 1e-6;

/// A time step longer than this many times the median step of a log is a gap: a new segment
/// starts after it, without a continuity residual (what happened in the gap is unknown).
const GAP_FACTOR: f64 = 5.0;

/// A parameter whose relative standard error is above this is reported as not identifiable.
const IDENTIFIABLE_RELATIVE_ERROR: f64 = 0.5;

/// How residuals count: squares, or Huber's loss (quadratic to `huber` σ, linear beyond).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    /// ½ Σ r² (Gaussian noise).
    #[default]
    Squares,
    /// Σ ρ(r), ρ = r²/2 for |r| ≤ c, c|r| − c²/2 beyond (outliers).
    Huber,
}

/// Settings of a fit (the `[fit]` keys of a fit file; docs/fit.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// Multiple-shooting segment length, s.
    pub segment: f64,
    /// Largest integration step, s (None: the base scenario's `integrator.dt`).
    pub dt: Option<f64>,
    /// Loss of the residuals.
    pub loss: Loss,
    /// Huber threshold c, in noise units σ.
    pub huber: f64,
    /// Most Levenberg–Marquardt iterations.
    pub max_iterations: usize,
    /// Converged when an accepted step lowers the cost by less than this fraction of the cost
    /// (or of ½ per residual, the cost the given noise alone would leave, when that is larger).
    pub tolerance: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            segment: 2.0,
            dt: None,
            loss: Loss::Squares,
            huber: 1.345,
            max_iterations: 100,
            tolerance: 1e-6,
        }
    }
}

/// The noise σ a fit takes for a signal when it is given none (a fit file without `[noise]`,
/// `ttmr.fit` without `noise`): 1 cm on the robot's position, 0.5° on its heading and on the
/// hitch angle (signal units: m, rad).
pub const DEFAULT_NOISE: [(&str, f64); 4] = [
    ("x_q", 0.01),
    ("y_q", 0.01),
    ("theta_q", 0.5 * (std::f64::consts::PI / 180.0)),
    ("hitch_angle", 0.5 * (std::f64::consts::PI / 180.0)),
];

/// The signals of [`DEFAULT_NOISE`] that some log of `logs` has, with their σ, in its order: the
/// residual of a fit given no noise. An error if no log has any of them.
pub fn default_noise(logs: &[Log]) -> Result<Vec<(String, f64)>> {
    let noise: Vec<(String, f64)> = DEFAULT_NOISE
        .iter()
        .filter(|(name, _)| logs.iter().any(|log| log.names.iter().any(|n| n == name)))
        .map(|&(name, sigma)| (name.to_string(), sigma))
        .collect();
    if noise.is_empty() {
        return Err(Error::invalid(
            "noise",
            "(none given)",
            format!(
                "no log has a signal with a default σ ({}): name the logged signals and their \
                 noise σ, e.g. [noise] x_q = 0.01",
                DEFAULT_NOISE.map(|(name, _)| name).join(", ")
            ),
        ));
    }
    Ok(noise)
}

/// One parameter to fit: its scenario key and optional bounds (the base scenario's value is
/// the initial guess and must lie strictly inside them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitParameter {
    /// Scenario key, e.g. `vehicle.trailer.body_mass` (see [`crate::model::parameter_keys`]).
    pub key: String,
    /// Lower bound, in the parameter's unit.
    #[serde(default)]
    pub lower: Option<f64>,
    /// Upper bound, in the parameter's unit.
    #[serde(default)]
    pub upper: Option<f64>,
}

/// A fit file as written (docs/fit.md).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSpec {
    /// Base scenario, relative to the fit file: the vehicle (the initial guess), the model
    /// variant and the integrator.
    pub base: String,
    /// Logged runs, relative to the fit file: CSV, or a format the front end reads (Parquet in
    /// the CLI, [`Fit::from_toml_str_with`]).
    pub logs: Vec<String>,
    /// The parameters to fit.
    pub parameters: Vec<FitParameter>,
    /// Signals that enter the residual and their noise standard deviations σ (signal units);
    /// without the table, [`DEFAULT_NOISE`] for the signals the logs have ([`default_noise`]).
    #[serde(default)]
    pub noise: Option<std::collections::BTreeMap<String, f64>>,
    /// Settings.
    #[serde(default)]
    pub fit: FitSettingsSpec,
}

/// The `[fit]` table as written (every key optional).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSettingsSpec {
    /// See [`FitSettings::segment`].
    pub segment: Option<f64>,
    /// See [`FitSettings::dt`].
    pub dt: Option<f64>,
    /// See [`FitSettings::loss`].
    pub loss: Option<Loss>,
    /// See [`FitSettings::huber`].
    pub huber: Option<f64>,
    /// See [`FitSettings::max_iterations`].
    pub max_iterations: Option<usize>,
    /// See [`FitSettings::tolerance`].
    pub tolerance: Option<f64>,
}

/// Progress of a fit, after each Levenberg–Marquardt iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitProgress {
    /// Iterations done.
    pub iteration: usize,
    /// The cost ½ Σ ρ(r) at the current estimate.
    pub cost: f64,
    /// The damping λ.
    pub damping: f64,
    /// The largest continuity defect between segments (state units: m, rad, m/s, rad/s).
    pub defect: f64,
}

/// The residuals of one signal of one log at the estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SignalResiduals {
    /// The log's source.
    pub log: String,
    /// Signal name (a trajectory.csv column).
    pub signal: String,
    /// Sample times, s.
    pub times: Vec<f64>,
    /// Model minus log, in the signal's unit (angles on the circle).
    pub residuals: Vec<f64>,
    /// Root mean square of the residuals.
    pub rms: f64,
    /// The noise σ given for the signal.
    pub noise: f64,
}

/// What a fit found (docs/fit.md).
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// The fitted keys, in order.
    pub keys: Vec<String>,
    /// Initial guesses (the base scenario's values).
    pub initial: Vec<f64>,
    /// Estimates.
    pub estimates: Vec<f64>,
    /// Standard errors (∞ where the logs do not determine the parameter).
    pub standard_errors: Vec<f64>,
    /// Correlation matrix of the estimates (p × p; NaN where a standard error is ∞).
    pub correlation: DMatrix<f64>,
    /// Whether each parameter is determined by the logs (finite standard error below half its
    /// size).
    pub identifiable: Vec<bool>,
    /// What the user should know: parameters not identifiable and the excitation that would
    /// identify them, strong correlations, no convergence.
    pub warnings: Vec<String>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// Simulations of all segments (with and without derivatives).
    pub evaluations: usize,
    /// Whether the cost stopped decreasing within the tolerance.
    pub converged: bool,
    /// Cost at the initial guess and at the estimate.
    pub initial_cost: f64,
    /// Cost at the estimate.
    pub cost: f64,
    /// √(Σ w r² / degrees of freedom): 1 when the noise levels given are right.
    pub residual_scale: f64,
    /// Measurement residuals (rows) and degrees of freedom.
    pub samples: usize,
    /// Degrees of freedom of the residual variance.
    pub degrees_of_freedom: usize,
    /// Multiple-shooting segments.
    pub segments: usize,
    /// Residuals by log and signal.
    pub residuals: Vec<SignalResiduals>,
    /// The base scenario with the estimates.
    pub fitted: Scenario,
}

impl FitReport {
    /// The report as text: one line per parameter (guess, estimate ± standard error, whether
    /// identifiable), the residuals' RMS against their noise, the fit's progress and the
    /// warnings. What `ttmr fit` prints and `FitResult.report()` returns.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let width = self.keys.iter().map(|k| k.len()).max().unwrap_or(0);
        let _ = writeln!(
            out,
            "{:<width$}  {:>12}  {:>12}  {:>12}  {:>8}",
            "parameter", "guess", "estimate", "std error", "rel"
        );
        for j in 0..self.keys.len() {
            let se = self.standard_errors[j];
            let relative = if se.is_finite() {
                format!("{:.2} %", 100.0 * se / self.estimates[j].abs().max(1e-300))
            } else {
                "∞".into()
            };
            let _ = writeln!(
                out,
                "{:<width$}  {:>12.6}  {:>12.6}  {:>12.4e}  {:>8}{}",
                self.keys[j],
                self.initial[j],
                self.estimates[j],
                se,
                relative,
                if self.identifiable[j] {
                    ""
                } else {
                    "  not identifiable"
                }
            );
        }
        for r in &self.residuals {
            let _ = writeln!(
                out,
                "residual {} of {}: RMS {:.4e} (noise {:.4e}, {} samples)",
                r.signal,
                r.log,
                r.rms,
                r.noise,
                r.residuals.len()
            );
        }
        let _ = writeln!(
            out,
            "{} after {} iterations ({} segment simulations): cost {:.6e} → {:.6e}, residual \
             scale {:.4} over {} residuals, {} segments",
            if self.converged {
                "converged"
            } else {
                "NOT converged"
            },
            self.iterations,
            self.evaluations,
            self.initial_cost,
            self.cost,
            self.residual_scale,
            self.samples,
            self.segments
        );
        for w in &self.warnings {
            let _ = writeln!(out, "warning: {w}");
        }
        out
    }
}

/// A ready fit: the base scenario, the logs, the parameters and the signals, checked.
#[derive(Debug, Clone)]
pub struct Fit {
    base: Scenario,
    logs: Vec<Log>,
    parameters: Vec<FitParameter>,
    settings: FitSettings,
    prepared: Prepared,
}

/// What a logged signal observes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Observation {
    /// A state component.
    State(usize),
    /// A hitch angle θ_a − θ_b.
    Difference(usize, usize),
    /// A coordinate (0: x, 1: y) of q = n + r_pn e_n + r_qp e_q.
    Robot(usize),
}

/// One signal of the residual.
#[derive(Debug, Clone)]
struct Signal {
    name: String,
    observation: Observation,
    angle: bool,
    noise: f64,
}

/// A multiple-shooting segment: samples `first..=last` of log `log`; `continues` when the next
/// segment starts at `last` (no gap between).
#[derive(Debug, Clone, Copy)]
struct Shot {
    log: usize,
    first: usize,
    last: usize,
    continues: bool,
}

/// Reparametrization keeping a parameter inside its bounds: p(u), u = 0 at the guess (or the
/// logit of it for two bounds).
#[derive(Debug, Clone, Copy)]
enum Transform {
    Free { guess: f64, scale: f64 },
    Lower { lower: f64, span: f64 },
    Upper { upper: f64, span: f64 },
    Both { lower: f64, upper: f64 },
}

impl Transform {
    fn new(guess: f64, lower: Option<f64>, upper: Option<f64>) -> Self {
        match (lower, upper) {
            (None, None) => Transform::Free {
                guess,
                scale: if guess != 0.0 { guess.abs() } else { 1.0 },
            },
            (Some(lower), None) => Transform::Lower {
                lower,
                span: guess - lower,
            },
            (None, Some(upper)) => Transform::Upper {
                upper,
                span: upper - guess,
            },
            (Some(lower), Some(upper)) => Transform::Both { lower, upper },
        }
    }

    /// u at the guess.
    fn start(&self, guess: f64) -> f64 {
        match *self {
            Transform::Both { lower, upper } => {
                let s = (guess - lower) / (upper - lower);
                (s / (1.0 - s)).ln()
            }
            _ => 0.0,
        }
    }

    /// p(u) and dp/du.
    fn value(&self, u: f64) -> (f64, f64) {
        match *self {
            Transform::Free { guess, scale } => (guess + scale * u, scale),
            Transform::Lower { lower, span } => {
                let e = span * u.exp();
                (lower + e, e)
            }
            Transform::Upper { upper, span } => {
                let e = span * u.exp();
                (upper - e, -e)
            }
            Transform::Both { lower, upper } => {
                let s = 1.0 / (1.0 + (-u).exp());
                (lower + (upper - lower) * s, (upper - lower) * s * (1.0 - s))
            }
        }
    }
}

/// Everything the evaluation needs, derived once.
#[derive(Debug, Clone)]
struct Prepared {
    vehicle: Vehicle,
    dynamics: Dynamics,
    swivel: Swivel,
    settings: StepperSettings,
    layout: StateLayout,
    keys: Vec<ParameterKey>,
    /// keys, then `initial.NAME` for every state component.
    seeds: Vec<String>,
    transforms: Vec<Transform>,
    signals: Vec<Signal>,
    /// Per log and signal, the logged values (None: not logged).
    observed: Vec<Vec<Option<Vec<f64>>>>,
    /// Per log, the sample times.
    times: Vec<Vec<f64>>,
    /// Per log, the input held from each sample.
    inputs: Vec<Vec<Input>>,
    shots: Vec<Shot>,
    loss: Loss,
    huber: f64,
    /// Whether each state component is an angle.
    angles: Vec<bool>,
    /// Fit key index of the robot's hitch_offset and the first trailer's hitch_to_axle.
    robot_hitch: Option<usize>,
    trailer_hitch: Option<usize>,
    /// Initial unknowns: u of the parameters, then each segment's initial state.
    start: Vec<f64>,
}

/// Normal equations, cost and continuity constraints at one estimate.
struct Evaluation {
    /// ½ Σ ρ(r) over the measurement residuals.
    cost: f64,
    /// JᵀWJ and JᵀWr of the measurement residuals (with the Jacobian).
    hessian: DMatrix<f64>,
    gradient: DVector<f64>,
    /// Continuity defects c = x_j(t_end) − s_(j+1) (state units) and, with the Jacobian, ∂c/∂z.
    constraints: Vec<f64>,
    constraint_jacobian: DMatrix<f64>,
    /// Σ w r² over measurement rows, and their number.
    weighted_squares: f64,
    rows: usize,
    /// Per log and signal, the residual at each sample (NaN: none), if kept.
    residuals: Vec<Vec<Vec<f64>>>,
}

/// The hint of what excites a parameter, by its field.
fn excitation(field: &str) -> &'static str {
    match field {
        "body_mass" | "mass" => {
            "accelerate and brake hard: a mass shows in the acceleration the logged torques give"
        }
        "body_inertia" | "inertia" => {
            "turns that start and end quickly: a yaw inertia shows in the yaw acceleration"
        }
        "caster.trail" => {
            "reversals of the direction of travel and sharp turns: the casters swivel at a rate \
             set by the trail"
        }
        "caster.rolling_resistance" | "caster.rolling_resistance_coulomb" => {
            "runs at several speeds, and coasting with zero torque"
        }
        f if f.starts_with("caster.") => {
            "quick swivels of the casters: reverse the direction of travel or turn sharply from \
             rest (a straight run does not swivel them)"
        }
        "hitch_offset" | "hitch_to_axle" => {
            "turns at several radii, with the hitch angle logged: the steady hitch angle depends \
             on the hitch geometry"
        }
        _ => "a manoeuvre in which this parameter changes the logged signals",
    }
}

/// Angle difference on the circle, in (−π, π].
fn wrap(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    angle - tau * ((angle + std::f64::consts::PI) / tau).floor()
}

impl Fit {
    /// Reads a fit file (`source` names it in errors); `loader` reads the base scenario, what
    /// it references and the logs by the paths written in the file, relative to the fit file.
    /// Every log is CSV text.
    pub fn from_toml_str(
        text: &str,
        source: &str,
        loader: &dyn Fn(&str) -> std::io::Result<String>,
    ) -> Result<Fit> {
        Fit::from_toml_str_with(text, source, loader, &|_| None)
    }

    /// [`Fit::from_toml_str`] with logs in other formats: `columns(path)` gives the named
    /// columns of a log the front end reads itself (a Parquet file: `Some(Ok((names,
    /// columns)))`, or `Some(Err(why))` if it cannot), `None` for a CSV log read through
    /// `loader`. Either way the log is checked as [`Log::from_columns`] checks one.
    pub fn from_toml_str_with(
        text: &str,
        source: &str,
        loader: &dyn Fn(&str) -> std::io::Result<String>,
        columns: &dyn Fn(&str) -> Option<std::result::Result<LogColumns, String>>,
    ) -> Result<Fit> {
        let spec: FitSpec = toml::from_str(text)
            .map_err(|e| toml_error::<FitSpec>(text, &e).locate(text, source))?;
        let located = |e: Error| e.locate(text, source);
        let base_text = loader(&spec.base).map_err(|e| {
            located(Error::invalid(
                "base",
                format!("{:?}", spec.base),
                format!("cannot be read: {e}"),
            ))
        })?;
        if base_text.len() as u64 > MAX_TOML_BYTES {
            return Err(located(Error::invalid(
                "base",
                format!("{:?}", spec.base),
                format!(
                    "is {}, more than the {} a scenario file may have",
                    bytes(base_text.len() as u64),
                    bytes(MAX_TOML_BYTES)
                ),
            )));
        }
        let mut base =
            Scenario::from_toml_str(&base_text).map_err(|e| e.locate(&base_text, &spec.base))?;
        let folder = std::path::Path::new(&spec.base)
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_default();
        base.resolve(&|file: &str| loader(&folder.join(file).to_string_lossy()))
            .map_err(|e| e.locate(&base_text, &spec.base))?;
        let mut logs = Vec::with_capacity(spec.logs.len());
        for (i, path) in spec.logs.iter().enumerate() {
            match columns(path) {
                Some(Ok((names, data))) => {
                    logs.push(Log::from_columns(path, names, data)?);
                    continue;
                }
                Some(Err(why)) => {
                    return Err(located(Error::invalid(
                        format!("logs[{i}]"),
                        format!("{path:?}"),
                        format!("cannot be read: {why}"),
                    )))
                }
                None => {}
            }
            let log_text = loader(path).map_err(|e| {
                located(Error::invalid(
                    format!("logs[{i}]"),
                    format!("{path:?}"),
                    format!("cannot be read: {e}"),
                ))
            })?;
            if log_text.len() as u64 > MAX_CSV_BYTES {
                return Err(located(Error::invalid(
                    format!("logs[{i}]"),
                    format!("{path:?}"),
                    format!(
                        "is {}, more than the {} a log may have",
                        bytes(log_text.len() as u64),
                        bytes(MAX_CSV_BYTES)
                    ),
                )));
            }
            logs.push(Log::from_csv(&log_text, path)?);
        }
        let defaults = FitSettings::default();
        let s = &spec.fit;
        let settings = FitSettings {
            segment: s.segment.unwrap_or(defaults.segment),
            dt: s.dt.or(defaults.dt),
            loss: s.loss.unwrap_or(defaults.loss),
            huber: s.huber.unwrap_or(defaults.huber),
            max_iterations: s.max_iterations.unwrap_or(defaults.max_iterations),
            tolerance: s.tolerance.unwrap_or(defaults.tolerance),
        };
        let noise: Vec<(String, f64)> = match spec.noise {
            Some(table) => table.into_iter().collect(),
            None => default_noise(&logs).map_err(located)?,
        };
        Fit::new(base, logs, spec.parameters, &noise, settings).map_err(located)
    }

    /// A fit of `parameters` of `base` (its vehicle is the initial guess; its model variant,
    /// integrator step and inner loop are used) to `logs`, with the signals of `noise` (name,
    /// σ) in the residual. Every input is checked here, before any simulation.
    pub fn new(
        base: Scenario,
        logs: Vec<Log>,
        parameters: Vec<FitParameter>,
        noise: &[(String, f64)],
        settings: FitSettings,
    ) -> Result<Fit> {
        check_settings(&settings)?;
        let mut timed = base.clone();
        if let Some(dt) = settings.dt {
            timed = timed.with_values(&[("integrator.dt".into(), toml::Value::Float(dt))])?;
        }
        let stepper = Stepper::from_scenario(&timed)?;
        let model = stepper.model().clone();
        let layout = model.layout().clone();
        let vehicle = model.vehicle().clone();
        if parameters.is_empty() {
            return Err(Error::invalid(
                "parameters",
                "[]",
                "name at least one parameter to fit, e.g. [[parameters]] key = \
                 \"vehicle.trailer.body_mass\"",
            ));
        }
        let mut keys = Vec::new();
        let mut transforms = Vec::new();
        let mut start = Vec::new();
        for (i, parameter) in parameters.iter().enumerate() {
            let field = |name: &str| format!("parameters[{i}].{name}");
            let key = parse_parameter(&vehicle, &parameter.key).map_err(|e| match e {
                Error::InvalidParameter { value, rule, .. } => {
                    Error::invalid(field("key"), value, rule)
                }
                other => other,
            })?;
            if parameters[..i].iter().any(|p| p.key == parameter.key) {
                return Err(Error::invalid(
                    field("key"),
                    &parameter.key,
                    "is named twice: fit each parameter once",
                ));
            }
            let guess = parameter_value(&vehicle, &key)?;
            for (name, bound) in [("lower", parameter.lower), ("upper", parameter.upper)] {
                if let Some(b) = bound {
                    if !b.is_finite() {
                        return Err(Error::invalid(field(name), b, "must be a finite number"));
                    }
                }
            }
            let lower_ok = parameter.lower.is_none_or(|l| l < guess);
            let upper_ok = parameter.upper.is_none_or(|u| u > guess);
            if !(lower_ok && upper_ok) {
                let name = if lower_ok { "upper" } else { "lower" };
                let shown = |b: Option<f64>| b.map_or("none".to_string(), |v| v.to_string());
                return Err(Error::invalid(
                    field(name),
                    shown(if lower_ok {
                        parameter.upper
                    } else {
                        parameter.lower
                    }),
                    format!(
                        "the bounds [{}, {}] exclude the initial guess {guess} (the base \
                         scenario's {}): the guess must lie strictly inside",
                        shown(parameter.lower),
                        shown(parameter.upper),
                        parameter.key
                    ),
                ));
            }
            let transform = Transform::new(guess, parameter.lower, parameter.upper);
            start.push(transform.start(guess));
            transforms.push(transform);
            keys.push(key);
        }
        let signals = signals(&layout, noise)?;
        if logs.is_empty() {
            return Err(Error::invalid(
                "logs",
                "[]",
                "name at least one log (CSV with t and the logged columns)",
            ));
        }
        let allowed = allowed_columns(&layout);
        let mut observed = Vec::new();
        let mut inputs = Vec::new();
        for log in &logs {
            if let Some(unknown) = log.names.iter().find(|n| !allowed.contains(n)) {
                return Err(Error::Scenario {
                    location: Some(log.source.clone()),
                    message: format!(
                        "unknown column {unknown}: a log's columns are t and those of \
                         trajectory.csv for this vehicle ({}), with wheel_speed_1, \
                         wheel_speed_2",
                        allowed.join(", ")
                    ),
                });
            }
            inputs.push(log_inputs(log, &vehicle, model.dynamics())?);
            observed.push(
                signals
                    .iter()
                    .map(|s| log.column(&s.name).map(|c| c.to_vec()))
                    .collect::<Vec<_>>(),
            );
        }
        for (i, signal) in signals.iter().enumerate() {
            if observed.iter().all(|o| o[i].is_none()) {
                return Err(Error::invalid(
                    format!("noise.{}", signal.name),
                    signal.noise,
                    "names a signal no log has: log it or remove it",
                ));
            }
        }
        let shots = shots(&logs, settings.segment);
        let names = layout.names();
        let mut seeds: Vec<String> = parameters.iter().map(|p| p.key.clone()).collect();
        seeds.extend(names.iter().map(|n| format!("initial.{n}")));
        let angles = names
            .iter()
            .map(|n| n.starts_with("theta") || n.starts_with("psi"))
            .collect();
        let robot_hitch = keys
            .iter()
            .position(|k| k.trailer.is_none() && k.field == "hitch_offset");
        let trailer_hitch = keys
            .iter()
            .position(|k| k.trailer == Some(0) && k.field == "hitch_to_axle");
        let mut prepared = Prepared {
            vehicle,
            dynamics: model.dynamics(),
            swivel: Swivel::from(model.swivel_disturbance()),
            settings: stepper.settings(),
            layout,
            keys,
            seeds,
            transforms,
            signals,
            observed,
            times: logs.iter().map(|l| l.times.clone()).collect(),
            inputs,
            shots,
            loss: settings.loss,
            huber: settings.huber,
            angles,
            robot_hitch,
            trailer_hitch,
            start: Vec::new(),
        };
        let states = initial_states(&prepared, &logs, &stepper)?;
        start.extend(states);
        prepared.start = start;
        Ok(Fit {
            base,
            logs,
            parameters,
            settings,
            prepared,
        })
    }

    /// The base scenario: the vehicle as the initial guess, the model variant, the integrator
    /// and the `[output]` keys.
    pub fn base(&self) -> &Scenario {
        &self.base
    }

    /// The logs.
    pub fn logs(&self) -> &[Log] {
        &self.logs
    }

    /// Multiple-shooting segments.
    pub fn segments(&self) -> usize {
        self.prepared.shots.len()
    }

    /// Runs the fit, calling `progress` after each iteration; a `ControlFlow::Break` from it
    /// stops the fit with [`Error::Interrupted`].
    pub fn run(
        &self,
        progress: &mut dyn FnMut(&FitProgress) -> ControlFlow<()>,
    ) -> Result<FitReport> {
        let prepared = &self.prepared;
        let p = prepared.keys.len();
        let mut z = prepared.start.clone();
        let mut evaluations = 1;
        let mut current = prepared.evaluate(&z, true, false)?;
        let initial_cost = current.cost;
        let mut damping = 1e-3;
        let mut growth = 2.0;
        // The merit φ = cost + μ Σ|c|, μ above the largest multiplier (an exact penalty).
        let mut penalty: f64 = 0.0;
        let defect = |e: &Evaluation| e.constraints.iter().map(|c| c.abs()).sum::<f64>();
        // An evaluation away from the current point: None where the model cannot run there
        // (a parameter out of its range, a failed simulation), which refuses the point.
        let attempt = |z: &[f64]| match prepared.evaluate(z, false, false) {
            Ok(e) => Ok(Some(e)),
            Err(e) if e.is_input_error() || matches!(e, Error::Simulation { .. }) => Ok(None),
            Err(e) => Err(e),
        };
        let closed = |e: &Evaluation| {
            e.constraints
                .iter()
                .all(|c| c.abs() <= CONTINUITY_TOLERANCE)
        };
        let mut converged = false;
        // Stopped because no step lowered the merit (rather than at max_iterations).
        let mut stuck = false;
        let mut last_decrease = f64::INFINITY;
        // The cost the given noise alone would leave (½ per residual): the scale of a negligible
        // decrease when the log fits better than its noise, as a noise-free log does.
        let noise_cost = 0.5 * current.rows as f64;
        let order = prepared.band_order();
        let mut iterations = 0;
        while iterations < self.settings.max_iterations {
            iterations += 1;
            let kkt = Kkt::new(&current, damping, p, &order);
            let Some((step, multipliers)) =
                kkt.solve(Some(&current.gradient), &current.constraints)
            else {
                damping *= growth;
                growth *= 2.0;
                continue;
            };
            let largest = multipliers.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
            penalty = penalty.max(2.0 * largest);
            let h = &current.hessian;
            let model_decrease = -(current.gradient.dot(&step) + 0.5 * step.dot(&(h * &step)));
            let merit = current.cost + penalty * defect(&current);
            let linearized = &current.constraint_jacobian * &step;
            let remaining: f64 = (0..linearized.len())
                .map(|r| (current.constraints[r] + linearized[r]).abs())
                .sum();
            let predicted = model_decrease + penalty * (defect(&current) - remaining);
            let mut trial: Vec<f64> = z.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            evaluations += 1;
            let tried = attempt(&trial)?;
            let mut trial_merit = tried
                .as_ref()
                .map_or(f64::INFINITY, |e| e.cost + penalty * defect(e));
            let mut trial_cost = tried.as_ref().map_or(f64::INFINITY, |e| e.cost);
            let mut trial_defect = tried.as_ref().map_or(f64::INFINITY, defect);
            // Second-order correction (Nocedal & Wright, Numerical Optimization, §15.4): the
            // linearized gaps are closed but the curvature of the segment ends leaves new ones,
            // which the exact penalty charges in full, so good steps lose half their predicted
            // decrease and the damping grows (the Maratos effect: linear convergence). The
            // smallest correction that closes the gaps the step left restores the decrease.
            if let Some(e) = &tried {
                if merit - trial_merit < 0.75 * predicted && defect(e) > 0.0 {
                    if let Some((correction, _)) = kkt.solve(None, &e.constraints) {
                        let corrected: Vec<f64> = trial
                            .iter()
                            .zip(correction.iter())
                            .map(|(a, b)| a + b)
                            .collect();
                        evaluations += 1;
                        if let Some(c) = attempt(&corrected)? {
                            if c.cost + penalty * defect(&c) < trial_merit {
                                trial_merit = c.cost + penalty * defect(&c);
                                trial_cost = c.cost;
                                trial_defect = defect(&c);
                                trial = corrected;
                            }
                        }
                    }
                }
            }
            if trial_merit < merit {
                let decrease = merit - trial_merit;
                // How well the model predicted: the merit's ratio, or the cost's alone when
                // that is better (the penalty part of the merit counts gaps of second order
                // that the correction closes, and says nothing of the Gauss–Newton model).
                let merit_ratio = if predicted > 0.0 {
                    decrease / predicted
                } else {
                    1.0
                };
                let cost_ratio = if model_decrease > 0.0 {
                    (current.cost - trial_cost) / model_decrease
                } else {
                    f64::NEG_INFINITY
                };
                let ratio = if trial_defect <= defect(&current) {
                    merit_ratio.max(cost_ratio)
                } else {
                    merit_ratio
                };
                z = trial;
                evaluations += 1;
                let previous_cost = current.cost;
                current = prepared.evaluate(&z, true, false)?;
                damping *= (1.0 - (2.0 * ratio - 1.0).powi(3)).max(1.0 / 3.0);
                growth = 2.0;
                let met = closed(&current);
                // Once the gaps are negligible, the step's change of the cost itself (not of
                // the merit, whose penalty part only measures gaps already closed) decides.
                last_decrease = (previous_cost - current.cost).abs();
                let scale = current.cost.max(noise_cost);
                if met && last_decrease <= self.settings.tolerance * scale {
                    converged = true;
                }
            } else {
                damping *= growth;
                growth *= 2.0;
                // No step lowers the merit any more: a minimum to rounding if the last steps
                // were already negligible, else the fit is stuck (reported as not converged).
                if damping > 1e12 {
                    stuck = true;
                    converged = closed(&current)
                        && last_decrease
                            <= 1e3 * self.settings.tolerance * current.cost.max(noise_cost);
                    break;
                }
            }
            let report = FitProgress {
                iteration: iterations,
                cost: current.cost,
                damping,
                defect: current
                    .constraints
                    .iter()
                    .fold(0.0, |m: f64, c| m.max(c.abs())),
            };
            if progress(&report).is_break() {
                return Err(Error::Interrupted { t: 0.0 });
            }
            if converged {
                break;
            }
        }
        // The normal equations at z are the last accepted point's; only the residuals are
        // still wanted (a replay without the sensitivities).
        let mut last = current;
        last.residuals = prepared.evaluate(&z, false, true)?.residuals;
        evaluations += 1;
        let estimates: Vec<f64> = (0..p)
            .map(|j| prepared.transforms[j].value(z[j]).0)
            .collect();
        let mut report = self.report(&z, &last, estimates)?;
        report.iterations = iterations;
        report.evaluations = evaluations;
        report.converged = converged;
        report.initial_cost = initial_cost;
        if !converged && stuck {
            report.warnings.push(format!(
                "the fit did not converge: after {iterations} iterations no step lowers the cost \
                 and the continuity gaps together any more (cost {:.6e}, from {initial_cost:.6e}); \
                 the model cannot follow the logs with only these parameters free: fit every \
                 parameter that may be wrong, or start from a better guess",
                last.cost
            ));
        } else if !converged {
            report.warnings.push(format!(
                "the fit did not converge in {iterations} iterations (fit.max_iterations): the \
                 cost was still falling; raise max_iterations or start from a better guess"
            ));
        }
        Ok(report)
    }

    /// Estimates, covariance, identifiability and residuals at the unknowns `z`.
    fn report(&self, z: &[f64], at: &Evaluation, estimates: Vec<f64>) -> Result<FitReport> {
        let prepared = &self.prepared;
        let p = prepared.keys.len();
        let n = prepared.layout.len();
        let links = prepared.links();
        let free = p + n * (prepared.shots.len() - links);
        let degrees_of_freedom = at.rows.saturating_sub(free);
        if degrees_of_freedom == 0 {
            return Err(Error::scenario(format!(
                "the logs give {} residuals for {free} unknowns: log more samples or signals",
                at.rows
            )));
        }
        let variance = at.weighted_squares / degrees_of_freedom as f64;
        let slopes: Vec<f64> = (0..p)
            .map(|j| prepared.transforms[j].value(z[j]).1)
            .collect();
        let (covariance, singular) = covariance(at, p, &prepared.band_order(), variance, &slopes);
        let mut standard_errors = Vec::with_capacity(p);
        let mut identifiable = Vec::with_capacity(p);
        let mut warnings = Vec::new();
        for j in 0..p {
            let se = if singular[j] {
                f64::INFINITY
            } else {
                covariance[(j, j)].max(0.0).sqrt()
            };
            let size = estimates[j].abs().max(1e-300);
            let ok = se.is_finite() && se <= IDENTIFIABLE_RELATIVE_ERROR * size;
            if !ok {
                let how = if se.is_finite() {
                    format!(
                        "standard error {se:.3e}, {:.0} % of the estimate",
                        100.0 * se / size
                    )
                } else {
                    "the logs carry no information on it".to_string()
                };
                warnings.push(format!(
                    "{} is not identifiable from these logs ({how}); to identify it, log {}",
                    prepared.keys[j].key,
                    excitation(&prepared.keys[j].field)
                ));
            }
            standard_errors.push(se);
            identifiable.push(ok);
        }
        let correlation = DMatrix::from_fn(p, p, |a, b| {
            if a == b {
                1.0
            } else if standard_errors[a].is_finite() && standard_errors[b].is_finite() {
                covariance[(a, b)] / (standard_errors[a] * standard_errors[b])
            } else {
                f64::NAN
            }
        });
        for a in 0..p {
            for b in a + 1..p {
                let r = correlation[(a, b)];
                if r.abs() > 0.95 {
                    warnings.push(format!(
                        "{} and {} are strongly correlated (ρ = {r:.3}): the logs determine a \
                         combination of them better than each one",
                        prepared.keys[a].key, prepared.keys[b].key
                    ));
                }
            }
        }
        let mut residuals = Vec::new();
        for (l, log) in self.logs.iter().enumerate() {
            for (s, signal) in prepared.signals.iter().enumerate() {
                if prepared.observed[l][s].is_none() {
                    continue;
                }
                let all = &at.residuals[l][s];
                let (times, values): (Vec<f64>, Vec<f64>) = log
                    .times
                    .iter()
                    .zip(all)
                    .filter(|(_, r)| r.is_finite())
                    .map(|(t, r)| (*t, *r))
                    .unzip();
                let rms =
                    (values.iter().map(|r| r * r).sum::<f64>() / values.len().max(1) as f64).sqrt();
                residuals.push(SignalResiduals {
                    log: log.source.clone(),
                    signal: signal.name.clone(),
                    times,
                    residuals: values,
                    rms,
                    noise: signal.noise,
                });
            }
        }
        let values: Vec<(String, toml::Value)> = self
            .parameters
            .iter()
            .zip(&estimates)
            .map(|(parameter, &v)| (parameter.key.clone(), toml::Value::Float(v)))
            .collect();
        let fitted = self.base.with_values(&values)?;
        let initial = prepared
            .keys
            .iter()
            .map(|k| parameter_value(&prepared.vehicle, k))
            .collect::<Result<Vec<_>>>()?;
        Ok(FitReport {
            keys: prepared.keys.iter().map(|k| k.key.clone()).collect(),
            initial,
            estimates,
            standard_errors,
            correlation,
            identifiable,
            warnings,
            iterations: 0,
            evaluations: 0,
            converged: false,
            initial_cost: 0.0,
            cost: at.cost,
            residual_scale: variance.sqrt(),
            samples: at.rows,
            degrees_of_freedom,
            segments: prepared.shots.len(),
            residuals,
            fitted,
        })
    }
}

/// The parameters' covariance σ² [K⁻¹]_pp of the constrained least-squares problem (K the KKT
/// matrix of the Gauss–Newton step without damping, so the segment states are marginalized out
/// and the continuity constraints hold), in the parameters' own units (`slopes` = dp/du), and
/// which parameters the logs leave undetermined (a direction of K that is numerically
/// singular, or no information at all).
fn covariance(
    at: &Evaluation,
    p: usize,
    order: &[usize],
    variance: f64,
    slopes: &[f64],
) -> (DMatrix<f64>, Vec<bool>) {
    let h = &at.hessian;
    let q = h.nrows();
    let m = at.constraints.len();
    let largest = (0..q).map(|i| h[(i, i)]).fold(0.0, f64::max).max(1e-300);
    let mut singular: Vec<bool> = (0..p)
        .map(|j| h[(j, j)] <= 1e-24 * largest || h[(j, j)].is_nan())
        .collect();
    // A tiny ridge keeps K invertible when a direction carries no information; such a
    // direction then shows as a huge variance, flagged below.
    let ridge = 1e-12;
    let kkt = Kkt::new(at, ridge, p, order);
    let mut inverse = DMatrix::from_element(p, p, f64::NAN);
    let mut unit = vec![0.0; q + m];
    for j in 0..p {
        unit[j] = 1.0;
        if let Some(column) = kkt.solve_scaled(&unit) {
            for a in 0..p {
                inverse[(a, j)] = column[a];
            }
        }
        unit[j] = 0.0;
    }
    let scale: Vec<f64> = (0..p).map(|j| kkt.scale(j)).collect();
    let mut covariance = DMatrix::from_fn(p, p, |a, b| {
        variance * inverse[(a, b)] * scale[a] * scale[b] * slopes[a] * slopes[b]
    });
    for j in 0..p {
        // The ridge's own variance: a parameter whose variance comes near it is undetermined.
        let ceiling = 1e-3 / ridge * variance * (scale[j] * slopes[j]).powi(2);
        if !(covariance[(j, j)].is_finite() && covariance[(j, j)] < ceiling) {
            singular[j] = true;
        }
    }
    for (j, flag) in singular.iter().enumerate() {
        if *flag {
            for k in 0..p {
                covariance[(j, k)] = f64::NAN;
                covariance[(k, j)] = f64::NAN;
            }
        }
    }
    (covariance, singular)
}

fn check_settings(settings: &FitSettings) -> Result<()> {
    let positive = |field: &str, value: f64, unit: &str| {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(Error::invalid(
                format!("fit.{field}"),
                value,
                format!("must be > 0{unit}"),
            ))
        }
    };
    positive("segment", settings.segment, " s")?;
    if let Some(dt) = settings.dt {
        positive("dt", dt, " s")?;
    }
    positive("huber", settings.huber, " (noise units)")?;
    positive("tolerance", settings.tolerance, "")?;
    if settings.max_iterations == 0 {
        return Err(Error::invalid("fit.max_iterations", 0, "must be ≥ 1"));
    }
    Ok(())
}

/// The columns a log may have for a vehicle of `layout` (besides t).
fn allowed_columns(layout: &StateLayout) -> Vec<String> {
    let mut allowed: Vec<String> = columns(layout).into_iter().skip(1).collect();
    allowed.extend(WHEEL_SPEED_COLUMNS.map(String::from));
    allowed
}

/// The residual's signals, from the `noise` table.
fn signals(layout: &StateLayout, noise: &[(String, f64)]) -> Result<Vec<Signal>> {
    if noise.is_empty() {
        return Err(Error::invalid(
            "noise",
            "{}",
            "name at least one logged signal and its noise σ, e.g. [noise] x_q = 0.01",
        ));
    }
    let names = layout.names();
    let mut options: Vec<String> = vec!["x_q".into(), "y_q".into(), "theta_q".into()];
    for i in 0..layout.trailers {
        let suffix = if i == 0 {
            String::new()
        } else {
            format!("{}", i + 1)
        };
        options.push(format!("hitch_angle{suffix}"));
    }
    options.extend(names.iter().filter(|n| *n != "theta_q").cloned());
    let mut out = Vec::new();
    for (name, sigma) in noise {
        let sigma = *sigma;
        let field = format!("noise.{name}");
        let observation = if let Some(i) = names.iter().position(|n| n == name) {
            Observation::State(i)
        } else if name == "x_q" || name == "y_q" {
            Observation::Robot(usize::from(name == "y_q"))
        } else if let Some(rest) = name.strip_prefix("hitch_angle") {
            let i = if rest.is_empty() {
                Some(0)
            } else {
                rest.parse::<usize>()
                    .ok()
                    .filter(|&k| k >= 2)
                    .map(|k| k - 1)
            };
            match i {
                Some(i) if i < layout.trailers => {
                    let before = if i == 0 {
                        THETA_Q
                    } else {
                        layout.theta_trailer(i - 1)
                    };
                    Observation::Difference(layout.theta_trailer(i), before)
                }
                _ => {
                    return Err(Error::invalid(
                        field,
                        sigma,
                        format!(
                            "names no signal of this vehicle; they are {}",
                            options.join(", ")
                        ),
                    ))
                }
            }
        } else {
            return Err(Error::invalid(
                field,
                sigma,
                format!(
                    "names no signal the fit can compare (positions of later trailers follow \
                     from the headings: log those); they are {}",
                    options.join(", ")
                ),
            ));
        };
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(Error::invalid(
                field,
                sigma,
                "must be > 0: the noise standard deviation of the signal, in its unit",
            ));
        }
        let angle =
            name.starts_with("theta") || name.starts_with("psi") || name.starts_with("hitch");
        out.push(Signal {
            name: name.clone(),
            observation,
            angle,
            noise: sigma,
        });
    }
    Ok(out)
}

/// The input held from each sample of `log`: its torques, or its wheel speeds as a commanded
/// (v_q, ω_q) through the inner loop.
fn log_inputs(log: &Log, vehicle: &Vehicle, dynamics: Dynamics) -> Result<Vec<Input>> {
    let pair = |names: [&str; 2]| match (log.column(names[0]), log.column(names[1])) {
        (Some(a), Some(b)) => Some((a, b)),
        _ => None,
    };
    let (torque, (left, right)) = match (pair(TORQUE_COLUMNS), pair(WHEEL_SPEED_COLUMNS)) {
        (Some(t), _) if dynamics != Dynamics::Kinematic => (true, t),
        (_, Some(w)) => (false, w),
        _ => {
            return Err(Error::Scenario {
                location: Some(log.source.clone()),
                message: format!(
                    "the log has no inputs: it needs tau_1, tau_2 (wheel torques, N·m){}",
                    if dynamics == Dynamics::Kinematic {
                        " — not for kinematic dynamics — or wheel_speed_1, wheel_speed_2 (rad/s)"
                    } else {
                        " or wheel_speed_1, wheel_speed_2 (rad/s)"
                    }
                ),
            })
        }
    };
    let robot = &vehicle.robot;
    let mut inputs = Vec::with_capacity(log.times.len());
    for k in 0..log.times.len() {
        let (a, b) = (left[k], right[k]);
        // The last sample's input holds nowhere: it may be missing.
        if !(a.is_finite() && b.is_finite()) && k + 1 < log.times.len() {
            return Err(Error::Scenario {
                location: Some(log.sample_name(k)),
                message: format!(
                    "the input ({a}, {b}) is not a pair of finite numbers: every sample but \
                     the last needs its input"
                ),
            });
        }
        let (a, b) = (
            if a.is_finite() { a } else { 0.0 },
            if b.is_finite() { b } else { 0.0 },
        );
        inputs.push(if torque {
            Input::Torque([a, b])
        } else {
            let r = robot.wheel_radius;
            Input::Velocity([r * (a + b) / 2.0, r * (b - a) / robot.wheel_separation])
        });
    }
    Ok(inputs)
}

/// Half the window over which a speed is estimated from logged positions, s.
const SLOPE_WINDOW: f64 = 0.25;

/// The rate of change of column `name` of `log` at sample `k`: the least-squares slope over
/// the samples within [`SLOPE_WINDOW`] (noise-robust, unlike a difference of neighbours).
/// Angles are unwrapped about the value at k.
fn slope(log: &Log, name: &str, k: usize) -> Option<f64> {
    let c = log.column(name)?;
    let angle = name.starts_with("theta");
    let t = &log.times;
    let points: Vec<(f64, f64)> = (0..t.len())
        .filter(|&i| (t[i] - t[k]).abs() <= SLOPE_WINDOW && c[i].is_finite())
        .map(|i| {
            let d = c[i] - c[k];
            (t[i] - t[k], if angle { wrap(d) } else { d })
        })
        .collect();
    if points.len() < 2 || !c[k].is_finite() {
        return None;
    }
    let m = points.len() as f64;
    let (mt, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, y)| (a + t / m, b + y / m));
    let (sty, stt) = points.iter().fold((0.0, 0.0), |(a, b), (t, y)| {
        (a + (t - mt) * (y - my), b + (t - mt) * (t - mt))
    });
    (stt > 0.0).then(|| sty / stt)
}

/// Cuts each log into segments of `length` seconds, and at gaps.
fn shots(logs: &[Log], length: f64) -> Vec<Shot> {
    let mut out = Vec::new();
    for (l, log) in logs.iter().enumerate() {
        let t = &log.times;
        let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let median = steps[steps.len() / 2];
        let mut first = 0;
        for k in 1..t.len() {
            let gap = t[k] - t[k - 1] > GAP_FACTOR * median;
            if gap {
                out.push(Shot {
                    log: l,
                    first,
                    last: k - 1,
                    continues: false,
                });
                first = k;
            } else if t[k] - t[first] >= length * (1.0 - 1e-9) && k + 1 < t.len() {
                out.push(Shot {
                    log: l,
                    first,
                    last: k,
                    continues: true,
                });
                first = k;
            }
        }
        out.push(Shot {
            log: l,
            first,
            last: t.len() - 1,
            continues: false,
        });
    }
    out
}

/// Each segment's initial state guessed from its log: the robot's pose, the hitch angles and
/// the speeds where logged (the speeds else from the pose's differences), the casters aligned
/// with their motion; what is not logged from the base scenario's initial state (first
/// segment) or the previous segment's end.
fn initial_states(prepared: &Prepared, logs: &[Log], stepper: &Stepper) -> Result<Vec<f64>> {
    let layout = &prepared.layout;
    let names = layout.names();
    let n = layout.len();
    let mut out: Vec<f64> = Vec::with_capacity(n * prepared.shots.len());
    let mut trajectory = Trajectory::new();
    for (j, shot) in prepared.shots.iter().enumerate() {
        let log = &logs[shot.log];
        let k = shot.first;
        let at = |name: &str| log.column(name).map(|c| c[k]).filter(|v| v.is_finite());
        let mut state: Vec<f64> = if j > 0 && prepared.shots[j - 1].continues {
            // The previous segment's end under the initial guess.
            let previous = prepared.shots[j - 1];
            let start = &out[(j - 1) * n..j * n];
            let times = &log.times[previous.first..=previous.last];
            let inputs = &prepared.inputs[shot.log][previous.first..previous.last];
            match stepper.replay(start, times, inputs, &mut trajectory) {
                Ok(()) => trajectory.last_state().map(|s| s.to_vec()),
                Err(_) => None,
            }
            .unwrap_or_else(|| start.to_vec())
        } else {
            stepper.state().to_vec()
        };
        if let (Some(x), Some(y), Some(theta)) = (at("x_q"), at("y_q"), at("theta_q")) {
            let hitches: Vec<f64> = (0..layout.trailers)
                .map(|i| {
                    let name = crate::simulation::trailer_column("hitch_angle", i);
                    at(&name).unwrap_or_else(|| {
                        let before = if i == 0 {
                            THETA_Q
                        } else {
                            layout.theta_trailer(i - 1)
                        };
                        state[layout.theta_trailer(i)] - state[before]
                    })
                })
                .collect();
            let speed = |name: &str, estimate: &dyn Fn() -> f64| at(name).unwrap_or_else(estimate);
            let difference = |name: &str| slope(log, name, k);
            let v = speed("v_q", &|| match (difference("x_q"), difference("y_q")) {
                (Some(dx), Some(dy)) => dx * theta.cos() + dy * theta.sin(),
                _ => state[layout.first_speed],
            });
            let omega = speed("omega_q", &|| {
                difference("theta_q").unwrap_or(state[layout.first_speed + 1])
            });
            state = stepper.state_from_pose([x, y, theta], &hitches, [v, omega])?;
        }
        for (i, name) in names.iter().enumerate() {
            if let Some(v) = at(name) {
                state[i] = v;
            }
        }
        out.extend(state);
    }
    Ok(out)
}

impl Prepared {
    /// The cost, and when `jacobian` the normal equations, at the unknowns `z`; `keep` keeps
    /// the residuals.
    fn evaluate(&self, z: &[f64], jacobian: bool, keep: bool) -> Result<Evaluation> {
        let p = self.keys.len();
        let n = self.layout.len();
        let q = z.len();
        let mut values = Vec::with_capacity(p);
        let mut slopes = Vec::with_capacity(p);
        for (j, t) in self.transforms.iter().enumerate() {
            let (v, s) = t.value(z[j]);
            values.push(v);
            slopes.push(s);
        }
        let vehicle = with_parameter_values(&self.vehicle, &self.keys, &values)?;
        let r_pn = vehicle.trailers[0].hitch_to_axle;
        let r_qp = vehicle.robot.hitch_offset;
        let model = Model::new(vehicle, self.dynamics, self.swivel)?;
        let stepper = Stepper::from_model(Arc::new(model), self.settings)?;
        let size = if jacobian { q } else { 0 };
        let links = if jacobian { n * self.links() } else { 0 };
        let mut out = Evaluation {
            cost: 0.0,
            hessian: DMatrix::zeros(size, size),
            gradient: DVector::zeros(size),
            constraints: Vec::with_capacity(n * self.links()),
            constraint_jacobian: DMatrix::zeros(links, size),
            weighted_squares: 0.0,
            rows: 0,
            residuals: if keep {
                self.observed
                    .iter()
                    .zip(&self.inputs)
                    .map(|(o, inputs)| vec![vec![f64::NAN; inputs.len()]; o.len()])
                    .collect()
            } else {
                Vec::new()
            },
        };
        let seed_count = self.seeds.len();
        // Segments replay a batch at a time, one per worker thread, and are accumulated in
        // order: the result does not depend on the thread count, and only a batch's
        // sensitivities are held at once.
        let batch = replay_batch();
        let mut index = Vec::with_capacity(p + 2 * n);
        let mut row = Vec::with_capacity(p + 2 * n);
        let mut weighted = Vec::with_capacity(p + 2 * n);
        for first in (0..self.shots.len()).step_by(batch) {
            let range = first..(first + batch).min(self.shots.len());
            let replays = self.replay_shots(&stepper, z, jacobian, range.clone())?;
            for (j, (states, derivatives)) in range.zip(replays) {
                let shot = &self.shots[j];
                let offset = p + j * n;
                let samples = shot.last - shot.first + 1;
                let end = if shot.continues { samples - 1 } else { samples };
                index.clear();
                index.extend(0..p);
                index.extend(offset..offset + n);
                for local in 0..end {
                    let k = shot.first + local;
                    let x = &states[local * n..(local + 1) * n];
                    for (s, signal) in self.signals.iter().enumerate() {
                        let Some(logged) = &self.observed[shot.log][s] else {
                            continue;
                        };
                        let y = logged[k];
                        if !y.is_finite() {
                            continue;
                        }
                        let (h, dx, dp) = self.observe(signal.observation, x, r_pn, r_qp);
                        let raw = if signal.angle { wrap(h - y) } else { h - y };
                        let r = raw / signal.noise;
                        if keep {
                            out.residuals[shot.log][s][k] = raw;
                        }
                        let weight = match self.loss() {
                            (Loss::Huber, c) if r.abs() > c => c / r.abs(),
                            _ => 1.0,
                        };
                        out.cost += match self.loss() {
                            (Loss::Huber, c) if r.abs() > c => c * r.abs() - 0.5 * c * c,
                            _ => 0.5 * r * r,
                        };
                        out.weighted_squares += weight * r * r;
                        out.rows += 1;
                        if !jacobian {
                            continue;
                        }
                        row.clear();
                        let d = |i: usize, seed: usize| {
                            derivatives[(local * n + i) * seed_count + seed]
                        };
                        for (jp, slope) in slopes.iter().enumerate() {
                            let mut value: f64 = dx
                                .iter()
                                .filter(|e| e.0 != usize::MAX)
                                .map(|&(i, c)| c * d(i, jp))
                                .sum();
                            value += dp
                                .iter()
                                .filter(|(k, _)| *k == jp)
                                .map(|(_, c)| c)
                                .sum::<f64>();
                            row.push(value * slope / signal.noise);
                        }
                        for m in 0..n {
                            let value: f64 = dx
                                .iter()
                                .filter(|e| e.0 != usize::MAX)
                                .map(|&(i, c)| c * d(i, p + m))
                                .sum();
                            row.push(value / signal.noise);
                        }
                        accumulate(&mut out, &index, &row, r, weight, &mut weighted);
                    }
                }
                if shot.continues {
                    let next = offset + n;
                    let x = &states[(samples - 1) * n..samples * n];
                    for i in 0..n {
                        let gap = x[i] - z[next + i];
                        let row = out.constraints.len();
                        out.constraints
                            .push(if self.angles[i] { wrap(gap) } else { gap });
                        if !jacobian {
                            continue;
                        }
                        let d =
                            |seed: usize| derivatives[((samples - 1) * n + i) * seed_count + seed];
                        let c = &mut out.constraint_jacobian;
                        for jp in 0..p {
                            c[(row, jp)] = d(jp) * slopes[jp];
                        }
                        for m in 0..n {
                            c[(row, offset + m)] = d(p + m);
                        }
                        c[(row, next + i)] = -1.0;
                    }
                }
            }
        }
        Ok(out)
    }

    /// The KKT indices of the segment states and the continuity multipliers in band order:
    /// each segment's start state, then its constraint's multipliers if it continues (the
    /// parameters, the first unknowns, border the band and are not in it).
    fn band_order(&self) -> Vec<usize> {
        let (p, n) = (self.keys.len(), self.layout.len());
        let q = p + n * self.shots.len();
        let mut order = Vec::with_capacity(n * (self.shots.len() + self.links()));
        let mut link = 0;
        for (j, shot) in self.shots.iter().enumerate() {
            order.extend(p + j * n..p + (j + 1) * n);
            if shot.continues {
                order.extend(q + link * n..q + (link + 1) * n);
                link += 1;
            }
        }
        order
    }

    /// The replays of the segments `range` from their start states in `z`: the states
    /// (samples × n) and, with the Jacobian, ∂x/∂(p, x_0) (samples × n × seeds). The segments
    /// are independent, so with the `parallel` feature they run on rayon's pool; the results
    /// are the same, in segment order, whatever the thread count.
    fn replay_shots(
        &self,
        stepper: &Stepper,
        z: &[f64],
        jacobian: bool,
        range: std::ops::Range<usize>,
    ) -> Result<Vec<(Vec<f64>, Vec<f64>)>> {
        let (p, n) = (self.keys.len(), self.layout.len());
        let seeds: Vec<&str> = self.seeds.iter().map(String::as_str).collect();
        let replay = |j: usize| -> Result<(Vec<f64>, Vec<f64>)> {
            let shot = &self.shots[j];
            let offset = p + j * n;
            let start = &z[offset..offset + n];
            let times = &self.times[shot.log][shot.first..=shot.last];
            let inputs = &self.inputs[shot.log][shot.first..shot.last];
            if shot.last == shot.first {
                let mut d = vec![0.0; n * seeds.len()];
                for i in 0..n {
                    d[i * seeds.len() + p + i] = 1.0;
                }
                Ok((start.to_vec(), d))
            } else if jacobian {
                let s = stepper.replay_sensitivities(start, times, inputs, &seeds)?;
                Ok((s.states, s.values))
            } else {
                let mut trajectory = Trajectory::new();
                stepper.replay(start, times, inputs, &mut trajectory)?;
                Ok((trajectory.states().flatten().copied().collect(), Vec::new()))
            }
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            range.into_par_iter().map(replay).collect()
        }
        #[cfg(not(feature = "parallel"))]
        {
            range.map(replay).collect()
        }
    }

    /// Segments followed by a segment that continues them (a continuity constraint each).
    fn links(&self) -> usize {
        self.shots.iter().filter(|s| s.continues).count()
    }

    fn loss(&self) -> (Loss, f64) {
        (self.loss, self.huber)
    }

    /// h(x), its non-zero ∂h/∂x_i and ∂h/∂p_j (fit key index), padded with [`NONE`]: no
    /// allocation per residual.
    fn observe(
        &self,
        observation: Observation,
        x: &[f64],
        r_pn: f64,
        r_qp: f64,
    ) -> (f64, [Entry; 3], [Entry; 2]) {
        match observation {
            Observation::State(i) => (x[i], [(i, 1.0), NONE, NONE], [NONE; 2]),
            Observation::Difference(a, b) => (x[a] - x[b], [(a, 1.0), (b, -1.0), NONE], [NONE; 2]),
            Observation::Robot(axis) => {
                let theta_n = self.layout.theta_trailer(0);
                let (sn, cn) = x[theta_n].sin_cos();
                let (sq, cq) = x[THETA_Q].sin_cos();
                let (h, dn, dq, en, eq, origin) = if axis == 0 {
                    (
                        x[X_N] + r_pn * cn + r_qp * cq,
                        -r_pn * sn,
                        -r_qp * sq,
                        cn,
                        cq,
                        X_N,
                    )
                } else {
                    (
                        x[Y_N] + r_pn * sn + r_qp * sq,
                        r_pn * cn,
                        r_qp * cq,
                        sn,
                        sq,
                        Y_N,
                    )
                };
                let dp = [
                    self.trailer_hitch.map_or(NONE, |k| (k, en)),
                    self.robot_hitch.map_or(NONE, |k| (k, eq)),
                ];
                (h, [(origin, 1.0), (theta_n, dn), (THETA_Q, dq)], dp)
            }
        }
    }
}

/// An unused entry (index, value) of a derivative row: it adds nothing and names no index.
const NONE: Entry = (usize::MAX, 0.0);

/// One entry (index, value) of a derivative row.
type Entry = (usize, f64);

/// Segments replayed at once: one per thread of rayon's pool (`RAYON_NUM_THREADS`), one
/// without the `parallel` feature.
fn replay_batch() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads().max(1)
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

/// Adds one weighted row of the Jacobian (non-zero at `index`) with residual `r` to the
/// normal equations. `weighted` is scratch for weight × row. The column-major Hessian is walked
/// down its columns: entry (a, b) still gains (weight · row_a) · row_b, as before.
fn accumulate(
    out: &mut Evaluation,
    index: &[usize],
    row: &[f64],
    r: f64,
    weight: f64,
    weighted: &mut Vec<f64>,
) {
    weighted.clear();
    weighted.extend(row.iter().map(|v| weight * v));
    for (&ia, &wa) in index.iter().zip(weighted.iter()) {
        if wa != 0.0 {
            out.gradient[ia] += wa * r;
        }
    }
    for (&ib, &rb) in index.iter().zip(row) {
        let mut column = out.hessian.column_mut(ib);
        for (&ia, &wa) in index.iter().zip(weighted.iter()) {
            if wa != 0.0 {
                column[ia] += wa * rb;
            }
        }
    }
}

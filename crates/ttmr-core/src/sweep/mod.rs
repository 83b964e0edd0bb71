//! Parameter sweeps and Monte-Carlo studies (docs/sweep.md): a base scenario, grid axes
//! (`linspace`, `values`) combined as a product, random axes (`uniform`, `normal`, `lognormal`)
//! drawn `samples` times per grid point. Run i always gets the same parameters and the same random
//! stream, whatever the thread count or machine: every draw is a counter-based hash of
//! (seed, i, axis, draw).

#[cfg(feature = "parallel")]
mod parallel;

#[cfg(feature = "parallel")]
pub use parallel::{run_batch, run_batch_here, run_batch_until, thread_pool, MAX_THREADS};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::input::{bytes, MAX_TOML_BYTES};
use crate::messages::{toml_error, value_message};
use crate::random::{box_muller, mix, unit_interval, GOLDEN_GAMMA};
pub use crate::scenario::set_dotted;
use crate::scenario::Scenario;
use crate::simulation::{EventKind, Record, Simulation, Summary};

/// One `[[vary]]` entry as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VarySpec {
    /// Dotted scenario key, e.g. `vehicle.trailer.caster.trail`.
    pub key: String,
    /// Random: uniform on [low, high].
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::scenario::exact::option_pair"
    )]
    pub uniform: Option<[f64; 2]>,
    /// Random: normal [mean, standard deviation].
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::scenario::exact::option_pair"
    )]
    pub normal: Option<[f64; 2]>,
    /// Random: lognormal [μ, σ] of the logarithm.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::scenario::exact::option_pair"
    )]
    pub lognormal: Option<[f64; 2]>,
    /// Grid axis: explicit values (numbers, strings or booleans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<toml::Value>>,
    /// Grid axis: [first, last, count] evenly spaced.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::scenario::exact::option_linspace"
    )]
    pub linspace: Option<(f64, f64, usize)>,
}

/// A sweep file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Path of the base scenario, relative to the sweep file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<String>,
    /// Inline base scenario (instead of `base`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<toml::Table>,
    /// Random draws per grid point (default 1).
    #[serde(default = "one")]
    pub samples: usize,
    /// Seed of every random draw.
    #[serde(default)]
    pub seed: u64,
    /// The varied keys.
    #[serde(default)]
    pub vary: Vec<VarySpec>,
    /// Most runs the sweep may have (default [`DEFAULT_MAX_RUNS`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_runs: Option<usize>,
}

/// Most runs a sweep may have unless its file says `max_runs = N`: 10 million. A front end keeps
/// every row (the CLI about 300 bytes of text each, to sort the table at the end), so a sweep
/// of 10⁷ runs needs about 3 GB, and at 170 runs/s per core it runs for a day on two cores.
pub const DEFAULT_MAX_RUNS: usize = 10_000_000;

fn one() -> usize {
    1
}

/// How one axis produces its values.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// Uniform on [low, high].
    Uniform(f64, f64),
    /// Normal (mean, sd).
    Normal(f64, f64),
    /// exp(Normal(μ, σ)).
    LogNormal(f64, f64),
    /// Grid of explicit values.
    Values(Vec<toml::Value>),
    /// Grid of `count` evenly spaced numbers from `first` to `last` inclusive, computed when
    /// asked for (a count of 10¹⁸ takes no memory).
    Linspace {
        /// The first value.
        first: f64,
        /// The last value (exactly).
        last: f64,
        /// How many values, ≥ 1.
        count: usize,
    },
}

impl Distribution {
    /// Number of values of a grid axis (None for a random axis).
    fn grid_size(&self) -> Option<usize> {
        match self {
            Distribution::Values(values) => Some(values.len()),
            Distribution::Linspace { count, .. } => Some(*count),
            _ => None,
        }
    }

    /// Value `k` of a grid axis (`k` < its size).
    fn grid_value(&self, k: usize) -> toml::Value {
        match self {
            Distribution::Values(values) => values
                .get(k)
                .cloned()
                .unwrap_or(toml::Value::Float(f64::NAN)),
            &Distribution::Linspace { first, last, count } => {
                if k > 0 && k + 1 == count {
                    // Exactly `last`, not first + (last − first) rounded (0.3 → 0.9 would end
                    // at 0.9000000000000001).
                    return toml::Value::Float(last);
                }
                let w = if count == 1 {
                    0.0
                } else {
                    k as f64 / (count - 1) as f64
                };
                toml::Value::Float(first + w * (last - first))
            }
            _ => toml::Value::Float(f64::NAN),
        }
    }
}

/// A ready sweep: the base scenario as a TOML table and the axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    base: toml::Table,
    base_name: String,
    keys: Vec<String>,
    axes: Vec<Distribution>,
    samples: usize,
    seed: u64,
    grid_sizes: Vec<usize>,
    /// Number of runs (checked: fits and is at most the limit).
    runs: usize,
    /// `max_runs` as written in the file.
    max_runs: Option<usize>,
}

/// The outcome of one run: its index, its parameters, its metrics or its error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// Run index i.
    pub run: usize,
    /// Value of each varied key, in `Sweep::keys` order.
    pub parameters: Vec<toml::Value>,
    /// Summary of a successful run.
    pub summary: Option<Summary>,
    /// Why the run failed (bad sampled parameter, simulation failure).
    pub error: Option<String>,
}

/// Names of the metric columns of a sweep table, in order (wall time is left out so tables are
/// reproducible).
pub const METRICS: [&str; 19] = [
    "t_reached",
    "rms_tracking_error",
    "max_tracking_error",
    "robot_path_error_rms",
    "robot_path_error_max",
    "trailer_path_error_rms",
    "trailer_path_error_max",
    "max_abs_hitch_angle",
    "hitch_margin",
    "max_abs_tau_d_1",
    "max_abs_tau_d_2",
    "peak_abs_torque_1",
    "peak_abs_torque_2",
    "energy_supplied",
    "final_kinetic_energy",
    "jackknife_t",
    "ticks",
    "final_position_error",
    "final_heading_error",
];

impl RunRow {
    /// The metric values in [`METRICS`] order (None where the metric does not apply or the run
    /// failed).
    pub fn metrics(&self) -> [Option<f64>; METRICS.len()] {
        let Some(s) = &self.summary else {
            return [None; METRICS.len()];
        };
        let jackknife = self.jackknife_t();
        [
            Some(s.t_reached),
            s.rms_tracking_error,
            s.max_tracking_error,
            s.robot_path_error_rms,
            s.robot_path_error_max,
            s.trailer_path_error_rms,
            s.trailer_path_error_max,
            Some(s.max_abs_hitch_angle),
            Some(s.hitch_margin),
            Some(s.max_abs_tau_d[0]),
            Some(s.max_abs_tau_d[1]),
            s.peak_abs_torque.map(|p| p[0]),
            s.peak_abs_torque.map(|p| p[1]),
            s.energy_supplied,
            Some(s.final_kinetic_energy),
            jackknife,
            Some(s.ticks as f64),
            s.final_position_error,
            s.final_heading_error,
        ]
    }

    /// Whether the run jackknifed: its summary has a jackknife event. A jackknife ends a run (it
    /// is an event of a successful run), so a failed run never jackknifed.
    pub fn jackknifed(&self) -> bool {
        self.jackknife_t().is_some()
    }

    /// When the run jackknifed (its first jackknife event), if it did.
    fn jackknife_t(&self) -> Option<f64> {
        self.summary.as_ref().and_then(|s| {
            s.events
                .iter()
                .find(|e| matches!(e.kind, EventKind::Jackknife { .. }))
                .map(|e| e.t)
        })
    }
}

/// Uniform in (0, 1) from (seed, run, axis, draw).
fn uniform(seed: u64, run: usize, axis: usize, draw: u64) -> f64 {
    let mut h = mix(seed ^ GOLDEN_GAMMA);
    h = mix(h ^ run as u64);
    h = mix(h ^ ((axis as u64) << 32 | draw));
    unit_interval(h)
}

fn standard_normal(seed: u64, run: usize, axis: usize) -> f64 {
    let (u1, u2) = (uniform(seed, run, axis, 0), uniform(seed, run, axis, 1));
    box_muller(u1, u2, 1.0).0
}

impl Sweep {
    /// Reads a sweep file (`source` names it in errors); `loader` reads the base scenario (and
    /// anything it references) by the path written in the file, relative to the sweep file. Every
    /// key is checked against the scenario schema before any run starts.
    pub fn from_toml_str(
        text: &str,
        source: &str,
        loader: &dyn Fn(&str) -> std::io::Result<String>,
    ) -> Result<Self> {
        let sweep_text = text;
        let spec: SweepSpec = toml::from_str(text)
            .map_err(|e| toml_error::<SweepSpec>(text, &e).locate(text, source))?;
        let located = |message: String| Error::Scenario {
            location: Some(source.to_string()),
            message,
        };
        let (mut base, base_name, base_text) = match (&spec.base, &spec.scenario) {
            (Some(_), Some(_)) => {
                return Err(located(
                    "give either base = \"file.toml\" or an inline [scenario], not both".into(),
                ))
            }
            (None, None) => {
                return Err(located(
                    "a sweep needs base = \"scenario.toml\" or an inline [scenario] table".into(),
                ))
            }
            (Some(path), None) => {
                let text = loader(path).map_err(|e| {
                    Error::invalid("base", format!("{path:?}"), format!("cannot be read: {e}"))
                        .locate(text, source)
                })?;
                let stem = std::path::Path::new(path)
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("base")
                    .to_string();
                if text.len() as u64 > MAX_TOML_BYTES {
                    return Err(Error::invalid(
                        "base",
                        format!("{path:?}"),
                        format!(
                            "is {}, more than the {} a scenario file may have",
                            bytes(text.len() as u64),
                            bytes(MAX_TOML_BYTES)
                        ),
                    )
                    .locate(sweep_text, source));
                }
                let table: toml::Table = toml::from_str(&text)
                    .map_err(|e| toml_error::<Scenario>(&text, &e).locate(&text, path))?;
                (table, stem, Some((path.clone(), text)))
            }
            (None, Some(table)) => (table.clone(), "sweep".to_string(), None),
        };
        // Load what the base references (a CSV reference) once, so runs need no files.
        let mut scenario = Scenario::deserialize(base.clone()).map_err(|e| match &base_text {
            Some((path, text)) => Scenario::from_toml_str(text)
                .err()
                .map(|e| e.locate(text, path))
                .unwrap_or_else(|| Error::scenario(e.to_string())),
            None => located(format!("[scenario]: {e}")),
        })?;
        // Files the base references are relative to the base file, as for `ttmr run`.
        let base_folder = spec
            .base
            .as_deref()
            .and_then(|path| std::path::Path::new(path).parent());
        match base_folder {
            Some(folder) if !folder.as_os_str().is_empty() => {
                scenario.resolve(&|file: &str| loader(&folder.join(file).to_string_lossy()))?
            }
            _ => scenario.resolve(loader)?,
        }
        base = toml::Table::try_from(&scenario)
            .map_err(|e| located(format!("cannot re-encode the base scenario: {e}")))?;
        let base_name = scenario.name.clone().unwrap_or(base_name);

        if spec.samples == 0 {
            return Err(Error::invalid("samples", 0, "must be ≥ 1").locate(text, source));
        }
        let mut keys: Vec<String> = Vec::new();
        let mut axes = Vec::new();
        for (i, vary) in spec.vary.iter().enumerate() {
            let field = format!("vary[{i}]");
            if let Some(first) = keys.iter().position(|k| *k == vary.key) {
                return Err(Error::invalid(
                    format!("{field}.key"),
                    format!("{:?}", vary.key),
                    format!(
                        "is varied twice, by vary[{first}] and vary[{i}]; give each key one \
                         [[vary]] entry (values = [...] lists several values)"
                    ),
                )
                .locate(text, source));
            }
            let given = [
                vary.uniform.is_some(),
                vary.normal.is_some(),
                vary.lognormal.is_some(),
                vary.values.is_some(),
                vary.linspace.is_some(),
            ];
            if given.iter().filter(|g| **g).count() != 1 {
                return Err(Error::invalid(
                    format!("{field}.key"),
                    format!("{:?}", vary.key),
                    "needs exactly one of uniform, normal, lognormal, values, linspace",
                )
                .locate(text, source));
            }
            let finite = |pair: [f64; 2]| pair.iter().all(|v| v.is_finite());
            let axis = if let Some([lo, hi]) = vary.uniform {
                if !(finite([lo, hi]) && lo <= hi) {
                    return Err(Error::invalid(
                        format!("{field}.uniform"),
                        format!("[{lo}, {hi}]"),
                        "needs finite low ≤ high",
                    )
                    .locate(text, source));
                }
                Distribution::Uniform(lo, hi)
            } else if let Some([mean, sd]) = vary.normal {
                if !(finite([mean, sd]) && sd >= 0.0) {
                    return Err(Error::invalid(
                        format!("{field}.normal"),
                        format!("[{mean}, {sd}]"),
                        "needs a finite mean and sd ≥ 0",
                    )
                    .locate(text, source));
                }
                Distribution::Normal(mean, sd)
            } else if let Some([mu, sigma]) = vary.lognormal {
                if !(finite([mu, sigma]) && sigma >= 0.0) {
                    return Err(Error::invalid(
                        format!("{field}.lognormal"),
                        format!("[{mu}, {sigma}]"),
                        "needs a finite μ and σ ≥ 0",
                    )
                    .locate(text, source));
                }
                Distribution::LogNormal(mu, sigma)
            } else if let Some(values) = &vary.values {
                if values.is_empty() {
                    return Err(Error::invalid(
                        format!("{field}.values"),
                        "[]",
                        "needs at least one value",
                    )
                    .locate(text, source));
                }
                Distribution::Values(values.clone())
            } else if let Some((first, last, count)) = vary.linspace {
                if !(first.is_finite() && last.is_finite() && count >= 1) {
                    return Err(Error::invalid(
                        format!("{field}.linspace"),
                        format!("[{first}, {last}, {count}]"),
                        "needs finite ends and a count ≥ 1",
                    )
                    .locate(text, source));
                }
                Distribution::Linspace { first, last, count }
            } else {
                unreachable_axis()?
            };
            // The key must exist in the scenario schema: set a trial value and parse.
            let trial = match &axis {
                Distribution::Values(_) | Distribution::Linspace { .. } => axis.grid_value(0),
                _ => toml::Value::Float(1.0),
            };
            let mut probe = base.clone();
            set_dotted(&mut probe, &vary.key, trial).map_err(|m| {
                Error::invalid(format!("{field}.key"), format!("{:?}", vary.key), m)
                    .locate(text, source)
            })?;
            if let Err(e) = Scenario::deserialize(probe) {
                return Err(Error::invalid(
                    format!("{field}.key"),
                    format!("{:?}", vary.key),
                    format!(
                        "is not a scenario key that takes this value: {}",
                        value_message::<Scenario>(&vary.key, e.message())
                    ),
                )
                .locate(text, source));
            }
            keys.push(vary.key.clone());
            axes.push(axis);
        }
        let grid_sizes: Vec<usize> = axes.iter().filter_map(Distribution::grid_size).collect();
        let runs = run_count(&grid_sizes, spec.samples, spec.max_runs).map_err(located)?;
        Ok(Sweep {
            base,
            base_name,
            keys,
            axes,
            samples: spec.samples,
            seed: spec.seed,
            grid_sizes,
            runs,
            max_runs: spec.max_runs,
        })
    }

    /// Number of runs: (product of the grid axes' sizes) × samples.
    pub fn len(&self) -> usize {
        self.runs
    }

    /// Most runs this sweep may have (`max_runs`, default [`DEFAULT_MAX_RUNS`]).
    pub fn max_runs(&self) -> usize {
        self.max_runs.unwrap_or(DEFAULT_MAX_RUNS)
    }

    /// Whether the sweep has no runs (never: every sweep has at least one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The varied keys, in column order.
    pub fn keys(&self) -> &[String] {
        &self.keys
    }

    /// Name of the base scenario.
    pub fn base_name(&self) -> &str {
        &self.base_name
    }

    /// Seed of every random draw (`seed` in the sweep file).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The parameter values of run `i` (grid axes: first axis slowest; random axes: counter-based
    /// draws from (seed, i, axis)).
    pub fn parameters(&self, run: usize) -> Vec<toml::Value> {
        let mut grid_index = run / self.samples;
        let mut grid_positions = vec![0; self.grid_sizes.len()];
        for (slot, size) in grid_positions.iter_mut().zip(&self.grid_sizes).rev() {
            *slot = grid_index % size;
            grid_index /= size;
        }
        let mut grid_axis = 0;
        self.axes
            .iter()
            .enumerate()
            .map(|(axis, distribution)| match distribution {
                Distribution::Values(_) | Distribution::Linspace { .. } => {
                    let v = distribution
                        .grid_value(grid_positions.get(grid_axis).copied().unwrap_or(0));
                    grid_axis += 1;
                    v
                }
                Distribution::Uniform(lo, hi) => {
                    toml::Value::Float(lo + (hi - lo) * uniform(self.seed, run, axis, 0))
                }
                Distribution::Normal(mean, sd) => {
                    toml::Value::Float(mean + sd * standard_normal(self.seed, run, axis))
                }
                Distribution::LogNormal(mu, sigma) => {
                    toml::Value::Float((mu + sigma * standard_normal(self.seed, run, axis)).exp())
                }
            })
            .collect()
    }

    /// The scenario of run `i`: the base with the run's parameters set, named `<base>-<i>`, and
    /// (if the base has a `[disturbance]` table and its seed is not varied) a per-run noise seed.
    pub fn scenario(&self, run: usize) -> Result<Scenario> {
        let mut table = self.base.clone();
        if table.contains_key("disturbance") && !self.keys.iter().any(|k| k == "disturbance.seed") {
            let seed = mix(mix(self.seed ^ 0xD1B5_4A32_D192_ED03) ^ run as u64) >> 1;
            set_dotted(
                &mut table,
                "disturbance.seed",
                toml::Value::Integer(seed as i64),
            )
            .map_err(Error::scenario)?;
        }
        for (key, value) in self.keys.iter().zip(self.parameters(run)) {
            set_dotted(&mut table, key, value).map_err(Error::scenario)?;
        }
        table.insert(
            "name".into(),
            toml::Value::String(format!("{}-{run}", self.base_name)),
        );
        Scenario::deserialize(table).map_err(|e| Error::scenario(e.to_string()))
    }

    /// Runs run `i`; a failure (bad sampled value, simulation failure) is recorded in the row.
    pub fn run(&self, run: usize) -> RunRow {
        self.run_recorded(run).0
    }

    /// Runs run `i` and also returns its trajectory (None when the run failed), for front ends
    /// that keep each run's trajectory.
    pub fn run_recorded(&self, run: usize) -> (RunRow, Option<Record>) {
        let outcome = self
            .scenario(run)
            .and_then(|s| Simulation::new(&s))
            .and_then(|sim| sim.run());
        self.row_of(run, outcome)
    }

    /// The row of run `run` and its trajectory (None when it failed) from its outcome.
    fn row_of(&self, run: usize, outcome: Result<Record>) -> (RunRow, Option<Record>) {
        let parameters = self.parameters(run);
        match outcome {
            Ok(record) => (
                RunRow {
                    run,
                    parameters,
                    summary: Some(record.summary.clone()),
                    error: None,
                },
                Some(record),
            ),
            Err(e) => (
                RunRow {
                    run,
                    parameters,
                    summary: None,
                    error: Some(e.to_string()),
                },
                None,
            ),
        }
    }
}

/// The number of runs, grid sizes × samples, checked: it must fit and be at most the limit
/// (`max_runs`, default [`DEFAULT_MAX_RUNS`]); otherwise the message writes the product out.
fn run_count(
    grid_sizes: &[usize],
    samples: usize,
    max_runs: Option<usize>,
) -> std::result::Result<usize, String> {
    let limit = max_runs.unwrap_or(DEFAULT_MAX_RUNS);
    if limit == 0 {
        return Err("max_runs = 0: must be ≥ 1".into());
    }
    let count = grid_sizes
        .iter()
        .try_fold(samples, |n, size| n.checked_mul(*size));
    match count {
        Some(n) if n <= limit => Ok(n),
        _ => {
            let mut factors: Vec<String> = grid_sizes.iter().map(|n| n.to_string()).collect();
            if samples != 1 || factors.is_empty() {
                factors.push(format!("{samples} samples"));
            }
            let product = grid_sizes
                .iter()
                .fold(samples as f64, |n, size| n * *size as f64);
            let total = match count {
                Some(n) => n.to_string(),
                None => format!("{product:.1e}"),
            };
            let source = if max_runs.is_some() {
                "max_runs in the sweep file"
            } else {
                "the default; a sweep file may raise it with max_runs = N"
            };
            let product = if factors == [total.clone()] {
                total
            } else {
                format!("{} = {total}", factors.join(" × "))
            };
            Err(format!(
                "the sweep has {product} runs, more than the limit of {limit} ({source})"
            ))
        }
    }
}

fn unreachable_axis() -> Result<Distribution> {
    Err(Error::scenario("an axis needs a distribution"))
}

impl Sweep {
    /// The sweep as self-contained TOML — base scenario inlined as `[scenario]` (CSV rows
    /// included) — which [`Sweep::from_toml_str`] reads back without any file: what a cluster
    /// ships to its workers.
    pub fn to_toml_string(&self) -> Result<String> {
        let mut scenario = self.base.clone();
        scenario.insert("name".into(), toml::Value::String(self.base_name.clone()));
        let vary = self
            .keys
            .iter()
            .zip(&self.axes)
            .map(|(key, axis)| {
                let mut spec = VarySpec {
                    key: key.clone(),
                    uniform: None,
                    normal: None,
                    lognormal: None,
                    values: None,
                    linspace: None,
                };
                match axis {
                    Distribution::Uniform(a, b) => spec.uniform = Some([*a, *b]),
                    Distribution::Normal(a, b) => spec.normal = Some([*a, *b]),
                    Distribution::LogNormal(a, b) => spec.lognormal = Some([*a, *b]),
                    Distribution::Values(v) => spec.values = Some(v.clone()),
                    &Distribution::Linspace { first, last, count } => {
                        spec.linspace = Some((first, last, count))
                    }
                }
                spec
            })
            .collect();
        let spec = SweepSpec {
            base: None,
            scenario: Some(scenario),
            samples: self.samples,
            seed: self.seed,
            vary,
            max_runs: self.max_runs,
        };
        toml::to_string(&spec)
            .map_err(|e| Error::scenario(format!("cannot write the sweep as TOML: {e}")))
    }
}

impl Sweep {
    /// A sweep of `scenario` (in memory, no file) over the `[[vary]]` axes `vary`, `samples` random
    /// draws per grid point with `seed`: exactly the sweep of a file with that scenario inlined
    /// as `[scenario]`, checked the same way before any run.
    pub fn from_scenario(
        scenario: &Scenario,
        vary: Vec<VarySpec>,
        samples: usize,
        seed: u64,
    ) -> Result<Self> {
        let table: toml::Table = toml::from_str(&scenario.to_toml_string()?)
            .map_err(|e| Error::scenario(format!("cannot read the scenario back: {e}")))?;
        let spec = SweepSpec {
            base: None,
            scenario: Some(table),
            samples,
            seed,
            vary,
            max_runs: None,
        };
        let text = toml::to_string(&spec)
            .map_err(|e| Error::scenario(format!("cannot write the sweep as TOML: {e}")))?;
        Sweep::from_toml_str(&text, "<sweep>", &|path: &str| {
            Err(std::io::Error::other(format!(
                "{path}: a sweep built in memory reads no file"
            )))
        })
    }
}

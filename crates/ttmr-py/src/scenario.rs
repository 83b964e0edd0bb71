//! `ttmr.Scenario`: a validated scenario, read the way the CLI reads it.

use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use ttmr_core::scenario::{Motion, ReferenceSpec};
use ttmr_core::{Error, Scenario, Simulation};

use crate::convert::{py_to_toml, quoted, toml_to_py, type_name};
use crate::error::core;

/// A validated scenario (the contents of a TOML scenario file, documented in docs/scenario.md).
///
/// Build one with `Scenario.from_file(path)`, `Scenario.from_toml(text)`,
/// `Scenario.from_dict(d)` or `Scenario.preset(name)`; every constructor checks the scenario
/// exactly as `ttmr run` does and raises `ScenarioError` with the CLI's message. Scenarios are
/// immutable: to vary a parameter, `with_values({"stop.t_end": 5.0})` returns a changed copy. A CSV
/// reference is read once and kept inside the scenario, so a scenario pickles and ships to other
/// processes without its files.
#[pyclass(module = "ttmr._core", name = "Scenario", frozen, eq)]
#[derive(Debug, Clone)]
pub struct PyScenario {
    pub(crate) inner: Scenario,
}

/// Equal when they say the same: a CSV reference without a theta column holds NaN, which
/// compares unequal as a number but reads the same as TOML.
impl PartialEq for PyScenario {
    fn eq(&self, other: &Self) -> bool {
        self.inner == other.inner
            || matches!(
                (self.inner.to_toml_string(), other.inner.to_toml_string()),
                (Ok(a), Ok(b)) if a == b
            )
    }
}

/// Reads a scenario from `text` exactly like the CLI: parse, name, load referenced files through
/// `loader`, build the simulation; errors are located as `source:line:column`.
fn load(
    py: Python<'_>,
    text: &str,
    source: &str,
    default_name: &str,
    loader: &dyn Fn(&str) -> std::io::Result<String>,
) -> PyResult<PyScenario> {
    core(py, || {
        ttmr_core::simulation::load(text, source, default_name, loader)
            .map(|(inner, _)| PyScenario { inner })
    })
}

/// Reads files named in the scenario (a reference CSV, a sweep's base) relative to `dir`, with the
/// CLI's limit on their size.
pub(crate) fn loader_in(dir: PathBuf) -> impl Fn(&str) -> std::io::Result<String> {
    move |path: &str| crate::input::read_referenced(&dir.join(path))
}

#[pymethods]
impl PyScenario {
    /// Parses a scenario from TOML text. Errors are located as `<string>:line:column`; a CSV
    /// reference is read relative to the current directory. Unnamed scenarios are called
    /// "scenario".
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        let cwd = std::env::current_dir().unwrap_or_default();
        load(py, text, "<string>", "scenario", &loader_in(cwd))
    }

    /// Reads a scenario file exactly like `ttmr run PATH`: errors are located as
    /// `PATH:line:column`, the name defaults to the file stem and a CSV reference is read
    /// relative to the file's folder. The file may have at most 16 MiB, a CSV reference 64 MiB
    /// (the CLI's limits and messages, docs/errors.md).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let source = path.display().to_string();
        let text = core(py, || crate::input::read_toml(&path, &source))?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into());
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        load(py, &text, &source, &stem, &loader_in(dir))
    }

    /// Builds a scenario from a dict shaped like the TOML file (as returned by `to_dict`), by
    /// writing it as TOML and reading that like `from_toml`; errors are located in that text as
    /// `<dict>:line:column` and name the key. `None` values count as absent keys. A dict or list
    /// that contains itself, or nesting deeper than 64 levels, is a `ScenarioError` naming the
    /// key.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
        if !d.is_instance_of::<PyDict>() {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "from_dict needs a dict, got {}",
                type_name(d)
            )));
        }
        let value = py_to_toml(d, "")?;
        let text = toml::to_string(&value).map_err(|e| {
            crate::error::to_py_err(py, Error::scenario(format!("cannot write as TOML: {e}")))
        })?;
        let cwd = std::env::current_dir().unwrap_or_default();
        core(py, || {
            ttmr_core::simulation::load(&text, "<dict>", "scenario", &loader_in(cwd))
                .map(|(inner, _)| PyScenario { inner })
                .map_err(|e| locate_in_dict(e, &text))
        })
    }

    /// A copy with each dotted key set to its value, e.g. `s.with_values({"stop.t_end": 5.0,
    /// "vehicle.trailer.caster.trail": 0.05, "model.dynamics": "exact"})` (the keys of a sweep
    /// and of `ttmr run --set`), checked like keys in a file: a wrong key or value raises
    /// `ScenarioError` naming it.
    fn with_values(&self, py: Python<'_>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut overrides = Vec::with_capacity(values.len());
        for (key, value) in values.iter() {
            let key: String = key.extract().map_err(|_| {
                pyo3::exceptions::PyTypeError::new_err(format!(
                    "with_values needs str keys (dotted scenario keys), got {}",
                    type_name(&key)
                ))
            })?;
            let value = py_to_toml(&value, &key)?;
            overrides.push((key, value));
        }
        let scenario = self.inner.clone();
        core(py, || {
            let changed = scenario.with_values(&overrides)?;
            Simulation::new(&changed)?;
            Ok(PyScenario { inner: changed })
        })
    }

    /// A default run of a vehicle preset (one of `ttmr.PRESETS`): Kanayama tracking of a 23.5 m
    /// circle at 0.5 m/s (accelerating at 0.25 m/s²) for 20 s, named after the preset.
    #[staticmethod]
    fn preset(py: Python<'_>, name: &str) -> PyResult<Self> {
        let mut inner = Scenario {
            name: Some(name.to_string()),
            ..Scenario::default()
        };
        inner.vehicle.preset = Some(name.to_string());
        inner.reference = Some(ReferenceSpec::Circle {
            motion: Motion {
                speed: Some(0.5),
                accel: Some(0.25),
                ..Motion::default()
            },
            radius: Some(23.5),
            direction: None,
        });
        core(py, || Simulation::new(&inner).map(|_| PyScenario { inner }))
    }

    /// The scenario as TOML text; `Scenario.from_toml(s.to_toml()) == s`.
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        core(py, || self.inner.to_toml_string())
    }

    /// The scenario as a dict shaped like the TOML file (only the keys that are set).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let value = core(py, || {
            toml::Value::try_from(&self.inner)
                .map_err(|e| Error::scenario(format!("cannot convert the scenario: {e}")))
        })?;
        toml_to_py(py, &value)
    }

    /// The scenario's name (its `name` key, else the file stem, else "scenario").
    #[getter]
    fn name(&self) -> &str {
        self.inner.name_or("scenario")
    }

    /// What the scenario shows (its `description` key), if given.
    #[getter]
    fn description(&self) -> Option<&str> {
        self.inner.description.as_deref()
    }

    fn __repr__(&self) -> String {
        let vehicle = self
            .inner
            .vehicle
            .preset
            .as_deref()
            .unwrap_or("paper-fixed-casters");
        format!(
            "Scenario(name={}, vehicle={}, dynamics={})",
            quoted(self.name()),
            quoted(vehicle),
            quoted(self.inner.model.dynamics.name())
        )
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let rebuild = py.import("ttmr._core")?.getattr("_scenario_from_state")?;
        (rebuild, (self.to_toml(py)?,)).into_pyobject(py)
    }
}

/// Locates an error of `from_dict` by its dotted key (`<dict> at model.foo`) rather than by a
/// line of the TOML text written from the dict, which the caller never sees.
fn locate_in_dict(error: Error, text: &str) -> Error {
    match error {
        Error::Scenario { location, message } => {
            let key = location
                .as_deref()
                .and_then(|l| l.strip_prefix("<dict>:"))
                .and_then(|l| l.split(':').next()?.parse().ok())
                .and_then(|line| key_on_line(text, line));
            Error::Scenario {
                location: Some(match key {
                    Some(key) => format!("<dict> at {key}"),
                    None => "<dict>".into(),
                }),
                message,
            }
        }
        // The message names the key already.
        Error::InvalidParameter {
            field, value, rule, ..
        } => Error::InvalidParameter {
            location: Some("<dict>".into()),
            field,
            value,
            rule,
        },
        other => other,
    }
}

/// The dotted key (or table) defined on `line` (1-based) of TOML text written by the toml crate
/// (one key or header per line).
fn key_on_line(text: &str, line: usize) -> Option<String> {
    let mut table = String::new();
    for (i, content) in text.lines().enumerate().take(line) {
        let content = content.trim();
        let header = content
            .strip_prefix("[[")
            .and_then(|h| h.strip_suffix("]]"))
            .or_else(|| content.strip_prefix('[').and_then(|h| h.strip_suffix(']')));
        if let Some(header) = header {
            table = header.trim().to_string();
        }
        if i + 1 == line {
            if header.is_some() {
                return Some(table);
            }
            let key = content.split('=').next()?.trim();
            return Some(if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            });
        }
    }
    None
}

/// Rebuilds a pickled scenario from its TOML text (used by `pickle`).
#[pyfunction]
pub fn _scenario_from_state(py: Python<'_>, state: &str) -> PyResult<PyScenario> {
    core(py, || {
        Scenario::from_toml_str(state).map(|inner| PyScenario { inner })
    })
}

//! Conversions between Python objects and the plain data of ttmr-core: TOML values (scenario
//! dicts) and NumPy arrays (columns, states, matrices).

use nalgebra::DMatrix;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use ttmr_core::Error;

use crate::error::to_py_err;

/// How deep `py_to_toml` follows dicts and lists into each other (a scenario needs fewer than
/// 10 levels); deeper input is refused instead of overflowing the stack.
pub const MAX_DEPTH: usize = 64;

/// A Python value as a TOML value: dict (str keys) → table, list/tuple → array, bool, int,
/// float, str. `None` entries of a dict are left out (TOML has no null; an absent key takes its
/// default). `path` names the value in errors, e.g. `vehicle.trailer.body_mass`. A container
/// that contains itself, or nesting deeper than [`MAX_DEPTH`], is a `ScenarioError` naming the
/// key where it was found.
pub fn py_to_toml(value: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    Walk { open: Vec::new() }.value(value, path)
}

/// The containers `py_to_toml` is inside of, outermost first: their identities (a container is
/// the same object again only while it is alive, and each one here is borrowed by the walk)
/// and their key paths.
struct Walk {
    open: Vec<(usize, String)>,
}

impl Walk {
    /// Enters the container `value` at `path`: refuses a cycle (the container is already open)
    /// and nesting deeper than [`MAX_DEPTH`].
    fn enter(&mut self, value: &Bound<'_, PyAny>, path: &str) -> PyResult<()> {
        let here = described(path);
        let id = value.as_ptr() as usize;
        if let Some((_, outer)) = self.open.iter().find(|(open, _)| *open == id) {
            let outer = if outer.is_empty() {
                "the scenario".to_string()
            } else {
                format!("the {} at {outer}", type_name(value))
            };
            return Err(to_py_err(
                value.py(),
                Error::scenario(format!(
                    "{outer} contains itself at key {here}: TOML cannot hold a cycle"
                )),
            ));
        }
        if self.open.len() >= MAX_DEPTH {
            return Err(to_py_err(
                value.py(),
                Error::scenario(format!(
                    "the scenario is nested more than {MAX_DEPTH} levels deep at key {here} \
                     (a scenario needs fewer than 10)"
                )),
            ));
        }
        self.open.push((id, path.to_string()));
        Ok(())
    }

    fn value(&mut self, value: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
        let here = described(path);
        if let Ok(dict) = value.cast::<PyDict>() {
            self.enter(value, path)?;
            let mut table = toml::Table::new();
            for (key, item) in dict.iter() {
                let Ok(key) = key.cast::<PyString>() else {
                    return Err(PyTypeError::new_err(format!(
                        "{here}: keys must be str, got {}",
                        type_name(&key)
                    )));
                };
                let key: String = key.extract()?;
                if item.is_none() {
                    continue;
                }
                let child = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                table.insert(key, self.value(&item, &child)?);
            }
            self.open.pop();
            return Ok(toml::Value::Table(table));
        }
        if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
            self.enter(value, path)?;
            let mut items = Vec::new();
            for (i, item) in value.try_iter()?.enumerate() {
                items.push(self.value(&item?, &format!("{path}[{i}]"))?);
            }
            self.open.pop();
            return Ok(toml::Value::Array(items));
        }
        if let Ok(b) = value.cast::<PyBool>() {
            return Ok(toml::Value::Boolean(b.is_true()));
        }
        if let Ok(s) = value.cast::<PyString>() {
            return Ok(toml::Value::String(s.extract::<String>()?));
        }
        if value.is_instance_of::<PyInt>() {
            return match value.extract::<i64>() {
                Ok(i) => Ok(toml::Value::Integer(i)),
                Err(_) => Err(to_py_err(
                    value.py(),
                    Error::invalid(
                        here,
                        value.str()?,
                        "must fit in a 64-bit integer (TOML's range)",
                    ),
                )),
            };
        }
        if value.is_instance_of::<PyFloat>() {
            return Ok(toml::Value::Float(value.extract::<f64>()?));
        }
        // NumPy scalars and arrays: through their Python equivalents. An object array can hold
        // itself, so it counts as a container.
        if value.hasattr("tolist")? && value.hasattr("dtype")? {
            self.enter(value, path)?;
            let plain = self.value(&value.call_method0("tolist")?, path)?;
            self.open.pop();
            return Ok(plain);
        }
        Err(PyTypeError::new_err(format!(
            "{here}: {} is not a TOML value (use dict, list, str, int, float or bool)",
            type_name(value)
        )))
    }
}

/// A key path for messages: the path, or "the scenario" for the top level.
fn described(path: &str) -> &str {
    if path.is_empty() {
        "the scenario"
    } else {
        path
    }
}

/// A TOML value as plain Python objects (dict, list, str, int, float, bool).
pub fn toml_to_py<'py>(py: Python<'py>, value: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(toml_to_py(py, item)?)?;
            }
            list.into_any()
        }
        toml::Value::Table(table) => {
            let dict = PyDict::new(py);
            for (key, item) in table {
                dict.set_item(key, toml_to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// The type name of a Python object, for error messages.
pub fn type_name(value: &Bound<'_, PyAny>) -> String {
    value
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".into())
}

/// A float64 vector (copied).
pub fn vector<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, values)
}

/// A float64 matrix in NumPy's row-major order (copied).
pub fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (rows, cols) = m.shape();
    let row_major: Vec<f64> = (0..rows)
        .flat_map(|i| (0..cols).map(move |j| m[(i, j)]))
        .collect();
    PyArray1::from_vec(py, row_major).reshape([rows, cols])
}

/// A sequence of floats (list, tuple, 1-D array) as a vector; `what` names it in errors.
pub fn floats(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if value.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(format!(
            "{what} must be a sequence of floats, got str"
        )));
    }
    if value.hasattr("ndim")? && value.getattr("ndim")?.extract::<usize>().ok() != Some(1) {
        return Err(PyTypeError::new_err(format!(
            "{what} must be 1-D, got an array of shape {}",
            value.getattr("shape")?.repr()?
        )));
    }
    value.extract::<Vec<f64>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be a 1-D sequence of floats, got {}",
            type_name(value)
        ))
    })
}

/// A string quoted for a `__repr__` the way Python quotes plain names: 'name'.
pub fn quoted(s: &str) -> String {
    format!("'{}'", s.replace('\\', "\\\\").replace('\'', "\\'"))
}

/// Rows of floats from a 1-D sequence (one row, `stacked` false) or a 2-D array or sequence of
/// sequences (`count` rows of `width`, `stacked` true), row-major in `values`.
#[derive(Debug)]
pub struct Rows {
    /// The values, row after row.
    pub values: Vec<f64>,
    /// Number of rows.
    pub count: usize,
    /// Length of each row.
    pub width: usize,
    /// Whether the input was 2-D.
    pub stacked: bool,
}

impl Rows {
    /// Row `i`, or the only row of an unstacked input (broadcast).
    pub fn row(&self, i: usize) -> &[f64] {
        let i = if self.count == 1 { 0 } else { i };
        &self.values[i * self.width..(i + 1) * self.width]
    }
}

/// [`Rows`] of `value`: a 2-D NumPy array or a sequence of sequences is stacked, anything else
/// goes through [`floats`] (and its errors). `what` names it in errors.
pub fn rows(py: Python<'_>, value: &Bound<'_, PyAny>, what: &str) -> PyResult<Rows> {
    let ndim = if value.hasattr("ndim")? {
        value.getattr("ndim")?.extract::<usize>().ok()
    } else if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        // A sequence of sequences is 2-D.
        match value.get_item(0) {
            Ok(first)
                if first.is_instance_of::<PyList>()
                    || first.is_instance_of::<PyTuple>()
                    || (first.hasattr("ndim")?
                        && first.getattr("ndim")?.extract::<usize>().unwrap_or(0) >= 1) =>
            {
                Some(2)
            }
            _ => Some(1),
        }
    } else {
        None
    };
    if ndim != Some(2) {
        let values = floats(value, what)?;
        let width = values.len();
        return Ok(Rows {
            values,
            count: 1,
            width,
            stacked: false,
        });
    }
    let numpy = py.import("numpy")?;
    let array = numpy
        .call_method1("ascontiguousarray", (value, "float64"))
        .map_err(|e| {
            PyTypeError::new_err(format!(
                "{what} must be a 2-D array of floats (one row per sample): {e}"
            ))
        })?;
    let array: PyReadonlyArray2<'_, f64> = array
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{what} must be a 2-D array of floats")))?;
    let shape = array.shape();
    let (count, width) = (shape[0], shape[1]);
    let values = array
        .as_slice()
        .map_err(|e| PyTypeError::new_err(format!("{what}: {e}")))?
        .to_vec();
    Ok(Rows {
        values,
        count,
        width,
        stacked: true,
    })
}

/// A float64 array of `shape` from row-major `values` (moved, not copied).
pub fn array<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
    PyArray1::from_vec(py, values).reshape(shape.to_vec())
}

/// Polygons (an obstacle map) as a list of (m, 2) arrays of vertices.
pub fn polygons<'py>(
    py: Python<'py>,
    polygons: &[Vec<nalgebra::Vector2<f64>>],
) -> PyResult<Vec<Bound<'py, numpy::PyArrayDyn<f64>>>> {
    polygons
        .iter()
        .map(|polygon| {
            let values = polygon.iter().flat_map(|p| [p.x, p.y]).collect();
            array(py, values, &[polygon.len(), 2])
        })
        .collect()
}

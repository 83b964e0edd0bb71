//! The one validation style of the core: a number is checked where it enters (a scenario key, a
//! vehicle parameter, a stepper setting) against a rule, and a failure names the key, the value
//! and the rule ([`Error::InvalidParameter`]).

use std::fmt::Display;

use crate::error::{Error, Result};

/// The largest magnitude of any number a scenario, a vehicle or a setting may hold, in SI units:
/// 10⁹ (a 10⁹ kg trailer or 10⁹ m path is far beyond any robot; beyond it, the model's products
/// of masses, lengths and speeds lose their precision or overflow).
pub const MAX_MAGNITUDE: f64 = 1e9;

/// `value` if it is finite, at most [`MAX_MAGNITUDE`] in magnitude and `ok` holds, else an error
/// naming `field`, the value and `rule` (e.g. "must be > 0 m"). `field` and `rule` are formatted
/// only for the error: a valid number costs no string (a sweep builds thousands of vehicles).
pub fn check(
    field: impl Display,
    value: f64,
    rule: impl Display,
    ok: impl Fn(f64) -> bool,
) -> Result<f64> {
    if !(value.is_finite() && ok(value)) {
        Err(Error::invalid(
            field.to_string(),
            shown(value),
            rule.to_string(),
        ))
    } else if value.abs() > MAX_MAGNITUDE {
        Err(Error::invalid(
            field.to_string(),
            shown(value),
            format!("must be at most {MAX_MAGNITUDE:e} in magnitude (SI units)"),
        ))
    } else {
        Ok(value)
    }
}

/// A number as an error message shows it: as written for everyday magnitudes (`-5`, `0.05`),
/// in scientific notation beyond them (`1e308`, `1e-320`).
pub fn shown(value: f64) -> String {
    let magnitude = value.abs();
    if magnitude != 0.0 && !(1e-6..1e9).contains(&magnitude) && value.is_finite() {
        format!("{value:e}")
    } else {
        value.to_string()
    }
}

/// An optional setting: `value` or, when absent, `default`, checked as by [`check`].
pub fn setting(
    field: impl Display,
    value: Option<f64>,
    default: f64,
    rule: impl Display,
    ok: impl Fn(f64) -> bool,
) -> Result<f64> {
    check(field, value.unwrap_or(default), rule, ok)
}

/// A setting that `kind` requires, checked as by [`check`].
pub fn required(
    field: impl Display,
    value: Option<f64>,
    kind: &str,
    rule: impl Display,
    ok: impl Fn(f64) -> bool,
) -> Result<f64> {
    let Some(v) = value else {
        return Err(Error::scenario(format!(
            "{field} is required for type {kind:?}"
        )));
    };
    check(field, v, rule, ok)
}

/// A finite number.
pub fn finite(field: impl Display, value: f64) -> Result<f64> {
    check(field, value, "must be a finite number", |_| true)
}

/// A number > 0 (in `unit`).
pub fn positive(field: impl Display, value: f64, unit: &str) -> Result<f64> {
    check(field, value, format_args!("must be > 0 {unit}"), |v| {
        v > 0.0
    })
}

/// A number ≥ 0 (in `unit`).
pub fn non_negative(field: impl Display, value: f64, unit: &str) -> Result<f64> {
    check(field, value, format_args!("must be ≥ 0 {unit}"), |v| {
        v >= 0.0
    })
}

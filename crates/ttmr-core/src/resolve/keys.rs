//! Keys that do not apply to a section's `type`.

use serde::Serialize;

use crate::error::{Error, Result};

/// Keys of a flat table that are set, for "does not apply" errors.
pub(crate) fn set_keys<T: Serialize>(table: &T) -> Vec<String> {
    match toml::Value::try_from(table) {
        Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

pub(crate) fn check_keys(
    section: &str,
    kind: &str,
    keys: &[String],
    allowed: &[&str],
) -> Result<()> {
    for key in keys {
        if key != "type" && !allowed.contains(&key.as_str()) {
            return Err(Error::scenario(format!(
                "{section}.{key} does not apply to type {kind:?} (its keys: {})",
                allowed.join(", ")
            )));
        }
    }
    Ok(())
}

/// The serde (TOML) spelling of a unit enum value.
pub(crate) fn serde_name<T: Serialize>(value: &T) -> String {
    match toml::Value::try_from(value) {
        Ok(toml::Value::String(s)) => s,
        _ => String::new(),
    }
}

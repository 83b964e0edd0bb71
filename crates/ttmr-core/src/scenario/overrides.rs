//! Overrides: dotted keys set to TOML values on a scenario in memory (`ttmr run --set KEY=VALUE`,
//! `Scenario.with_values` in Python, the axes of a sweep), checked like keys in a file.

use crate::error::{Error, Result};
use crate::input::excerpt;
use crate::messages::value_message;

use super::Scenario;

/// Sets a dotted key (`a.b.c`, `a.list[2].c`) in a TOML table, creating tables on the way.
pub fn set_dotted(
    table: &mut toml::Table,
    dotted: &str,
    value: toml::Value,
) -> std::result::Result<(), String> {
    let parts: Vec<&str> = dotted.split('.').collect();
    let mut current = table;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let (name, index) = match part.find('[') {
            Some(open) if part.ends_with(']') => {
                let index = part[open + 1..part.len() - 1]
                    .parse::<usize>()
                    .map_err(|_| format!("{dotted}: {part:?} is not name[index]"))?;
                (&part[..open], Some(index))
            }
            _ => (*part, None),
        };
        if name.is_empty() {
            return Err(format!("{dotted}: empty key part"));
        }
        match index {
            None if last => {
                current.insert(name.to_string(), value);
                return Ok(());
            }
            None => {
                let entry = current
                    .entry(name.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                current = entry
                    .as_table_mut()
                    .ok_or_else(|| format!("{dotted}: {name} is not a table"))?;
            }
            Some(index) => {
                let list = current
                    .get_mut(name)
                    .and_then(|v| v.as_array_mut())
                    .ok_or_else(|| {
                        format!("{dotted}: {name} is not an array in the base scenario")
                    })?;
                let len = list.len();
                let item = list
                    .get_mut(index)
                    .ok_or_else(|| format!("{dotted}: index {index} out of range (len {len})"))?;
                if last {
                    *item = value;
                    return Ok(());
                }
                current = item
                    .as_table_mut()
                    .ok_or_else(|| format!("{dotted}: {name}[{index}] is not a table"))?;
            }
        }
    }
    Ok(())
}

/// `KEY=VALUE` as written on a command line: the dotted key and the value as TOML (`5`, `0.05`,
/// `true`, `"exact"`, `[1.0, 2.0]`); a value that is not TOML is taken as a string
/// (`model.dynamics=exact`).
pub fn parse_override(argument: &str) -> Result<(String, toml::Value)> {
    let shown = excerpt(argument);
    let Some((key, value)) = argument.split_once('=') else {
        return Err(Error::Scenario {
            location: Some(format!("--set {shown}")),
            message: "expected KEY=VALUE, e.g. --set stop.t_end=5".into(),
        });
    };
    let key = key.trim();
    if key.is_empty() {
        return Err(Error::Scenario {
            location: Some(format!("--set {shown}")),
            message: "the key is empty: expected KEY=VALUE, e.g. --set stop.t_end=5".into(),
        });
    }
    let value = value.trim();
    let parsed = toml::from_str::<toml::Table>(&format!("value = {value}"))
        .ok()
        .and_then(|mut table| table.remove("value"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    Ok((key.to_string(), parsed))
}

impl Scenario {
    /// The scenario with each dotted key set to its value (`vehicle.trailer.caster.trail`,
    /// `vehicle.trailers[1].body_mass`, `stop.t_end`, …), checked as keys in a file are: an
    /// unknown key, a wrong type or a key that does not apply is an error naming the key and the
    /// value.
    pub fn with_values(&self, values: &[(String, toml::Value)]) -> Result<Scenario> {
        let text = self.to_toml_string()?;
        let mut table: toml::Table = toml::from_str(&text)
            .map_err(|e| Error::scenario(format!("cannot read the scenario back: {e}")))?;
        for (key, value) in values {
            let shown = || format!("{key}={}", excerpt(&value.to_string()));
            set_dotted(&mut table, key, value.clone()).map_err(|message| Error::Scenario {
                location: Some(format!("--set {}", shown())),
                message,
            })?;
            // Each override checked on its own, so the error names the one that is wrong.
            toml::Value::Table(table.clone())
                .try_into::<Scenario>()
                .map_err(|e| Error::Scenario {
                    location: Some(format!("--set {}", shown())),
                    message: value_message::<Scenario>(key, e.message()),
                })?;
        }
        toml::Value::Table(table)
            .try_into::<Scenario>()
            .map_err(|e| Error::scenario(e.message().trim().to_string()))
    }
}

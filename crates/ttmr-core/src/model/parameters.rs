//! Vehicle parameters named by their scenario keys (`vehicle.trailer.caster.trail`,
//! `vehicle.trailers[1].body_mass`, `vehicle.robot.hitch_offset`, …), and the model whose
//! constants carry derivatives with respect to some of them.

use serde::Serialize;

use super::{Model, ParameterName, Swivel};
use crate::error::{Error, Result};
use crate::scalar::{Dual, Real};
use crate::vehicle::{TrailerKeys, Vehicle};

/// One vehicle parameter: the robot's field (`trailer` = `None`) or trailer i's (`caster.` for
/// its casters'), with the key it was named by.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParameterKey {
    /// The scenario key as given, e.g. `vehicle.trailer.caster.trail`.
    pub key: String,
    /// `None`: the robot; `Some(i)`: trailer i (0 = hitched to the robot).
    pub trailer: Option<usize>,
    /// The field, e.g. `body_mass` or `caster.trail`.
    pub field: String,
}

impl ParameterKey {
    /// Whether this is the parameter the model builder names `name`.
    fn names(&self, name: ParameterName) -> bool {
        self.trailer == name.0 && self.field == name.1
    }
}

/// The numeric fields of a parameter struct (serialized as TOML floats), nested ones as
/// `table.field`.
fn numeric_fields<T: Serialize>(value: &T) -> Vec<String> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
        for (key, value) in table {
            match value {
                toml::Value::Float(_) => out.push(format!("{prefix}{key}")),
                toml::Value::Table(inner) => walk(&format!("{prefix}{key}."), inner, out),
                _ => {}
            }
        }
    }
    let mut out = Vec::new();
    if let Ok(toml::Value::Table(table)) = toml::Value::try_from(value) {
        walk("", &table, &mut out);
    }
    out
}

/// Every numeric vehicle parameter of `vehicle` by its scenario key: `vehicle.robot.*`, then
/// `vehicle.trailer.*` (one trailer) or `vehicle.trailers[i].*` (a chain), casters included
/// (`….caster.trail`). Parameters that do not enter the dynamics (outline sizes, the kingpin
/// height, the first trailer's `hitch_offset`) are listed too; their derivatives are zero.
pub fn parameter_keys(vehicle: &Vehicle) -> Vec<String> {
    let mut keys: Vec<String> = numeric_fields(&vehicle.robot)
        .into_iter()
        .map(|f| format!("vehicle.robot.{f}"))
        .collect();
    let single = vehicle.trailers.len() == 1;
    for (index, trailer) in vehicle.trailers.iter().enumerate() {
        let prefix = TrailerKeys { index, single };
        keys.extend(
            numeric_fields(trailer)
                .into_iter()
                .map(|f| format!("{prefix}.{f}")),
        );
    }
    keys
}

/// The parameter `key` names in `vehicle` (see [`parameter_keys`]); `vehicle.trailer.*` names
/// the only trailer of a one-trailer vehicle.
pub fn parse_parameter(vehicle: &Vehicle, key: &str) -> Result<ParameterKey> {
    let unknown = |rule: String| Error::invalid("parameter", format!("\"{key}\""), rule);
    let listing = || {
        let keys = parameter_keys(vehicle);
        format!(
            "is not a numeric vehicle parameter of this vehicle; the {} parameters are {}",
            keys.len(),
            keys.join(", ")
        )
    };
    let Some(rest) = key.strip_prefix("vehicle.") else {
        return Err(unknown(listing()));
    };
    let (trailer, field) = if let Some(field) = rest.strip_prefix("robot.") {
        (None, field)
    } else if let Some(field) = rest.strip_prefix("trailer.") {
        if vehicle.trailers.len() != 1 {
            return Err(unknown(format!(
                "`vehicle.trailer.*` names the trailer of a one-trailer vehicle; this one has {} \
                 trailers: name one as `vehicle.trailers[i].{field}`",
                vehicle.trailers.len()
            )));
        }
        (Some(0), field)
    } else if let Some(indexed) = rest.strip_prefix("trailers[") {
        let Some((index, field)) = indexed.split_once("].") else {
            return Err(unknown(listing()));
        };
        match index.parse::<usize>() {
            Ok(i) if i < vehicle.trailers.len() => (Some(i), field),
            _ => {
                return Err(unknown(format!(
                    "names trailer {index}; the vehicle has trailers 0..{}",
                    vehicle.trailers.len().saturating_sub(1)
                )))
            }
        }
    } else {
        return Err(unknown(listing()));
    };
    let fields = match trailer {
        None => numeric_fields(&vehicle.robot),
        Some(i) => numeric_fields(&vehicle.trailers[i]),
    };
    if !fields.iter().any(|f| f == field) {
        return Err(unknown(listing()));
    }
    Ok(ParameterKey {
        key: key.to_string(),
        trailer,
        field: field.to_string(),
    })
}

/// The numeric table of the part of `vehicle` a key names (the robot or trailer i).
fn part_table(vehicle: &Vehicle, key: &ParameterKey) -> Result<toml::Table> {
    let value = match key.trailer {
        None => toml::Table::try_from(&vehicle.robot),
        Some(i) => toml::Table::try_from(&vehicle.trailers[i]),
    };
    value.map_err(|e| Error::scenario(format!("{}: cannot encode the vehicle: {e}", key.key)))
}

/// The value of the parameter `key` in `vehicle` (a key from [`parse_parameter`]).
pub fn parameter_value(vehicle: &Vehicle, key: &ParameterKey) -> Result<f64> {
    let mut table = &part_table(vehicle, key)?;
    let parts: Vec<&str> = key.field.split('.').collect();
    for part in &parts[..parts.len() - 1] {
        table = table
            .get(*part)
            .and_then(|v| v.as_table())
            .ok_or_else(|| Error::scenario(format!("{}: not a numeric field", key.key)))?;
    }
    table
        .get(parts[parts.len() - 1])
        .and_then(|v| v.as_float())
        .ok_or_else(|| Error::scenario(format!("{}: not a numeric field", key.key)))
}

/// `vehicle` with each of `keys` (from [`parse_parameter`]) set to the value at the same place
/// of `values`, checked as a vehicle of a scenario is ([`Vehicle::validate`]).
pub fn with_parameter_values(
    vehicle: &Vehicle,
    keys: &[ParameterKey],
    values: &[f64],
) -> Result<Vehicle> {
    let mut changed = vehicle.clone();
    for (key, &value) in keys.iter().zip(values) {
        let mut table = part_table(&changed, key)?;
        let parts: Vec<&str> = key.field.split('.').collect();
        let mut inner = &mut table;
        for part in &parts[..parts.len() - 1] {
            inner = inner
                .get_mut(*part)
                .and_then(|v| v.as_table_mut())
                .ok_or_else(|| Error::scenario(format!("{}: not a numeric field", key.key)))?;
        }
        inner.insert(
            parts[parts.len() - 1].to_string(),
            toml::Value::Float(value),
        );
        let bad = |e: toml::de::Error| Error::invalid(&key.key, value, e.message().to_string());
        match key.trailer {
            None => changed.robot = table.try_into().map_err(bad)?,
            Some(i) => changed.trailers[i] = table.try_into().map_err(bad)?,
        }
    }
    changed.validate()?;
    Ok(changed)
}

impl<P: Real> Model<P> {
    /// The same model (vehicle, dynamics, swivel switch) with its constants as dual numbers
    /// whose derivative k is ∂/∂`parameters[k]` (D ≥ the number of parameters): evaluating it
    /// gives parameter sensitivities. Its real parts equal this model's bit for bit.
    pub fn with_parameters<const D: usize>(
        &self,
        parameters: &[ParameterKey],
    ) -> Result<Model<Dual<D>>> {
        if parameters.len() > D {
            return Err(Error::invalid(
                "parameters",
                parameters.len(),
                format!("at most {D} per dual model"),
            ));
        }
        Model::build(
            self.vehicle.clone(),
            self.dynamics,
            Swivel::from(self.swivel_disturbance),
            &|name, value| match parameters.iter().position(|p| p.names(name)) {
                Some(k) => Dual::variable(value, k),
                None => Dual::constant(value),
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Layout;

    #[test]
    fn keys_name_every_numeric_field_and_parse_back() {
        let vehicle = Vehicle::paper(Layout::FixedCasters);
        let keys = parameter_keys(&vehicle);
        assert!(keys.contains(&"vehicle.trailer.caster.trail".to_string()));
        assert!(keys.contains(&"vehicle.robot.hitch_offset".to_string()));
        assert!(!keys.iter().any(|k| k.ends_with("layout")));
        for key in &keys {
            let parsed = parse_parameter(&vehicle, key).expect(key);
            assert_eq!(&parsed.key, key);
        }
        let e = parse_parameter(&vehicle, "vehicle.trailer.caster.trial").unwrap_err();
        assert!(
            e.to_string().contains("vehicle.trailer.caster.trail"),
            "{e}"
        );
        let mut chain = vehicle.clone();
        chain.trailers.push(chain.trailers[0].clone());
        let e = parse_parameter(&chain, "vehicle.trailer.body_mass").unwrap_err();
        assert!(
            e.to_string().contains("vehicle.trailers[i].body_mass"),
            "{e}"
        );
        let p = parse_parameter(&chain, "vehicle.trailers[1].caster.mass").unwrap();
        assert_eq!((p.trailer, p.field.as_str()), (Some(1), "caster.mass"));
        assert!(parse_parameter(&chain, "vehicle.trailers[2].body_mass").is_err());
    }
}

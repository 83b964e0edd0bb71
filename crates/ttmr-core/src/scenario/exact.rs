//! Fixed-length arrays read exactly: a coordinate has two components, no more and no fewer.
//! (serde reads `[f64; 2]` from the first two items of a longer array and drops the rest; a
//! user's `start = [1.0, 2.0, 3.0]` must be an error, not a silently different scenario.)

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

fn two<E: serde::de::Error>(items: Vec<f64>) -> Result<[f64; 2], E> {
    match items[..] {
        [a, b] => Ok([a, b]),
        _ => Err(E::custom(format!(
            "expected 2 numbers [x, y], got {} ({items:?})",
            items.len()
        ))),
    }
}

/// `[a, b]`, exactly two numbers.
pub(crate) fn pair<'de, D: Deserializer<'de>>(deserializer: D) -> Result<[f64; 2], D::Error> {
    two(Vec::<f64>::deserialize(deserializer)?)
}

/// An optional `[a, b]`, exactly two numbers.
pub(crate) fn option_pair<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<[f64; 2]>, D::Error> {
    Option::<Vec<f64>>::deserialize(deserializer)?
        .map(two)
        .transpose()
}

/// An optional list of `[x, y]` points, each exactly two numbers.
pub(crate) fn option_pairs<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
    let Some(points) = Option::<Vec<Vec<f64>>>::deserialize(deserializer)? else {
        return Ok(None);
    };
    points
        .into_iter()
        .enumerate()
        .map(|(i, point)| {
            two::<D::Error>(point).map_err(|e| D::Error::custom(format!("point {i}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// Polygons as written: each a list of `[x, y]` points.
pub(crate) type Polygons = Vec<Vec<[f64; 2]>>;

/// An optional list of polygons, each a list of `[x, y]` points of exactly two numbers.
pub(crate) fn option_polygons<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<Polygons>, D::Error> {
    let Some(polygons) = Option::<Vec<Vec<Vec<f64>>>>::deserialize(deserializer)? else {
        return Ok(None);
    };
    polygons
        .into_iter()
        .enumerate()
        .map(|(i, polygon)| {
            polygon
                .into_iter()
                .enumerate()
                .map(|(j, point)| {
                    two::<D::Error>(point)
                        .map_err(|e| D::Error::custom(format!("polygon {i}, point {j}: {e}")))
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// An optional `[first, last, count]`, exactly three items.
pub(crate) fn option_linspace<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<(f64, f64, usize)>, D::Error> {
    let Some(items) = Option::<Vec<toml::Value>>::deserialize(deserializer)? else {
        return Ok(None);
    };
    let number = |v: &toml::Value| match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    match &items[..] {
        [first, last, count] => match (number(first), number(last), count.as_integer()) {
            (Some(first), Some(last), Some(count)) if count >= 0 => {
                Ok(Some((first, last, count as usize)))
            }
            _ => Err(D::Error::custom(format!(
                "expected [first, last, count] with two numbers and a count ≥ 0, got {items:?}"
            ))),
        },
        _ => Err(D::Error::custom(format!(
            "expected 3 items [first, last, count], got {}",
            items.len()
        ))),
    }
}

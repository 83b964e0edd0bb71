//! The TOML parser's messages in human words: the key they are about, the value as written, and
//! what was expected (the allowed keys of a table, the allowed values of a choice), quoting at
//! most a short, escaped excerpt of what the user wrote.
//!
//! | the parser says | the user reads |
//! | --- | --- |
//! | `duplicate key` | ``duplicate key `preset` in [vehicle] (first given on line 2): a key may be given once`` |
//! | `invalid type: integer `3`, expected struct VehicleSpec` | `vehicle = 3: expected a table [vehicle] with the keys preset, robot, trailer, trailers` |
//! | `invalid type: map, expected f64` (a date) | `vehicle.robot.body_mass = 1979-05-27: invalid type: a date/time, expected f64` |
//! | ``unknown variant `x`, expected one of `paper`, …`` | `unknown value "x" for model.dynamics, expected one of "paper", "exact", "kinematic"` |
//! | `wanted string or table`, `invalid type: unit variant` | `model.dynamics = 3: expected one of "paper", "exact", "kinematic"` |
//! | ``unknown field `x`, expected one of …`` | ``unknown field `x` in [vehicle], expected one of …`` |
//!
//! Allowed keys and values are asked of serde itself (a probe value at the same key), so they
//! never drift from the schema.

use std::ops::Range;

use serde::de::DeserializeOwned;
use toml::de::{DeTable, DeValue};

use crate::error::Error;
use crate::input::{escape, excerpt, EXCERPT_CHARS};
use crate::location::line_column;

/// Longest message kept (a list of allowed keys fits many times over).
const MAX_MESSAGE_CHARS: usize = 1000;

/// A parse error of `text` into `T` as an [`Error::Scenario`] located at `line:column` (the
/// front end's [`Error::locate`] adds the file), its message rewritten in human words.
pub(crate) fn toml_error<T: DeserializeOwned>(text: &str, error: &toml::de::Error) -> Error {
    let span = error.span();
    let message = error.message().trim_end();
    let rewritten = match &span {
        Some(span) if message == "duplicate key" => duplicate(text, span.clone()),
        // A field missing from the document itself: toml gives the empty span at its start,
        // where the key the document starts with is not the one meant.
        Some(span) if message.starts_with("missing field") && *span == (0..0) => {
            format!("{message} (at the top level of the file)")
        }
        _ => {
            let found = span
                .as_ref()
                .and_then(|span| key_at(text, span.start).map(|(key, value)| (key, value, span)));
            match found {
                Some((key, value_span, _)) => {
                    let written = value_span.and_then(|v| text.get(v)).map(str::trim);
                    rewrite::<T>(message, Some(&key), written)
                }
                None => rewrite::<T>(message, None, None),
            }
        }
    };
    Error::Scenario {
        location: span.map(|s| line_column(text, s.start)),
        message: finish(&rewritten),
    }
}

/// A serde message about the value at the dotted `key` (deserialising a table built in code,
/// as a sweep does), rewritten like [`toml_error`]'s.
pub(crate) fn value_message<T: DeserializeOwned>(key: &str, message: &str) -> String {
    // The toml value deserialiser appends "\nin `key`"; the key is said up front instead.
    let message = message.split("\nin `").next().unwrap_or(message).trim_end();
    finish(&rewrite::<T>(message, Some(key), None))
}

/// Cuts over-long quoted values and escapes what must not reach a terminal.
fn finish(message: &str) -> String {
    let short = shorten_quoted(message);
    let mut out = escape(&short);
    if out.chars().count() > MAX_MESSAGE_CHARS {
        out = out.chars().take(MAX_MESSAGE_CHARS).collect::<String>() + "…";
    }
    out
}

/// The rewrite of one parser message about `key` (dotted, when known), whose value is written
/// `written` in the file (when known).
fn rewrite<T: DeserializeOwned>(message: &str, key: Option<&str>, written: Option<&str>) -> String {
    let shown = |key: &str| match written {
        Some(w) => format!("{key} = {}", excerpt(w)),
        None => key.to_string(),
    };
    if let Some(rest) = message.strip_prefix("unknown variant `") {
        if let Some((value, expected)) = rest.split_once("`, expected ") {
            let choices = quoted_list(&backticked(expected));
            return match key {
                Some(key) => format!(
                    "unknown value \"{}\" for {key}, expected {choices}",
                    excerpt(value)
                ),
                None => format!("unknown value \"{}\", expected {choices}", excerpt(value)),
            };
        }
    }
    if message == "wanted string or table" || message.contains("unit variant") {
        if let Some(key) = key {
            let variants = probe::<T>(key, toml::Value::String("\u{1}".into()));
            if !variants.is_empty() {
                return format!("{}: expected {}", shown(key), quoted_list(&variants));
            }
            return format!("{}: expected a string naming a choice", shown(key));
        }
    }
    if let Some((what, name)) = message
        .strip_prefix("invalid type: ")
        .and_then(|rest| rest.split_once(", expected struct "))
    {
        let key = key.unwrap_or("");
        let header = if key.is_empty() {
            "the top level".to_string()
        } else if key.ends_with(']') {
            format!("table {key}")
        } else {
            format!("table [{key}]")
        };
        let keys = probe_table::<T>(key);
        let found = written.map_or_else(|| what.to_string(), excerpt);
        let subject = if key.is_empty() {
            found
        } else {
            format!("{key} = {found}")
        };
        return if keys.is_empty() {
            format!("{subject}: expected a {header} ({name})")
        } else {
            format!(
                "{subject}: expected a {header} with the keys {}",
                keys.join(", ")
            )
        };
    }
    if let (Some(rest), Some(w)) = (message.strip_prefix("invalid type: map, "), written) {
        if w.parse::<toml::value::Datetime>().is_ok() {
            let subject = key.map_or_else(|| excerpt(w), |k| format!("{k} = {}", excerpt(w)));
            return format!("{subject}: invalid type: a date/time, {rest}");
        }
    }
    if let Some(rest) = message.strip_prefix("unknown field `") {
        if let Some((field, tail)) = rest.split_once('`') {
            let table = key
                .and_then(|k| {
                    k.rsplit_once('.')
                        .map(|(table, _)| format!(" in [{table}]"))
                })
                .unwrap_or_default();
            return format!("unknown field `{field}`{table}{tail}");
        }
    }
    match key {
        Some(key) if !key.is_empty() && !message.starts_with(key) => {
            // The value only where the parser did not already quote it.
            let says_value = written.is_some_and(|w| message.contains(w.trim_matches('"')));
            if says_value {
                format!("{key}: {message}")
            } else {
                format!("{}: {message}", shown(key))
            }
        }
        _ => message.to_string(),
    }
}

/// The message for a key (or table) given twice: its name, its table, where it was first given.
fn duplicate(text: &str, span: Range<usize>) -> String {
    let line_start = text[..span.start.min(text.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = text[line_start..line_end].trim();
    if line.starts_with('[') {
        let header = line
            .split(']')
            .next()
            .unwrap_or(line)
            .trim_start_matches('[');
        return format!(
            "duplicate table [{}]: a table may be given once (put all its keys under one \
             header, or use [[{}]] for a list of tables)",
            excerpt(header.trim()),
            excerpt(header.trim())
        );
    }
    let key = text
        .get(span.clone())
        .unwrap_or("")
        .split('=')
        .next()
        .unwrap_or("")
        .trim();
    // The table the key is in, and the line it was first given on.
    let before = &text[..line_start];
    let mut table = None;
    let mut table_start = 0;
    let mut offset = 0;
    for line in before.split_inclusive('\n') {
        if line.trim_start().starts_with('[') {
            table = Some(line.trim().to_string());
            table_start = offset;
        }
        offset += line.len();
    }
    let first = before[table_start..]
        .lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| before[..table_start].matches('\n').count() + i + 1);
    let mut message = format!("duplicate key `{}`", excerpt(key));
    if let Some(table) = table {
        message += &format!(" in {}", excerpt(&table));
    }
    if let Some(line) = first {
        message += &format!(" (first given on line {line})");
    }
    message + ": a key may be given once"
}

/// The dotted key (`vehicle.trailers[1].width`) whose key or value holds byte `offset` of
/// `text`, and the span of its value (None when `offset` is on the key).
fn key_at(text: &str, offset: usize) -> Option<(String, Option<Range<usize>>)> {
    let document = DeTable::parse(text).ok()?;
    find_in_table(document.get_ref(), offset, "")
}

fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

fn find_in_table(
    table: &DeTable<'_>,
    offset: usize,
    prefix: &str,
) -> Option<(String, Option<Range<usize>>)> {
    for (key, value) in table.iter() {
        let path = join(prefix, key.get_ref());
        if key.span().contains(&offset) {
            return Some((path, None));
        }
        if let Some(found) = find_in_value(value.get_ref(), value.span(), offset, &path) {
            return Some(found);
        }
    }
    None
}

fn find_in_value(
    value: &DeValue<'_>,
    span: Range<usize>,
    offset: usize,
    path: &str,
) -> Option<(String, Option<Range<usize>>)> {
    // Header tables' spans need not cover their bodies: look inside first.
    let inner = match value {
        DeValue::Table(table) => find_in_table(table, offset, path),
        DeValue::Array(items) => items.iter().enumerate().find_map(|(i, item)| {
            find_in_value(item.get_ref(), item.span(), offset, &format!("{path}[{i}]"))
        }),
        _ => None,
    };
    inner.or_else(|| {
        (span.contains(&offset) || span.start == offset).then(|| (path.to_string(), Some(span)))
    })
}

/// The names serde lists after "expected" when `value` is put at `key` of an otherwise empty
/// document (an unknown variant or field lists every allowed one).
fn probe<T: DeserializeOwned>(key: &str, value: toml::Value) -> Vec<String> {
    let mut document = toml::Table::new();
    if key.is_empty() {
        return Vec::new();
    }
    if put(&mut document, key, value).is_none() {
        return Vec::new();
    }
    match T::deserialize(document) {
        Ok(_) => Vec::new(),
        Err(e) => {
            let message = e.message().to_string();
            let is_probe = message.contains("\u{1}");
            match message.split_once("expected ") {
                Some((_, list)) if is_probe => {
                    backticked(list.split("\nin `").next().unwrap_or(list))
                }
                _ => Vec::new(),
            }
        }
    }
}

/// The keys a table at dotted `key` ("" for the top level) takes.
fn probe_table<T: DeserializeOwned>(key: &str) -> Vec<String> {
    if key.is_empty() {
        let mut document = toml::Table::new();
        document.insert("\u{1}".into(), toml::Value::Integer(0));
        return match T::deserialize(document) {
            Err(e) if e.message().contains('\u{1}') => e
                .message()
                .split_once("expected ")
                .map(|(_, list)| backticked(list))
                .unwrap_or_default(),
            _ => Vec::new(),
        };
    }
    let mut table = toml::Table::new();
    table.insert("\u{1}".into(), toml::Value::Integer(0));
    probe::<T>(key, toml::Value::Table(table))
}

/// Puts `value` at dotted `key` of `table` (`name[i]` becomes a one-element list).
fn put(table: &mut toml::Table, key: &str, value: toml::Value) -> Option<()> {
    let (first, rest) = match key.split_once('.') {
        Some((first, rest)) => (first, Some(rest)),
        None => (key, None),
    };
    let (name, listed) = match first.split_once('[') {
        Some((name, _)) => (name, true),
        None => (first, false),
    };
    let inner = match rest {
        Some(rest) => {
            let mut inner = toml::Table::new();
            put(&mut inner, rest, value)?;
            toml::Value::Table(inner)
        }
        None => value,
    };
    let inner = if listed {
        toml::Value::Array(vec![inner])
    } else {
        inner
    };
    table.insert(name.to_string(), inner);
    Some(())
}

/// The `backticked` names of a serde list (`one of `a`, `b``, `` `a` or `b` ``).
fn backticked(list: &str) -> Vec<String> {
    list.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// `one of "a", "b", "c"` (or `"a"` alone).
fn quoted_list(names: &[String]) -> String {
    let quoted: Vec<String> = names
        .iter()
        .map(|n| format!("\"{}\"", excerpt(n)))
        .collect();
    match quoted.len() {
        1 => quoted[0].clone(),
        _ => format!("one of {}", quoted.join(", ")),
    }
}

/// `message` with every quoted (`"…"`, `` `…` ``) part longer than [`EXCERPT_CHARS`] cut.
fn shorten_quoted(message: &str) -> String {
    let mut out = String::new();
    let mut rest = message;
    while let Some(open) = rest.find(['"', '`']) {
        let quote = rest[open..].chars().next().unwrap_or('"');
        out += &rest[..=open];
        let after = &rest[open + 1..];
        match after.find(quote) {
            Some(close) => {
                let inner = &after[..close];
                if inner.chars().count() > EXCERPT_CHARS {
                    out += &inner.chars().take(EXCERPT_CHARS).collect::<String>();
                    out.push('…');
                } else {
                    out += inner;
                }
                out.push(quote);
                rest = &after[close + 1..];
            }
            None => {
                rest = after;
            }
        }
    }
    out + rest
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    fn message(text: &str) -> String {
        match toml::from_str::<Scenario>(text) {
            Err(e) => toml_error::<Scenario>(text, &e).to_string(),
            Ok(_) => panic!("{text:?} parsed"),
        }
    }

    #[test]
    fn a_missing_top_level_key_is_not_put_on_the_first_key() {
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct Two {
            base: String,
            noise: std::collections::BTreeMap<String, f64>,
        }
        let text = "base = \"guess.toml\"\n";
        let e = toml::from_str::<Two>(text).unwrap_err();
        let m = toml_error::<Two>(text, &e).to_string();
        assert!(
            m.contains("missing field `noise` (at the top level of the file)")
                && !m.contains("base:"),
            "{m}"
        );
    }

    #[test]
    fn a_duplicate_key_is_named_with_its_table_and_first_line() {
        assert_eq!(
            message("[vehicle]\npreset = \"a\"\npreset = \"b\"\n"),
            "3:1: duplicate key `preset` in [vehicle] (first given on line 2): a key may be given once"
        );
        assert!(message("[vehicle]\n[vehicle]\n").contains("duplicate table [vehicle]"));
    }

    #[test]
    fn a_wrong_table_lists_its_keys() {
        assert_eq!(
            message("vehicle = 3\n"),
            "1:11: vehicle = 3: expected a table [vehicle] with the keys preset, robot, trailer, trailers"
        );
    }

    #[test]
    fn a_date_is_called_a_date() {
        assert_eq!(
            message("[vehicle.robot]\nbody_mass = 1979-05-27\n"),
            "2:13: vehicle.robot.body_mass = 1979-05-27: invalid type: a date/time, expected f64"
        );
    }

    #[test]
    fn a_wrong_choice_lists_the_choices() {
        assert_eq!(
            message("[model]\ndynamics = \"x\"\n"),
            "2:12: unknown value \"x\" for model.dynamics, expected one of \"paper\", \"exact\", \"kinematic\""
        );
        assert_eq!(
            message("[model]\ndynamics = 3\n"),
            "2:12: model.dynamics = 3: expected one of \"paper\", \"exact\", \"kinematic\""
        );
        assert_eq!(
            value_message::<Scenario>(
                "model.dynamics",
                "invalid type: unit variant, expected string only\nin `model.dynamics`\n"
            ),
            "model.dynamics: expected one of \"paper\", \"exact\", \"kinematic\""
        );
    }

    #[test]
    fn an_unknown_key_names_its_table_and_is_escaped() {
        let text = "[reference]\ntype = \"circle\"\n\"\\u001b[31mred\" = 1\n";
        let m = message(text);
        assert!(
            m.starts_with(
                "3:1: unknown field `\\u{1b}[31mred` in [reference], expected one of `type`"
            ),
            "{m}"
        );
        assert!(!m.contains('\u{1b}'));
    }

    #[test]
    fn a_long_value_is_cut() {
        let text = format!("[reference]\nradius = \"{}\"\n", "x".repeat(100_000));
        let m = message(&text);
        assert!(m.len() < 300, "{m}");
        assert!(
            m.starts_with("2:10: reference.radius: invalid type: string \"xxx") && m.contains('…'),
            "{m}"
        );
    }
}

//! Source locations in scenario and sweep text: byte offsets and dotted keys to `line:column`.

use toml::de::{DeTable, DeValue};

/// Byte offset → "line:column" (1-based).
pub fn line_column(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map(|i| before[i + 1..].chars().count())
        .unwrap_or(before.chars().count())
        + 1;
    format!("{line}:{column}")
}

/// Finds the span of a dotted key (e.g. `vehicle.trailer.caster.trail`, `vehicle.trailers[1].width`)
/// in TOML text, for error messages.
pub fn locate_key(text: &str, dotted: &str) -> Option<String> {
    let document = DeTable::parse(text).ok()?;
    let mut table = document.get_ref();
    let mut span = None;
    let parts: Vec<&str> = dotted.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let (name, index) = match part.find('[') {
            Some(open) => (
                &part[..open],
                part[open + 1..part.len() - 1].parse::<usize>().ok(),
            ),
            None => (*part, None),
        };
        let (key, value) = table.iter().find(|(k, _)| k.get_ref() == name)?;
        span = Some(key.span());
        let mut value = value.get_ref();
        if let (Some(index), DeValue::Array(items)) = (index, value) {
            value = items.get(index)?.get_ref();
        }
        match value {
            DeValue::Table(inner) if i + 1 < parts.len() => table = inner,
            _ if i + 1 < parts.len() => return None,
            _ => {}
        }
    }
    span.map(|s| line_column(text, s.start))
}

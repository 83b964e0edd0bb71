//! Limits on what the front ends read, and the small text helpers that keep error messages short
//! and safe to print: at most [`EXCERPT_CHARS`] characters of a user's value or line, with
//! control characters and terminal escape sequences shown escaped (`\u{1b}[31m`), never raw.
//!
//! The limits are documented in docs/errors.md; every front end reads files with them.

/// Largest scenario or sweep file (TOML) a front end reads: 16 MiB. Hand-written scenarios are a
/// few kB; a `ttmr check` output with a long CSV reference inlined is a few MB.
pub const MAX_TOML_BYTES: u64 = 16 << 20;

/// Largest reference CSV a front end reads: 64 MiB (a million rows of six numbers is ~60 MB).
pub const MAX_CSV_BYTES: u64 = 64 << 20;

/// Most data rows a reference CSV may have (each row is kept in memory as six `f64`).
pub const MAX_CSV_ROWS: usize = 1_000_000;

/// Longest excerpt of a user's value or line that an error message quotes, in characters.
pub const EXCERPT_CHARS: usize = 80;

/// A size in bytes for messages: `16 MiB (16777216 bytes)`, `312 bytes`.
pub fn bytes(n: u64) -> String {
    const MIB: u64 = 1 << 20;
    if n >= MIB {
        let mib = n as f64 / MIB as f64;
        if n % MIB == 0 {
            format!("{} MiB ({n} bytes)", n / MIB)
        } else {
            format!("{mib:.1} MiB ({n} bytes)")
        }
    } else {
        format!("{n} bytes")
    }
}

/// Whether `c` must not reach a terminal raw: control characters (ESC, BEL, CR, …) and the
/// invisible format characters that reorder or hide text (bidirectional overrides, zero-width).
fn is_unsafe(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '\u{feff}')
}

/// `text` with every unsafe character escaped (`\t`, `\n`, `\r`, otherwise `\u{1b}`).
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        push_escaped(&mut out, c);
    }
    out
}

fn push_escaped(out: &mut String, c: char) {
    match c {
        '\t' => out.push_str("\\t"),
        '\n' => out.push_str("\\n"),
        '\r' => out.push_str("\\r"),
        c if is_unsafe(c) => out.extend(c.escape_unicode()),
        c => out.push(c),
    }
}

/// At most `max` characters of `text`, escaped; a longer text is cut and ends with `…`.
pub fn excerpt_of(text: &str, max: usize) -> String {
    let mut out = String::new();
    for (count, c) in text.chars().enumerate() {
        if count + 1 > max {
            out.push('…');
            return out;
        }
        push_escaped(&mut out, c);
    }
    out
}

/// At most [`EXCERPT_CHARS`] characters of `text`, escaped (see [`excerpt_of`]).
pub fn excerpt(text: &str) -> String {
    excerpt_of(text, EXCERPT_CHARS)
}

/// A window of at most `max` characters of one line around the 1-based character `column`, for
/// quoting under an error: (the excerpt, escaped, with `…` where it was cut; the column of the
/// caret within it, 1-based).
pub fn line_window(line: &str, column: usize, max: usize) -> (String, usize) {
    let chars: Vec<char> = line.chars().collect();
    let at = column.saturating_sub(1).min(chars.len());
    let start = if chars.len() <= max {
        0
    } else {
        at.saturating_sub(max / 4)
            .min(chars.len().saturating_sub(max))
    };
    let end = (start + max).min(chars.len());
    let mut out = String::new();
    let mut caret = 1;
    if start > 0 {
        out.push('…');
        caret += 1;
    }
    for (i, c) in chars[start..end].iter().enumerate() {
        let before = out.chars().count();
        push_escaped(&mut out, *c);
        if start + i < at {
            caret += out.chars().count() - before;
        }
    }
    if end < chars.len() {
        out.push('…');
    }
    (out, caret)
}

/// `line:column` (1-based, columns in characters) of byte `offset`, of which every byte before is
/// valid UTF-8.
pub fn utf8_position(bytes: &[u8], offset: usize) -> String {
    let before = &bytes[..offset.min(bytes.len())];
    let line_start = before
        .iter()
        .rposition(|b| *b == b'\n')
        .map_or(0, |i| i + 1);
    let line = before.iter().filter(|b| **b == b'\n').count() + 1;
    let column = String::from_utf8_lossy(&before[line_start..])
        .chars()
        .count()
        + 1;
    format!("{line}:{column}")
}

/// What an invalid byte sequence at `offset` is, for messages.
pub fn invalid_utf8_message(bytes: &[u8], offset: usize) -> String {
    let byte = bytes.get(offset).copied().unwrap_or(0);
    format!(
        "invalid UTF-8 (byte 0x{byte:02x} at byte offset {offset}); the file must be UTF-8 text"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::decode_utf8;

    #[test]
    fn escapes_terminal_sequences_and_cuts_long_text() {
        assert_eq!(escape("\u{1b}[31mred\u{7}"), "\\u{1b}[31mred\\u{7}");
        assert_eq!(escape("tab\there"), "tab\\there");
        assert_eq!(escape("\u{202e}abc"), "\\u{202e}abc");
        assert_eq!(excerpt("short"), "short");
        let long = "x".repeat(1000);
        let cut = excerpt(&long);
        assert_eq!(cut.chars().count(), EXCERPT_CHARS + 1);
        assert!(cut.ends_with('…'));
    }

    #[test]
    fn a_window_keeps_the_caret_under_its_character() {
        let line = format!("{}bad{}", "a".repeat(500), "b".repeat(500));
        let (window, caret) = line_window(&line, 501, 80);
        assert!(window.chars().count() <= 82);
        let under: String = window.chars().skip(caret - 1).take(3).collect();
        assert_eq!(under, "bad");
        let (window, caret) = line_window("x = \u{1b}y", 6, 80);
        assert_eq!(window, "x = \\u{1b}y");
        assert_eq!(window.chars().nth(caret - 1), Some('y'));
    }

    #[test]
    fn invalid_utf8_is_located_by_line_and_column() {
        let error = decode_utf8(b"a = 1\nb = \"\xc3\xa9\xff\"\n".to_vec(), "x.toml").unwrap_err();
        assert_eq!(
            error.to_string(),
            "x.toml:2:7: invalid UTF-8 (byte 0xff at byte offset 13); the file must be UTF-8 text"
        );
    }

    #[test]
    fn sizes_read_in_mib_and_bytes() {
        assert_eq!(bytes(16 << 20), "16 MiB (16777216 bytes)");
        assert_eq!(bytes(312), "312 bytes");
        assert_eq!(bytes(50_000_000), "47.7 MiB (50000000 bytes)");
    }
}

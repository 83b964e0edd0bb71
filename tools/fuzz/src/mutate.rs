//! The mutation engine: byte- and token-level edits of TOML/CSV text taken from a pool (the seed
//! corpus plus structured samples plus inputs that produced a new outcome).

use crate::rng::Rng;

/// Numbers a parser or a physics check may get wrong, as TOML spells them (integers, floats and
/// the special floats TOML allows).
pub const NASTY_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "+0",
    "0.0",
    "-0.0",
    "1",
    "-1",
    "2",
    "3",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "1e-320",
    "-1e-320",
    "5e-324",
    "2.2250738585072014e-308",
    "1e-300",
    "1e300",
    "1e15",
    "1e-15",
    "1e9",
    "1e-9",
    "0.001",
    "1e-3",
    "0.1",
    "0.5",
    "-0.5",
    "3.141592653589793",
    "1.5707963267948966",
    "-1.5707963267948966",
    "6.283185307179586",
    "1.0e2",
    "100",
    "1000",
    "65535",
    "4294967295",
    "4294967296",
    "2147483647",
    "-2147483648",
    "9007199254740993",
    "9223372036854775807",
    "-9223372036854775808",
    "9223372036854775808",
    "18446744073709551615",
    "99999999999999999999",
    "1_000_000",
    "0x7fffffffffffffff",
    "0o777",
    "0b1010",
    "nan",
    "+nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "1e",
    "1.",
    ".5",
    "1__0",
    "01",
    "1e+",
    "0.1e-5",
    "1E5",
    "4e-3",
    "20000",
    "19999",
    "0.05",
    "50",
    "1000000",
    "1e6",
    "1e12",
];

/// Whole values of other types (strings, arrays, tables, dates) to splice in place of a value.
pub const NASTY_VALUES: &[&str] = &[
    "\"\"",
    "\"x\"",
    "\"nan\"",
    "\"inf\"",
    "\"1e308\"",
    "\"paper\"",
    "\"exact\"",
    "\"kinematic\"",
    "\"csv\"",
    "\"ref.csv\"",
    "\"../../etc/passwd\"",
    "\"\\u0000\"",
    "\"\\uD800\"",
    "\"\\U0010FFFF\"",
    "\"\\x41\"",
    "\"\\t\\n\\r\\\\\\\"\"",
    "'''multi\nline'''",
    "\"\"\"\nmulti\\\n  line\"\"\"",
    "'literal\\n'",
    "\"é∆💥\u{202e}\"",
    "true",
    "false",
    "[]",
    "[[]]",
    "[0.0]",
    "[0.0, 0.0]",
    "[0.0, 0.0, 0.0]",
    "[1e308, -1e308, nan]",
    "[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]",
    "[[0.0, 0.0, 0.0], [1.0, 0.0]]",
    "[[0, 0], [0, 0]]",
    "[\"a\", 1]",
    "{}",
    "{ a = 1 }",
    "{ until = 1.0 }",
    "{ until = 1.0, v = [0.5, 0.0], tau = [1.0, 1.0] }",
    "[{ until = 1e308, v = [1e308, 0.0] }]",
    "[{ until = -1.0, tau = [0.0, 0.0] }]",
    "1979-05-27T07:32:00Z",
    "1979-05-27",
    "07:32:00",
    "1979-05-27T00:32:00.999999-07:00",
    "0000-00-00",
];

/// Keys the scenario and sweep schemas know (for key swaps and insertions).
pub const KEYS: &[&str] = &[
    "name",
    "description",
    "preset",
    "robot",
    "trailer",
    "trailers",
    "layout",
    "body_mass",
    "com_offset",
    "body_inertia",
    "wheel_mass",
    "wheel_radius",
    "wheel_separation",
    "wheel_spin_inertia",
    "wheel_yaw_inertia",
    "hitch_offset",
    "wheel_friction",
    "length",
    "width",
    "hitch_to_axle",
    "fixed_wheel_mass",
    "fixed_wheel_yaw_inertia",
    "fixed_wheel_radius",
    "fixed_wheel_spin_inertia",
    "body_length",
    "body_width",
    "caster",
    "mass",
    "trail",
    "height",
    "spin_inertia",
    "yaw_inertia",
    "rolling_resistance",
    "rolling_resistance_coulomb",
    "swivel_friction",
    "dynamics",
    "swivel_disturbance",
    "method",
    "dt",
    "rtol",
    "atol",
    "type",
    "k_x",
    "k_y",
    "k_theta",
    "track",
    "max_speed",
    "max_yaw_rate",
    "max_wheel_speed",
    "inner",
    "bandwidth",
    "compensate_swivel",
    "kp",
    "ki",
    "max_torque",
    "segments",
    "until",
    "tau",
    "v",
    "start",
    "heading",
    "speed",
    "accel",
    "radius",
    "direction",
    "points",
    "corner_radius",
    "closed",
    "lead",
    "offset",
    "file",
    "rows",
    "x_q",
    "y_q",
    "theta_q",
    "hitch_angle",
    "hitch_angles",
    "psi",
    "v_q",
    "omega_q",
    "omega_n",
    "t_end",
    "jackknife_angle",
    "rate_hz",
    "torque_noise",
    "torque_bias",
    "wheel_radius_mismatch",
    "payload_mass",
    "payload_offset",
    "seed",
    "base",
    "scenario",
    "samples",
    "vary",
    "key",
    "uniform",
    "normal",
    "lognormal",
    "values",
    "linspace",
];

/// Table headers (for splices and duplicate tables).
pub const HEADERS: &[&str] = &[
    "[vehicle]",
    "[vehicle.robot]",
    "[vehicle.trailer]",
    "[vehicle.trailer.caster]",
    "[[vehicle.trailers]]",
    "[vehicle.trailers.caster]",
    "[model]",
    "[integrator]",
    "[control]",
    "[[control.segments]]",
    "[reference]",
    "[initial]",
    "[stop]",
    "[output]",
    "[disturbance]",
    "[[vary]]",
    "[scenario]",
    "[scenario.vehicle]",
    "[scenario.reference]",
    "[scenario.stop]",
    "[vehicle.trailer.caster.extra]",
    "[[reference.rows]]",
    "[a.b.c.d]",
    "[]",
    "[[]]",
    "[ a . b ]",
];

/// Enum spellings (so that mutated files reach past the type checks more often).
pub const WORDS: &[&str] = &[
    "paper",
    "exact",
    "kinematic",
    "rk4",
    "dopri5",
    "kanayama",
    "torque-schedule",
    "velocity-schedule",
    "robot",
    "trailer",
    "ideal",
    "pi",
    "computed-torque",
    "circle",
    "waypoints",
    "figure-eight",
    "lane-change",
    "line",
    "reverse-line",
    "csv",
    "left",
    "right",
    "fixed-casters",
    "four-casters",
    "four-casters-free",
    "paper-fixed-casters",
    "paper-four-casters",
    "paper-four-casters-free",
];

fn is_number_byte(b: u8) -> bool {
    b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E' | b'_')
}

/// Byte ranges of number-looking tokens in `text`.
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i].is_ascii_digit()
            && (i == 0 || !(text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_'))
        {
            let mut start = i;
            if start > 0 && matches!(text[start - 1], b'-' | b'+') {
                start -= 1;
            }
            let mut end = i;
            while end < text.len() && is_number_byte(text[end]) {
                end += 1;
            }
            spans.push((start, end));
            i = end;
        } else {
            i += 1;
        }
    }
    spans
}

/// Byte ranges of values: what follows `= ` up to the end of the line.
fn value_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut line_start = 0;
    for (i, &b) in text
        .iter()
        .enumerate()
        .chain(std::iter::once((text.len(), &b'\n')))
    {
        if b == b'\n' {
            let line = &text[line_start..i];
            if let Some(eq) = line.iter().position(|&c| c == b'=') {
                let mut s = line_start + eq + 1;
                while s < i && text[s] == b' ' {
                    s += 1;
                }
                let e = text[s..i]
                    .iter()
                    .position(|&c| c == b'#')
                    .map_or(i, |p| s + p);
                if s < e {
                    spans.push((s, e));
                }
            }
            line_start = i + 1;
        }
    }
    spans
}

fn line_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut start = 0;
    for (i, &b) in text.iter().enumerate() {
        if b == b'\n' {
            spans.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < text.len() {
        spans.push((start, text.len()));
    }
    spans
}

fn key_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    for (s, e) in line_spans(text) {
        let line = &text[s..e];
        let mut k = 0;
        while k < line.len() && line[k] == b' ' {
            k += 1;
        }
        let mut j = k;
        while j < line.len() && (line[j].is_ascii_alphanumeric() || line[j] == b'_') {
            j += 1;
        }
        if j > k && line[j..].iter().find(|c| **c != b' ') == Some(&b'=') {
            spans.push((s + k, s + j));
        }
    }
    spans
}

fn replace(text: &mut Vec<u8>, (s, e): (usize, usize), with: &[u8]) {
    text.splice(s..e, with.iter().copied());
}

/// A very long string, deep nesting or many entries: the sizes parsers tend to fall over at.
fn big_token(rng: &mut Rng) -> String {
    match rng.below(8) {
        0 => format!("\"{}\"", "A".repeat(1 << rng.below(17))),
        1 => {
            let d = 1 + rng.below(3000);
            format!("{}0{}", "[".repeat(d), "]".repeat(d))
        }
        2 => {
            let d = 1 + rng.below(3000);
            format!("{}1{}", "{a=".repeat(d), "}".repeat(d))
        }
        3 => {
            let n = 1 + rng.below(3000);
            let items: Vec<String> = (0..n).map(|k| format!("{}.0", k)).collect();
            format!("[{}]", items.join(", "))
        }
        4 => {
            let n = 1 + rng.below(500);
            let items: Vec<String> = (0..n).map(|k| format!("[{}.0, {}.5]", k, k)).collect();
            format!("[{}]", items.join(", "))
        }
        5 => format!("\"{}\"", "\\u00e9".repeat(1 << rng.below(12))),
        6 => format!("1{}", "0".repeat(rng.below(400))),
        _ => format!("0.{}1", "0".repeat(rng.below(400))),
    }
}

/// Applies 1–4 random edits to `input`, with `other` (another pool entry) for splices.
pub fn mutate(rng: &mut Rng, input: &[u8], other: &[u8]) -> Vec<u8> {
    let mut text = input.to_vec();
    let edits = 1 + rng.below(4);
    for _ in 0..edits {
        mutate_once(rng, &mut text, other);
        if text.len() > 256 * 1024 {
            text.truncate(256 * 1024);
        }
    }
    text
}

fn mutate_once(rng: &mut Rng, text: &mut Vec<u8>, other: &[u8]) {
    match rng.below(20) {
        // Number substitution from the table (the most useful edit for this schema).
        0..=4 => {
            let spans = number_spans(text);
            if !spans.is_empty() {
                let span = *rng.pick(&spans);
                replace(text, span, rng.pick(NASTY_NUMBERS).as_bytes());
            }
        }
        // A whole value replaced by one of another type or shape.
        5 | 6 => {
            let spans = value_spans(text);
            if !spans.is_empty() {
                let span = *rng.pick(&spans);
                let with = if rng.chance(0.15) {
                    big_token(rng)
                } else if rng.chance(0.3) {
                    format!("\"{}\"", rng.pick(WORDS))
                } else if rng.chance(0.4) {
                    rng.pick(NASTY_NUMBERS).to_string()
                } else {
                    rng.pick(NASTY_VALUES).to_string()
                };
                replace(text, span, with.as_bytes());
            }
        }
        // Key swap / rename.
        7 => {
            let spans = key_spans(text);
            if !spans.is_empty() {
                let span = *rng.pick(&spans);
                let key = if rng.chance(0.1) {
                    format!("\"{}\"", rng.pick(KEYS))
                } else {
                    rng.pick(KEYS).to_string()
                };
                replace(text, span, key.as_bytes());
            }
        }
        // Duplicate a line (duplicate keys, duplicate tables).
        8 => {
            let lines = line_spans(text);
            if !lines.is_empty() {
                let (s, e) = *rng.pick(&lines);
                let line = text[s..e].to_vec();
                let at = rng.pick(&lines).0;
                text.splice(at..at, line);
            }
        }
        // Delete a line.
        9 => {
            let lines = line_spans(text);
            if !lines.is_empty() {
                let span = *rng.pick(&lines);
                replace(text, span, b"");
            }
        }
        // Splice lines from another pool entry.
        10 | 11 => {
            let theirs = line_spans(other);
            let ours = line_spans(text);
            if !theirs.is_empty() {
                let (s, _) = *rng.pick(&theirs);
                let n = 1 + rng.below(6);
                let e = theirs
                    .iter()
                    .filter(|l| l.0 >= s)
                    .take(n)
                    .last()
                    .map_or(s, |l| l.1);
                let piece = other[s..e].to_vec();
                let at = if ours.is_empty() {
                    0
                } else {
                    rng.pick(&ours).0
                };
                text.splice(at..at, piece);
            }
        }
        // Insert a table header, or a key = value line.
        12 => {
            let ours = line_spans(text);
            let at = if ours.is_empty() {
                0
            } else {
                rng.pick(&ours).0
            };
            let line = if rng.chance(0.4) {
                format!("{}\n", rng.pick(HEADERS))
            } else {
                let value = if rng.chance(0.5) {
                    rng.pick(NASTY_NUMBERS).to_string()
                } else {
                    rng.pick(NASTY_VALUES).to_string()
                };
                format!("{} = {}\n", rng.pick(KEYS), value)
            };
            text.splice(at..at, line.into_bytes());
        }
        // Byte flips.
        13 => {
            if !text.is_empty() {
                for _ in 0..1 + rng.below(4) {
                    let i = rng.below(text.len());
                    text[i] ^= 1 << rng.below(8);
                }
            }
        }
        // Interesting bytes.
        14 => {
            let bytes: &[&[u8]] = &[
                b"\0",
                b"\r",
                b"\r\n",
                b"\t",
                b"\"",
                b"'",
                b"[",
                b"]",
                b"{",
                b"}",
                b"=",
                b",",
                b".",
                b"#",
                b"\\",
                b"\xff",
                b"\xc3",
                b"\xef\xbb\xbf",
                b"\xe2\x80\xae",
                b"\n",
                b"\x7f",
                b"\\u",
                b"\"\"\"",
                b"'''",
            ];
            let at = rng.below(text.len() + 1);
            let b = rng.pick(bytes).to_vec();
            text.splice(at..at, b);
        }
        // Delete or duplicate a byte range.
        15 => {
            if !text.is_empty() {
                let s = rng.below(text.len());
                let e = (s + 1 + rng.below(32)).min(text.len());
                if rng.chance(0.5) {
                    text.drain(s..e);
                } else {
                    let piece = text[s..e].to_vec();
                    text.splice(s..s, piece);
                }
            }
        }
        // Arithmetic on a number's digits (off-by-one, sign, scale).
        16 => {
            let spans = number_spans(text);
            if !spans.is_empty() {
                let span = *rng.pick(&spans);
                let token = String::from_utf8_lossy(&text[span.0..span.1]).to_string();
                if let Ok(v) = token.replace('_', "").parse::<f64>() {
                    let new = match rng.below(6) {
                        0 => -v,
                        1 => v * 1e6,
                        2 => v / 1e6,
                        3 => v + 1.0,
                        4 => v - 1.0,
                        _ => v * 10f64.powi(rng.below(600) as i32 - 300),
                    };
                    let s = if new.is_finite() {
                        format!("{new:?}")
                    } else {
                        "inf".into()
                    };
                    replace(text, span, s.as_bytes());
                }
            }
        }
        // A big token somewhere.
        17 => {
            let at = rng.below(text.len() + 1);
            let t = big_token(rng).into_bytes();
            text.splice(at..at, t);
        }
        // Swap two lines.
        18 => {
            let lines = line_spans(text);
            if lines.len() >= 2 {
                let a = rng.below(lines.len());
                let b = rng.below(lines.len());
                let (a, b) = (a.min(b), a.max(b));
                if a != b {
                    let la = text[lines[a].0..lines[a].1].to_vec();
                    let lb = text[lines[b].0..lines[b].1].to_vec();
                    text.splice(lines[b].0..lines[b].1, la);
                    text.splice(lines[a].0..lines[a].1, lb);
                }
            }
        }
        // Replace an enum word.
        _ => {
            let spans = value_spans(text);
            let quoted: Vec<_> = spans
                .into_iter()
                .filter(|&(s, e)| e > s + 1 && text[s] == b'"')
                .collect();
            if !quoted.is_empty() {
                let span = *rng.pick(&quoted);
                replace(text, span, format!("\"{}\"", rng.pick(WORDS)).as_bytes());
            }
        }
    }
}

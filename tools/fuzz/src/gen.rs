//! Structured generators: scenario, sweep and CSV files built from the schema (docs/scenario.md,
//! docs/sweep.md) with plausible values most of the time and values from the nasty tables the
//! rest, so that inputs get past the parser into the resolver and the simulation.

use std::fmt::Write;

use crate::mutate::{NASTY_NUMBERS, NASTY_VALUES};
use crate::rng::Rng;

/// A float in TOML spelling: usually in [lo, hi], sometimes a nasty number, rarely another type.
pub fn number(rng: &mut Rng, lo: f64, hi: f64) -> String {
    let r = rng.unit();
    if r < 0.94 {
        let v = rng.range(lo, hi);
        // Round to a few digits half the time (round numbers hit exact boundaries).
        if hi - lo >= 1.0 && rng.chance(0.5) {
            format!("{:?}", (v * 100.0).round() / 100.0)
        } else {
            format!("{v:?}")
        }
    } else if r < 0.99 {
        rng.pick(NASTY_NUMBERS).to_string()
    } else {
        rng.pick(NASTY_VALUES).to_string()
    }
}

fn word(rng: &mut Rng, choices: &[&str]) -> String {
    if rng.chance(0.97) {
        format!("\"{}\"", rng.pick(choices))
    } else {
        rng.pick(NASTY_VALUES).to_string()
    }
}

fn boolean(rng: &mut Rng) -> String {
    if rng.chance(0.97) {
        rng.pick(&["true", "false"]).to_string()
    } else {
        rng.pick(NASTY_VALUES).to_string()
    }
}

fn pair(rng: &mut Rng, lo: f64, hi: f64) -> String {
    match rng.below(100) {
        0 => format!("[{}]", number(rng, lo, hi)),
        1 => format!(
            "[{}, {}, {}]",
            number(rng, lo, hi),
            number(rng, lo, hi),
            number(rng, lo, hi)
        ),
        2 => "[]".into(),
        _ => format!("[{}, {}]", number(rng, lo, hi), number(rng, lo, hi)),
    }
}

fn list(rng: &mut Rng, n: usize, lo: f64, hi: f64) -> String {
    let items: Vec<String> = (0..n).map(|_| number(rng, lo, hi)).collect();
    format!("[{}]", items.join(", "))
}

/// (key, lo, hi) of the robot's numeric keys.
const ROBOT_KEYS: &[(&str, f64, f64)] = &[
    ("body_mass", 0.0, 100.0),
    ("com_offset", -1.0, 1.0),
    ("body_inertia", 0.0, 10.0),
    ("wheel_mass", 0.0, 5.0),
    ("wheel_radius", 0.0, 0.5),
    ("wheel_separation", 0.0, 1.0),
    ("wheel_spin_inertia", 0.0, 0.1),
    ("wheel_yaw_inertia", 0.0, 0.1),
    ("hitch_offset", -1.0, 1.5),
    ("wheel_friction", 0.0, 1.0),
    ("length", 0.0, 2.0),
    ("width", 0.0, 2.0),
];

const TRAILER_KEYS: &[(&str, f64, f64)] = &[
    ("body_mass", 0.0, 100.0),
    ("com_offset", -1.0, 1.0),
    ("body_inertia", 0.0, 10.0),
    ("hitch_offset", -1.0, 1.0),
    ("hitch_to_axle", -0.5, 2.0),
    ("length", 0.0, 2.0),
    ("width", 0.0, 2.0),
    ("fixed_wheel_mass", 0.0, 5.0),
    ("fixed_wheel_yaw_inertia", 0.0, 0.1),
    ("fixed_wheel_radius", 0.0, 0.5),
    ("fixed_wheel_spin_inertia", 0.0, 0.1),
    ("body_length", 0.0, 2.0),
    ("body_width", 0.0, 2.0),
];

const CASTER_KEYS: &[(&str, f64, f64)] = &[
    ("mass", 0.0, 2.0),
    ("trail", -0.01, 0.2),
    ("height", 0.0, 0.3),
    ("wheel_radius", 0.0, 0.2),
    ("spin_inertia", 0.0, 0.01),
    ("yaw_inertia", 0.0, 0.01),
    ("rolling_resistance", 0.0, 2.0),
    ("rolling_resistance_coulomb", 0.0, 2.0),
    ("swivel_friction", 0.0, 1.0),
];

const LAYOUTS: &[&str] = &["fixed-casters", "four-casters", "four-casters-free"];

fn some_keys(rng: &mut Rng, out: &mut String, keys: &[(&str, f64, f64)], p: f64) {
    for &(key, lo, hi) in keys {
        if rng.chance(p) {
            let _ = writeln!(out, "{key} = {}", number(rng, lo, hi));
        }
    }
}

fn trailer_body(rng: &mut Rng, out: &mut String, caster_header: &str) {
    if rng.chance(0.4) {
        let _ = writeln!(out, "layout = {}", word(rng, LAYOUTS));
    }
    some_keys(rng, out, TRAILER_KEYS, 0.12);
    if rng.chance(0.3) {
        let _ = writeln!(out, "{caster_header}");
        some_keys(rng, out, CASTER_KEYS, 0.2);
    }
}

/// The `[vehicle]`, `[model]`, … tables of a scenario, with every table under `prefix` (""
/// or "scenario." for an inline sweep base).
pub fn scenario_tables(rng: &mut Rng, prefix: &str, trailers: &mut usize) -> String {
    let mut s = String::new();
    let p = prefix;
    if rng.chance(0.1) {
        let name = if rng.chance(0.9) {
            "\"fuzz\"".to_string()
        } else {
            rng.pick(NASTY_VALUES).to_string()
        };
        if p.is_empty() {
            let _ = writeln!(s, "name = {name}");
        }
    }
    // [vehicle]
    let _ = writeln!(s, "[{p}vehicle]");
    if rng.chance(0.8) {
        let _ = writeln!(
            s,
            "preset = {}",
            word(
                rng,
                &[
                    "paper-fixed-casters",
                    "paper-four-casters",
                    "paper-four-casters-free",
                    "fixed-casters",
                    "four-casters",
                    "four-casters-free",
                ]
            )
        );
    }
    if rng.chance(0.3) {
        let _ = writeln!(s, "[{p}vehicle.robot]");
        some_keys(rng, &mut s, ROBOT_KEYS, 0.15);
    }
    *trailers = 1;
    match rng.below(10) {
        0..=3 => {}
        4..=6 => {
            let _ = writeln!(s, "[{p}vehicle.trailer]");
            trailer_body(rng, &mut s, &format!("[{p}vehicle.trailer.caster]"));
        }
        _ => {
            let n = match rng.below(20) {
                0 => 0,
                1 => 4 + rng.below(3),
                _ => 1 + rng.below(3),
            };
            *trailers = n.max(1);
            for _ in 0..n {
                let _ = writeln!(s, "[[{p}vehicle.trailers]]");
                trailer_body(rng, &mut s, &format!("[{p}vehicle.trailers.caster]"));
            }
        }
    }
    // [model]
    let dynamics = *rng.pick(&["paper", "exact", "kinematic"]);
    if rng.chance(0.8) {
        let _ = writeln!(s, "[{p}model]");
        let _ = writeln!(s, "dynamics = {}", word(rng, &[dynamics]));
        if rng.chance(0.4) {
            let _ = writeln!(s, "swivel_disturbance = {}", boolean(rng));
        }
    }
    // [integrator]
    let mut dt = 1e-3;
    if rng.chance(0.5) {
        let _ = writeln!(s, "[{p}integrator]");
        if rng.chance(0.5) {
            let _ = writeln!(s, "method = {}", word(rng, &["rk4", "dopri5"]));
        }
        if rng.chance(0.6) {
            let text = match rng.below(4) {
                0 => "0.01".to_string(),
                1 => "0.002".to_string(),
                2 => "0.005".to_string(),
                _ => number(rng, 1e-4, 0.05),
            };
            dt = text.parse().unwrap_or(1e-3);
            let _ = writeln!(s, "dt = {text}");
        }
        if rng.chance(0.2) {
            let _ = writeln!(s, "rtol = {}", number(rng, 1e-12, 1e-3));
        }
        if rng.chance(0.2) {
            let _ = writeln!(s, "atol = {}", number(rng, 1e-14, 1e-3));
        }
    }
    // [control]: keys mostly those the type (and inner loop) takes; 3 % of the time any key.
    let control = *rng.pick(&["kanayama", "torque-schedule", "velocity-schedule"]);
    let _ = writeln!(s, "[{p}control]");
    let _ = writeln!(s, "type = {}", word(rng, &[control]));
    let inner = *rng.pick(&["ideal", "pi", "computed-torque"]);
    let sloppy = rng.chance(0.03);
    let takes = |key: &str| -> bool {
        let limits = ["max_speed", "max_yaw_rate", "max_wheel_speed"].contains(&key);
        let inner_key = match key {
            "inner" | "max_torque" => true,
            "bandwidth" | "compensate_swivel" => inner == "computed-torque",
            "kp" | "ki" => inner == "pi",
            _ => false,
        };
        match control {
            "kanayama" => ["k_x", "k_y", "k_theta", "track"].contains(&key) || limits || inner_key,
            "velocity-schedule" => limits || inner_key,
            _ => key == "max_torque",
        }
    };
    if (takes("inner") || sloppy) && rng.chance(0.5) {
        let _ = writeln!(s, "inner = {}", word(rng, &[inner]));
    }
    for (key, lo, hi) in [
        ("k_x", 0.0, 20.0),
        ("k_y", 0.0, 50.0),
        ("k_theta", 0.0, 20.0),
        ("max_speed", 0.0, 3.0),
        ("max_yaw_rate", 0.0, 5.0),
        ("max_wheel_speed", 0.0, 50.0),
        ("bandwidth", 0.0, 100.0),
        ("kp", 0.0, 50.0),
        ("ki", 0.0, 500.0),
        ("max_torque", 0.0, 100.0),
    ] {
        if (takes(key) || sloppy) && rng.chance(0.15) {
            let _ = writeln!(s, "{key} = {}", number(rng, lo, hi));
        }
    }
    if (takes("track") || sloppy) && rng.chance(0.3) {
        let _ = writeln!(s, "track = {}", word(rng, &["robot", "trailer"]));
    }
    if (takes("compensate_swivel") || sloppy) && rng.chance(0.3) {
        let _ = writeln!(s, "compensate_swivel = {}", boolean(rng));
    }
    if control != "kanayama" || sloppy {
        let n = if rng.chance(0.03) {
            0
        } else {
            1 + rng.below(4)
        };
        let mut until = 0.0;
        let segments: Vec<String> = (0..n)
            .map(|_| {
                until += rng.range(0.0, 0.5);
                let until_text = if rng.chance(0.95) {
                    format!("{until:?}")
                } else {
                    number(rng, -1.0, 2.0)
                };
                let key = match (control, rng.below(50)) {
                    (_, 0) => "tau = [1.0, 1.0], v",
                    ("torque-schedule", _) => "tau",
                    _ => "v",
                };
                format!(
                    "{{ until = {until_text}, {key} = {} }}",
                    pair(rng, -1.0, 1.0)
                )
            })
            .collect();
        let _ = writeln!(s, "segments = [{}]", segments.join(", "));
    }
    // [reference]: likewise, the keys of its type.
    if control == "kanayama" || rng.chance(0.05) {
        let _ = writeln!(s, "[{p}reference]");
        let kind = *rng.pick(&[
            "circle",
            "waypoints",
            "figure-eight",
            "lane-change",
            "line",
            "reverse-line",
            "csv",
        ]);
        let _ = writeln!(s, "type = {}", word(rng, &[kind]));
        let motion = ["start", "heading", "speed", "accel"];
        let sloppy = rng.chance(0.03);
        let takes = |key: &str| -> bool {
            sloppy
                || match kind {
                    "circle" => motion.contains(&key) || key == "radius" || key == "direction",
                    "figure-eight" => motion.contains(&key) || key == "radius",
                    "waypoints" => {
                        ["points", "corner_radius", "closed", "speed", "accel"].contains(&key)
                    }
                    "lane-change" => {
                        motion.contains(&key) || ["lead", "length", "offset"].contains(&key)
                    }
                    "csv" => key == "file" || key == "rows",
                    _ => motion.contains(&key),
                }
        };
        for (key, lo, hi) in [
            ("heading", -4.0, 4.0),
            ("speed", -0.5, 2.0),
            ("accel", -0.1, 1.0),
            ("radius", -1.0, 20.0),
            ("corner_radius", -0.1, 2.0),
            ("lead", -0.1, 2.0),
            ("length", -1.0, 20.0),
            ("offset", -3.0, 3.0),
        ] {
            if takes(key) && rng.chance(0.3) {
                let _ = writeln!(s, "{key} = {}", number(rng, lo, hi));
            }
        }
        if takes("start") && rng.chance(0.3) {
            let _ = writeln!(s, "start = {}", pair(rng, -5.0, 5.0));
        }
        if takes("direction") && rng.chance(0.3) {
            let _ = writeln!(s, "direction = {}", word(rng, &["left", "right"]));
        }
        if takes("closed") && rng.chance(0.3) {
            let _ = writeln!(s, "closed = {}", boolean(rng));
        }
        if kind == "waypoints" && rng.chance(0.97) || sloppy && rng.chance(0.3) {
            let n = rng.below(7);
            let points: Vec<String> = (0..n).map(|_| pair(rng, -10.0, 10.0)).collect();
            let _ = writeln!(s, "points = [{}]", points.join(", "));
        }
        if kind == "csv" {
            if rng.chance(0.7) {
                let _ = writeln!(s, "file = \"ref.csv\"");
            } else if rng.chance(0.9) {
                let n = rng.below(6);
                let mut t = 0.0;
                let rows: Vec<String> = (0..n)
                    .map(|_| {
                        t += rng.range(-0.1, 0.5);
                        let cols = if rng.chance(0.8) { 6 } else { 3 + rng.below(5) };
                        let mut row = vec![format!("{t:?}")];
                        row.extend((1..cols).map(|_| number(rng, -2.0, 2.0)));
                        format!("[{}]", row.join(", "))
                    })
                    .collect();
                let _ = writeln!(s, "rows = [{}]", rows.join(", "));
            }
        }
    }
    // [initial]
    if rng.chance(0.4) {
        let _ = writeln!(s, "[{p}initial]");
        for (key, lo, hi) in [
            ("x_q", -5.0, 5.0),
            ("y_q", -5.0, 5.0),
            ("theta_q", -4.0, 4.0),
            ("hitch_angle", -2.0, 2.0),
            ("v_q", -1.0, 1.0),
            ("omega_q", -1.0, 1.0),
        ] {
            if rng.chance(0.2) {
                let _ = writeln!(s, "{key} = {}", number(rng, lo, hi));
            }
        }
        let n = *trailers;
        for (key, count, lo, hi) in [
            ("hitch_angles", n, -2.0, 2.0),
            ("psi", 4 * n, -4.0, 4.0),
            ("omega_n", n, -1.0, 1.0),
        ] {
            if rng.chance(0.15) {
                let count = if rng.chance(0.8) { count } else { rng.below(9) };
                let _ = writeln!(s, "{key} = {}", list(rng, count, lo, hi));
            }
        }
    }
    // [stop]: t_end keeps most runs short (the driver only runs ≤ 20 000 ticks anyway).
    if rng.chance(0.9) {
        let _ = writeln!(s, "[{p}stop]");
        if rng.chance(0.9) {
            let t = if rng.chance(0.9) {
                format!("{:?}", (rng.range(0.0, 20.0 * dt) * 1e4).round() / 1e4)
            } else {
                number(rng, -1.0, 100.0)
            };
            let _ = writeln!(s, "t_end = {t}");
        }
        if rng.chance(0.2) {
            let _ = writeln!(s, "jackknife_angle = {}", number(rng, -0.5, 3.5));
        }
    }
    if rng.chance(0.2) {
        let _ = writeln!(s, "[{p}output]");
        let rate = match rng.below(3) {
            0 => "10.0".to_string(),
            1 => "1000.0".to_string(),
            _ => number(rng, 0.0, 2000.0),
        };
        let _ = writeln!(s, "rate_hz = {rate}");
    }
    if rng.chance(0.2) {
        let _ = writeln!(s, "[{p}disturbance]");
        for (key, lo, hi) in [
            ("torque_noise", -0.1, 2.0),
            ("wheel_radius_mismatch", -1.2, 0.5),
            ("payload_mass", -1.0, 50.0),
            ("payload_offset", -1.0, 1.0),
        ] {
            if rng.chance(0.4) {
                let _ = writeln!(s, "{key} = {}", number(rng, lo, hi));
            }
        }
        if rng.chance(0.3) {
            let _ = writeln!(s, "torque_bias = {}", pair(rng, -1.0, 1.0));
        }
        if rng.chance(0.3) {
            let seed = match rng.below(3) {
                0 => rng.next_u64().to_string(),
                1 => (rng.next_u64() >> 1).to_string(),
                _ => rng.pick(NASTY_NUMBERS).to_string(),
            };
            let _ = writeln!(s, "seed = {seed}");
        }
    }
    s
}

pub fn scenario(rng: &mut Rng) -> String {
    let mut trailers = 1;
    scenario_tables(rng, "", &mut trailers)
}

/// Dotted keys a sweep may vary (valid ones, wrong ones, malformed ones).
const SWEEP_KEYS: &[&str] = &[
    "vehicle.trailer.caster.trail",
    "vehicle.robot.hitch_offset",
    "vehicle.trailer.hitch_to_axle",
    "vehicle.trailer.body_mass",
    "vehicle.trailers[0].caster.trail",
    "vehicle.trailers[1].hitch_to_axle",
    "vehicle.trailers[2].layout",
    "vehicle.trailers[99].width",
    "vehicle.trailers[18446744073709551615].width",
    "vehicle.trailers[-1].width",
    "vehicle.trailers[].width",
    "vehicle.trailers[0]",
    "vehicle.preset",
    "vehicle",
    "model.dynamics",
    "model.swivel_disturbance",
    "integrator.dt",
    "integrator.method",
    "control.type",
    "control.k_x",
    "control.segments[0].until",
    "reference.radius",
    "reference.speed",
    "reference.points[1]",
    "initial.hitch_angle",
    "initial.hitch_angles",
    "stop.t_end",
    "output.rate_hz",
    "disturbance.seed",
    "disturbance.torque_noise",
    "name",
    "nonexistent.key",
    "",
    ".",
    "a..b",
    "vehicle.robot.",
    "[0]",
    "vehicle.trailer.caster.trail.deeper",
];

pub fn sweep(rng: &mut Rng) -> String {
    let mut s = String::new();
    let mut trailers = 1;
    let inline = rng.chance(0.5);
    match rng.below(20) {
        0 => {} // neither
        1 => {
            let _ = writeln!(s, "base = \"base.toml\"");
            let tables = scenario_tables(rng, "scenario.", &mut trailers);
            s.push_str(&tables);
        }
        _ if !inline => {
            let base = *rng.pick(&["base.toml", "dir/base.toml", "../x/base.toml", "", "/"]);
            let _ = writeln!(s, "base = \"{base}\"");
        }
        _ => {}
    }
    if rng.chance(0.7) {
        let samples = match rng.below(10) {
            0 => rng.pick(NASTY_NUMBERS).to_string(),
            1 => "0".into(),
            _ => (1 + rng.below(5)).to_string(),
        };
        let _ = writeln!(s, "samples = {samples}");
    }
    if rng.chance(0.5) {
        let seed = match rng.below(3) {
            0 => rng.next_u64().to_string(),
            1 => (rng.next_u64() >> 1).to_string(),
            _ => rng.pick(NASTY_NUMBERS).to_string(),
        };
        let _ = writeln!(s, "seed = {seed}");
    }
    let axes = rng.below(5);
    for _ in 0..axes {
        let _ = writeln!(s, "[[vary]]");
        let key = *rng.pick(SWEEP_KEYS);
        let _ = writeln!(s, "key = \"{key}\"");
        let kinds = if rng.chance(0.05) { 2 } else { 1 };
        for _ in 0..kinds {
            match rng.below(5) {
                0 => {
                    let _ = writeln!(s, "uniform = {}", pair(rng, -1.0, 2.0));
                }
                1 => {
                    let _ = writeln!(s, "normal = {}", pair(rng, -1.0, 2.0));
                }
                2 => {
                    let _ = writeln!(s, "lognormal = {}", pair(rng, -5.0, 3.0));
                }
                3 => {
                    let n = if rng.chance(0.05) {
                        0
                    } else {
                        1 + rng.below(5)
                    };
                    let values: Vec<String> = (0..n)
                        .map(|_| match rng.below(6) {
                            0 => format!("\"{}\"", rng.pick(crate::mutate::WORDS)),
                            1 => rng.pick(NASTY_VALUES).to_string(),
                            _ => number(rng, -1.0, 2.0),
                        })
                        .collect();
                    let _ = writeln!(s, "values = [{}]", values.join(", "));
                }
                _ => {
                    let count = match rng.below(12) {
                        0 => rng.pick(NASTY_NUMBERS).to_string(),
                        1 => "0".into(),
                        2 => (rng.next_u64() >> (1 + rng.below(63))).to_string(),
                        _ => (1 + rng.below(6)).to_string(),
                    };
                    let _ = writeln!(
                        s,
                        "linspace = [{}, {}, {count}]",
                        number(rng, -1.0, 2.0),
                        number(rng, -1.0, 2.0)
                    );
                }
            }
        }
    }
    if inline {
        let tables = scenario_tables(rng, "scenario.", &mut trailers);
        s.push_str(&tables);
    }
    s
}

fn csv_cell(rng: &mut Rng, lo: f64, hi: f64) -> String {
    // Mostly numbers: one bad cell spoils the file, and the file should often load.
    match if rng.chance(0.97) { 99 } else { rng.below(14) } {
        0 => "".into(),
        1 => "nan".into(),
        2 => "inf".into(),
        3 => "-inf".into(),
        4 => "1e400".into(),
        5 => "-0".into(),
        6 => "0x10".into(),
        7 => " 1 ".into(),
        8 => "1,5".into(),
        9 => "\"1\"".into(),
        10 => "1e-320".into(),
        11 => "infinity".into(),
        12 => "NaN".into(),
        13 => "é".into(),
        _ => {
            let v = rng.range(lo, hi);
            if rng.chance(0.5) {
                format!("{:?}", (v * 1000.0).round() / 1000.0)
            } else {
                format!("{v}")
            }
        }
    }
}

/// A reference CSV: a header naming some of t, x, y, theta, v, omega (any order and case,
/// sometimes missing or repeated ones, extra columns) and rows of mostly increasing times.
pub fn csv(rng: &mut Rng) -> String {
    let mut names: Vec<String> = ["t", "x", "y", "theta", "v", "omega"]
        .iter()
        .enumerate()
        .filter(|(i, _)| rng.chance(if *i < 3 { 0.97 } else { 0.7 }))
        .map(|(_, s)| s)
        .map(|s| s.to_string())
        .collect();
    if rng.chance(0.2) {
        names.push(
            rng.pick(&["extra", "t", "X", " y ", "", "time", "θ"])
                .to_string(),
        );
    }
    for i in (1..names.len()).rev() {
        if rng.chance(0.3) {
            let j = rng.below(i + 1);
            names.swap(i, j);
        }
    }
    if rng.chance(0.2) {
        for n in names.iter_mut() {
            *n = n.to_uppercase();
        }
    }
    let eol = if rng.chance(0.1) { "\r\n" } else { "\n" };
    let mut s = String::new();
    if rng.chance(0.05) {
        s.push('\u{feff}');
    }
    if rng.chance(0.2) {
        let _ = write!(s, "# a reference{eol}");
    }
    let _ = write!(
        s,
        "{}{eol}",
        names.join(if rng.chance(0.1) { " , " } else { "," })
    );
    let rows = match rng.below(10) {
        0 => 0,
        1 => 1,
        2 => 2 + rng.below(2000),
        _ => 2 + rng.below(30),
    };
    let mut t = rng.range(-1.0, 1.0);
    for _ in 0..rows {
        t += match rng.below(300) {
            0 => 0.0,
            1 => -0.1,
            2 => 1e-300,
            _ => rng.range(1e-3, 0.5),
        };
        let cells: Vec<String> = names
            .iter()
            .map(|n| {
                if n.trim().eq_ignore_ascii_case("t") && rng.chance(0.995) {
                    format!("{t:?}")
                } else {
                    csv_cell(rng, -5.0, 5.0)
                }
            })
            .collect();
        let mut cells = cells;
        if rng.chance(0.005) {
            cells.pop();
        }
        if rng.chance(0.01) {
            cells.push("9".into());
        }
        let _ = write!(s, "{}{eol}", cells.join(","));
        if rng.chance(0.02) {
            let _ = write!(s, "{eol}");
        }
    }
    s
}

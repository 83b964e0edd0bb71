//! What a user reads when a scenario is wrong, through the public API: the parser's messages in
//! human words, short escaped excerpts, the reference CSV's limits, and the vehicle's keys (named
//! in an error, and costing nothing when the values are valid).

use std::alloc::{GlobalAlloc, Layout as MemoryLayout, System};
use std::cell::Cell;

use ttmr_core::input::MAX_CSV_ROWS;
use ttmr_core::scenario::decode_utf8;
use ttmr_core::scenario::parse_reference_csv;
use ttmr_core::vehicle::{Layout, Vehicle};
use ttmr_core::Scenario;

/// The system allocator, counting this thread's allocations (tests run on their own threads).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is passed on to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: MemoryLayout) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        System.alloc(layout)
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: MemoryLayout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Allocations made on this thread so far.
fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

fn message(text: &str) -> String {
    Scenario::from_toml_str(text)
        .expect_err("the scenario is wrong")
        .locate(text, "s.toml")
        .to_string()
}

#[test]
fn the_parser_is_rewritten_in_human_words_keeping_file_line_column() {
    let cases = [
        (
            "[vehicle]\npreset = \"paper-fixed-casters\"\npreset = \"paper-four-casters\"\n",
            "s.toml:3:1: duplicate key `preset` in [vehicle] (first given on line 2): a key may \
             be given once",
        ),
        (
            "vehicle = \"paper-four-casters\"\n",
            "s.toml:1:11: vehicle = \"paper-four-casters\": expected a table [vehicle] with the \
             keys preset, robot, trailer, trailers",
        ),
        (
            "[control]\nsegments = [{ until = 1.0, tau = [1.0, 1.0], x = 2 }]\n",
            "s.toml:2:46: unknown field `x` in [control.segments[0]], expected one of `until`, \
             `tau`, `v`",
        ),
        (
            "[stop]\nt_end = 2026-12-15T18:00:00Z\n",
            "s.toml:2:9: stop.t_end = 2026-12-15T18:00:00Z: invalid type: a date/time, expected f64",
        ),
        (
            "[integrator]\nmethod = \"euler\"\n",
            "s.toml:2:10: unknown value \"euler\" for integrator.method, expected one of \"rk4\", \
             \"dopri5\"",
        ),
        (
            "[control]\ntrack = true\n",
            "s.toml:2:9: control.track = true: expected one of \"robot\", \"trailer\"",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(message(text), expected, "for {text:?}");
    }
}

#[test]
fn values_are_quoted_short_and_escaped() {
    let text = format!(
        "name = 3\n[model]\ndynamics = \"{}\\u001b[2J\"\n",
        "p".repeat(500)
    );
    let m = message(&text);
    assert!(m.len() < 300, "{m}");
    assert!(m.contains("unknown value \"ppp") && m.contains('…'), "{m}");
    assert!(!m.contains('\u{1b}'), "{m}");
    let m = message("[reference]\ntype = \"circle\"\n\"bell\\u0007\" = 1\n");
    assert!(
        m.contains("unknown field `bell\\u{7}` in [reference]"),
        "{m}"
    );
}

#[test]
fn invalid_utf8_names_line_column_and_byte() {
    let error = decode_utf8(b"[reference]\ntype = \"\xfeline\"\n".to_vec(), "s.toml").unwrap_err();
    assert_eq!(
        error.to_string(),
        "s.toml:2:9: invalid UTF-8 (byte 0xfe at byte offset 20); the file must be UTF-8 text"
    );
}

#[test]
fn a_reference_csv_quotes_short_escaped_cells_and_has_a_row_limit() {
    let long = format!("t,x,y\n0,{}\u{1b}[31m,0\n", "9".repeat(300));
    let message = parse_reference_csv(&long).unwrap_err();
    assert!(message.starts_with("line 2: \"999"), "{message}");
    assert!(
        message.len() < 120 && !message.contains('\u{1b}'),
        "{message}"
    );
    let header = format!("{}\n", "a".repeat(10_000));
    let message = parse_reference_csv(&header).unwrap_err();
    assert!(message.len() < 200, "{message}");

    let mut rows = String::from("t,x,y\n");
    for i in 0..=MAX_CSV_ROWS {
        rows += &format!("{i},0,0\n");
    }
    let message = parse_reference_csv(&rows).unwrap_err();
    assert_eq!(
        message,
        format!(
            "has more than {MAX_CSV_ROWS} rows, the most a reference CSV may have (line {})",
            MAX_CSV_ROWS + 2
        )
    );
    let fits: String = rows
        .lines()
        .take(MAX_CSV_ROWS + 1)
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(
        parse_reference_csv(&fits).map(|r| r.len()),
        Ok(MAX_CSV_ROWS)
    );
}

#[test]
fn a_valid_vehicle_is_checked_without_a_string_and_a_bad_value_is_named_by_its_key() {
    // A sweep or a fit builds thousands of vehicles: their keys are formatted only for an error
    // (formatting them all cost 80 % of building a simulation).
    let mut chain = Vehicle::paper(Layout::FourCasters);
    let mut second = Vehicle::paper(Layout::FixedCasters).trailers[0].clone();
    second.hitch_offset = 0.3;
    chain.trailers.push(second.clone());
    chain.trailers.push(second);
    for vehicle in [
        Vehicle::paper(Layout::FixedCasters),
        Vehicle::paper(Layout::FourCasters),
        chain.clone(),
    ] {
        let before = allocations();
        let outcome = vehicle.validate();
        let made = allocations() - before;
        assert!(outcome.is_ok(), "{outcome:?}");
        assert_eq!(
            made, 0,
            "validating a valid vehicle made {made} allocations"
        );
    }
    let mut one = Vehicle::paper(Layout::FixedCasters);
    one.trailers[0].body_mass = -3.0;
    chain.trailers[1].hitch_offset = f64::NAN;
    let mut robot = Vehicle::paper(Layout::FixedCasters);
    robot.robot.wheel_friction = -1.0;
    let cases = [
        (one, "vehicle.trailer.body_mass = -3: must be > 0 kg"),
        (
            chain,
            "vehicle.trailers[1].hitch_offset = NaN: must be > 0 m (behind the previous \
             trailer's n)",
        ),
        (
            robot,
            "vehicle.robot.wheel_friction = -1: must be ≥ 0 N·m·s",
        ),
    ];
    for (vehicle, expected) in cases {
        let error = vehicle.validate().expect_err("a bad value");
        assert_eq!(error.to_string(), expected);
    }
    let mut chain = Vehicle::paper(Layout::FixedCasters);
    let mut second = chain.trailers[0].clone();
    second.hitch_offset = 0.3;
    second.caster.trail = 0.0;
    chain.trailers.push(second);
    assert_eq!(
        chain.validate().expect_err("a bad trail").to_string(),
        "vehicle.trailers[1].caster.trail = 0: must be ≥ 1e-6 m (the wheel must trail its \
         kingpin; Ψ̇ divides by d_cw)"
    );
}

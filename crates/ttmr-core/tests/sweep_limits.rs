//! Sweep arithmetic and validation: a run count that overflows or exceeds the limit is an error
//! that writes the product out, a huge `linspace` takes no memory, a key varied twice is an
//! error naming both entries, and a base scenario over the size limit is refused.

use std::time::Instant;

use ttmr_core::input::MAX_TOML_BYTES;
use ttmr_core::sweep::{Sweep, DEFAULT_MAX_RUNS};

const BASE: &str = "[reference]\ntype = \"line\"\n[stop]\nt_end = 0.1\n";

fn sweep(text: &str) -> Result<Sweep, ttmr_core::Error> {
    let text = format!("base = \"base.toml\"\n{text}");
    Sweep::from_toml_str(&text, "study.toml", &|_| Ok(BASE.to_string()))
}

fn axes(count: &str, n: usize) -> String {
    let keys = [
        "vehicle.robot.hitch_offset",
        "vehicle.robot.body_mass",
        "vehicle.trailer.body_mass",
        "vehicle.trailer.hitch_to_axle",
    ];
    keys[..n]
        .iter()
        .map(|key| format!("[[vary]]\nkey = \"{key}\"\nlinspace = [1.0, 2.0, {count}]\n"))
        .collect()
}

#[test]
fn two_to_the_64_runs_is_an_error_that_writes_the_product_out() {
    let started = Instant::now();
    let message = sweep(&axes("65536", 4)).unwrap_err().to_string();
    assert_eq!(
        message,
        format!(
            "study.toml: the sweep has 65536 × 65536 × 65536 × 65536 = 1.8e19 runs, more than \
             the limit of {DEFAULT_MAX_RUNS} (the default; a sweep file may raise it with \
             max_runs = N)"
        )
    );
    assert!(started.elapsed().as_secs_f64() < 1.0);
}

#[test]
fn a_count_that_fits_but_exceeds_the_limit_is_an_error() {
    let message = sweep(&format!("samples = 11\n{}", axes("1000", 2)))
        .unwrap_err()
        .to_string();
    assert!(
        message
            .contains("1000 × 1000 × 11 samples = 11000000 runs, more than the limit of 10000000"),
        "{message}"
    );
    let message = sweep("samples = 18446744073709551615\n")
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("18446744073709551615 samples = 18446744073709551615 runs"),
        "{message}"
    );
}

#[test]
fn a_linspace_near_2_to_the_63_is_an_error_not_a_panic() {
    let started = Instant::now();
    let message = sweep(&axes("9223372036854775807", 1))
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("the sweep has 9223372036854775807 runs, more than"),
        "{message}"
    );
    assert!(started.elapsed().as_secs_f64() < 1.0);
}

#[test]
fn max_runs_raises_the_limit_and_a_long_linspace_is_computed_lazily() {
    let text = format!("max_runs = 20000000\n{}", axes("20000000", 1));
    let started = Instant::now();
    let s = sweep(&text).expect("sweep");
    assert_eq!(s.len(), 20_000_000);
    assert_eq!(s.max_runs(), 20_000_000);
    assert_eq!(s.parameters(0)[0].as_float(), Some(1.0));
    assert_eq!(s.parameters(19_999_999)[0].as_float(), Some(2.0));
    assert!(
        started.elapsed().as_secs_f64() < 1.0,
        "the axis was materialised"
    );
    // The self-contained form keeps the linspace (not 2·10⁷ values) and the limit.
    let toml = s.to_toml_string().expect("toml");
    assert!(toml.len() < 10_000, "{} bytes", toml.len());
    let back = Sweep::from_toml_str(&toml, "<toml>", &|_| unreachable!()).expect("reads back");
    assert_eq!((back.len(), back.keys()), (s.len(), s.keys()));
    assert_eq!(back.parameters(12_345_678), s.parameters(12_345_678));
    assert_eq!(back.max_runs(), 20_000_000);
    // Too small a limit is an error that says where it came from.
    let message = sweep(&format!("max_runs = 2\n{}", axes("3", 1)))
        .unwrap_err()
        .to_string();
    assert!(
        message.ends_with("limit of 2 (max_runs in the sweep file)"),
        "{message}"
    );
}

#[test]
fn a_key_varied_twice_names_both_entries() {
    let message = sweep(
        "[[vary]]\nkey = \"vehicle.robot.body_mass\"\nvalues = [40.0]\n\
         [[vary]]\nkey = \"control.inner\"\nvalues = [\"pi\"]\n\
         [[vary]]\nkey = \"vehicle.robot.body_mass\"\nuniform = [40.0, 60.0]\n",
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        message,
        "study.toml:9:1: vary[2].key = \"vehicle.robot.body_mass\": is varied twice, by vary[0] \
         and vary[2]; give each key one [[vary]] entry (values = [...] lists several values)"
    );
}

#[test]
fn a_wrong_choice_of_a_varied_key_lists_the_choices() {
    let message = sweep("[[vary]]\nkey = \"model.dynamics\"\nvalues = [3]\n")
        .unwrap_err()
        .to_string();
    assert!(
        message.ends_with(
            "is not a scenario key that takes this value: model.dynamics: expected one of \
             \"paper\", \"exact\", \"kinematic\""
        ),
        "{message}"
    );
}

#[test]
fn a_base_over_the_size_limit_is_refused() {
    let big = format!("{BASE}# {}\n", "x".repeat(MAX_TOML_BYTES as usize));
    let message = Sweep::from_toml_str("base = \"big.toml\"\n", "study.toml", &|_| Ok(big.clone()))
        .unwrap_err()
        .to_string();
    assert_eq!(
        message,
        "study.toml:1:1: base = \"big.toml\": is 16.0 MiB (16777264 bytes), more than the 16 MiB \
         (16777216 bytes) a scenario file may have"
    );
}

#[cfg(feature = "parallel")]
#[test]
fn more_threads_than_the_limit_is_an_error_before_any_starts() {
    use ttmr_core::sweep::{thread_pool, MAX_THREADS};
    let message = thread_pool(Some(MAX_THREADS + 1)).unwrap_err().to_string();
    assert!(
        message.contains("threads") && message.contains("257") && message.contains("at most 256"),
        "{message}"
    );
    assert!(thread_pool(Some(usize::MAX)).is_err());
    assert_eq!(thread_pool(Some(2)).unwrap().current_num_threads(), 2);
}

//! Smoke run of the fuzz targets of tools/fuzz (docs/fuzzing.md) inside the test suite: a few
//! thousand inputs per target, generated and mutated exactly as `ttmr-fuzz` does (the modules
//! below are the driver's own), each under catch_unwind and a watchdog. Inputs of the known,
//! unfixed findings listed in docs/fuzzing.md are skipped here (one process: an abort would end
//! the test binary, a hang costs the watchdog's time); the long runs (`tools/fuzz.sh`) run them.
//! The reproducers of fixed findings (tools/fuzz/corpus/TARGET/fixed/) are replayed by
//! `fixed_findings_stay_fixed`.
//!
//! TTMR_FUZZ_SMOKE_INPUTS (default 10 000) and TTMR_FUZZ_SEED (default 1) change the run.

#[allow(dead_code)]
#[path = "../../../tools/fuzz/src/campaign.rs"]
mod campaign;
#[allow(dead_code)]
#[path = "../../../tools/fuzz/src/gen.rs"]
mod gen;
#[allow(dead_code)]
#[path = "../../../tools/fuzz/src/mutate.rs"]
mod mutate;
#[allow(dead_code)]
#[path = "../../../tools/fuzz/src/rng.rs"]
mod rng;
#[allow(dead_code)]
#[path = "../../../tools/fuzz/src/targets.rs"]
mod targets;

use std::collections::HashSet;
use std::panic::{self, AssertUnwindSafe};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Longest an input may run before the watchdog ends the test binary (printing the input).
const TIMEOUT: Duration = Duration::from_secs(20);

/// The input being run and since when.
type Current = Arc<Mutex<Option<(Instant, Vec<u8>)>>>;

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn smoke(target: &str) {
    let inputs = env_number("TTMR_FUZZ_SMOKE_INPUTS", 10_000);
    let seed = env_number("TTMR_FUZZ_SEED", 1);
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/fuzz/corpus");
    let mut pool = campaign::load_seeds(&corpus, target);
    assert!(!pool.is_empty(), "no seed corpus in {}", corpus.display());
    let limits = targets::Limits {
        ticks: 200,
        max_run_ticks: 20_000.0,
    };
    let current: Current = Arc::new(Mutex::new(None));
    let watched = Arc::clone(&current);
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let finished = Arc::clone(&done);
    let name = target.to_string();
    let watchdog = std::thread::spawn(move || {
        while !finished.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
            if let Some((start, input)) = watched.lock().unwrap().as_ref() {
                if start.elapsed() > TIMEOUT {
                    eprintln!(
                        "fuzz smoke {name}: an input ran over {TIMEOUT:?} (hang):\n{}",
                        String::from_utf8_lossy(input)
                    );
                    std::process::abort();
                }
            }
        }
    });
    let mut outcomes = HashSet::new();
    let mut panics = Vec::new();
    let mut skipped = 0;
    for index in 0..inputs {
        let mut rng = rng::Rng::for_input(seed, index);
        let input = campaign::make_input(target, &mut rng, &pool, None);
        if targets::known_finding(target, &input).is_some() {
            skipped += 1;
            continue;
        }
        *current.lock().unwrap() = Some((Instant::now(), input.clone()));
        let mut obs = targets::ModelObservation::default();
        let result = panic::catch_unwind(AssertUnwindSafe(|| {
            campaign::run_target(target, &input, &limits, &mut obs)
        }));
        *current.lock().unwrap() = None;
        match result {
            Ok(outcome) => {
                if outcomes.insert(outcome) && pool.len() < 4000 {
                    pool.push(input);
                }
            }
            Err(_) => panics.push(String::from_utf8_lossy(&input).to_string()),
        }
    }
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    watchdog.join().unwrap();
    println!(
        "fuzz smoke {target}: {inputs} inputs (seed {seed}), {} distinct outcomes, {skipped} \
         known-finding inputs skipped, {} panics",
        outcomes.len(),
        panics.len()
    );
    assert!(
        panics.is_empty(),
        "{} inputs panicked (messages above); the first:\n{}",
        panics.len(),
        panics[0]
    );
}

/// Every finding saved in the corpus (crash-, hang-, abort- files directly in TARGET/) is one the
/// smoke run knows to skip; a new finding needs an entry in `targets::known_finding` (or its
/// fix, and then its files move to TARGET/fixed/).
#[test]
fn saved_findings_are_known() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/fuzz/corpus");
    for target in campaign::TARGETS {
        let Ok(dir) = std::fs::read_dir(corpus.join(target)) else {
            continue;
        };
        for entry in dir.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            let finding = ["crash-", "hang-", "abort-"]
                .iter()
                .any(|p| name.starts_with(p));
            if finding && !name.ends_with(".txt") && entry.path().is_file() {
                let input = std::fs::read(entry.path()).unwrap();
                assert!(
                    targets::known_finding(target, &input).is_some(),
                    "{target}/{name} is not a known finding (targets::known_finding)"
                );
            }
        }
    }
}

/// Longest a fixed finding may take now (they take well under a millisecond in release).
const FIXED_TIME: Duration = Duration::from_millis(500);

/// The reproducers of fixed findings (TARGET/fixed/, listed with the outcome each must give in
/// TARGET/fixed/expected.tsv) still give that outcome — an error or a finished run — without a
/// panic, an abort or a hang, and quickly. A fix that regresses fails here (an abort ends the test
/// binary; a hang is ended by the watchdog after TIMEOUT, printing the file).
#[test]
fn fixed_findings_stay_fixed() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/fuzz/corpus");
    // Runs of any length (as with `ttmr-fuzz --any-t-end`), capped at 200 control ticks.
    let limits = targets::Limits {
        ticks: 200,
        max_run_ticks: f64::INFINITY,
    };
    let current: Arc<Mutex<Option<(Instant, String)>>> = Arc::new(Mutex::new(None));
    let watched = Arc::clone(&current);
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let finished = Arc::clone(&done);
    let watchdog = std::thread::spawn(move || {
        while !finished.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
            if let Some((start, file)) = watched.lock().unwrap().as_ref() {
                if start.elapsed() > TIMEOUT {
                    eprintln!("fixed finding {file} ran over {TIMEOUT:?}: it hangs again");
                    std::process::abort();
                }
            }
        }
    });
    let mut failures = Vec::new();
    let mut replayed = 0;
    for target in campaign::TARGETS {
        let dir = corpus.join(target).join("fixed");
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let manifest = std::fs::read_to_string(dir.join("expected.tsv"))
            .unwrap_or_else(|e| panic!("{}/expected.tsv: {e}", dir.display()));
        let mut expected: std::collections::BTreeMap<String, String> = manifest
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
            .map(|l| {
                let (file, outcome) = l
                    .split_once('\t')
                    .unwrap_or_else(|| panic!("{target}/fixed/expected.tsv: no tab in {l:?}"));
                (file.to_string(), outcome.to_string())
            })
            .collect();
        let mut names: Vec<String> = entries
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .filter(|n| !n.ends_with(".txt") && n != "expected.tsv")
            .collect();
        names.sort();
        for name in names {
            let Some(want) = expected.remove(&name) else {
                failures.push(format!(
                    "{target}/fixed/{name}: not in expected.tsv (add the outcome it gives now)"
                ));
                continue;
            };
            let input = std::fs::read(dir.join(&name)).unwrap();
            let start = Instant::now();
            *current.lock().unwrap() = Some((start, format!("{target}/fixed/{name}")));
            let mut obs = targets::ModelObservation::default();
            let result = panic::catch_unwind(AssertUnwindSafe(|| {
                campaign::run_target(target, &input, &limits, &mut obs)
            }));
            let took = start.elapsed();
            *current.lock().unwrap() = None;
            replayed += 1;
            match result {
                Err(_) => failures.push(format!("{target}/fixed/{name}: panics again")),
                Ok(outcome) if !outcome.contains(&want) => failures.push(format!(
                    "{target}/fixed/{name}: outcome {outcome:?}, expected one containing {want:?}"
                )),
                Ok(_) if took > FIXED_TIME => failures.push(format!(
                    "{target}/fixed/{name}: took {took:?} (more than {FIXED_TIME:?})"
                )),
                Ok(_) => {}
            }
        }
        for name in expected.keys() {
            failures.push(format!(
                "{target}/fixed/expected.tsv names {name}, which is not there"
            ));
        }
    }
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    watchdog.join().unwrap();
    println!("fixed findings: {replayed} replayed");
    assert!(
        replayed > 0,
        "no fixed findings found under {}",
        corpus.display()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn fuzz_smoke_scenario() {
    smoke("scenario");
}

#[test]
fn fuzz_smoke_sweep() {
    smoke("sweep");
}

#[test]
fn fuzz_smoke_csv() {
    smoke("csv");
}

#[test]
fn fuzz_smoke_model() {
    smoke("model");
}

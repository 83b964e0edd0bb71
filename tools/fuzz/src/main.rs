//! ttmr-fuzz: a fuzz driver for ttmr-core on stable Rust (docs/fuzzing.md).
//!
//! ```text
//! ttmr-fuzz TARGET [--inputs N] [--seed S] [--corpus DIR] [--timeout-ms T] [--ticks K]
//!                  [--memory-mb M] [--structured P] [--skip-known] [--any-t-end] [--quiet]
//! ttmr-fuzz replay TARGET FILE... [--timeout-ms T] [--ticks K] [--any-t-end]
//! ttmr-fuzz sample TARGET N [SEED]
//! TARGET: scenario | sweep | csv | model | all
//! ```
//!
//! The supervisor (what you start) runs a worker child process (this binary with `--worker`);
//! the worker generates input i of the campaign from (seed, i) — a structured sample from the
//! schema or 1–4 mutations of a pool entry (seed corpus + inputs that gave a new outcome) —
//! writes it to `DIR/.work/current-TARGET` before running it, and runs it under catch_unwind
//! while a watchdog thread times it. A panic is saved by the worker (minimized, with message
//! and backtrace) and the campaign goes on; an input over the time limit makes the watchdog end
//! the worker (exit 75); an abort (allocation failure, stack overflow) kills it. Either way the
//! supervisor saves the current input as the finding and starts a new worker at i + 1.

mod campaign;
mod gen;
mod mutate;
mod rng;
mod targets;

use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use campaign::{load_seeds, make_input, run_target, stage, stage_line, TARGETS};
use rng::Rng;
use targets::{Limits, ModelObservation};

/// Exit code of a worker ended by its watchdog.
const HANG_EXIT: i32 = 75;
/// Pool size cap (seeds + inputs with a new outcome).
const POOL_CAP: usize = 4000;

#[derive(Clone, Debug)]
struct Options {
    target: String,
    inputs: u64,
    seed: u64,
    corpus: PathBuf,
    timeout_ms: u64,
    ticks: u64,
    memory_mb: u64,
    structured: Option<f64>,
    skip_known: bool,
    any_t_end: bool,
    quiet: bool,
    worker_start: Option<u64>,
    replay: Vec<PathBuf>,
}

fn usage() -> ! {
    eprintln!(
        "usage: ttmr-fuzz TARGET [--inputs N] [--seed S] [--corpus DIR] [--timeout-ms T] \
         [--ticks K] [--memory-mb M] [--structured P] [--skip-known] [--any-t-end] [--quiet]\n       ttmr-fuzz replay TARGET FILE... \
         [--timeout-ms T]\nTARGET: scenario | sweep | csv | model | all"
    );
    std::process::exit(2)
}

fn parse_args() -> Options {
    let mut args = std::env::args().skip(1);
    let mut o = Options {
        target: String::new(),
        inputs: 10_000,
        seed: 1,
        corpus: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus")),
        timeout_ms: 1000,
        ticks: 200,
        memory_mb: 2048,
        structured: None,
        skip_known: false,
        any_t_end: false,
        quiet: false,
        worker_start: None,
        replay: Vec::new(),
    };
    let mut replay = false;
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next().unwrap_or_else(|| {
                eprintln!("{name} needs a value");
                usage()
            })
        };
        let number = |name: &str, v: String| -> u64 {
            v.replace('_', "").parse().unwrap_or_else(|_| {
                eprintln!("{name}: {v:?} is not a whole number");
                usage()
            })
        };
        match a.as_str() {
            "--inputs" => o.inputs = number("--inputs", value("--inputs")),
            "--seed" => o.seed = number("--seed", value("--seed")),
            "--corpus" => o.corpus = PathBuf::from(value("--corpus")),
            "--timeout-ms" => o.timeout_ms = number("--timeout-ms", value("--timeout-ms")),
            "--ticks" => o.ticks = number("--ticks", value("--ticks")),
            "--memory-mb" => o.memory_mb = number("--memory-mb", value("--memory-mb")),
            "--worker" => o.worker_start = Some(number("--worker", value("--worker"))),
            "--structured" => {
                let v = value("--structured");
                o.structured = Some(
                    v.parse()
                        .ok()
                        .filter(|p: &f64| (0.0..=1.0).contains(p))
                        .unwrap_or_else(|| {
                            eprintln!("--structured: {v:?} is not a probability");
                            usage()
                        }),
                )
            }
            "--quiet" => o.quiet = true,
            "--skip-known" => o.skip_known = true,
            "--any-t-end" => o.any_t_end = true,
            "-h" | "--help" => usage(),
            "replay" if o.target.is_empty() && !replay => replay = true,
            _ if a.starts_with("--") => {
                eprintln!("unknown option {a}");
                usage()
            }
            _ if o.target.is_empty() => o.target = a,
            _ if replay => o.replay.push(PathBuf::from(a)),
            _ => usage(),
        }
    }
    if !(TARGETS.contains(&o.target.as_str()) || (o.target == "all" && !replay)) {
        usage()
    }
    if replay && o.replay.is_empty() {
        usage()
    }
    o
}

fn extension(target: &str) -> &'static str {
    if target == "csv" {
        "csv"
    } else {
        "toml"
    }
}

fn short_hash(bytes: &[u8]) -> String {
    // FNV-1a, 32 bits: enough to name files.
    let mut h: u32 = 0x811c_9dc5;
    for b in bytes {
        h ^= *b as u32;
        h = h.wrapping_mul(0x0100_0193);
    }
    format!("{h:08x}")
}

// ---------------------------------------------------------------------------------------------
// Panics: the hook records message, location and (the first time a location is seen) a
// backtrace; nothing is printed.

#[derive(Clone, Debug, Default)]
struct PanicInfo {
    message: String,
    location: String,
    backtrace: Option<String>,
}

fn last_panic() -> &'static Mutex<Option<PanicInfo>> {
    static LAST: OnceLock<Mutex<Option<PanicInfo>>> = OnceLock::new();
    LAST.get_or_init(|| Mutex::new(None))
}

fn seen_locations() -> &'static Mutex<HashSet<String>> {
    static SEEN: OnceLock<Mutex<HashSet<String>>> = OnceLock::new();
    SEEN.get_or_init(|| Mutex::new(HashSet::new()))
}

fn install_quiet_hook() {
    panic::set_hook(Box::new(|info| {
        let message = if let Some(s) = info.payload().downcast_ref::<&str>() {
            s.to_string()
        } else if let Some(s) = info.payload().downcast_ref::<String>() {
            s.clone()
        } else {
            "(non-string panic payload)".into()
        };
        let location = info
            .location()
            .map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()))
            .unwrap_or_default();
        // The input is over; symbolizing a backtrace can take seconds (DWARF, a loaded
        // machine), which is not the input's time.
        WATCH_START.store(0, Ordering::SeqCst);
        let new = seen_locations()
            .lock()
            .map(|mut s| s.insert(location.clone()))
            .unwrap_or(false);
        let backtrace = new.then(|| std::backtrace::Backtrace::force_capture().to_string());
        if let Ok(mut last) = last_panic().lock() {
            *last = Some(PanicInfo {
                message,
                location,
                backtrace,
            });
        }
    }));
}

/// Runs one input under catch_unwind: Ok(outcome) or Err(panic info).
fn guarded(
    target: &str,
    input: &[u8],
    limits: &Limits,
    obs: &mut ModelObservation,
) -> Result<String, PanicInfo> {
    WATCH_START.store(now_ms(), Ordering::SeqCst);
    let result = panic::catch_unwind(AssertUnwindSafe(|| run_target(target, input, limits, obs)));
    WATCH_START.store(0, Ordering::SeqCst);
    result.map_err(|_| {
        last_panic()
            .lock()
            .ok()
            .and_then(|mut l| l.take())
            .unwrap_or_default()
    })
}

/// Line deletion, then chunk deletion, then byte deletion, while `still` holds (bounded).
fn minimize(input: &[u8], mut still: impl FnMut(&[u8]) -> bool, budget: usize) -> Vec<u8> {
    let mut best = input.to_vec();
    let mut tries = 0;
    // Lines.
    let mut changed = true;
    while changed && tries < budget {
        changed = false;
        let lines: Vec<&[u8]> = best.split_inclusive(|b| *b == b'\n').collect();
        let mut chunk = (lines.len() / 2).max(1);
        while chunk >= 1 && tries < budget {
            let lines: Vec<Vec<u8>> = best
                .split_inclusive(|b| *b == b'\n')
                .map(|l| l.to_vec())
                .collect();
            let mut start = 0;
            let mut removed_any = false;
            while start < lines.len() && tries < budget {
                let candidate: Vec<u8> = lines
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i < start || *i >= start + chunk)
                    .flat_map(|(_, l)| l.iter().copied())
                    .collect();
                tries += 1;
                if candidate.len() < best.len() && still(&candidate) {
                    best = candidate;
                    removed_any = true;
                    changed = true;
                    break;
                }
                start += chunk;
            }
            if !removed_any {
                if chunk == 1 {
                    break;
                }
                chunk /= 2;
            }
        }
    }
    // Bytes within lines (long tokens): halve ranges.
    let mut width = (best.len() / 4).max(1);
    while width >= 1 && tries < budget {
        let mut start = 0;
        let mut removed = false;
        while start + width <= best.len() && tries < budget {
            let mut candidate = best.clone();
            candidate.drain(start..start + width);
            tries += 1;
            if still(&candidate) {
                best = candidate;
                removed = true;
            } else {
                start += width;
            }
        }
        if !removed {
            if width == 1 {
                break;
            }
            width /= 2;
        }
    }
    best
}

// ---------------------------------------------------------------------------------------------
// The watchdog.

static WATCH_START: AtomicU64 = AtomicU64::new(0);

fn now_ms() -> u64 {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_millis() as u64 + 1
}

fn start_watchdog(timeout_ms: u64) {
    now_ms();
    std::thread::spawn(move || loop {
        std::thread::sleep(Duration::from_millis((timeout_ms / 10).clamp(5, 100)));
        let start = WATCH_START.load(Ordering::SeqCst);
        if start != 0 && now_ms().saturating_sub(start) > timeout_ms {
            eprintln!("ttmr-fuzz: input over {timeout_ms} ms: hang");
            std::process::exit(HANG_EXIT);
        }
    });
}

fn limit_memory(mb: u64) {
    if mb == 0 {
        return;
    }
    let bytes = mb.saturating_mul(1 << 20) as libc::rlim_t;
    let limit = libc::rlimit {
        rlim_cur: bytes,
        rlim_max: bytes,
    };
    // SAFETY: setrlimit with a valid struct; only lowers this process's own limit.
    unsafe {
        libc::setrlimit(libc::RLIMIT_AS, &limit);
    }
}

// ---------------------------------------------------------------------------------------------
// The worker.

fn save_panic(o: &Options, input: &[u8], info: &PanicInfo, limits: &Limits) -> PathBuf {
    let target = o.target.as_str();
    let location = info.location.clone();
    let minimal = minimize(
        input,
        |candidate| {
            let mut obs = ModelObservation::default();
            matches!(guarded(target, candidate, limits, &mut obs), Err(p) if p.location == location)
        },
        3000,
    );
    // The message of the minimal input (it may differ in values).
    let mut obs = ModelObservation::default();
    let message = match guarded(target, &minimal, limits, &mut obs) {
        Err(p) => p.message,
        Ok(_) => info.message.clone(),
    };
    let dir = o.corpus.join(target);
    let _ = std::fs::create_dir_all(&dir);
    let name = format!("crash-{target}-{}", short_hash(location.as_bytes()));
    let path = dir.join(format!("{name}.{}", extension(target)));
    let _ = std::fs::write(&path, &minimal);
    let report = format!(
        "target: {target}\nlocation: {location}\nmessage: {message}\noriginal input ({} bytes) \
         minimized to {} bytes: {}\nreplay: ttmr-fuzz replay {target} {}\n\nbacktrace (of the \
         first input that hit this location):\n{}\n",
        input.len(),
        minimal.len(),
        path.display(),
        path.display(),
        info.backtrace.as_deref().unwrap_or("(not captured)")
    );
    let _ = std::fs::write(dir.join(format!("{name}.txt")), report);
    path
}

fn worker(o: &Options, start: u64) -> ExitCode {
    limit_memory(o.memory_mb);
    install_quiet_hook();
    start_watchdog(o.timeout_ms);
    let limits = Limits {
        ticks: o.ticks,
        // Runs are capped at `ticks` control ticks anyway; the t_end/dt cap keeps legitimately
        // long runs (and their record pre-allocation) out unless --any-t-end.
        max_run_ticks: if o.any_t_end { f64::INFINITY } else { 20_000.0 },
    };
    let target = o.target.as_str();
    let mut pool = load_seeds(&o.corpus, target);
    let seeds = pool.len();
    let work = o.corpus.join(".work");
    let _ = std::fs::create_dir_all(&work);
    let mut current = std::fs::File::create(work.join(format!("current-{target}")))
        .expect("cannot write the current-input file");
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut outcomes: HashSet<String> = HashSet::new();
    let mut panics: HashSet<String> = HashSet::new();
    let mut odd_saved = 0;
    let mut stages: BTreeMap<String, u64> = BTreeMap::new();
    let mut pool_rng = Rng::new(o.seed ^ 0xA5A5);
    for index in start..o.inputs {
        let mut rng = Rng::for_input(o.seed, index);
        let input = make_input(target, &mut rng, &pool, o.structured);
        // Before running: the input, for the supervisor if this process dies.
        let _ = current.seek(SeekFrom::Start(0));
        let _ = current.write_all(format!("{index:020}\n").as_bytes());
        let _ = current.write_all(&input);
        let _ = current.set_len(21 + input.len() as u64);
        if o.skip_known {
            if let Some(known) = targets::known_finding(target, &input) {
                *stages
                    .entry(format!("skipped-known-{}", &known[..2]))
                    .or_default() += 1;
                continue;
            }
        }
        let mut obs = ModelObservation::default();
        match guarded(target, &input, &limits, &mut obs) {
            Ok(outcome) => {
                *stages.entry(stage(&outcome)).or_default() += 1;
                if outcomes.insert(outcome.clone()) {
                    let _ = writeln!(out, "O {outcome}");
                    if pool.len() < POOL_CAP {
                        pool.push(input.clone());
                    } else {
                        let k = seeds + pool_rng.below(POOL_CAP - seeds);
                        pool[k] = input.clone();
                    }
                }
                if obs.suspicious {
                    let _ = writeln!(out, "S");
                    if odd_saved < 5 {
                        odd_saved += 1;
                        let dir = o.corpus.join(target);
                        let path = dir.join(format!("odd-{target}-{}.toml", short_hash(&input)));
                        let _ = std::fs::write(&path, &input);
                        let _ = writeln!(out, "s {}", path.display());
                    }
                }
            }
            Err(info) => {
                *stages.entry("panic".into()).or_default() += 1;
                if panics.insert(info.location.clone()) {
                    let path = save_panic(o, &input, &info, &limits);
                    let _ = writeln!(
                        out,
                        "P {}\t{}\t{}",
                        info.location,
                        path.display(),
                        info.message.replace('\n', " ")
                    );
                } else {
                    let _ = writeln!(out, "p {}", info.location);
                }
            }
        }
        if index % 256 == 255 {
            let _ = writeln!(out, "C {}", stage_line(&stages));
            let _ = writeln!(out, "N {}", index + 1);
            let _ = out.flush();
        }
    }
    let _ = writeln!(out, "C {}", stage_line(&stages));
    let _ = writeln!(out, "N {}", o.inputs);
    let _ = out.flush();
    ExitCode::SUCCESS
}

// ---------------------------------------------------------------------------------------------
// The supervisor.

#[derive(Default, Debug)]
struct Tally {
    inputs: u64,
    outcomes: BTreeSet<String>,
    panics: u64,
    panic_locations: BTreeMap<String, (u64, String)>,
    hangs: u64,
    aborts: u64,
    abort_kinds: BTreeMap<String, (u64, String)>,
    hang_files: Vec<String>,
    suspicious: u64,
    odd_files: Vec<String>,
    restarts: u64,
    stages: BTreeMap<String, u64>,
}

fn head(path: &Path, bytes: usize) -> String {
    let mut buffer = Vec::new();
    if let Ok(f) = std::fs::File::open(path) {
        let _ = f.take(bytes as u64).read_to_end(&mut buffer);
    }
    String::from_utf8_lossy(&buffer).to_string()
}

/// Replays `input` in a fresh child: its exit (None: killed by a signal) and stderr.
fn replay_in_child(o: &Options, input: &[u8]) -> (Option<i32>, String) {
    let work = o.corpus.join(".work");
    let path = work.join(format!("minimize-{}.{}", o.target, extension(&o.target)));
    let _ = std::fs::write(&path, input);
    let exe = std::env::current_exe().expect("own path");
    let output = Command::new(exe)
        .args(["replay", &o.target])
        .arg(&path)
        .args(["--timeout-ms", &o.timeout_ms.to_string()])
        .args(["--memory-mb", &o.memory_mb.to_string()])
        .args(["--ticks", &o.ticks.to_string()])
        .args(o.any_t_end.then_some("--any-t-end"))
        .args(["--corpus"])
        .arg(&o.corpus)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output();
    match output {
        Ok(out) => (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        ),
        Err(_) => (Some(0), String::new()),
    }
}

fn abort_signature(stderr: &str) -> String {
    // The runtime's own line (allocation failure, stack overflow, …), not the backtrace.
    let line = stderr
        .lines()
        .find(|l| {
            !l.trim().is_empty()
                && !l.starts_with("ttmr-fuzz")
                && !l.starts_with(' ')
                && !l.starts_with("stack backtrace")
        })
        .unwrap_or("(no message)");
    targets::classify("abort", line)
}

fn supervise_one(o: &Options) -> (Tally, u64) {
    let began = Instant::now();
    let mut tally = Tally::default();
    let target = o.target.clone();
    let work = o.corpus.join(".work");
    let _ = std::fs::create_dir_all(&work);
    let stderr_path = work.join(format!("stderr-{target}"));
    let current_path = work.join(format!("current-{target}"));
    let exe = std::env::current_exe().expect("own path");
    let mut next = 0u64;
    let dir = o.corpus.join(&target);
    let _ = std::fs::create_dir_all(&dir);
    let mut last_report = Instant::now();
    while next < o.inputs {
        let _ = std::fs::remove_file(&current_path);
        let stderr_file = std::fs::File::create(&stderr_path).expect("stderr file");
        let mut child = Command::new(&exe)
            .arg(&target)
            .args(["--worker", &next.to_string()])
            .args(["--inputs", &o.inputs.to_string()])
            .args(["--seed", &o.seed.to_string()])
            .arg("--corpus")
            .arg(&o.corpus)
            .args(["--timeout-ms", &o.timeout_ms.to_string()])
            .args(["--ticks", &o.ticks.to_string()])
            .args(["--memory-mb", &o.memory_mb.to_string()])
            .args(
                o.structured
                    .map(|p| ["--structured".to_string(), p.to_string()])
                    .into_iter()
                    .flatten(),
            )
            .args(o.skip_known.then_some("--skip-known"))
            .args(o.any_t_end.then_some("--any-t-end"))
            .env("RUST_BACKTRACE", "1")
            .stdout(Stdio::piped())
            .stderr(Stdio::from(stderr_file))
            .spawn()
            .expect("cannot start the worker");
        let reader = BufReader::new(child.stdout.take().expect("piped"));
        let mut reached = next;
        let mut generation: BTreeMap<String, u64> = BTreeMap::new();
        for line in reader.lines().map_while(|l| l.ok()) {
            let (tag, rest) = line.split_once(' ').unwrap_or((line.as_str(), ""));
            match tag {
                "O" => {
                    tally.outcomes.insert(rest.to_string());
                }
                "N" => reached = rest.parse().unwrap_or(reached),
                "C" => {
                    generation = rest
                        .split(';')
                        .filter_map(|kv| kv.rsplit_once('='))
                        .map(|(k, v)| (k.to_string(), v.parse().unwrap_or(0)))
                        .collect();
                }
                "P" => {
                    tally.panics += 1;
                    let mut parts = rest.splitn(3, '\t');
                    let location = parts.next().unwrap_or("").to_string();
                    let file = parts.next().unwrap_or("").to_string();
                    let message = parts.next().unwrap_or("").to_string();
                    if !o.quiet {
                        eprintln!("[{target}] PANIC at {location}: {message}\n  saved {file}");
                    }
                    tally
                        .panic_locations
                        .entry(location)
                        .or_insert((0, format!("{file} — {message}")))
                        .0 += 1;
                }
                "p" => {
                    tally.panics += 1;
                    tally.panic_locations.entry(rest.to_string()).or_default().0 += 1;
                }
                "S" => tally.suspicious += 1,
                "s" => tally.odd_files.push(rest.to_string()),
                _ => {}
            }
            if !o.quiet && last_report.elapsed() > Duration::from_secs(30) {
                last_report = Instant::now();
                eprintln!(
                    "[{target}] {reached} inputs, {} outcomes, {} panics, {} hangs, {} aborts, {:.0} s",
                    tally.outcomes.len(),
                    tally.panics,
                    tally.hangs,
                    tally.aborts,
                    began.elapsed().as_secs_f64()
                );
            }
        }
        let status = child.wait().expect("wait for the worker");
        for (k, v) in generation {
            *tally.stages.entry(k).or_default() += v;
        }
        if status.success() {
            next = o.inputs;
            break;
        }
        tally.restarts += 1;
        // The input it died on.
        let raw = std::fs::read(&current_path).unwrap_or_default();
        let (index, input) = match raw.iter().position(|b| *b == b'\n') {
            Some(20) => (
                String::from_utf8_lossy(&raw[..20])
                    .parse::<u64>()
                    .unwrap_or(reached),
                raw[21..].to_vec(),
            ),
            _ => (reached, Vec::new()),
        };
        next = index + 1;
        let stderr = head(&stderr_path, 6000);
        let hang = status.code() == Some(HANG_EXIT);
        let kind = if hang { "hang" } else { "abort" };
        let signature = if hang {
            "hang".to_string()
        } else {
            abort_signature(&stderr)
        };
        let first = if hang {
            tally.hangs += 1;
            tally.hangs <= 5
        } else {
            tally.aborts += 1;
            let e = tally.abort_kinds.entry(signature.clone()).or_default();
            e.0 += 1;
            e.0 == 1
        };
        if first {
            // Minimize with fresh children (bounded: a hang costs the timeout per try).
            let budget = if hang { 40 } else { 400 };
            let started = Instant::now();
            let minimal = minimize(
                &input,
                |candidate| {
                    if started.elapsed() > Duration::from_secs(120) {
                        return false;
                    }
                    let (code, err) = replay_in_child(o, candidate);
                    if hang {
                        code == Some(HANG_EXIT)
                    } else {
                        code != Some(0)
                            && code != Some(HANG_EXIT)
                            && code != Some(101)
                            && abort_signature(&err) == signature
                    }
                },
                budget,
            );
            let name = format!("{kind}-{target}-{}", short_hash(&minimal));
            let path = dir.join(format!("{name}.{}", extension(&target)));
            let _ = std::fs::write(&path, &minimal);
            let report = format!(
                "target: {target}\nkind: {kind} ({})\ninput index {index} of seed {}; {} bytes, \
                 minimized to {}\nreplay: ttmr-fuzz replay {target} {}\n\nworker stderr (head):\n{stderr}\n",
                if hang {
                    format!("over {} ms", o.timeout_ms)
                } else {
                    format!("worker ended by {status}")
                },
                o.seed,
                input.len(),
                minimal.len(),
                path.display()
            );
            let _ = std::fs::write(dir.join(format!("{name}.txt")), report);
            if !o.quiet {
                eprintln!(
                    "[{target}] {} at input {index}: {}\n  saved {}",
                    kind.to_uppercase(),
                    signature,
                    path.display()
                );
            }
            if hang {
                tally.hang_files.push(path.display().to_string());
            } else if let Some(e) = tally.abort_kinds.get_mut(&signature) {
                e.1 = path.display().to_string();
            }
        }
    }
    tally.inputs = next.min(o.inputs);
    (tally, began.elapsed().as_millis() as u64)
}

fn supervise(o: &Options) -> ExitCode {
    let targets: Vec<String> = if o.target == "all" {
        TARGETS.iter().map(|s| s.to_string()).collect()
    } else {
        vec![o.target.clone()]
    };
    let mut findings = 0;
    for target in targets {
        let mut one = o.clone();
        one.target = target.clone();
        let (t, ms) = supervise_one(&one);
        findings += t.panics + t.hangs + t.aborts;
        println!(
            "{target}: {} inputs in {:.1} s ({:.0}/s), seed {}: {} distinct outcomes, {} panics \
             ({} locations), {} hangs, {} aborts ({} kinds), {} suspicious",
            t.inputs,
            ms as f64 / 1000.0,
            t.inputs as f64 / (ms.max(1) as f64 / 1000.0),
            o.seed,
            t.outcomes.len(),
            t.panics,
            t.panic_locations.len(),
            t.hangs,
            t.aborts,
            t.abort_kinds.len(),
            t.suspicious
        );
        for (location, (count, what)) in &t.panic_locations {
            println!("  panic ×{count} at {location}: {what}");
        }
        for (kind, (count, file)) in &t.abort_kinds {
            println!("  abort ×{count} {kind}: {file}");
        }
        for file in &t.hang_files {
            println!("  hang: {file}");
        }
        let staged: u64 = t.stages.values().sum();
        println!("  how far inputs got ({staged} counted; the few inputs of a worker since its last report before it died are not):");
        for (stage, count) in &t.stages {
            println!("    {count:>9}  {stage}");
        }
        for file in &t.odd_files {
            println!("  suspicious (non-finite derivative, fine mass matrix): {file}");
        }
        if std::env::var_os("TTMR_FUZZ_OUTCOMES").is_some() {
            for outcome in &t.outcomes {
                println!("    outcome {outcome}");
            }
        }
    }
    if findings > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// Replays files in this process with the default panic hook (message and backtrace on
/// stderr with RUST_BACKTRACE=1), under the watchdog.
fn replay(o: &Options) -> ExitCode {
    limit_memory(o.memory_mb);
    start_watchdog(o.timeout_ms);
    let limits = Limits {
        ticks: o.ticks,
        // Runs are capped at `ticks` control ticks anyway; the t_end/dt cap keeps legitimately
        // long runs (and their record pre-allocation) out unless --any-t-end.
        max_run_ticks: if o.any_t_end { f64::INFINITY } else { 20_000.0 },
    };
    for path in &o.replay {
        let input = std::fs::read(path).unwrap_or_else(|e| {
            eprintln!("{}: {e}", path.display());
            std::process::exit(2)
        });
        let mut obs = ModelObservation::default();
        let began = Instant::now();
        WATCH_START.store(now_ms(), Ordering::SeqCst);
        let outcome = run_target(&o.target, &input, &limits, &mut obs);
        WATCH_START.store(0, Ordering::SeqCst);
        println!(
            "{}: {outcome}{} ({:.1} ms)",
            path.display(),
            if obs.suspicious { " (suspicious)" } else { "" },
            began.elapsed().as_secs_f64() * 1000.0
        );
    }
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    // `ttmr-fuzz sample TARGET N [SEED]`: prints N structured inputs (to look at the generator).
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("sample") && args.len() >= 4 {
        let n: u64 = args[3].parse().unwrap_or(1);
        let seed: u64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1);
        for i in 0..n {
            let mut rng = Rng::for_input(seed, i);
            let input = make_input(&args[2], &mut rng, &[], Some(1.0));
            println!("##### sample {i}\n{}", String::from_utf8_lossy(&input));
        }
        return ExitCode::SUCCESS;
    }
    let o = parse_args();
    if !o.replay.is_empty() {
        return replay(&o);
    }
    match o.worker_start {
        Some(start) => worker(&o, start),
        None => supervise(&o),
    }
}

//! Bad input that must not hurt: inputs too large for memory, control characters and huge lines
//! in messages, run counts that overflow, keys varied twice, a resume without sweep.json, absurd
//! thread counts, temp files left by a killed ttmr, and Ctrl-C in the middle of a run or sweep.

mod support;

use std::io::Write;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use support::{assert_success, read, stderr, stdout, temp_dir, ttmr};

/// Runs `ttmr args…` and returns its output and how long it took.
fn timed(args: &[&std::ffi::OsStr]) -> (Output, Duration) {
    let started = Instant::now();
    let output = ttmr().args(args).output().unwrap();
    (output, started.elapsed())
}

/// Exit 2, one `error:` line first, no panic, no raw control character, no line over 400
/// characters (a quoted excerpt is at most 80).
fn assert_clean_bad_input(output: &Output) -> String {
    let message = stderr(output);
    assert_eq!(output.status.code(), Some(2), "{message}");
    assert!(message.starts_with("error: "), "{message}");
    assert!(!message.contains("panicked"), "{message}");
    for line in message.lines() {
        assert!(
            line.chars().count() <= 400,
            "a line of {} chars",
            line.len()
        );
        assert!(
            !line.chars().any(|c| c.is_control()),
            "raw control char in {line:?}"
        );
    }
    message
}

/// The pid of a process that has exited.
fn dead_pid() -> u32 {
    let mut child = Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn temp_files(dir: &Path) -> Vec<String> {
    names(dir)
        .into_iter()
        .filter(|n| n.contains("tmp"))
        .collect()
}

#[test]
fn an_endless_input_is_refused_at_the_limit_at_once() {
    let (output, took) = timed(&["run".as_ref(), "/dev/zero".as_ref()]);
    let message = assert_clean_bad_input(&output);
    assert_eq!(
        message,
        "error: /dev/zero is more than 16 MiB (16777216 bytes), the most a scenario or sweep file \
         may have (reading stopped after 16777217 bytes)\n"
    );
    assert!(took < Duration::from_secs(1), "{took:?}");

    // Standard input, likewise.
    let mut child = ttmr()
        .args(["check", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        let block = vec![b'#'; 1 << 20];
        // Stops when ttmr closes the pipe.
        for _ in 0..64 {
            if stdin.write_all(&block).is_err() {
                break;
            }
        }
    });
    let output = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    let message = assert_clean_bad_input(&output);
    assert!(
        message.starts_with("error: <stdin> is more than 16 MiB"),
        "{message}"
    );
}

#[test]
fn a_50_mb_file_is_refused_by_its_size_and_a_reference_csv_by_its_own_limit() {
    let dir = temp_dir("reliability", "big");
    let big = dir.join("big.toml");
    let mut file = std::fs::File::create(&big).unwrap();
    file.write_all(b"name = \"").unwrap();
    file.write_all(&vec![b'x'; 50_000_000]).unwrap();
    file.write_all(b"\"\n").unwrap();
    drop(file);
    let (output, took) = timed(&["run".as_ref(), big.as_os_str()]);
    let message = assert_clean_bad_input(&output);
    assert_eq!(
        message,
        format!(
            "error: {} is 47.7 MiB (50000010 bytes), more than the 16 MiB (16777216 bytes) a \
             scenario or sweep file may have\n",
            big.display()
        )
    );
    assert!(took < Duration::from_secs(1), "{took:?}");

    let scenario = dir.join("csv.toml");
    std::fs::write(
        &scenario,
        "[reference]\ntype = \"csv\"\nfile = \"/dev/zero\"\n",
    )
    .unwrap();
    let (output, took) = timed(&["check".as_ref(), scenario.as_os_str()]);
    let message = assert_clean_bad_input(&output);
    assert!(
        message.contains(
            "reference.file = \"/dev/zero\": cannot be read: is more than 64 MiB (67108864 \
             bytes), the most a file a scenario refers to (reference CSV, sweep base) may have"
        ),
        "{message}"
    );
    assert!(took < Duration::from_secs(1), "{took:?}");
}

#[test]
fn a_huge_line_and_escape_sequences_are_quoted_short_and_escaped() {
    let dir = temp_dir("reliability", "excerpts");
    let path = dir.join("bad.toml");
    let long = format!(
        "[reference]\ntype = \"circle\"\nradius = \"{}\"\n",
        "y".repeat(1_000_000)
    );
    std::fs::write(&path, long).unwrap();
    let (output, _) = timed(&["check".as_ref(), path.as_os_str()]);
    let message = assert_clean_bad_input(&output);
    assert!(message.len() < 600, "{} bytes", message.len());
    assert!(
        message.contains("reference.radius: invalid type: string \"yyy"),
        "{message}"
    );

    std::fs::write(
        &path,
        "[reference]\ntype = \"circle\"\n\"\\u001b[31mred\\u0007\" = 1\n",
    )
    .unwrap();
    let (output, _) = timed(&["check".as_ref(), path.as_os_str()]);
    let message = assert_clean_bad_input(&output);
    assert!(
        message.contains("unknown field `\\u{1b}[31mred\\u{7}` in [reference]"),
        "{message}"
    );
    // A raw escape in the file itself (TOML rejects it in strings, not in comments).
    std::fs::write(&path, "[reference]\ntype = 3 # \u{1b}[2J\n").unwrap();
    let (output, _) = timed(&["check".as_ref(), path.as_os_str()]);
    let message = assert_clean_bad_input(&output);
    assert!(message.contains("# \\u{1b}[2J"), "{message}");
}

#[test]
fn invalid_utf8_is_located_by_line_and_column() {
    let dir = temp_dir("reliability", "utf8");
    let path = dir.join("bad.toml");
    std::fs::write(
        &path,
        b"[reference]\ntype = \"circle\"\nname = \"\xc3\xa9\xff\"\n",
    )
    .unwrap();
    let (output, _) = timed(&["check".as_ref(), path.as_os_str()]);
    let message = assert_clean_bad_input(&output);
    assert!(
        message.starts_with(&format!(
            "error: {}:3:10: invalid UTF-8 (byte 0xff at byte offset 38); the file must be UTF-8 \
             text\n3 | name = \"é\u{fffd}\"\n",
            path.display()
        )),
        "{message}"
    );
}

/// `[[vary]]` axes as TOML: `n` linspace axes of `count` values each.
fn axes(count: &str, n: usize) -> String {
    [
        "vehicle.robot.hitch_offset",
        "vehicle.robot.body_mass",
        "vehicle.trailer.body_mass",
        "vehicle.trailer.hitch_to_axle",
    ][..n]
        .iter()
        .map(|key| format!("[[vary]]\nkey = \"{key}\"\nlinspace = [1.0, 2.0, {count}]\n"))
        .collect()
}

const INLINE_BASE: &str = "[scenario.reference]\ntype = \"circle\"\nradius = 5.0\nspeed = 0.5\n";

fn sweep_file(dir: &Path, text: &str) -> std::path::PathBuf {
    let path = dir.join("study.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn an_overflowing_run_count_is_bad_input_with_the_product_written_out() {
    let dir = temp_dir("reliability", "overflow");
    let out = dir.join("out");
    for (count, product) in [
        ("65536", "65536 × 65536 × 65536 × 65536 = 1.8e19 runs"),
        (
            "1000000",
            "1000000 × 1000000 × 1000000 × 1000000 = 1.0e24 runs",
        ),
    ] {
        let file = sweep_file(&dir, &format!("{INLINE_BASE}{}", axes(count, 4)));
        let (output, took) = timed(&[
            "sweep".as_ref(),
            file.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        let message = assert_clean_bad_input(&output);
        assert!(
            message.contains(&format!(
                "{product}, more than the limit of 10000000 (the default; a sweep file may raise \
                 it with max_runs = N)"
            )),
            "{message}"
        );
        assert!(took < Duration::from_secs(1), "{took:?}");
        assert!(!out.exists());
    }
    let file = sweep_file(
        &dir,
        &format!("{INLINE_BASE}{}", axes("9223372036854775807", 1)),
    );
    let (output, took) = timed(&[
        "sweep".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    let message = assert_clean_bad_input(&output);
    assert!(
        message.contains("the sweep has 9223372036854775807 runs, more than"),
        "{message}"
    );
    assert!(took < Duration::from_secs(1), "{took:?}");
}

#[test]
fn a_key_varied_twice_is_bad_input_naming_both_entries() {
    let dir = temp_dir("reliability", "twice");
    let file = sweep_file(
        &dir,
        &format!(
            "{INLINE_BASE}[[vary]]\nkey = \"vehicle.robot.body_mass\"\nvalues = [40.0]\n\
             [[vary]]\nkey = \"vehicle.robot.body_mass\"\nvalues = [60.0]\n"
        ),
    );
    let out = dir.join("out");
    let (output, _) = timed(&[
        "sweep".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    let message = assert_clean_bad_input(&output);
    assert!(
        message.contains(
            "vary[1].key = \"vehicle.robot.body_mass\": is varied twice, by vary[0] and vary[1]"
        ),
        "{message}"
    );
}

#[test]
fn resuming_a_table_without_sweep_json_is_refused() {
    let dir = temp_dir("reliability", "no-sweep-json");
    let file = sweep_file(
        &dir,
        &format!(
            "{INLINE_BASE}[scenario.stop]\nt_end = 0.1\n{}",
            axes("2", 1)
        ),
    );
    let out = dir.join("out");
    let args = |extra: &[&str]| -> Output {
        ttmr()
            .arg("sweep")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    assert_success(&args(&[]));
    std::fs::remove_file(out.join("sweep.json")).unwrap();
    let table = read(out.join("runs.csv"));
    let message = assert_clean_bad_input(&args(&["--resume"]));
    assert_eq!(
        message,
        format!(
            "error: cannot resume from {}: the folder has no sweep.json, so which sweep wrote it \
             cannot be checked; ttmr does not guess: leave out --resume to start over (runs.csv \
             is replaced), or give another --out\n",
            out.join("runs.csv").display()
        )
    );
    assert_eq!(read(out.join("runs.csv")), table, "runs.csv was touched");
    // A sweep.json that is not ttmr's is refused too.
    std::fs::write(out.join("sweep.json"), "not json").unwrap();
    let message = assert_clean_bad_input(&args(&["--resume"]));
    assert!(
        message.contains("is not what ttmr sweep writes"),
        "{message}"
    );
}

#[test]
fn an_absurd_thread_count_is_lowered_to_the_runs_and_said() {
    let dir = temp_dir("reliability", "threads");
    let file = sweep_file(
        &dir,
        &format!(
            "{INLINE_BASE}[scenario.stop]\nt_end = 0.1\n{}",
            axes("4", 1)
        ),
    );
    let out = dir.join("out");
    let (output, took) = timed(&[
        "sweep".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--threads".as_ref(),
        "10000".as_ref(),
    ]);
    assert_success(&output);
    assert_eq!(
        stderr(&output),
        "note: --threads 10000 lowered to 4: one per run to do (4)\n"
    );
    assert!(
        stdout(&output).contains("on 4 threads"),
        "{}",
        stdout(&output)
    );
    assert!(took < Duration::from_secs(10), "{took:?}");
}

#[test]
fn temp_files_of_a_killed_ttmr_are_removed_by_the_next_run_and_others_kept() {
    let dir = temp_dir("reliability", "stale");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let dead = dead_pid();
    let stale = [
        format!(".trajectory.csv.ttmr-tmp-{dead}"),
        format!("trajectory.csv.tmp-{dead}"), // the name of earlier versions
        format!(".summary.json.ttmr-tmp-{dead}"),
    ];
    for name in &stale {
        std::fs::write(out.join(name), "half a file").unwrap();
    }
    std::fs::write(out.join("notes.txt.tmp-1"), "not ttmr's").unwrap();
    let scenario = dir.join("s.toml");
    std::fs::write(
        &scenario,
        "[control]\ntype = \"torque-schedule\"\nsegments = [{ until = 0.1, tau = [1.0, 1.0] }]\n",
    )
    .unwrap();
    let output = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&output);
    assert_eq!(temp_files(&out), ["notes.txt.tmp-1"]);
    assert!(read(out.join("trajectory.csv")).starts_with("t,"));

    // A sweep resumed with --keep-trajectories clears its trajectories folder of them too.
    let file = sweep_file(
        &dir,
        &format!(
            "{INLINE_BASE}[scenario.stop]\nt_end = 0.1\n{}",
            axes("2", 1)
        ),
    );
    let sweep_out = dir.join("sweep");
    let sweep = |extra: &[&str]| {
        ttmr()
            .arg("sweep")
            .arg(&file)
            .arg("--out")
            .arg(&sweep_out)
            .arg("--keep-trajectories")
            .args(extra)
            .output()
            .unwrap()
    };
    assert_success(&sweep(&[]));
    let trajectories = sweep_out.join("trajectories");
    std::fs::write(
        trajectories.join(format!(".run-1.csv.ttmr-tmp-{dead}")),
        "x",
    )
    .unwrap();
    std::fs::write(trajectories.join(format!("run-1.csv.tmp-{dead}")), "x").unwrap();
    std::fs::write(sweep_out.join(format!(".runs.csv.ttmr-tmp-{dead}")), "x").unwrap();
    assert_success(&sweep(&["--resume"]));
    assert_eq!(names(&trajectories), ["run-0.csv", "run-1.csv"]);
    assert!(temp_files(&sweep_out).is_empty(), "{:?}", names(&sweep_out));
}

/// Sends SIGINT to `child`.
fn interrupt(child: &Child) {
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn ctrl_c_stops_a_run_with_130_and_leaves_no_temp_file() {
    let dir = temp_dir("reliability", "sigint-run");
    let scenario = dir.join("long.toml");
    std::fs::write(
        &scenario,
        "[reference]\ntype = \"circle\"\nradius = 5.0\n[stop]\nt_end = 100000.0\n[output]\nrate_hz = 1.0\n",
    )
    .unwrap();
    let out = dir.join("out");
    let child = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The output folder is prepared before the simulation starts.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !out.exists() {
        assert!(Instant::now() < deadline, "no output folder after 30 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(200));
    let sent = Instant::now();
    interrupt(&child);
    let output = child.wait_with_output().unwrap();
    let took = sent.elapsed();
    assert_eq!(output.status.code(), Some(130), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("interrupted"),
        "{}",
        stderr(&output)
    );
    assert!(took < Duration::from_millis(500), "{took:?}");
    assert!(names(&out).is_empty(), "{:?}", names(&out));
}

#[test]
fn ctrl_c_stops_a_sweep_with_130_keeping_its_rows_and_no_temp_file() {
    let dir = temp_dir("reliability", "sigint-sweep");
    let t_end = if cfg!(debug_assertions) { 0.5 } else { 5.0 };
    let file = sweep_file(
        &dir,
        &format!(
            "{INLINE_BASE}[scenario.stop]\nt_end = {t_end:?}\n{}",
            axes("400", 1)
        ),
    );
    let out = dir.join("out");
    let child = ttmr()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--threads", "2", "--keep-trajectories"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let table = out.join("runs.csv");
    let rows = || {
        std::fs::read_to_string(&table)
            .map(|t| t.matches('\n').count().saturating_sub(1))
            .unwrap_or(0)
    };
    let deadline = Instant::now() + Duration::from_secs(60);
    while rows() < 3 {
        assert!(Instant::now() < deadline, "no rows after 60 s");
        std::thread::sleep(Duration::from_millis(1));
    }
    let before = rows();
    let sent = Instant::now();
    interrupt(&child);
    let output = child.wait_with_output().unwrap();
    let took = sent.elapsed();
    assert_eq!(output.status.code(), Some(130), "{}", stderr(&output));
    assert!(took < Duration::from_millis(500), "{took:?}");
    assert!(
        stderr(&output).contains("interrupted: the runs finished so far are kept in runs.csv"),
        "{}",
        stderr(&output)
    );
    let after = rows();
    assert!(
        (before..400).contains(&after),
        "{before} rows before, {after} after"
    );
    assert!(temp_files(&out).is_empty(), "{:?}", names(&out));
    let trajectories = out.join("trajectories");
    assert!(
        temp_files(&trajectories).is_empty(),
        "{:?}",
        names(&trajectories)
    );
    // Every row kept has its trajectory, and the sweep resumes from them.
    let output = ttmr()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--resume", "--threads", "2"])
        .output()
        .unwrap();
    assert_success(&output);
    assert!(
        stdout(&output).contains(&format!("{after} resumed")),
        "{}",
        stdout(&output)
    );
}

#[test]
fn a_rayon_num_threads_out_of_range_is_bad_input_before_any_thread_starts() {
    // rayon would start 20,000 threads for the fit's segments and the planner's samples (a
    // minute and more before any work), and silently ignore `abc`.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let fit = root.join("examples/fit/fit.toml");
    let planned = root.join("scenarios/mppi-sharp-turns.toml");
    let dir = temp_dir("reliability", "rayon-threads");
    for value in ["abc", "-1", "20000"] {
        for (command, file) in [("fit", &fit), ("run", &planned)] {
            let out = dir.join(format!("{command}-{value}"));
            let started = Instant::now();
            let output = ttmr()
                .env("RAYON_NUM_THREADS", value)
                .args([
                    command.as_ref(),
                    file.as_os_str(),
                    "--out".as_ref(),
                    out.as_os_str(),
                ])
                .output()
                .unwrap();
            let took = started.elapsed();
            let message = assert_clean_bad_input(&output);
            assert_eq!(
                message,
                format!(
                    "error: RAYON_NUM_THREADS = {value}: must be a whole number of threads from 1 \
                     to 256 (the most ttmr starts), or 0 or unset for one per core\n"
                ),
                "ttmr {command}"
            );
            assert!(took < Duration::from_secs(10), "ttmr {command}: {took:?}");
            // Refused before the output folder is touched.
            assert!(!out.exists(), "ttmr {command} made {}", out.display());
        }
    }
    // A count in range is used: the fit runs on one thread.
    let out = dir.join("fit-1");
    let output = ttmr()
        .env("RAYON_NUM_THREADS", "1")
        .args([
            "fit".as_ref(),
            fit.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .output()
        .unwrap();
    assert_success(&output);
    assert!(out.join("fit.json").exists());
}

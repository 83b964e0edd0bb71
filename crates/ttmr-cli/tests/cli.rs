//! The `ttmr` binary end to end: bundled scenarios, the template and `check` round trips, the
//! exit statuses and messages of bad input and failed simulations, and the result files.
//!
//! Long scenarios are run with a shorter `stop.t_end` (written into a copy of their text) so the
//! whole file runs in seconds even in debug builds.

mod support;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use support::{assert_success, read, stderr, stdout, temp_dir, ttmr};

/// The closed-form steady hitch angle on the paper's 23.5 m circle (docs/model.md), rad.
const PAPER_CIRCLE_HITCH_ANGLE: f64 = -0.053186475;

fn repo_file(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// `text` with `stop.t_end` set to `t_end` (TOML forbids a second `[stop]` table, so the line
/// is replaced or inserted under the existing header).
fn with_t_end(text: &str, t_end: f64) -> String {
    let line = format!("t_end = {t_end:?}");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if let Some(i) = lines
        .iter()
        .position(|l| l.trim_start().starts_with("t_end"))
    {
        lines[i] = line;
    } else if let Some(i) = lines.iter().position(|l| l.trim() == "[stop]") {
        lines.insert(i + 1, line);
    } else {
        lines.push(format!("[stop]\n{line}"));
    }
    lines.join("\n") + "\n"
}

fn run_with_stdin(command: &mut Command, input: &str) -> Output {
    let mut child = command
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

/// trajectory.csv as (header, columns of numbers; empty cells are NaN).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = read(path);
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut columns = vec![Vec::new(); header.len()];
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len(), "row {line:?}");
        for (column, cell) in columns.iter_mut().zip(cells) {
            column.push(if cell.is_empty() {
                f64::NAN
            } else {
                cell.parse().unwrap()
            });
        }
    }
    (header, columns)
}

fn column<'a>(csv: &'a (Vec<String>, Vec<Vec<f64>>), name: &str) -> &'a [f64] {
    let index = csv.0.iter().position(|c| c == name).unwrap();
    &csv.1[index]
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&read(dir.join("summary.json"))).unwrap()
}

fn leftover_temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.contains("tmp"))
        .collect()
}

/// Writes `scenario` to a file, runs it, and checks exit status 2, `error:` and every word.
fn assert_bad_input(test: &str, scenario: &str, words: &[&str]) {
    let dir = temp_dir("cli", test);
    let path = dir.join("bad.toml");
    std::fs::write(&path, scenario).unwrap();
    let output = ttmr()
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let message = stderr(&output);
    assert_eq!(output.status.code(), Some(2), "stderr:\n{message}");
    assert!(message.starts_with("error: "), "{message}");
    assert!(!message.contains("panicked"), "{message}");
    for word in words {
        assert!(message.contains(word), "{word:?} not in:\n{message}");
    }
    assert!(
        !dir.join("out").join("summary.json").exists(),
        "no results for bad input"
    );
}

#[test]
fn paper_circle_hitch_angle_settles_at_the_closed_form_value() {
    let dir = temp_dir("cli", "paper-circle");
    // 20 s: the hitch angle is within 1e-5 rad of its steady value after 16 s.
    let scenario = dir.join("paper-circle.toml");
    std::fs::write(
        &scenario,
        with_t_end(&read(repo_file("scenarios/paper-circle.toml")), 20.0),
    )
    .unwrap();
    let out = dir.join("results");
    let output = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&output);
    let printed = stdout(&output);
    assert!(printed.contains("paper-circle"), "{printed}");
    assert!(printed.contains(&format!("results in {}", out.display())));

    for file in [
        "trajectory.csv",
        "summary.json",
        "path.svg",
        "hitch_angle.svg",
        "swivel_disturbance.svg",
        "torques.svg",
    ] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    for svg in [
        "path.svg",
        "hitch_angle.svg",
        "swivel_disturbance.svg",
        "torques.svg",
    ] {
        let text = read(out.join(svg));
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
        assert!(text.contains("<polyline"), "{svg} has no data line");
    }
    assert!(read(out.join("path.svg")).contains("reference"));
    assert!(leftover_temp_files(&out).is_empty());

    let csv = read_csv(&out.join("trajectory.csv"));
    // The issue's columns for a four-caster trailer, then the core's kinetic energy.
    let expected = "t,x_q,y_q,theta_q,x_n,y_n,theta_n,hitch_angle,psi_1,psi_2,psi_3,psi_4,v_q,\
                    omega_q,tau_1,tau_2,tau_d_1,tau_d_2,x_ref,y_ref,theta_ref,e_x,e_y,e_theta,\
                    kinetic_energy";
    assert_eq!(csv.0.join(","), expected);
    let hitch = column(&csv, "hitch_angle");
    let settled = &hitch[hitch.len() * 4 / 5..];
    assert!(settled.len() > 50);
    for angle in settled {
        assert!(
            (angle - PAPER_CIRCLE_HITCH_ANGLE).abs() < 1e-4,
            "hitch angle {angle} after the transient"
        );
    }
    let t = column(&csv, "t");
    assert_eq!(t[0], 0.0);
    assert_eq!(*t.last().unwrap(), 20.0);

    let summary = summary(&out);
    assert_eq!(summary["scenario"], "paper-circle");
    assert_eq!(summary["t_reached"], 20.0);
    assert_eq!(summary["events"].as_array().unwrap().len(), 0);
    let max_hitch = summary["max_abs_hitch_angle"].as_f64().unwrap();
    assert!((max_hitch - PAPER_CIRCLE_HITCH_ANGLE.abs()).abs() < 1e-4);
}

#[test]
fn readme_command_runs_the_sharp_turns_and_says_where_the_results_went() {
    // `ttmr run scenarios/paper-sharp-turns.toml` from a working folder, shortened.
    let dir = temp_dir("cli", "readme");
    std::fs::create_dir_all(dir.join("scenarios")).unwrap();
    let bundled = repo_file("scenarios/paper-sharp-turns.toml");
    let bundled = if bundled.exists() {
        bundled
    } else {
        repo_file("scenarios/paper-circle.toml")
    };
    let name = bundled.file_stem().unwrap().to_string_lossy().into_owned();
    let relative = format!("scenarios/{name}.toml");
    std::fs::write(dir.join(&relative), with_t_end(&read(&bundled), 4.0)).unwrap();
    let output = ttmr()
        .current_dir(&dir)
        .args(["run", &relative])
        .output()
        .unwrap();
    assert_success(&output);
    let printed = stdout(&output);
    let results = Path::new("out").join(&name);
    assert!(
        printed.contains(&format!("results in {}", results.display())),
        "{printed}"
    );
    let summary = summary(&dir.join(&results));
    for metric in [
        "t_reached",
        "wall_time_s",
        "rms_tracking_error",
        "max_tracking_error",
        "robot_path_error_rms",
        "robot_path_error_max",
        "trailer_path_error_rms",
        "trailer_path_error_max",
        "max_abs_hitch_angle",
        "energy_supplied",
        "final_kinetic_energy",
    ] {
        let value = summary[metric].as_f64();
        assert!(value.is_some_and(f64::is_finite), "{metric}: {value:?}");
    }
    for pair in ["max_abs_tau_d", "peak_abs_torque"] {
        let values = summary[pair].as_array().unwrap();
        assert_eq!(values.len(), 2);
        assert!(values
            .iter()
            .all(|v| v.as_f64().is_some_and(f64::is_finite)));
    }
}

#[test]
fn template_runs_from_stdin_for_every_preset() {
    let dir = temp_dir("cli", "template");
    let presets: [Option<&str>; 4] = [
        None,
        Some("paper-fixed-casters"),
        Some("paper-four-casters"),
        Some("paper-four-casters-free"),
    ];
    for preset in presets {
        let mut new = ttmr();
        new.arg("new");
        if let Some(preset) = preset {
            new.args(["--preset", preset]);
        }
        let template = new.output().unwrap();
        assert_success(&template);
        let text = stdout(&template);
        assert!(text.contains("[reference]") && text.contains("type = \"kanayama\""));
        assert!(text.contains("# [vehicle.trailer.caster]"));
        if let Some(preset) = preset {
            assert!(text.contains(&format!("preset = \"{preset}\"")));
        }
        // `ttmr new | ttmr run -`, shortened from the template's 30 s.
        let out = dir.join(preset.unwrap_or("default"));
        let output = run_with_stdin(
            ttmr().arg("run").arg("-").arg("--out").arg(&out),
            &with_t_end(&text, 1.0),
        );
        assert_success(&output);
        assert_eq!(summary(&out)["scenario"], "stdin");
        assert!(out.join("trajectory.csv").is_file());
    }
}

#[test]
fn template_parses_unchanged() {
    let template = stdout(&ttmr().arg("new").output().unwrap());
    let output = run_with_stdin(ttmr().args(["check", "-"]), &template);
    assert_success(&output);
    assert!(stdout(&output).contains("t_end = 30.0"));
}

#[test]
fn run_from_stdin_without_out_writes_to_out_stdin() {
    let dir = temp_dir("cli", "stdin-default");
    let template = stdout(&ttmr().arg("new").output().unwrap());
    let output = run_with_stdin(
        ttmr().current_dir(&dir).args(["run", "-"]),
        &with_t_end(&template, 0.5),
    );
    assert_success(&output);
    assert!(stdout(&output).contains("results in out/stdin"));
    assert!(dir.join("out/stdin/summary.json").is_file());
}

#[test]
fn checked_scenario_runs_as_is_and_gives_the_same_trajectory() {
    let dir = temp_dir("cli", "check");
    let scenario = dir.join("circle.toml");
    std::fs::write(
        &scenario,
        with_t_end(&read(repo_file("scenarios/paper-circle.toml")), 2.0),
    )
    .unwrap();
    let check = ttmr().arg("check").arg(&scenario).output().unwrap();
    assert_success(&check);
    let resolved = stdout(&check);
    for filled in [
        "[vehicle.robot]",
        "body_mass = 50.0",
        "[vehicle.trailer.caster]",
        "trail = 0.04",
        "k_y = 16.0",
        "[initial]",
        "psi = [",
        "t_end = 2.0",
    ] {
        assert!(resolved.contains(filled), "{filled:?} not in:\n{resolved}");
    }

    let original = dir.join("original");
    assert_success(
        &ttmr()
            .arg("run")
            .arg(&scenario)
            .arg("--out")
            .arg(&original)
            .output()
            .unwrap(),
    );
    let again = dir.join("resolved");
    let output = run_with_stdin(
        ttmr().arg("run").arg("-").arg("--out").arg(&again),
        &resolved,
    );
    assert_success(&output);
    let (a, b) = (
        read_csv(&original.join("trajectory.csv")),
        read_csv(&again.join("trajectory.csv")),
    );
    assert_eq!(a.0, b.0);
    for (name, (x, y)) in a.0.iter().zip(a.1.iter().zip(&b.1)) {
        assert_eq!(x.len(), y.len());
        for (p, q) in x.iter().zip(y) {
            assert!(
                (p.is_nan() && q.is_nan()) || (p - q).abs() <= 1e-9 * (1.0 + p.abs()),
                "{name}: {p} vs {q}"
            );
        }
    }
}

#[test]
fn checked_chain_with_a_csv_reference_runs_from_stdin() {
    let dir = temp_dir("cli", "check-chain");
    std::fs::write(
        dir.join("path.csv"),
        "# t, x, y of a gentle curve\nt,x,y\n0,0,0\n1,0.4,0\n2,0.8,0.05\n3,1.2,0.15\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("chain.toml"),
        r#"
[vehicle]
preset = "paper-fixed-casters"

[[vehicle.trailers]]

[[vehicle.trailers]]
layout = "four-casters"
body_mass = 80.0

[vehicle.trailers.caster]
trail = 0.05

[reference]
type = "csv"
file = "path.csv"

[stop]
t_end = 1.0
"#,
    )
    .unwrap();
    // Checked from another folder: the CSV is found next to the scenario...
    let check = ttmr()
        .current_dir(std::env::temp_dir())
        .arg("check")
        .arg(dir.join("chain.toml"))
        .output()
        .unwrap();
    assert_success(&check);
    let resolved = stdout(&check);
    assert!(resolved.contains("[[vehicle.trailers]]"));
    assert!(resolved.contains("hitch_angles = [0.0, 0.0]"));
    assert!(resolved.contains("rows = ["));
    // ...and its rows travel with the resolved text, so stdin needs no file.
    let out = dir.join("results");
    let output = run_with_stdin(ttmr().arg("run").arg("-").arg("--out").arg(&out), &resolved);
    assert_success(&output);
    let csv = read_csv(&out.join("trajectory.csv"));
    assert!(csv.0.contains(&"hitch_angle2".to_string()));
    assert!(csv.0.contains(&"psi_6".to_string()));
}

#[test]
fn kinematic_run_has_no_torques_and_says_so() {
    let dir = temp_dir("cli", "kinematic");
    let scenario = dir.join("kinematic.toml");
    std::fs::write(
        &scenario,
        "[model]\ndynamics = \"kinematic\"\n\n[reference]\ntype = \"line\"\n\n[stop]\nt_end = 2.0\n",
    )
    .unwrap();
    let out = dir.join("results");
    let output = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&output);
    assert!(read(out.join("torques.svg")).contains("no torques (kinematic)"));
    assert!(summary(&out)["peak_abs_torque"].is_null());
    let csv = read_csv(&out.join("trajectory.csv"));
    assert!(column(&csv, "tau_1").iter().all(|t| t.is_nan()));
}

#[test]
fn open_loop_run_has_empty_reference_columns() {
    let dir = temp_dir("cli", "open-loop");
    let scenario = dir.join("open.toml");
    std::fs::write(
        &scenario,
        "[control]\ntype = \"torque-schedule\"\nsegments = [{ until = 0.5, tau = [2.0, 2.2] }]\n",
    )
    .unwrap();
    let out = dir.join("results");
    let output = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&output);
    assert!(stdout(&output).contains("n/a (no reference)"));
    let csv = read_csv(&out.join("trajectory.csv"));
    for name in ["x_ref", "y_ref", "theta_ref", "e_x", "e_y", "e_theta"] {
        assert!(column(&csv, name).iter().all(|v| v.is_nan()), "{name}");
    }
    assert!(!read(out.join("path.svg")).contains("reference"));
    assert_eq!(summary(&out)["t_end"], 0.5);
}

#[test]
fn jackknife_is_an_event_not_a_failure() {
    let dir = temp_dir("cli", "jackknife");
    let scenario = dir.join("push.toml");
    // Pushing the trailer backwards with a slight turn folds it.
    std::fs::write(
        &scenario,
        "[model]\ndynamics = \"kinematic\"\n\n[control]\ntype = \"velocity-schedule\"\n\
         segments = [{ until = 20.0, v = [-0.5, 0.05] }]\n\n[stop]\njackknife_angle = 0.5\n",
    )
    .unwrap();
    let out = dir.join("results");
    let output = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&output);
    assert!(stdout(&output).contains("jackknife at t = "));
    let summary = summary(&out);
    assert_eq!(summary["events"][0]["kind"], "jackknife");
    assert!(summary["t_reached"].as_f64().unwrap() < 20.0);
    assert!(read(out.join("hitch_angle.svg")).contains("jackknife"));
}

#[test]
fn unknown_key_is_bad_input() {
    assert_bad_input(
        "unknown-key",
        "[vehicle.robot]\nbody_mas = 3\n",
        &["bad.toml:2:1", "body_mas", "expected one of", "body_mass"],
    );
}

#[test]
fn negative_mass_is_bad_input() {
    assert_bad_input(
        "negative-mass",
        "[vehicle]\npreset = \"paper-four-casters\"\n\n[vehicle.robot]\nbody_mass = -5\n",
        &["bad.toml:5:1", "vehicle.robot.body_mass", "-5", "> 0 kg"],
    );
}

#[test]
fn hitch_on_the_axle_is_bad_input() {
    assert_bad_input(
        "hitch-to-axle",
        "[vehicle.trailer]\nhitch_to_axle = 0\n",
        &[
            "bad.toml:2:1",
            "vehicle.trailer.hitch_to_axle",
            "= 0",
            "> 0",
        ],
    );
}

#[test]
fn malformed_toml_is_bad_input() {
    assert_bad_input(
        "malformed",
        "[vehicle\npreset = \"paper-four-casters\"\n",
        &["bad.toml:1:", "expected"],
    );
}

#[test]
fn wrong_type_is_bad_input() {
    assert_bad_input(
        "wrong-type",
        "[reference]\ntype = \"circle\"\nradius = \"big\"\n",
        &[
            "bad.toml:3:10",
            "\"big\"",
            "expected f64",
            "radius = \"big\"",
        ],
    );
}

#[test]
fn empty_torque_schedule_is_bad_input() {
    assert_bad_input(
        "empty-schedule",
        "[control]\ntype = \"torque-schedule\"\nsegments = []\n",
        &["bad.toml:3:1", "control.segments", "at least one segment"],
    );
}

#[test]
fn key_of_another_type_is_bad_input() {
    assert_bad_input(
        "does-not-apply",
        "[reference]\ntype = \"line\"\nradius = 3.0\n",
        &["reference.radius", "does not apply", "line"],
    );
}

#[test]
fn missing_file_is_bad_input() {
    let missing = temp_dir("cli", "missing").join("no-such-scenario.toml");
    let output = ttmr().arg("run").arg(&missing).output().unwrap();
    let message = stderr(&output);
    assert_eq!(output.status.code(), Some(2), "{message}");
    assert!(message.contains("cannot read") && message.contains("no-such-scenario.toml"));
    assert!(!message.contains("panicked"));
    let output = ttmr().arg("check").arg(&missing).output().unwrap();
    assert_eq!(output.status.code(), Some(2));
}

#[test]
fn bad_command_line_is_bad_input() {
    for args in [
        &["new", "--preset", "no-such-preset"][..],
        &["run"][..],
        &["fly"][..],
    ] {
        let output = ttmr().args(args).output().unwrap();
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        assert!(!stderr(&output).contains("panicked"));
    }
}

#[test]
fn simulation_failure_exits_1() {
    let dir = temp_dir("cli", "blow-up");
    let scenario = dir.join("absurd.toml");
    std::fs::write(
        &scenario,
        "[control]\ntype = \"torque-schedule\"\nsegments = [{ until = 5.0, tau = [1e200, -1e200] }]\n",
    )
    .unwrap();
    let out = dir.join("results");
    let output = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let message = stderr(&output);
    assert_eq!(output.status.code(), Some(1), "{message}");
    assert!(
        message.starts_with("error: simulation failed at t = "),
        "{message}"
    );
    assert!(message.contains("non-finite"));
    assert!(!message.contains("panicked"));
    assert!(!out.join("summary.json").exists());
    assert!(!out.join("trajectory.csv").exists());
}

#[test]
fn unwritable_output_folder_is_bad_input() {
    let dir = temp_dir("cli", "unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let scenario = dir.join("s.toml");
    std::fs::write(
        &scenario,
        "[control]\ntype = \"torque-schedule\"\nsegments = [{ until = 0.1, tau = [1.0, 1.0] }]\n",
    )
    .unwrap();
    let out = file.join("results");
    let output = ttmr()
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let message = stderr(&output);
    assert_eq!(output.status.code(), Some(2), "{message}");
    assert!(
        message.contains("cannot write") && message.contains("a-file"),
        "{message}"
    );
    assert!(!message.contains("panicked"));
}

#[test]
fn rerun_replaces_every_result_file_and_leaves_no_temp_files() {
    let dir = temp_dir("cli", "rerun");
    let out = dir.join("results");
    for (i, tau) in ["1.0", "2.0"].iter().enumerate() {
        let scenario = dir.join(format!("s{i}.toml"));
        std::fs::write(
            &scenario,
            format!(
                "name = \"run-{i}\"\n[control]\ntype = \"torque-schedule\"\n\
                 segments = [{{ until = 0.2, tau = [{tau}, {tau}] }}]\n"
            ),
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
    }
    assert_eq!(summary(&out)["scenario"], "run-1");
    assert!(read(out.join("path.svg")).contains("run-1"));
    let csv = read_csv(&out.join("trajectory.csv"));
    assert_eq!(column(&csv, "tau_1")[0], 2.0);
    assert!(leftover_temp_files(&out).is_empty());
}

#[test]
fn closed_stdout_is_not_an_error() {
    let mut child = ttmr()
        .arg("new")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(!stderr(&output).contains("panicked"));
}

/// The fenced blocks of `language` in a Markdown text.
fn fenced_blocks(markdown: &str, language: &str) -> Vec<String> {
    let open = format!("```{language}");
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in markdown.lines() {
        match &mut current {
            None if line.trim_end() == open => current = Some(String::new()),
            Some(block) if line.trim_end() == "```" => {
                blocks.push(std::mem::take(block));
                current = None;
            }
            Some(block) => {
                block.push_str(line);
                block.push('\n');
            }
            None => {}
        }
    }
    blocks
}

#[test]
fn every_example_of_the_scenario_doc_runs() {
    let doc = read(repo_file("docs/scenario.md"));
    let dir = temp_dir("cli", "doc-examples");
    // The doc's CSV reference example is the file its TOML example names.
    let csv = fenced_blocks(&doc, "csv");
    assert_eq!(csv.len(), 1);
    std::fs::write(dir.join("reference.csv"), &csv[0]).unwrap();
    let examples = fenced_blocks(&doc, "toml");
    assert!(examples.len() >= 10, "{} examples", examples.len());
    for (i, example) in examples.iter().enumerate() {
        let path = dir.join(format!("example-{i}.toml"));
        std::fs::write(&path, with_t_end(example, 0.5)).unwrap();
        let output = ttmr()
            .arg("run")
            .arg(&path)
            .arg("--out")
            .arg(dir.join(format!("out-{i}")))
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "example {i}:\n{example}\n{}",
            stderr(&output)
        );
    }
}

/// `ttmr fit` on the bundled example (docs/fit.md) recovers the hidden vehicle of
/// examples/fit/truth.toml within two standard errors, writes fit.json, residuals.svg and a
/// fitted.toml that `ttmr run` takes.
#[test]
fn fit_example_recovers_the_hidden_vehicle_and_its_fitted_scenario_runs() {
    let dir = std::env::temp_dir().join(format!("ttmr-fit-example-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let output = Command::new(env!("CARGO_BIN_EXE_ttmr"))
        .args([
            "fit",
            repo_file("examples/fit/fit.toml").to_str().unwrap(),
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("converged after"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fit.json")).unwrap()).unwrap();
    let truth = [
        ("vehicle.trailer.body_mass", 120.0),
        ("vehicle.trailer.body_inertia", 15.0),
        ("vehicle.trailer.caster.trail", 0.05),
        ("vehicle.trailer.caster.rolling_resistance", 20.0),
        ("vehicle.robot.hitch_offset", 0.45),
    ];
    for (key, value) in truth {
        let estimate = report["estimates"][key].as_f64().unwrap();
        let se = report["standard_errors"][key].as_f64().unwrap();
        assert!(
            (estimate - value).abs() <= 2.0 * se,
            "{key}: {estimate} ± {se}"
        );
        assert_eq!(report["identifiable"][key], true);
    }
    assert!(std::fs::read_to_string(dir.join("residuals.svg"))
        .unwrap()
        .starts_with("<svg"));
    let run = Command::new(env!("CARGO_BIN_EXE_ttmr"))
        .args(["run", dir.join("fitted.toml").to_str().unwrap(), "--out"])
        .arg(dir.join("run"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fit file with a bound that excludes the guess is bad input (exit 2) located at the key.
#[test]
fn fit_with_bounds_excluding_the_guess_is_bad_input_at_its_line() {
    let dir = std::env::temp_dir().join(format!("ttmr-fit-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fit = dir.join("bad.toml");
    let example = repo_file("examples/fit");
    std::fs::write(
        &fit,
        format!(
            "base = \"{0}/guess.toml\"\nlogs = [\"{0}/field-log.csv\"]\n\n[[parameters]]\nkey = \"vehicle.trailer.body_mass\"\nupper = 100.0\n\n[noise]\nx_q = 0.01\n",
            example.display()
        ),
    )
    .unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_ttmr"))
        .args(["fit", fit.to_str().unwrap(), "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("bad.toml:6:1: parameters[0].upper = 100: the bounds [none, 100] exclude the initial guess 156"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

//! `replay.html` and `scenario.toml` from `ttmr run`, and `ttmr replay` rebuilding the page from a
//! run's CSV (docs/replay.md). The page in a browser is tested in tests/python/test_replay.py.

mod support;

use std::path::{Path, PathBuf};
use support::{assert_success, read, stderr, stdout, temp_dir, ttmr};

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

fn run(dir: &Path, scenario: &Path, extra: &[&str]) {
    let output = ttmr()
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    assert_success(&output);
}

/// The JSON embedded in a page.
fn embedded(page: &str) -> serde_json::Value {
    let start = page
        .find(r#"<script id="ttmr-data" type="application/json">"#)
        .unwrap();
    let rest = &page[start..];
    let rest = &rest[rest.find('>').unwrap() + 1..];
    let json = &rest[..rest.find("</script>").unwrap()];
    serde_json::from_str(&json.replace("<\\/", "</")).unwrap()
}

#[test]
fn the_sixty_second_sharp_turn_replay_is_one_file_under_two_megabytes() {
    let dir = temp_dir("replay", "sharp-turns");
    run(&dir, &scenario("paper-sharp-turns.toml"), &[]);
    let page = read(dir.join("replay.html"));
    assert!(page.len() <= 2 << 20, "{} bytes", page.len());
    assert!(!page.contains("<script src") && !page.contains("https://"));
    let data = embedded(&page);
    let frames = data["frames"].as_array().unwrap();
    let times = data["t"].as_array().unwrap();
    assert_eq!(frames.len(), times.len());
    assert!(frames.len() <= 2001);
    assert_eq!(times.first().unwrap().as_f64(), Some(0.0));
    assert_eq!(times.last().unwrap().as_f64(), Some(60.0));
    // Every frame holds every point of every shape.
    let points: u64 = data["shapes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["points"].as_u64().unwrap())
        .sum();
    assert!(frames
        .iter()
        .all(|f| f.as_array().unwrap().len() as u64 == 2 * points));
    assert_eq!(data["title"], "paper-sharp-turns");
}

#[test]
fn ttmr_replay_rebuilds_the_same_page_from_the_csv() {
    let dir = temp_dir("replay", "rebuild");
    run(&dir, &scenario("open-loop-torque.toml"), &[]);
    let written = read(dir.join("replay.html"));
    assert!(embedded(&written)["events"][0]["name"] == "jackknife");
    let again = dir.join("again.html");
    let output = ttmr()
        .arg("replay")
        .arg(dir.join("trajectory.csv"))
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert_success(&output);
    assert!(stdout(&output).contains("replay in"), "{}", stdout(&output));
    assert_eq!(read(&again), written);
    // The saved scenario runs as it is and gives the same trajectory.
    let rerun = temp_dir("replay", "rerun");
    run(&rerun, &dir.join("scenario.toml"), &[]);
    assert_eq!(
        read(rerun.join("trajectory.csv")),
        read(dir.join("trajectory.csv"))
    );
}

#[test]
fn replay_false_writes_no_page_and_removes_an_old_one() {
    let dir = temp_dir("replay", "off");
    let path = scenario("lane-change.toml");
    run(&dir, &path, &["--set", "stop.t_end=2"]);
    assert!(dir.join("replay.html").is_file());
    run(
        &dir,
        &path,
        &["--set", "stop.t_end=2", "--set", "output.replay=false"],
    );
    assert!(!dir.join("replay.html").exists());
    assert!(dir.join("summary.json").is_file());
}

#[test]
fn ttmr_replay_without_a_scenario_or_of_another_vehicle_is_bad_input() {
    let dir = temp_dir("replay", "bad");
    run(
        &dir,
        &scenario("lane-change.toml"),
        &["--set", "stop.t_end=2"],
    );
    let lonely = dir.join("lonely");
    std::fs::create_dir_all(&lonely).unwrap();
    std::fs::copy(dir.join("trajectory.csv"), lonely.join("trajectory.csv")).unwrap();
    let output = ttmr()
        .arg("replay")
        .arg(lonely.join("trajectory.csv"))
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("--scenario"),
        "{}",
        stderr(&output)
    );
    // A chain's scenario needs columns this one-trailer CSV does not have.
    let output = ttmr()
        .arg("replay")
        .arg(lonely.join("trajectory.csv"))
        .arg("--scenario")
        .arg(scenario("chain-reverse.toml"))
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    let message = stderr(&output);
    assert!(
        message.contains("trajectory.csv") && message.contains("no column `theta_n2`"),
        "{message}"
    );
    assert!(!lonely.join("replay.html").exists());
}

#[test]
fn run_mcap_is_written_only_when_asked() {
    let dir = temp_dir("replay", "mcap");
    let path = scenario("lane-change.toml");
    run(&dir, &path, &["--set", "stop.t_end=2", "--mcap"]);
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    // The MCAP magic at both ends: the file is complete.
    assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
    assert_eq!(&bytes[bytes.len() - 8..], b"\x89MCAP0\r\n");
    run(&dir, &path, &["--set", "stop.t_end=2"]);
    assert!(
        !dir.join("run.mcap").exists(),
        "an old run.mcap must not stay"
    );
    run(
        &dir,
        &path,
        &["--set", "stop.t_end=2", "--set", "output.mcap=true"],
    );
    assert!(dir.join("run.mcap").is_file());
}

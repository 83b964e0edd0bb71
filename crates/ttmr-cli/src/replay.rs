//! The animated replay page (docs/replay.md): `ttmr run` writes `replay.html` beside
//! `trajectory.csv` (unless `[output] replay = false`), and `ttmr replay trajectory.csv` rebuilds
//! it from a CSV, with the vehicle from the run folder's `scenario.toml` (or `--scenario`) and
//! the events from its `summary.json`. The page itself is `ttmr_replay::page`, which the wheel
//! shares.

use std::path::{Path, PathBuf};

use ttmr_core::fit::Log;
use ttmr_core::{Record, Simulation, Summary};

use crate::error::CliError;
use crate::output::{write_atomic, SUMMARY_FILE};

/// The replay page of a run.
pub const REPLAY_FILE: &str = "replay.html";
/// The run's scenario with every default written out (as `ttmr check` prints it).
pub const SCENARIO_FILE: &str = "scenario.toml";

/// Writes `dir/replay.html` for `record`, a run of `simulation`.
pub fn write_page(dir: &Path, record: &Record, simulation: &Simulation) -> Result<(), CliError> {
    let page = ttmr_replay::page(record, simulation.model(), simulation.obstacles())?;
    write_atomic(&dir.join(REPLAY_FILE), |w| w.write_all(page.as_bytes()))
}

/// What `ttmr replay` was asked.
pub struct Request<'a> {
    /// trajectory.csv of a run.
    pub csv: &'a Path,
    /// The run's scenario [default: scenario.toml beside the CSV].
    pub scenario: Option<&'a Path>,
    /// The page to write [default: replay.html beside the CSV].
    pub out: Option<&'a Path>,
}

/// `ttmr replay`: returns the text to print.
pub fn replay(request: &Request) -> Result<String, CliError> {
    let folder = request
        .csv
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let scenario_path = match request.scenario {
        Some(path) => path.to_path_buf(),
        None => {
            let beside = folder.join(SCENARIO_FILE);
            if !beside.is_file() {
                return Err(CliError::from(ttmr_core::Error::scenario(format!(
                    "{}: no {SCENARIO_FILE} beside it to take the vehicle from; give the run's \
                     scenario with --scenario FILE",
                    request.csv.display()
                ))));
            }
            beside
        }
    };
    let loaded = crate::load(&scenario_path, &[])?;

    let source = request.csv.display().to_string();
    let text = crate::input::read_referenced(request.csv).map_err(|e| CliError::Read {
        path: source.clone(),
        source: e,
    })?;
    let log = Log::from_csv(&text, &source)?;
    let summary_path = folder.join(SUMMARY_FILE);
    let mut summary = match std::fs::read_to_string(&summary_path) {
        Ok(json) => serde_json::from_str::<Summary>(&json).map_err(|e| {
            CliError::from(ttmr_core::Error::Scenario {
                location: Some(summary_path.display().to_string()),
                message: format!("not the summary.json of a run: {e}"),
            })
        })?,
        Err(_) => Summary::default(),
    };
    if summary.scenario.is_empty() {
        summary.scenario = loaded.scenario.name.clone().unwrap_or_default();
    }
    let mut columns = vec!["t".to_string()];
    columns.extend(log.names);
    let mut data = vec![log.times];
    data.extend(log.data);
    let record = Record {
        columns,
        data,
        summary,
    };
    let out: PathBuf = match request.out {
        Some(path) => path.to_path_buf(),
        None => folder.join(REPLAY_FILE),
    };
    let simulation = &loaded.simulation;
    let page = ttmr_replay::page(&record, simulation.model(), simulation.obstacles()).map_err(
        |e| match e {
            ttmr_core::Error::Scenario {
                location: None,
                message,
            } => CliError::from(ttmr_core::Error::Scenario {
                location: Some(source.clone()),
                message: format!("{message} (the vehicle is {})", scenario_path.display()),
            }),
            other => CliError::from(other),
        },
    )?;
    write_atomic(&out, |w| w.write_all(page.as_bytes()))?;
    Ok(format!("replay in {}\n", out.display()))
}

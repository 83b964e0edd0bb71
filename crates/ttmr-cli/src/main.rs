//! The `ttmr` command line: a thin shell over ttmr-core that reads TOML scenarios, runs them and
//! writes trajectory.csv, summary.json and SVG figures (see docs/scenario.md), and runs sweeps
//! into runs.csv (see docs/sweep.md).

mod error;
mod export;
mod fit;
mod foxglove;
mod input;
mod output;
mod plot;
mod progress;
mod replay;
mod report;
mod svg;
mod sweep;
#[cfg(feature = "parquet")]
mod tables;
mod template;

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::builder::PossibleValuesParser;
use clap::{Parser, Subcommand};
use ttmr_core::scenario::{FigureFormat, FigureFormats};
use ttmr_core::{Scenario, Simulation, Vehicle};

use crate::error::CliError;
use crate::output::{write_atomic, SUMMARY_FILE};
use crate::progress::Progress;

/// Simulate a differential-drive robot towing off-axle trailers on fixed and caster wheels.
#[derive(Parser)]
#[command(name = "ttmr", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario; write trajectory.csv, summary.json, SVG plots, replay.html and the resolved
    /// scenario.toml; print a summary.
    Run {
        /// Scenario TOML file, or `-` to read it from standard input.
        scenario: PathBuf,
        /// Output folder [default: out/<scenario name>/].
        #[arg(long, short, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Override a key without editing the file: a dotted key and a TOML value, e.g.
        /// `--set stop.t_end=5 --set vehicle.trailer.caster.trail=0.05` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Also write run.mcap for Foxglove (as `[output] mcap = true` does).
        #[arg(long)]
        mcap: bool,
        /// Also write trajectory.parquet (as `[output] parquet = true` does).
        #[arg(long)]
        parquet: bool,
        /// The figure files to write, e.g. `--figures svg,pdf,png` (instead of `[output]
        /// figures`; PNG at `[output] figure_dpi`).
        #[arg(long, value_name = "FORMATS", value_delimiter = ',',
              value_parser = PossibleValuesParser::new(FigureFormat::ALL.map(FigureFormat::extension)))]
        figures: Option<Vec<String>>,
    },
    /// Run every run of a sweep file in parallel; write runs.csv (one row per run) and sweep.json.
    Sweep {
        /// Sweep TOML file (docs/sweep.md).
        sweep: PathBuf,
        /// Output folder [default: out/<sweep file stem>/].
        #[arg(long, short, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Worker threads [default: one per core].
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
        threads: Option<u32>,
        /// Keep the runs already in DIR/runs.csv and run only the others.
        #[arg(long)]
        resume: bool,
        /// Also write each run's trajectory to DIR/trajectories/run-<i>.csv.
        #[arg(long)]
        keep_trajectories: bool,
    },
    /// Fit vehicle parameters to logged runs; write fit.json, fitted.toml and the residual
    /// figure (residuals.svg, in the base scenario's `[output] figures`).
    Fit {
        /// Fit TOML file (docs/fit.md): base scenario, logs, parameters, noise.
        fit: PathBuf,
        /// Output folder [default: out/<fit file stem>/].
        #[arg(long, short, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Rebuild the animated replay page of a run from its trajectory.csv.
    Replay {
        /// trajectory.csv of a run (a log in the same columns works too).
        csv: PathBuf,
        /// The run's scenario, for the vehicle [default: scenario.toml beside the CSV].
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
        /// The page to write [default: replay.html beside the CSV].
        #[arg(long, short, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Validate a scenario and print it with its defaults filled in.
    Check {
        /// Scenario TOML file, or `-` to read it from standard input.
        scenario: PathBuf,
        /// Override a key without editing the file (as for `run`; repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Print a commented template scenario.
    New {
        /// Vehicle preset of the template.
        #[arg(long, default_value = Vehicle::PRESETS[0],
              value_parser = PossibleValuesParser::new(Vehicle::PRESETS))]
        preset: String,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let interrupted = match cli.command {
        Command::Sweep { .. } => {
            "interrupted: the runs finished so far are kept in runs.csv (continue with --resume)"
        }
        _ => "interrupted",
    };
    // Ctrl-C removes the temp files being written and exits 130; without a handler (it could not
    // be installed) Ctrl-C still stops ttmr, and the next run removes what it left.
    let _ = ctrlc::set_handler(move || output::exit_interrupted(interrupted));
    let result = match cli.command {
        Command::Run {
            scenario,
            out,
            overrides,
            mcap,
            parquet,
            figures,
        } => figure_formats(figures).and_then(|figures| {
            run(
                &scenario,
                out.as_deref(),
                &overrides,
                Extras {
                    mcap,
                    parquet,
                    figures,
                },
            )
        }),
        Command::Sweep {
            sweep,
            out,
            threads,
            resume,
            keep_trajectories,
        } => sweep::sweep(&sweep::Request {
            path: &sweep,
            out: out.as_deref(),
            threads: threads.map(|n| n as usize),
            resume,
            keep_trajectories,
        })
        .and_then(|text| print(&text)),
        Command::Fit { fit, out } => fit::fit(&fit, out.as_deref()).and_then(|text| print(&text)),
        Command::Replay { csv, scenario, out } => replay::replay(&replay::Request {
            csv: &csv,
            scenario: scenario.as_deref(),
            out: out.as_deref(),
        })
        .and_then(|text| print(&text)),
        Command::Check {
            scenario,
            overrides,
        } => check(&scenario, &overrides),
        Command::New { preset } => template::template(&preset)
            .map_err(CliError::from)
            .and_then(|text| print(&text)),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => error.report(),
    }
}

/// A scenario read from a file (or stdin) and built into a simulation.
struct Loaded {
    scenario: Scenario,
    simulation: Simulation,
    /// The file as named in messages.
    source: String,
}

/// Reads and builds a scenario: `path` names it in error locations, its stem is the default
/// name and files it references resolve against its folder (stdin: `stdin`, the current folder).
fn load(path: &Path, overrides: &[String]) -> Result<Loaded, CliError> {
    let overrides = overrides
        .iter()
        .map(|o| ttmr_core::scenario::parse_override(o))
        .collect::<Result<Vec<_>, _>>()?;
    let from_stdin = path.as_os_str() == "-";
    let source = if from_stdin {
        "<stdin>".to_string()
    } else {
        path.display().to_string()
    };
    let text = input::read_toml(path, &source)?;
    let default_name = if from_stdin {
        "stdin".to_string()
    } else {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into())
    };
    let base = if from_stdin {
        PathBuf::new()
    } else {
        path.parent().map(Path::to_path_buf).unwrap_or_default()
    };
    let loader = |file: &str| input::read_referenced(&base.join(file));
    let (scenario, simulation) =
        ttmr_core::simulation::load_with(&text, &source, &default_name, &loader, &overrides)
            .map_err(|e| CliError::in_scenario(e, &text, &source))?;
    Ok(Loaded {
        scenario,
        simulation,
        source,
    })
}

/// The files `ttmr run` writes beyond the scenario's `[output]` keys (its command-line flags).
struct Extras {
    /// `--mcap`: run.mcap.
    mcap: bool,
    /// `--parquet`: trajectory.parquet.
    parquet: bool,
    /// `--figures`: the figure formats instead of `[output] figures`.
    figures: Option<FigureFormats>,
}

/// The formats of `--figures svg,pdf` (clap has checked each name); a format given twice is a
/// usage error.
fn figure_formats(names: Option<Vec<String>>) -> Result<Option<FigureFormats>, CliError> {
    let Some(names) = names else {
        return Ok(None);
    };
    let formats: Vec<FigureFormat> = names
        .iter()
        .filter_map(|name| {
            FigureFormat::ALL
                .into_iter()
                .find(|f| f.extension() == name)
        })
        .collect();
    FigureFormats::of(&formats)
        .map(Some)
        .map_err(|message| ttmr_core::Error::scenario(format!("--figures: {message}")).into())
}

/// `ttmr run`.
fn run(
    path: &Path,
    out: Option<&Path>,
    overrides: &[String],
    flags: Extras,
) -> Result<(), CliError> {
    let Loaded {
        scenario,
        simulation,
        source,
    } = load(path, overrides)?;
    let figure_formats = flags.figures.unwrap_or(scenario.output.figures);
    export::check_available(figure_formats)?;
    let name = scenario.name.clone().unwrap_or_else(|| "scenario".into());
    let dir = match out {
        Some(dir) => dir.to_path_buf(),
        None => Path::new("out").join(folder_name(&name)),
    };
    // An MPPI planner's samples roll out in parallel: on ttmr's pool (RAYON_NUM_THREADS
    // checked), not rayon's global one, which would start any number of threads it asks for.
    let pool = match simulation.resolved().planner {
        Some(_) => Some(ttmr_core::sweep::thread_pool(None)?),
        None => None,
    };
    output::prepare_dir(&dir)?;

    let mut progress = Progress::new(simulation.t_end());
    let mut simulate = || {
        simulation.run_with_progress(&mut |t| {
            progress.update(t);
            std::ops::ControlFlow::Continue(())
        })
    };
    let record = match &pool {
        Some(pool) => pool.install(simulate),
        None => simulate(),
    };
    progress.finish();
    let record = record?;

    output::remove_stale_summary(&dir)?;
    write_atomic(&dir.join("trajectory.csv"), |w| {
        output::write_csv(&record, w)
    })?;
    let figure_options = plot::Options::of(&scenario.output);
    export::write_figures(
        &dir,
        &plot::figures(
            &record,
            simulation.model(),
            simulation.obstacles(),
            &figure_options,
        ),
        figure_formats,
        scenario.output.figure_dpi,
    )?;
    let resolved = resolved_text(&scenario, &simulation, &source)?;
    write_atomic(&dir.join(replay::SCENARIO_FILE), |w| {
        w.write_all(resolved.as_bytes())
    })?;
    if scenario.output.replay {
        replay::write_page(&dir, &record, &simulation)?;
    } else {
        output::remove_file(&dir.join(replay::REPLAY_FILE))?;
    }
    if flags.mcap || scenario.output.mcap {
        let mut bytes = std::io::Cursor::new(Vec::new());
        foxglove::write(&record, simulation.model(), &mut bytes).map_err(|e| CliError::Write {
            path: dir.join(foxglove::MCAP_FILE),
            source: io::Error::other(e),
        })?;
        write_atomic(&dir.join(foxglove::MCAP_FILE), |w| {
            w.write_all(bytes.get_ref())
        })?;
    } else {
        output::remove_file(&dir.join(foxglove::MCAP_FILE))?;
    }
    let parquet_path = dir.join(output::TRAJECTORY_PARQUET);
    if flags.parquet || scenario.output.parquet {
        write_trajectory_parquet(&parquet_path, &record)?;
    } else {
        output::remove_file(&parquet_path)?;
    }
    write_atomic(&dir.join(SUMMARY_FILE), |w| {
        output::write_summary(&record.summary, w)
    })?;

    print(&format!(
        "{}results in {}\n",
        report::table(&record.summary),
        dir.display()
    ))
}

/// trajectory.parquet (crate::tables), written atomically.
#[cfg(feature = "parquet")]
fn write_trajectory_parquet(path: &Path, record: &ttmr_core::Record) -> Result<(), CliError> {
    let bytes = tables::to_bytes(&tables::trajectory(record)).map_err(|e| CliError::Write {
        path: path.to_path_buf(),
        source: io::Error::other(e),
    })?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// Without the `parquet` feature, asking for trajectory.parquet is an error, not a silent skip.
#[cfg(not(feature = "parquet"))]
fn write_trajectory_parquet(path: &Path, _record: &ttmr_core::Record) -> Result<(), CliError> {
    Err(CliError::Write {
        path: path.to_path_buf(),
        source: io::Error::other(
            "this ttmr was built without Parquet (cargo feature `parquet` of ttmr-cli); \
             rebuild with it or leave out --parquet / [output] parquet",
        ),
    })
}

/// `ttmr check`.
fn check(path: &Path, overrides: &[String]) -> Result<(), CliError> {
    let loaded = load(path, overrides)?;
    print(&resolved_text(
        &loaded.scenario,
        &loaded.simulation,
        &loaded.source,
    )?)
}

/// The scenario with every default written out, as `ttmr check` prints it and `ttmr run` saves
/// it (scenario.toml): it runs as it is, from any folder.
fn resolved_text(
    scenario: &Scenario,
    simulation: &Simulation,
    source: &str,
) -> Result<String, CliError> {
    let resolved = ttmr_core::resolve::written_out(scenario, simulation.resolved())?;
    let text = resolved.to_toml_string()?;
    Ok(format!(
        "# {source} resolved by `ttmr check` (ttmr {}). Keys left out take the defaults listed in\n\
         # docs/scenario.md.\n{text}",
        env!("CARGO_PKG_VERSION")
    ))
}

/// A scenario name made safe as one folder name: anything but letters, digits, `-`, `_` and `.`
/// becomes `_`, so a name cannot point outside `out/`.
fn folder_name(name: &str) -> String {
    let safe: String = name
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if safe.chars().all(|c| c == '.') {
        "scenario".into()
    } else {
        safe
    }
}

fn print(text: &str) -> Result<(), CliError> {
    let mut stdout = io::stdout().lock();
    stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
        .map_err(CliError::Stdout)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_names_stay_inside_out() {
        assert_eq!(folder_name("paper-circle"), "paper-circle");
        assert_eq!(folder_name("../etc/x y"), ".._etc_x_y");
        assert_eq!(folder_name(".."), "scenario");
        assert_eq!(folder_name(""), "scenario");
    }

    #[test]
    fn cli_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}

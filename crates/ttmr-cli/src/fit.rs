//! `ttmr fit FIT.toml --out DIR` (docs/fit.md): reads the fit file, its base scenario and logs,
//! runs the fit of ttmr-core, prints the report and writes `fit.json`, `fitted.toml` (the base
//! scenario with the estimates, which `ttmr run` takes) and the residual figure
//! (`residuals.svg`, or the formats of the base scenario's `[output] figures`).

use std::path::{Path, PathBuf};

use serde_json::json;
use ttmr_core::fit::{Fit, FitReport, LogColumns};
use ttmr_core::scenario::FigureFormat;
use ttmr_core::sweep::thread_pool;
use ttmr_replay::palette::{self, ROBOT, SECOND, TRAILER};

use crate::error::CliError;
use crate::export;
use crate::output::{self, write_atomic};
use crate::plot;
use crate::svg::{Figure, Line, Panel};

/// The fit's report as JSON.
pub const FIT_FILE: &str = "fit.json";
/// The base scenario with the estimates.
pub const FITTED_FILE: &str = "fitted.toml";
/// Residuals of each signal against time: `residuals.svg` (or `.pdf`, `.png`, as the base
/// scenario's `[output] figures` ask).
const RESIDUALS_STEM: &str = "residuals";

const COLORS: [&str; 4] = [ROBOT, TRAILER, SECOND, palette::TRAILERS[2]];

/// The columns of a log written as Parquet (a `.parquet` path in `logs`).
#[cfg(feature = "parquet")]
fn parquet_log(path: &Path) -> Result<LogColumns, String> {
    crate::tables::read_log(path)
}

/// Without the `parquet` feature a Parquet log is an error, not read as CSV.
#[cfg(not(feature = "parquet"))]
fn parquet_log(_path: &Path) -> Result<LogColumns, String> {
    Err(
        "this ttmr was built without Parquet (cargo feature `parquet` of ttmr-cli); \
         write the log as CSV or rebuild with the feature"
            .into(),
    )
}

/// Runs `ttmr fit` and returns the text to print.
pub fn fit(path: &Path, out: Option<&Path>) -> Result<String, CliError> {
    let source = path.display().to_string();
    let text = crate::input::read_toml(path, &source)?;
    let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let loader = |file: &str| crate::input::read_referenced(&folder.join(file));
    let parquet = |file: &str| {
        let parquet = Path::new(file)
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("parquet"));
        parquet.then(|| parquet_log(&folder.join(file)))
    };
    let fit = Fit::from_toml_str_with(&text, &source, &loader, &parquet)
        .map_err(|e| CliError::in_scenario(e, &text, &source))?;
    // The segments replay in parallel: on ttmr's pool (RAYON_NUM_THREADS checked), not rayon's
    // global one, which would start any number of threads RAYON_NUM_THREADS asks for.
    let pool = thread_pool(None)?;
    let dir = match out {
        Some(dir) => dir.to_path_buf(),
        None => {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "fit".into());
            PathBuf::from("out").join(crate::folder_name(&stem))
        }
    };
    output::prepare_dir(&dir)?;
    // Files of an earlier fit must not pass for this one's if it fails.
    let figures = fit.base().output;
    export::check_available(figures.figures)?;
    let residual_files = FigureFormat::ALL.map(|f| format!("{RESIDUALS_STEM}.{}", f.extension()));
    for file in [FIT_FILE, FITTED_FILE]
        .into_iter()
        .chain(residual_files.iter().map(String::as_str))
    {
        match std::fs::remove_file(dir.join(file)) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                return Err(CliError::Write {
                    path: dir.join(file),
                    source,
                })
            }
        }
    }
    eprintln!(
        "fitting {} logs in {} segments…",
        fit.logs().len(),
        fit.segments()
    );
    let report = pool.install(|| {
        fit.run(&mut |p| {
            eprintln!(
                "  iteration {:>3}: cost {:.6e}, continuity defect {:.1e} (damping {:.1e})",
                p.iteration, p.cost, p.defect, p.damping
            );
            std::ops::ControlFlow::Continue(())
        })
    })?;
    let fitted = report.fitted.to_toml_string()?;
    write_atomic(&dir.join(FITTED_FILE), |w| {
        writeln!(
            w,
            "# {source} fitted by `ttmr fit` (ttmr {}): the base scenario with the estimates.",
            env!("CARGO_PKG_VERSION")
        )?;
        w.write_all(fitted.as_bytes())
    })?;
    export::write_figures(
        &dir,
        &[(
            RESIDUALS_STEM,
            residual_figure(&report, &source, &plot::Options::of(&figures)),
        )],
        figures.figures,
        figures.figure_dpi,
    )?;
    // fit.json last: its presence says the fit finished.
    write_atomic(&dir.join(FIT_FILE), |w| {
        let text = serde_json::to_string_pretty(&report_json(&report, &source))
            .map_err(std::io::Error::other)?;
        writeln!(w, "{text}")
    })?;
    let written: Vec<String> = [FIT_FILE.to_string(), FITTED_FILE.to_string()]
        .into_iter()
        .chain(
            figures
                .figures
                .iter()
                .map(|f| format!("{RESIDUALS_STEM}.{}", f.extension())),
        )
        .collect();
    Ok(format!(
        "{}results in {}/ ({})\n",
        report.table(),
        dir.display(),
        written.join(", ")
    ))
}

/// A number for JSON: non-finite values (an undetermined standard error) as null.
fn number(value: f64) -> serde_json::Value {
    if value.is_finite() {
        json!(value)
    } else {
        serde_json::Value::Null
    }
}

fn report_json(report: &FitReport, source: &str) -> serde_json::Value {
    let p = report.keys.len();
    let by_key = |values: &[f64]| -> serde_json::Map<String, serde_json::Value> {
        report
            .keys
            .iter()
            .zip(values)
            .map(|(k, &v)| (k.clone(), number(v)))
            .collect()
    };
    json!({
        "fit": source,
        "keys": report.keys,
        "initial": by_key(&report.initial),
        "estimates": by_key(&report.estimates),
        "standard_errors": by_key(&report.standard_errors),
        "identifiable": report.keys.iter().zip(&report.identifiable)
            .map(|(k, &v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "correlation": (0..p).map(|a| (0..p).map(|b| number(report.correlation[(a, b)]))
            .collect::<Vec<_>>()).collect::<Vec<_>>(),
        "warnings": report.warnings,
        "converged": report.converged,
        "iterations": report.iterations,
        "evaluations": report.evaluations,
        "initial_cost": number(report.initial_cost),
        "cost": number(report.cost),
        "residual_scale": number(report.residual_scale),
        "residuals_count": report.samples,
        "degrees_of_freedom": report.degrees_of_freedom,
        "segments": report.segments,
        "signals": report.residuals.iter().map(|r| json!({
            "log": r.log,
            "signal": r.signal,
            "rms": number(r.rms),
            "noise": number(r.noise),
            "samples": r.residuals.len(),
        })).collect::<Vec<_>>(),
    })
}

/// One panel per signal: the residual of each log against time (angles in degrees, positions
/// in cm), with the ±σ band of the noise given.
fn residual_figure(report: &FitReport, source: &str, options: &plot::Options) -> String {
    let mut signals: Vec<&str> = Vec::new();
    for r in &report.residuals {
        if !signals.contains(&r.signal.as_str()) {
            signals.push(&r.signal);
        }
    }
    let panels = signals
        .iter()
        .map(|&signal| {
            let angle = signal.starts_with("theta")
                || signal.starts_with("psi")
                || signal.starts_with("hitch");
            let (scale, unit) = if angle {
                (180.0 / std::f64::consts::PI, "deg")
            } else if signal.starts_with("v_") {
                (1.0, "m/s")
            } else if signal.starts_with("omega") {
                (1.0, "rad/s")
            } else {
                (100.0, "cm")
            };
            let mut panel = Panel {
                y_label: format!("residual [{unit}]"),
                height: 180.0,
                ..Default::default()
            };
            let of_signal: Vec<_> = report
                .residuals
                .iter()
                .filter(|r| r.signal == signal)
                .collect();
            for (i, r) in of_signal.iter().enumerate() {
                let label = if of_signal.len() > 1 {
                    format!("{signal}, {} (RMS {:.3})", r.log, r.rms * scale)
                } else {
                    format!("{signal}: RMS {:.3} {unit}", r.rms * scale)
                };
                panel.lines.push(Line {
                    label: Some(label),
                    points: r
                        .times
                        .iter()
                        .zip(&r.residuals)
                        .map(|(&t, &v)| (t, v * scale))
                        .collect(),
                    color: COLORS[i % COLORS.len()],
                    dashed: false,
                    width: 0.8,
                });
            }
            if let Some(first) = of_signal.first() {
                let (t0, t1) = (
                    first.times.first().copied().unwrap_or(0.0),
                    first.times.last().copied().unwrap_or(1.0),
                );
                for sign in [1.0, -1.0] {
                    let level = sign * first.noise * scale;
                    panel.lines.push(Line {
                        label: (sign > 0.0).then(|| "±σ (noise given)".to_string()),
                        points: vec![(t0, level), (t1, level)],
                        color: palette::OVER_DATA,
                        dashed: true,
                        width: 1.6,
                    });
                }
            }
            panel
        })
        .collect();
    Figure {
        title: if options.titles {
            format!("{source}: residuals at the estimate")
        } else {
            String::new()
        },
        x_label: "t [s]".into(),
        panels,
    }
    .to_svg_with(&options.style)
}

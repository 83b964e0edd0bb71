//! `ttmr sweep` (docs/sweep.md): runs every run of a sweep file on a thread pool and writes the
//! results table `runs.csv`, one row per run, appended as runs finish so that a killed sweep keeps
//! every finished run and `--resume` carries on where it stopped.
//!
//! The folder holds `sweep.json` (what the sweep is, written first), `runs.csv` (rows in
//! completion order while the sweep runs, rewritten sorted by `run` once it completes) and, with
//! `--keep-trajectories`, `trajectories/run-<i>.csv`.

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use ttmr_core::sweep::{RunRow, Sweep, MAX_THREADS, METRICS};
use ttmr_core::Record;

use crate::error::CliError;
use crate::output::{self, write_atomic};
use crate::progress::SweepProgress;
use crate::report::number;

/// The results table.
pub const RUNS_FILE: &str = "runs.csv";
/// The results table as Parquet, written once the sweep completes (CLI feature `parquet`).
pub const PARQUET_FILE: &str = "runs.parquet";
/// What the sweep is: keys, run count, seed, base scenario.
pub const SWEEP_FILE: &str = "sweep.json";
/// Folder of the kept trajectories.
pub const TRAJECTORIES_DIR: &str = "trajectories";
/// The last column of runs.csv: whether the run jackknifed (`true`/`false`).
pub const JACKKNIFED: &str = "jackknifed";

/// What `ttmr sweep` was asked to do.
pub struct Request<'a> {
    /// The sweep file.
    pub path: &'a Path,
    /// Output folder (default `out/<sweep file stem>/`).
    pub out: Option<&'a Path>,
    /// Worker threads (None: one per core).
    pub threads: Option<usize>,
    /// Continue the table already in the output folder.
    pub resume: bool,
    /// Also write each run's trajectory.
    pub keep_trajectories: bool,
}

/// Runs the sweep and returns the summary to print.
pub fn sweep(request: &Request) -> Result<String, CliError> {
    let source = request.path.display().to_string();
    let text = crate::input::read_toml(request.path, &source)?;
    let folder = request
        .path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let loader = |file: &str| crate::input::read_referenced(&folder.join(file));
    let sweep = Sweep::from_toml_str(&text, &source, &loader)
        .map_err(|e| CliError::in_scenario(e, &text, &source))?;

    let dir = match request.out {
        Some(dir) => dir.to_path_buf(),
        None => {
            let stem = request
                .path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into());
            Path::new("out").join(crate::folder_name(&stem))
        }
    };
    output::prepare_dir(&dir)?;
    let runs_path = dir.join(RUNS_FILE);
    // runs.parquet is written once the table is complete: an older one never stands beside a
    // table still being written.
    output::remove_file(&dir.join(PARQUET_FILE))?;
    let header = header(&sweep);
    let description = description(&sweep);

    // Rows kept from an interrupted sweep, by run index, as their original text.
    let trajectories = dir.join(TRAJECTORIES_DIR);
    output::remove_stale_temp_files(&trajectories)?;
    let done = if request.resume {
        check_description(&dir.join(SWEEP_FILE), &description, &runs_path)?;
        match fs::read_to_string(&runs_path) {
            Ok(table) => {
                let (rows, columns) = finished_rows(&table, &header, &sweep, &runs_path)?;
                if columns == Columns::BeforeJackknifed {
                    let _ = writeln!(
                        io::stderr(),
                        "note: {} has no {JACKKNIFED} column (an earlier ttmr wrote it): its {} \
                         rows are given one from their jackknife_t (true where it is set), and \
                         the table is rewritten with it",
                        runs_path.display(),
                        rows.len()
                    );
                }
                rows
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => BTreeMap::new(),
            Err(e) => {
                return Err(CliError::Read {
                    path: runs_path.display().to_string(),
                    source: e,
                })
            }
        }
    } else {
        remove_stale_trajectories(&dir)?;
        BTreeMap::new()
    };
    write_atomic(&dir.join(SWEEP_FILE), |w| {
        let text = serde_json::to_string_pretty(&description).map_err(io::Error::other)?;
        writeln!(w, "{text}")
    })?;
    // The kept rows alone (a torn last line of a killed sweep is dropped), then append.
    write_table(&runs_path, &header, &done)?;
    let file = fs::OpenOptions::new()
        .append(true)
        .open(&runs_path)
        .map_err(|source| CliError::Write {
            path: runs_path.clone(),
            source,
        })?;
    if request.keep_trajectories {
        fs::create_dir_all(&trajectories).map_err(|source| CliError::Write {
            path: trajectories.clone(),
            source,
        })?;
    }

    let todo: Vec<usize> = (0..sweep.len()).filter(|i| !done.contains_key(i)).collect();
    let resumed = done.len();
    let table = Mutex::new(Table {
        writer: BufWriter::new(file),
        rows: done,
        failed_now: 0,
        jackknifed_now: 0,
        stopped: None,
    });
    let threads = thread_count(request.threads, todo.len());
    let progress = SweepProgress::new(todo.len());
    let started = Instant::now();
    let on_run = |row: RunRow, record: Option<Record>| {
        // A trajectory is written before its row, so a row in runs.csv means its file exists.
        let kept = match (&record, request.keep_trajectories) {
            (Some(record), true) => {
                let path = trajectories.join(format!("run-{}.csv", row.run));
                write_atomic(&path, |w| output::write_csv(record, w))
            }
            _ => Ok(()),
        };
        let Ok(mut table) = table.lock() else {
            return;
        };
        if table.stopped.is_some() {
            return;
        }
        let line = row_line(&row);
        let (failed, jackknifed) = (row.error.is_some(), row.jackknifed());
        let written = kept.and_then(|()| {
            table
                .writer
                .write_all(line.as_bytes())
                .and_then(|()| table.writer.flush())
                .map_err(|source| CliError::Write {
                    path: runs_path.clone(),
                    source,
                })
        });
        match written {
            Ok(()) => {
                table.failed_now += usize::from(failed);
                table.jackknifed_now += usize::from(jackknifed);
                table.rows.insert(
                    row.run,
                    Finished {
                        line,
                        failed,
                        jackknifed,
                    },
                );
                progress.run_finished(failed, jackknifed);
            }
            Err(e) => table.stopped = Some(e),
        }
    };
    let outcome = sweep.run_many_recorded(&todo, Some(threads), &on_run);
    let wall_time_s = started.elapsed().as_secs_f64();
    progress.finish();
    let table = table.into_inner().map_err(|_| {
        CliError::SweepStopped(Box::new(CliError::Write {
            path: runs_path.clone(),
            source: io::Error::other("a worker thread panicked while writing a row"),
        }))
    })?;
    outcome.map_err(|e| CliError::SweepStopped(Box::new(e.into())))?;
    if let Some(e) = table.stopped {
        return Err(CliError::SweepStopped(Box::new(e)));
    }
    drop(table.writer);
    write_table(&runs_path, &header, &table.rows)
        .map_err(|e| CliError::SweepStopped(Box::new(e)))?;
    #[cfg(feature = "parquet")]
    write_parquet(&dir.join(PARQUET_FILE), &sweep, &header, &table.rows)
        .map_err(|e| CliError::SweepStopped(Box::new(e)))?;
    let failed = table.rows.values().filter(|row| row.failed).count();
    let jackknifed = table.rows.values().filter(|row| row.jackknifed).count();
    // The counts go into sweep.json once the table is complete.
    let mut complete = description;
    if let Some(fields) = complete.as_object_mut() {
        fields.insert("failed".into(), failed.into());
        fields.insert(JACKKNIFED.into(), jackknifed.into());
    }
    write_atomic(&dir.join(SWEEP_FILE), |w| {
        let text = serde_json::to_string_pretty(&complete).map_err(io::Error::other)?;
        writeln!(w, "{text}")
    })
    .map_err(|e| CliError::SweepStopped(Box::new(e)))?;

    Ok(summary(&Summary {
        sweep: &sweep,
        source: &source,
        ran: todo.len(),
        resumed,
        failed,
        failed_now: table.failed_now,
        jackknifed,
        jackknifed_now: table.jackknifed_now,
        wall_time_s,
        threads,
        runs_path: &runs_path,
        trajectories: request.keep_trajectories.then_some(trajectories.as_path()),
    }))
}

/// The worker threads for `runs` runs: `requested` (default one per core), at most one per run
/// and at most [`MAX_THREADS`]; a `--threads` lowered is said on stderr.
fn thread_count(requested: Option<usize>, runs: usize) -> usize {
    let cores = std::thread::available_parallelism()
        .map(usize::from)
        .unwrap_or(1);
    let wanted = requested.unwrap_or(cores).max(1);
    let threads = wanted.min(MAX_THREADS).min(runs.max(1));
    if let Some(requested) = requested.filter(|n| *n > threads) {
        let why = if threads == runs.max(1) && runs < MAX_THREADS {
            format!("one per run to do ({runs})")
        } else {
            format!("the most ttmr sweep starts ({MAX_THREADS})")
        };
        let _ = writeln!(
            io::stderr(),
            "note: --threads {requested} lowered to {threads}: {why}"
        );
    }
    threads
}

/// The table while the sweep runs.
struct Table {
    /// runs.csv, opened for appending.
    writer: BufWriter<fs::File>,
    /// Every finished row (resumed and new) by run index.
    rows: BTreeMap<usize, Finished>,
    /// Failed runs among those run now.
    failed_now: usize,
    /// Jackknifed runs among those run now.
    jackknifed_now: usize,
    /// The first write failure; once set, no more rows are written.
    stopped: Option<CliError>,
}

/// A finished row of runs.csv: its text (with the newline) and what it says.
struct Finished {
    line: String,
    failed: bool,
    jackknifed: bool,
}

/// The columns of runs.csv: `run`, each varied key, each metric, `error`, `jackknifed`.
/// (`jackknifed` came last, after the others, so that every earlier column kept its place.)
fn header(sweep: &Sweep) -> Vec<String> {
    std::iter::once("run".to_string())
        .chain(sweep.keys().iter().cloned())
        .chain(METRICS.iter().map(|m| m.to_string()))
        .chain(["error".to_string(), JACKKNIFED.to_string()])
        .collect()
}

/// Which columns an existing runs.csv has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Columns {
    /// This sweep's.
    Current,
    /// This sweep's less the last, `jackknifed`: written by a ttmr from before that column.
    BeforeJackknifed,
}

/// sweep.json: what a results folder holds, checked again by `--resume`.
fn description(sweep: &Sweep) -> serde_json::Value {
    serde_json::json!({
        "base": sweep.base_name(),
        "keys": sweep.keys(),
        "runs": sweep.len(),
        "seed": sweep.seed(),
    })
}

/// A resumed sweep must be the one that started the folder: same keys, run count, seed, base.
fn check_description(
    path: &Path,
    description: &serde_json::Value,
    runs_path: &Path,
) -> Result<(), CliError> {
    let text = match fs::read_to_string(path) {
        Ok(text) => text,
        // A folder with no results yet: the whole sweep runs.
        Err(e) if e.kind() == io::ErrorKind::NotFound && !runs_path.exists() => return Ok(()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(CliError::Resume {
                path: runs_path.to_path_buf(),
                message: format!(
                    "the folder has no {SWEEP_FILE}, so which sweep wrote it cannot be checked; \
                     ttmr does not guess: leave out --resume to start over (runs.csv is \
                     replaced), or give another --out"
                ),
            })
        }
        Err(e) => {
            return Err(CliError::Read {
                path: path.display().to_string(),
                source: e,
            })
        }
    };
    let found = serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .filter(|v| v.is_object())
        .ok_or_else(|| CliError::Resume {
            path: runs_path.to_path_buf(),
            message: format!(
                "{} is not what ttmr sweep writes, so which sweep wrote the folder cannot be \
                 checked: leave out --resume to start over, or give another --out",
                path.display()
            ),
        })?;
    for field in ["base", "keys", "runs", "seed"] {
        if found.get(field) != description.get(field) {
            return Err(CliError::Resume {
                path: runs_path.to_path_buf(),
                message: format!(
                    "it was written by another sweep ({SWEEP_FILE} has {field} = {}, this sweep \
                     has {}); give another --out, or leave out --resume to start over",
                    found.get(field).unwrap_or(&serde_json::Value::Null),
                    description.get(field).unwrap_or(&serde_json::Value::Null),
                ),
            });
        }
    }
    Ok(())
}

/// The complete rows of an existing runs.csv, checked against this sweep: the header must match,
/// and each row's parameters must be the ones this sweep gives its run. A last line without its
/// newline (the sweep was killed while writing it) is dropped; a repeated run is kept once.
///
/// A table written before runs.csv had its last column, `jackknifed`, is accepted: each row is
/// given the cell from its `jackknife_t` (set exactly when the run jackknifed), so the rows are
/// the ones this sweep writes.
fn finished_rows(
    table: &str,
    header: &[String],
    sweep: &Sweep,
    path: &Path,
) -> Result<(BTreeMap<usize, Finished>, Columns), CliError> {
    let resume_error = |message: String| CliError::Resume {
        path: path.to_path_buf(),
        message,
    };
    let mut records = records(table).into_iter();
    let Some((_, first)) = records.next() else {
        // Empty or a torn header: nothing finished.
        return Ok((BTreeMap::new(), Columns::Current));
    };
    let found = fields(first);
    let columns = if found == header {
        Columns::Current
    } else if header.split_last().map(|(_, before)| before) == Some(&found[..]) {
        Columns::BeforeJackknifed
    } else {
        return Err(resume_error(format!(
            "its columns are\n  {}\nbut this sweep's are\n  {}\ngive another --out, or leave \
             out --resume to start over",
            found.join(","),
            header.join(",")
        )));
    };
    let keys = sweep.keys();
    let error_at = 1 + keys.len() + METRICS.len();
    let jackknife_t_at = METRICS
        .iter()
        .position(|m| *m == "jackknife_t")
        .map(|i| 1 + keys.len() + i);
    let mut rows = BTreeMap::new();
    for (line, raw) in records {
        let cells = fields(raw);
        if cells.len() != found.len() {
            return Err(resume_error(format!(
                "line {line} has {} cells, the header {}",
                cells.len(),
                found.len()
            )));
        }
        let run = cells[0]
            .parse::<usize>()
            .ok()
            .filter(|run| *run < sweep.len())
            .ok_or_else(|| {
                resume_error(format!(
                    "line {line}: run {:?} is not a run of this sweep (0 to {})",
                    cells[0],
                    sweep.len() - 1
                ))
            })?;
        for ((key, value), cell) in keys.iter().zip(sweep.parameters(run)).zip(&cells[1..]) {
            let expected = value_cell(&value);
            if fields(&expected).first() != Some(cell) {
                return Err(resume_error(format!(
                    "line {line}: run {run} has {key} = {cell} but this sweep gives it \
                     {expected}; it was written by another sweep (give another --out, or leave \
                     out --resume to start over)"
                )));
            }
        }
        let failed = cells.get(error_at).is_some_and(|cell| !cell.is_empty());
        let (jackknifed, text) = match columns {
            Columns::Current => match cells.last().map(String::as_str) {
                Some("true") => (true, raw.to_string()),
                Some("false") => (false, raw.to_string()),
                other => {
                    return Err(resume_error(format!(
                        "line {line}: run {run} has {JACKKNIFED} = {}, not true or false",
                        other.unwrap_or_default()
                    )))
                }
            },
            Columns::BeforeJackknifed => {
                let jackknifed = jackknife_t_at
                    .and_then(|at| cells.get(at))
                    .is_some_and(|cell| !cell.is_empty());
                let kept = raw.strip_suffix('\n').unwrap_or(raw);
                (jackknifed, format!("{kept},{jackknifed}\n"))
            }
        };
        rows.entry(run).or_insert(Finished {
            line: text,
            failed,
            jackknifed,
        });
    }
    Ok((rows, columns))
}

/// The complete records of a CSV text (each with the line it starts on and its text including
/// the newline); a quoted cell may hold newlines. A last record without its newline is torn and
/// left out.
fn records(text: &str) -> Vec<(usize, &str)> {
    let mut records = Vec::new();
    let (mut start, mut line, mut start_line) = (0, 1, 1);
    let mut quoted = false;
    for (i, c) in text.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '\n' => {
                line += 1;
                if !quoted {
                    records.push((start_line, &text[start..=i]));
                    start = i + 1;
                    start_line = line;
                }
            }
            _ => {}
        }
    }
    records
}

/// The cells of one CSV record (quotes removed, `""` read as `"`).
fn fields(record: &str) -> Vec<String> {
    let record = record.strip_suffix('\n').unwrap_or(record);
    let mut cells = Vec::new();
    let mut cell = String::new();
    let mut quoted = false;
    let mut chars = record.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => cells.push(std::mem::take(&mut cell)),
            c => cell.push(c),
        }
    }
    cells.push(cell);
    cells
}

/// A cell quoted when it holds a comma, a quote or a line break.
fn quoted(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// A parameter value as a cell: numbers in Rust's shortest round-trip form, strings unquoted
/// (CSV-quoted when needed), anything else as TOML.
fn value_cell(value: &toml::Value) -> String {
    match value {
        toml::Value::Float(v) => format!("{v}"),
        toml::Value::Integer(v) => format!("{v}"),
        toml::Value::Boolean(v) => format!("{v}"),
        toml::Value::String(s) => quoted(s),
        other => quoted(&other.to_string()),
    }
}

/// One row of runs.csv, with its newline.
fn row_line(row: &RunRow) -> String {
    let mut cells = vec![row.run.to_string()];
    cells.extend(row.parameters.iter().map(value_cell));
    cells.extend(
        row.metrics()
            .iter()
            .map(|m| m.map(|v| format!("{v}")).unwrap_or_default()),
    );
    cells.push(row.error.as_deref().map(quoted).unwrap_or_default());
    cells.push(row.jackknifed().to_string());
    cells.join(",") + "\n"
}

/// Writes runs.csv atomically: the header, then `rows` in run order.
fn write_table(
    path: &Path,
    header: &[String],
    rows: &BTreeMap<usize, Finished>,
) -> Result<(), CliError> {
    write_atomic(path, |w| {
        writeln!(w, "{}", header.join(","))?;
        rows.values()
            .try_for_each(|row| w.write_all(row.line.as_bytes()))
    })
}

/// Writes runs.parquet atomically: the columns of runs.csv, typed (crate::tables): the varied
/// keys from the sweep's own values, the metrics and the error read back from the rows' cells.
#[cfg(feature = "parquet")]
fn write_parquet(
    path: &Path,
    sweep: &Sweep,
    header: &[String],
    rows: &BTreeMap<usize, Finished>,
) -> Result<(), CliError> {
    use crate::tables::{Column, Values};
    let bad = |message: String| CliError::Write {
        path: path.to_path_buf(),
        source: io::Error::other(message),
    };
    let runs: Vec<usize> = rows.keys().copied().collect();
    let cells: Vec<Vec<String>> = rows.values().map(|row| fields(&row.line)).collect();
    let keys = sweep.keys().len();
    let parameters: Vec<Vec<toml::Value>> = runs.iter().map(|&run| sweep.parameters(run)).collect();
    let mut columns = vec![Column {
        name: header[0].clone(),
        values: Values::Int(runs.iter().map(|&run| run as i64).collect()),
    }];
    for (k, name) in header[1..=keys].iter().enumerate() {
        let values: Vec<&toml::Value> = parameters.iter().map(|p| &p[k]).collect();
        let is = |test: fn(&toml::Value) -> bool| values.iter().all(|v| test(v));
        let values = if is(|v| v.is_integer()) {
            Values::Int(values.iter().filter_map(|v| v.as_integer()).collect())
        } else if is(|v| v.is_integer() || v.is_float()) {
            Values::Float(
                values
                    .iter()
                    .map(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
                    .collect(),
            )
        } else if is(|v| v.is_bool()) {
            Values::Bool(values.iter().filter_map(|v| v.as_bool()).collect())
        } else {
            Values::Text(
                values
                    .iter()
                    .map(|v| Some(v.as_str().map_or_else(|| v.to_string(), str::to_string)))
                    .collect(),
            )
        };
        columns.push(Column {
            name: name.clone(),
            values,
        });
    }
    for (i, name) in header.iter().enumerate().skip(1 + keys).take(METRICS.len()) {
        let values = cells
            .iter()
            .map(|row| match row[i].as_str() {
                "" => Ok(None),
                cell => cell
                    .parse::<f64>()
                    .map(Some)
                    .map_err(|_| bad(format!("{name} = {cell:?} is not a number"))),
            })
            .collect::<Result<_, _>>()?;
        columns.push(Column {
            name: name.clone(),
            values: Values::Float(values),
        });
    }
    let error_at = 1 + keys + METRICS.len();
    columns.push(Column {
        name: header[error_at].clone(),
        values: Values::Text(
            cells
                .iter()
                .map(|row| Some(row[error_at].clone()).filter(|e| !e.is_empty()))
                .collect(),
        ),
    });
    columns.push(Column {
        name: header[error_at + 1].clone(),
        values: Values::Bool(rows.values().map(|row| row.jackknifed).collect()),
    });
    let bytes = crate::tables::to_bytes(&columns).map_err(|e| bad(e.to_string()))?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// Removes the trajectories of an earlier sweep into the same folder (`trajectories/run-<i>.csv`
/// only), so the folder never mixes two sweeps.
fn remove_stale_trajectories(dir: &Path) -> Result<(), CliError> {
    let folder = dir.join(TRAJECTORIES_DIR);
    let Ok(entries) = fs::read_dir(&folder) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let is_run = name
            .strip_prefix("run-")
            .and_then(|rest| rest.strip_suffix(".csv"))
            .is_some_and(|i| i.parse::<usize>().is_ok());
        if is_run {
            fs::remove_file(entry.path()).map_err(|source| CliError::Write {
                path: entry.path(),
                source,
            })?;
        }
    }
    Ok(())
}

/// What the summary reports.
struct Summary<'a> {
    sweep: &'a Sweep,
    source: &'a str,
    ran: usize,
    resumed: usize,
    failed: usize,
    failed_now: usize,
    jackknifed: usize,
    jackknifed_now: usize,
    wall_time_s: f64,
    threads: usize,
    runs_path: &'a Path,
    trajectories: Option<&'a Path>,
}

/// The lines printed after a sweep.
fn summary(s: &Summary) -> String {
    let total = s.sweep.len();
    let mut runs = format!("{total} ({} run now", s.ran);
    if s.resumed > 0 {
        runs += &format!(", {} resumed", s.resumed);
    }
    runs += ")";
    let failed = match (s.failed, s.failed_now) {
        (0, _) => "0".to_string(),
        (all, now) if all == now => format!("{all} (the error column of runs.csv says why)"),
        (all, now) => format!("{all} ({now} of them now; the error column of runs.csv says why)"),
    };
    let jackknifed = match (s.jackknifed, s.jackknifed_now) {
        (0, _) => "0".to_string(),
        (all, now) if all == now => {
            format!("{all} (each stopped early; jackknife_t in runs.csv says when)")
        }
        (all, now) => {
            format!("{all} ({now} of them now; jackknife_t in runs.csv says when)")
        }
    };
    let throughput = if s.ran > 0 && s.wall_time_s > 0.0 {
        format!(
            "{} runs/s on {} thread{}",
            number(s.ran as f64 / s.wall_time_s),
            s.threads,
            if s.threads == 1 { "" } else { "s" }
        )
    } else {
        "n/a (no run this time)".to_string()
    };
    let mut rows = vec![
        (
            "sweep",
            format!("{} (base {})", s.source, s.sweep.base_name()),
        ),
        ("runs", runs),
        ("failed", failed),
        (JACKKNIFED, jackknifed),
        ("wall time", format!("{} s", number(s.wall_time_s))),
        ("throughput", throughput),
    ];
    if let Some(dir) = s.trajectories {
        rows.push(("trajectories", format!("{}", dir.display())));
    }
    let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    let mut out = String::new();
    for (label, value) in rows {
        out += &format!("{label:<width$}  {value}\n");
    }
    out + &format!("results in {}\n", s.runs_path.display())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_with_commas_quotes_or_newlines_are_quoted_and_read_back() {
        let message = "vehicle.robot.body_mass = -5: must be > 0 kg, \"really\"\nsecond line";
        let line = format!("3,{},x\n", quoted(message));
        assert_eq!(fields(&line), vec!["3", message, "x"]);
        assert_eq!(quoted("plain"), "plain");
    }

    #[test]
    fn a_torn_last_record_is_left_out() {
        let text = "run,error\n0,\"a\nb\"\n1,";
        let records = records(text);
        assert_eq!(records, vec![(1, "run,error\n"), (2, "0,\"a\nb\"\n")]);
    }

    #[test]
    fn values_are_written_in_shortest_form() {
        assert_eq!(value_cell(&toml::Value::Float(0.1)), "0.1");
        assert_eq!(value_cell(&toml::Value::Float(50.0)), "50");
        assert_eq!(value_cell(&toml::Value::String("rk4".into())), "rk4");
        assert_eq!(value_cell(&toml::Value::Boolean(true)), "true");
    }
}

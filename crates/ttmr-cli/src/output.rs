//! Result files: atomic writes (temp file in the same folder, then rename), trajectory.csv and
//! summary.json.
//!
//! A file is either absent, the previous run's complete file, or this run's complete file: never
//! half written under its final name. `summary.json` is written last and removed before anything
//! else is written, so its presence means the folder holds one complete run.
//!
//! Temporary files are named `.<file>.ttmr-tmp-<pid>` (hidden, and never ending like a result).
//! Those in flight are removed on Ctrl-C ([`exit_interrupted`]); those a killed ttmr left behind
//! are removed by the next ttmr that writes into the same folder ([`remove_stale_temp_files`]).

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use ttmr_core::{Record, Summary};

use crate::error::CliError;

/// Name of the summary file, written last.
pub const SUMMARY_FILE: &str = "summary.json";
/// The trajectory as Parquet (`[output] parquet = true` or `--parquet`; CLI feature `parquet`).
pub const TRAJECTORY_PARQUET: &str = "trajectory.parquet";

/// Creates `dir` (and its parents) and checks that files can be created in it, so that a bad
/// `--out` is reported before a long simulation rather than after it.
pub fn prepare_dir(dir: &Path) -> Result<(), CliError> {
    let fail = |source| CliError::Write {
        path: dir.to_path_buf(),
        source,
    };
    fs::create_dir_all(dir).map_err(fail)?;
    remove_stale_temp_files(dir)?;
    let probe = temp_path(&dir.join("write-probe"));
    drop(create_temp(&probe).map_err(fail)?);
    let removed = fs::remove_file(&probe).map_err(fail);
    forget_temp(&probe);
    removed
}

/// Removes the previous run's summary (if any) before new result files replace the old ones.
pub fn remove_stale_summary(dir: &Path) -> Result<(), CliError> {
    remove_file(&dir.join(SUMMARY_FILE))
}

/// Removes `path` if it is there (an earlier run's file that this run does not write).
pub fn remove_file(path: &Path) -> Result<(), CliError> {
    let path = path.to_path_buf();
    match fs::remove_file(&path) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(CliError::Write { path, source: e }),
        _ => Ok(()),
    }
}

/// The suffix of ttmr's temporary files, before the pid.
const TEMP_MARK: &str = ".ttmr-tmp-";

/// `.<name>.ttmr-tmp-<pid>` beside `path`.
fn temp_path(path: &Path) -> PathBuf {
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name().unwrap_or_default());
    name.push(format!("{TEMP_MARK}{}", std::process::id()));
    path.with_file_name(name)
}

/// The pid of a temporary file ttmr wrote, from its name: `.<file>.ttmr-tmp-<pid>`, or
/// `<file>.tmp-<pid>` of earlier versions, for the files ttmr writes (`.csv`, `.json`, `.svg`,
/// `.write-probe`).
fn temp_owner(name: &str) -> Option<u32> {
    if let Some((file, pid)) = name.rsplit_once(TEMP_MARK) {
        if file.starts_with('.') && file.len() > 1 {
            return pid.parse().ok();
        }
    }
    let (file, pid) = name.rsplit_once(".tmp-")?;
    let ours = [".csv", ".json", ".svg", ".write-probe"]
        .iter()
        .any(|ending| file.ends_with(ending));
    if ours {
        pid.parse().ok()
    } else {
        None
    }
}

/// Whether process `pid` is running (Linux: /proc; elsewhere every other process counts as
/// gone, so its temporary files are removed).
fn is_running(pid: u32) -> bool {
    Path::new("/proc/self").exists() && Path::new("/proc").join(pid.to_string()).exists()
}

/// Removes the temporary files ttmr left in `dir` when it was killed: ttmr's own names only
/// ([`temp_owner`]), of this process (none are in flight yet) or of a process that is gone.
/// Results are never touched.
pub fn remove_stale_temp_files(dir: &Path) -> Result<(), CliError> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temp_owner) else {
            continue;
        };
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file && (pid == std::process::id() || !is_running(pid)) {
            match fs::remove_file(entry.path()) {
                Err(e) if e.kind() != io::ErrorKind::NotFound => {
                    return Err(CliError::Write {
                        path: entry.path(),
                        source: e,
                    })
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// The temporary files being written now, and whether Ctrl-C has been pressed. Creating a temp
/// file and renaming it happen under this lock, so the interrupt handler, which takes it and
/// keeps it until the process exits, removes every temp file and no new one appears.
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn in_flight() -> MutexGuard<'static, Vec<PathBuf>> {
    IN_FLIGHT
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Creates the temp file `temp` and notes it as in flight.
fn create_temp(temp: &Path) -> io::Result<fs::File> {
    let mut files = in_flight();
    let file = fs::File::create(temp)?;
    files.push(temp.to_path_buf());
    Ok(file)
}

/// Renames the temp file `temp` to `path` (it is then no longer in flight).
fn rename_temp(temp: &Path, path: &Path) -> io::Result<()> {
    let mut files = in_flight();
    let renamed = fs::rename(temp, path);
    files.retain(|f| f != temp);
    renamed
}

/// Notes that `temp` is no longer in flight (removed, or never created).
fn forget_temp(temp: &Path) {
    in_flight().retain(|f| f != temp);
}

/// The Ctrl-C handler: removes every temp file in flight, prints `message`, and exits with
/// status 130 (128 + SIGINT). Finished result files (and the rows already in runs.csv) stay.
pub fn exit_interrupted(message: &str) -> ! {
    let files = in_flight();
    for file in files.iter() {
        let _ = fs::remove_file(file);
    }
    let _ = writeln!(io::stderr(), "\n{message}");
    std::process::exit(130)
}

/// Writes `path` atomically: `contents` writes into a temp file in the same folder, which is
/// flushed to disk and renamed over `path`; on any failure the temp file is removed.
pub fn write_atomic(
    path: &Path,
    contents: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), CliError> {
    let temp = temp_path(path);
    let result = (|| {
        let file = create_temp(&temp)?;
        let mut writer = BufWriter::new(file);
        contents(&mut writer)?;
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        rename_temp(&temp, path)
    })();
    result.map_err(|source| {
        let _ = fs::remove_file(&temp);
        forget_temp(&temp);
        CliError::Write {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// trajectory.csv: a header of the record's columns, then one row per sample; floats in Rust's
/// shortest round-trip form, NaN (a column that does not apply) as an empty cell.
pub fn write_csv(record: &Record, out: &mut dyn Write) -> io::Result<()> {
    writeln!(out, "{}", record.columns.join(","))?;
    for row in 0..record.len() {
        for (i, column) in record.data.iter().enumerate() {
            if i > 0 {
                out.write_all(b",")?;
            }
            let value = column.get(row).copied().unwrap_or(f64::NAN);
            if !value.is_nan() {
                write!(out, "{value}")?;
            }
        }
        out.write_all(b"\n")?;
    }
    Ok(())
}

/// summary.json: the core's [`Summary`], pretty-printed (metrics that do not apply are null).
pub fn write_summary(summary: &Summary, out: &mut dyn Write) -> io::Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(io::Error::other)?;
    writeln!(out, "{text}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_is_an_empty_cell_and_floats_round_trip() {
        let record = Record {
            columns: vec!["t".into(), "x".into()],
            data: vec![vec![0.0, 0.1], vec![f64::NAN, 1.0 / 3.0]],
            summary: Summary::default(),
        };
        let mut out = Vec::new();
        write_csv(&record, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text, "t,x\n0,\n0.1,0.3333333333333333\n");
        let third: f64 = text.lines().nth(2).unwrap()[4..].parse().unwrap();
        assert_eq!(third, 1.0 / 3.0);
    }

    #[test]
    fn atomic_write_leaves_no_temp_file_on_failure() {
        let dir = std::env::temp_dir().join(format!("ttmr-output-unit-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.txt");
        write_atomic(&path, |w| w.write_all(b"complete")).unwrap();
        let failed = write_atomic(&path, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("interrupted"))
        });
        assert!(failed.is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "complete");
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.txt")]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn only_ttmr_temp_files_are_recognised() {
        assert_eq!(temp_owner(".trajectory.csv.ttmr-tmp-42"), Some(42));
        assert_eq!(temp_owner("trajectory.csv.tmp-42"), Some(42));
        assert_eq!(temp_owner("run-3.csv.tmp-7"), Some(7));
        assert_eq!(temp_owner("notes.txt.tmp-42"), None);
        assert_eq!(temp_owner("trajectory.csv"), None);
        assert_eq!(temp_owner(".ttmr-tmp-x"), None);
        assert!(temp_path(Path::new("a/run-1.csv"))
            .to_string_lossy()
            .starts_with("a/.run-1.csv.ttmr-tmp-"));
    }
}

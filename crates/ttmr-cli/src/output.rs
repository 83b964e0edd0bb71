//! Result files: atomic writes (temp file in the same folder, then rename), trajectory.csv and
//! summary.json.
//!
//! A file is either absent, the previous run's complete file, or this run's complete file: never
//! half written under its final name. `summary.json` is written last and removed before anything
//! else is written, so its presence means the folder holds one complete run.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use ttmr_core::{Record, Summary};

use crate::error::CliError;

/// Name of the summary file, written last.
pub const SUMMARY_FILE: &str = "summary.json";

/// Creates `dir` (and its parents) and checks that files can be created in it, so that a bad
/// `--out` is reported before a long simulation rather than after it.
pub fn prepare_dir(dir: &Path) -> Result<(), CliError> {
    let fail = |source| CliError::Write {
        path: dir.to_path_buf(),
        source,
    };
    fs::create_dir_all(dir).map_err(fail)?;
    let probe = temp_path(&dir.join(".write-probe"));
    fs::File::create(&probe).map_err(fail)?;
    fs::remove_file(&probe).map_err(fail)
}

/// Removes the previous run's summary (if any) before new result files replace the old ones.
pub fn remove_stale_summary(dir: &Path) -> Result<(), CliError> {
    let path = dir.join(SUMMARY_FILE);
    match fs::remove_file(&path) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(CliError::Write { path, source: e }),
        _ => Ok(()),
    }
}

/// `<name>.tmp-<pid>` beside `path`.
fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(name)
}

/// Writes `path` atomically: `contents` writes into a temp file in the same folder, which is
/// flushed to disk and renamed over `path`; on any failure the temp file is removed.
pub fn write_atomic(
    path: &Path,
    contents: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), CliError> {
    let temp = temp_path(path);
    let result = (|| {
        let file = fs::File::create(&temp)?;
        let mut writer = BufWriter::new(file);
        contents(&mut writer)?;
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&temp, path)
    })();
    result.map_err(|source| {
        let _ = fs::remove_file(&temp);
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
}

//! A logged run for a fit (docs/fit.md): a `t` column and any subset of the columns of a run's
//! trajectory.csv (same names), with the wheel inputs as torques `tau_1, tau_2` or wheel speeds
//! `wheel_speed_1, wheel_speed_2`. Text in, checked columns out: the front end reads the file.

use crate::error::{Error, Result};
use crate::input::{excerpt, MAX_CSV_ROWS};

/// The wheel-speed input columns, rad/s (1 = left, 2 = right, as `tau_1, tau_2`).
pub const WHEEL_SPEED_COLUMNS: [&str; 2] = ["wheel_speed_1", "wheel_speed_2"];

/// The torque input columns, N·m (1 = left, 2 = right).
pub const TORQUE_COLUMNS: [&str; 2] = ["tau_1", "tau_2"];

/// One logged run: sample times and named columns of the same length (NaN: not logged at that
/// sample).
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Where the log came from (a path, `logs[0]`), for messages.
    pub source: String,
    /// Sample times t_k, s, finite and strictly increasing (any spacing, gaps allowed).
    pub times: Vec<f64>,
    /// Column names other than `t`, as in trajectory.csv.
    pub names: Vec<String>,
    /// One vector per name, each as long as `times`.
    pub data: Vec<Vec<f64>>,
}

impl Log {
    /// Parses a CSV log: a header line naming the columns (one of them `t`), then one row of
    /// numbers per sample; an empty cell is a value not logged (NaN), lines starting with `#`
    /// and blank lines are skipped. Errors name `source` and the line.
    pub fn from_csv(text: &str, source: &str) -> Result<Log> {
        let at = |line: usize, message: String| Error::Scenario {
            location: Some(format!("{source}:{line}")),
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((header_line, header)) = lines.next() else {
            return Err(Error::Scenario {
                location: Some(source.to_string()),
                message: "the log is empty: it needs a header naming t and the logged columns"
                    .into(),
            });
        };
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut columns: Vec<Vec<f64>> = names.iter().map(|_| Vec::new()).collect();
        for (number, line) in lines {
            if columns[0].len() == MAX_CSV_ROWS {
                return Err(at(
                    number + 1,
                    format!("the log has more than {MAX_CSV_ROWS} rows, the most a log may have"),
                ));
            }
            let cells: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
            if cells.len() != names.len() {
                return Err(at(
                    number + 1,
                    format!(
                        "{} cells, but the header (line {}) names {} columns",
                        cells.len(),
                        header_line + 1,
                        names.len()
                    ),
                ));
            }
            for (j, cell) in cells.iter().enumerate() {
                let value = if cell.is_empty() {
                    f64::NAN
                } else {
                    cell.parse::<f64>().map_err(|_| {
                        at(
                            number + 1,
                            format!("column {}: \"{}\" is not a number", names[j], excerpt(cell)),
                        )
                    })?
                };
                columns[j].push(value);
            }
        }
        // Rows are numbered by their line in the text for the checks that follow.
        let line_of = |row: usize| -> usize {
            text.lines()
                .enumerate()
                .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
                .nth(row + 1)
                .map(|(i, _)| i + 1)
                .unwrap_or(0)
        };
        Log::checked(source, names, columns, &|row| {
            format!("{source}:{}", line_of(row))
        })
    }

    /// A log from named columns (a DataFrame, a dict of arrays): one of them `t`. Errors name
    /// `source` and the row (0-based).
    pub fn from_columns(source: &str, names: Vec<String>, data: Vec<Vec<f64>>) -> Result<Log> {
        if names.len() != data.len() {
            return Err(Error::Scenario {
                location: Some(source.to_string()),
                message: format!("{} names for {} columns", names.len(), data.len()),
            });
        }
        if let Some((name, column)) = names
            .iter()
            .zip(&data)
            .find(|(_, c)| c.len() != data[0].len())
        {
            return Err(Error::Scenario {
                location: Some(source.to_string()),
                message: format!(
                    "column {name} has {} values, column {} has {}: columns must be as long",
                    column.len(),
                    names[0],
                    data[0].len()
                ),
            });
        }
        Log::checked(source, names, data, &|row| format!("{source} row {row}"))
    }

    /// The checks both readers share: a `t` column, distinct names, at least two samples,
    /// times finite and strictly increasing.
    fn checked(
        source: &str,
        mut names: Vec<String>,
        mut data: Vec<Vec<f64>>,
        row: &dyn Fn(usize) -> String,
    ) -> Result<Log> {
        let whole = |message: String| Error::Scenario {
            location: Some(source.to_string()),
            message,
        };
        for (i, name) in names.iter().enumerate() {
            if names[..i].contains(name) {
                return Err(whole(format!("the column {name} appears twice")));
            }
        }
        let Some(t) = names.iter().position(|n| n == "t") else {
            return Err(whole(format!(
                "the log has no t column (sample times, s); its columns are {}",
                excerpt(&names.join(", "))
            )));
        };
        names.remove(t);
        let times = data.remove(t);
        if times.len() < 2 {
            return Err(whole(format!(
                "the log has {} sample(s): a fit needs at least two",
                times.len()
            )));
        }
        for (k, &time) in times.iter().enumerate() {
            if !time.is_finite() {
                return Err(Error::Scenario {
                    location: Some(row(k)),
                    message: format!("t = {time}: sample times must be finite numbers"),
                });
            }
            if k > 0 && time <= times[k - 1] {
                return Err(Error::Scenario {
                    location: Some(row(k)),
                    message: format!(
                        "t = {time} s does not come after the time before ({} s): sample \
                         times must increase",
                        times[k - 1]
                    ),
                });
            }
        }
        Ok(Log {
            source: source.to_string(),
            times,
            names,
            data,
        })
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(&self.data[i])
    }

    /// The row of sample `k`, for messages.
    pub(crate) fn sample_name(&self, k: usize) -> String {
        format!("{} sample {k} (t = {} s)", self.source, self.times[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_header_rows_and_empty_cells() {
        let log = Log::from_csv("# a comment\nt,x_q,tau_1\n0,1,\n0.01,2,3\n", "log.csv").unwrap();
        assert_eq!(log.times, [0.0, 0.01]);
        assert_eq!(log.names, ["x_q", "tau_1"]);
        assert!(log.column("tau_1").unwrap()[0].is_nan());
        assert_eq!(log.column("x_q").unwrap(), [1.0, 2.0]);
    }

    #[test]
    fn bad_logs_are_located() {
        let e = Log::from_csv("x_q,y_q\n1,2\n3,4\n", "a.csv").unwrap_err();
        assert!(
            e.to_string().starts_with("a.csv: the log has no t column"),
            "{e}"
        );
        let e = Log::from_csv("t,x_q\n0,1\n# gap\n0,2\n", "a.csv").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("a.csv:4: t = 0 s does not come after"),
            "{e}"
        );
        let e = Log::from_csv("t,x_q\n0,1\n1,abc\n", "a.csv").unwrap_err();
        assert!(
            e.to_string()
                .contains("a.csv:3: column x_q: \"abc\" is not a number"),
            "{e}"
        );
        let e = Log::from_csv("t,x_q\n0,1\n1\n", "a.csv").unwrap_err();
        assert!(e.to_string().contains("a.csv:3: 1 cells"), "{e}");
        let e =
            Log::from_columns("logs[0]", vec!["t".into()], vec![vec![0.0, f64::NAN]]).unwrap_err();
        assert!(e.to_string().starts_with("logs[0] row 1: t = NaN"), "{e}");
    }
}

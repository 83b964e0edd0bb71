//! The one place where failures become a message on stderr and an exit status.
//!
//! Exit status: 0 success, 2 bad input (any input error of ttmr-core, an unreadable scenario
//! or reference file, an input over its size limit, an output folder that cannot be written, a
//! `--resume` folder of another sweep; clap's usage errors also exit 2), 1 simulation failure
//! ([`ttmr_core::Error::Simulation`]) or a sweep that started and could not go on, 130 Ctrl-C
//! (handled in [`crate::output::exit_interrupted`]). A jackknife is an event of a successful run, not
//! an error, and a failed run of a sweep is a row of its table.

use std::fmt;
use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit status of a run whose input was wrong.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit status of a run whose simulation failed (non-finite state, step-size underflow), or of a
/// sweep whose machinery failed.
pub const EXIT_SIMULATION_FAILED: u8 = 1;

/// Everything that can stop a `ttmr` command.
#[derive(Debug)]
pub enum CliError {
    /// An error of ttmr-core: its Display already names the location, key, value and rule.
    Core {
        /// The error.
        error: ttmr_core::Error,
        /// The scenario line the error points at, when it has a `file:line:column` location.
        excerpt: Option<String>,
    },
    /// A file given on the command line (or standard input) could not be read.
    Read {
        /// The path as given (`<stdin>` for standard input).
        path: String,
        /// Why.
        source: io::Error,
    },
    /// An input is larger than its limit (docs/errors.md).
    TooLarge {
        /// The path as given (`<stdin>` for standard input).
        path: String,
        /// Its size and the limit.
        message: String,
    },
    /// An output file or folder could not be written.
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// Standard output could not be written (a closed pipe is not reported).
    Stdout(io::Error),
    /// `ttmr sweep --resume` found a results table it cannot continue.
    Resume {
        /// The table (runs.csv).
        path: PathBuf,
        /// What does not match.
        message: String,
    },
    /// A sweep that had started could not go on (its threads did not start, or its results
    /// could not be written); the runs already in runs.csv are kept.
    SweepStopped(Box<CliError>),
}

impl From<ttmr_core::Error> for CliError {
    fn from(error: ttmr_core::Error) -> Self {
        CliError::Core {
            error,
            excerpt: None,
        }
    }
}

impl CliError {
    /// An error about the scenario `text` read from `source`, with the line it points at quoted
    /// under the message (the toml parser's own messages do not always repeat the key).
    pub fn in_scenario(error: ttmr_core::Error, text: &str, source: &str) -> Self {
        let location = match &error {
            ttmr_core::Error::InvalidParameter { location, .. }
            | ttmr_core::Error::Scenario { location, .. } => location.as_deref(),
            _ => None,
        };
        let excerpt = location.and_then(|l| excerpt(text, source, l));
        CliError::Core { error, excerpt }
    }
}

/// `  3 | radius = "big"` and a caret under the column, for a location `source:3:10`: at most
/// [`ttmr_core::input::EXCERPT_CHARS`] characters of the line around the column, escaped.
fn excerpt(text: &str, source: &str, location: &str) -> Option<String> {
    let rest = location.strip_prefix(source)?.strip_prefix(':')?;
    let (line, column) = rest.split_once(':')?;
    let (line, column): (usize, usize) = (line.parse().ok()?, column.parse().ok()?);
    let content = text.lines().nth(line.checked_sub(1)?)?;
    let (content, column) =
        ttmr_core::input::line_window(content, column, ttmr_core::input::EXCERPT_CHARS);
    let number = line.to_string();
    let pad = " ".repeat(number.len());
    let caret = " ".repeat(column.saturating_sub(1));
    Some(format!("{number} | {content}\n{pad} | {caret}^"))
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Core { error, excerpt } => {
                write!(f, "{error}")?;
                match excerpt {
                    Some(excerpt) => write!(f, "\n{excerpt}"),
                    None => Ok(()),
                }
            }
            CliError::Read { path, source } => write!(f, "cannot read {path}: {source}"),
            CliError::TooLarge { path, message } => write!(f, "{path} {message}"),
            CliError::Write { path, source } => {
                write!(f, "cannot write {}: {source}", path.display())
            }
            CliError::Stdout(source) => write!(f, "cannot write to standard output: {source}"),
            CliError::Resume { path, message } => {
                write!(f, "cannot resume from {}: {message}", path.display())
            }
            CliError::SweepStopped(cause) => write!(
                f,
                "{cause}\nthe sweep stopped; the runs in runs.csv are kept (continue with --resume)"
            ),
        }
    }
}

impl CliError {
    /// The exit status for this error.
    pub fn exit_status(&self) -> u8 {
        match self {
            CliError::Core { error, .. } if !error.is_input_error() => EXIT_SIMULATION_FAILED,
            CliError::SweepStopped(_) => EXIT_SIMULATION_FAILED,
            _ => EXIT_BAD_INPUT,
        }
    }

    /// Prints `error: <message>` to stderr and returns the exit status. A reader that closed
    /// our standard output early (`ttmr new | head`) is not an error.
    pub fn report(&self) -> ExitCode {
        if let CliError::Stdout(e) = self {
            if e.kind() == io::ErrorKind::BrokenPipe {
                return ExitCode::SUCCESS;
            }
        }
        // Whatever a message quotes, no control character reaches the terminal raw.
        let message: Vec<String> = self
            .to_string()
            .lines()
            .map(ttmr_core::input::escape)
            .collect();
        // If stderr itself is gone there is nobody left to tell.
        let _ = writeln!(io::stderr(), "error: {}", message.join("\n"));
        ExitCode::from(self.exit_status())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn located_errors_quote_their_line() {
        let text = "[reference]\ntype = \"circle\"\nradius = \"big\"\n";
        let error = ttmr_core::Error::Scenario {
            location: Some("x.toml:3:10".into()),
            message: "invalid type: string \"big\", expected f64".into(),
        };
        let message = CliError::in_scenario(error, text, "x.toml").to_string();
        assert!(
            message.ends_with("3 | radius = \"big\"\n  |          ^"),
            "{message}"
        );
    }

    #[test]
    fn a_long_line_is_quoted_as_a_short_escaped_window() {
        let text = format!(
            "[reference]\nradius = \"{}\u{1b}[31m\"\n",
            "x".repeat(10_000)
        );
        let error = ttmr_core::Error::Scenario {
            location: Some("x.toml:2:10".into()),
            message: "invalid type".into(),
        };
        let message = CliError::in_scenario(error, &text, "x.toml").to_string();
        let quoted = message.lines().nth(1).unwrap();
        assert!(
            quoted.starts_with("2 | radius = \"xxx") && quoted.ends_with('…'),
            "{quoted}"
        );
        assert!(quoted.chars().count() < 100, "{quoted}");
        assert!(message.ends_with("\n  |          ^"), "{message}");
    }

    #[test]
    fn simulation_failures_exit_1_and_input_errors_2() {
        let failed: CliError = ttmr_core::Error::simulation(1.0, "non-finite state").into();
        assert_eq!(failed.exit_status(), EXIT_SIMULATION_FAILED);
        let bad: CliError = ttmr_core::Error::invalid("a.b", 0, "must be > 0").into();
        assert_eq!(bad.exit_status(), EXIT_BAD_INPUT);
    }
}

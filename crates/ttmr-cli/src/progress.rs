//! The progress bars of `ttmr run` (simulated time) and `ttmr sweep` (finished runs): shown on a
//! terminal only, and only once the work has taken more than about a second, so short runs and
//! pipelines stay quiet.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Wall time after which the bar appears.
const SHOW_AFTER: Duration = Duration::from_secs(1);
/// Least wall time between two redraws.
const REDRAW_EVERY: Duration = Duration::from_millis(50);
/// Resolution of the bar (positions from 0 to t_end).
const STEPS: u64 = 1000;

/// Progress of one run, fed with the simulated time after every control tick.
pub struct Progress {
    enabled: bool,
    t_end: f64,
    started: Instant,
    last_redraw: Instant,
    bar: Option<ProgressBar>,
}

impl Progress {
    /// Progress towards `t_end` (s); silent unless stderr is a terminal.
    pub fn new(t_end: f64) -> Self {
        let now = Instant::now();
        Progress {
            enabled: std::io::stderr().is_terminal(),
            t_end,
            started: now,
            last_redraw: now,
            bar: None,
        }
    }

    /// Reports the simulated time `t` (s).
    pub fn update(&mut self, t: f64) {
        if !self.enabled {
            return;
        }
        let now = Instant::now();
        if now.duration_since(self.last_redraw) < REDRAW_EVERY {
            return;
        }
        if self.bar.is_none() && now.duration_since(self.started) < SHOW_AFTER {
            return;
        }
        self.last_redraw = now;
        let t_end = self.t_end;
        let fraction = if t_end > 0.0 { t / t_end } else { 1.0 };
        let position = (fraction.clamp(0.0, 1.0) * STEPS as f64) as u64;
        let message = format!("t = {t:.1} / {t_end} s");
        match &self.bar {
            Some(bar) => {
                bar.set_position(position);
                bar.set_message(message);
            }
            None => self.bar = Some(new_bar(STEPS, RUN_TEMPLATE, position, message)),
        }
    }

    /// Removes the bar, if it was shown.
    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Bar of one run: the position is the fraction of t_end in thousandths.
const RUN_TEMPLATE: &str =
    "{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}%  {msg}  (eta {eta})";
/// Bar of a sweep: the position is the number of runs finished.
const SWEEP_TEMPLATE: &str =
    "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} runs  {msg}  (eta {eta})";

/// Progress of a sweep, fed by the worker threads as each run finishes.
pub struct SweepProgress {
    started: Instant,
    /// The bar, drawn nowhere until [`SHOW_AFTER`] has passed (None off a terminal).
    bar: Option<ProgressBar>,
    shown: AtomicBool,
    failed: AtomicU64,
    jackknifed: AtomicU64,
}

impl SweepProgress {
    /// Progress over `runs` runs to do now; silent unless stderr is a terminal.
    pub fn new(runs: usize) -> Self {
        let bar = std::io::stderr()
            .is_terminal()
            .then(|| new_bar(runs as u64, SWEEP_TEMPLATE, 0, String::new()));
        if let Some(bar) = &bar {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        SweepProgress {
            started: Instant::now(),
            bar,
            shown: AtomicBool::new(false),
            failed: AtomicU64::new(0),
            jackknifed: AtomicU64::new(0),
        }
    }

    /// Counts one finished run (`failed`: it ended with an error; `jackknifed`: it stopped at a
    /// jackknife).
    pub fn run_finished(&self, failed: bool, jackknifed: bool) {
        let Some(bar) = &self.bar else {
            return;
        };
        if failed || jackknifed {
            let failures = self.failed.fetch_add(u64::from(failed), Ordering::Relaxed);
            let folds = self
                .jackknifed
                .fetch_add(u64::from(jackknifed), Ordering::Relaxed);
            bar.set_message(counts(
                failures + u64::from(failed),
                folds + u64::from(jackknifed),
            ));
        }
        bar.inc(1);
        if self.started.elapsed() >= SHOW_AFTER && !self.shown.swap(true, Ordering::Relaxed) {
            bar.set_draw_target(ProgressDrawTarget::stderr());
            bar.enable_steady_tick(Duration::from_millis(200));
        }
    }

    /// Removes the bar, if it was shown.
    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}

/// The message of the sweep's bar: the failed and the jackknifed runs so far, each once there is
/// one (`2 failed, 18 jackknifed`).
fn counts(failed: u64, jackknifed: u64) -> String {
    let mut parts = Vec::new();
    if failed > 0 {
        parts.push(format!("{failed} failed"));
    }
    if jackknifed > 0 {
        parts.push(format!("{jackknifed} jackknifed"));
    }
    parts.join(", ")
}

/// A bar of `len` steps whose first frame already shows `position` and `message`.
fn new_bar(len: u64, template: &str, position: u64, message: String) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
    let style =
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_position(position);
    bar.set_message(message);
    bar.set_draw_target(ProgressDrawTarget::stderr());
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_bar_counts_failed_and_jackknifed_runs() {
        assert_eq!(counts(0, 0), "");
        assert_eq!(counts(2, 0), "2 failed");
        assert_eq!(counts(0, 18), "18 jackknifed");
        assert_eq!(counts(2, 18), "2 failed, 18 jackknifed");
    }
}

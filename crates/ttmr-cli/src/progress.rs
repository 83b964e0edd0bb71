//! The progress bar of `ttmr run`: shown on a terminal only, and only once a run has taken more
//! than about a second, so short runs and pipelines stay quiet.

use std::io::IsTerminal;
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
            None => self.bar = Some(new_bar(position, message)),
        }
    }

    /// Removes the bar, if it was shown.
    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}

/// A bar whose first frame already shows `position` and `message`.
fn new_bar(position: u64, message: String) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(STEPS), ProgressDrawTarget::hidden());
    let style = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}%  {msg}  (eta {eta})",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_position(position);
    bar.set_message(message);
    bar.set_draw_target(ProgressDrawTarget::stderr());
    bar
}

//! Sweeps and batches in parallel on a rayon pool, stoppable from outside (Ctrl-C): the one
//! place every parallel front end gets its threads and its cancellation from.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::simulation::{lane_width, lanes_pay, run_all, stop_once, Record, Simulation};

use super::{RunRow, Sweep};

impl Sweep {
    /// Runs the given runs on `threads` threads (None: all cores), calling `on_row` as each
    /// finishes (in completion order; sort by `run` for the table).
    pub fn run_many(
        &self,
        runs: &[usize],
        threads: Option<usize>,
        on_row: &(dyn Fn(RunRow) + Sync),
    ) -> Result<()> {
        self.run_many_until(runs, threads, &AtomicBool::new(false), on_row)
    }

    /// [`Sweep::run_many`] that stops early once `cancel` is set (checked before each run and
    /// after every control tick of a run): the runs it stopped or never started get no row, and
    /// it returns [`Error::Interrupted`] (with the furthest time a stopped run reached, 0 if none
    /// had started). Rows of runs that finished are the ones `run_many` gives.
    pub fn run_many_until(
        &self,
        runs: &[usize],
        threads: Option<usize>,
        cancel: &AtomicBool,
        on_row: &(dyn Fn(RunRow) + Sync),
    ) -> Result<()> {
        self.run_many_recorded_until(runs, threads, cancel, &|row, _| on_row(row))
    }

    /// [`Sweep::run_many`] that also hands `on_run` each run's trajectory (None when it failed).
    pub fn run_many_recorded(
        &self,
        runs: &[usize],
        threads: Option<usize>,
        on_run: &(dyn Fn(RunRow, Option<Record>) + Sync),
    ) -> Result<()> {
        self.run_many_recorded_until(runs, threads, &AtomicBool::new(false), on_run)
    }

    /// [`Sweep::run_many_recorded`] that stops early once `cancel` is set, as
    /// [`Sweep::run_many_until`] does.
    pub fn run_many_recorded_until(
        &self,
        runs: &[usize],
        threads: Option<usize>,
        cancel: &AtomicBool,
        on_run: &(dyn Fn(RunRow, Option<Record>) + Sync),
    ) -> Result<()> {
        let stopped = Stopped::default();
        thread_pool(threads)?.install(|| {
            runs.par_chunks(task_size(runs.len())).for_each(|task| {
                if cancel.load(Ordering::Relaxed) {
                    stopped.at(0.0);
                    return;
                }
                let built: Vec<Result<Simulation>> = task
                    .iter()
                    .map(|&run| self.scenario(run).and_then(|s| Simulation::new(&s)))
                    .collect();
                let mut outcomes = {
                    let ready: Vec<&Simulation> =
                        built.iter().filter_map(|b| b.as_ref().ok()).collect();
                    run_all(&ready, &mut stop_once(cancel)).into_iter()
                };
                for (&run, build) in task.iter().zip(built) {
                    let outcome = build.and_then(|_| {
                        outcomes
                            .next()
                            .unwrap_or(Err(Error::Interrupted { t: 0.0 }))
                    });
                    match outcome {
                        Err(Error::Interrupted { t }) => stopped.at(t),
                        outcome => {
                            let (row, record) = self.row_of(run, outcome);
                            on_run(row, record)
                        }
                    }
                }
            })
        });
        stopped.result()
    }
}

/// Most runs of one parallel task, in lanes' worths ([`lane_width`] runs share the lanes of a
/// task, on one thread, and each lane takes the task's next run when its own ends).
const LANE_WIDTHS_PER_TASK: usize = 4;

/// The fewest runs of a task that go into lanes: four, the AVX2 width (a lane run of fewer
/// vehicles than its lanes does not pay; `run_all` puts fewer than eight into four lanes).
const FEWEST_IN_LANES: usize = 4;

/// Runs per task of a batch of `runs` on the current pool: one where lanes do not pay on this
/// CPU ([`lanes_pay`]); else as many as leave each thread two tasks at least (so that the
/// threads share the work out), at most [`LANE_WIDTHS_PER_TASK`] lanes' worth, and one if that
/// is fewer than [`FEWEST_IN_LANES`].
fn task_size(runs: usize) -> usize {
    let threads = rayon::current_num_threads().max(1);
    let size = (runs / (2 * threads)).min(LANE_WIDTHS_PER_TASK * lane_width());
    if lanes_pay() && size >= FEWEST_IN_LANES {
        size
    } else {
        1
    }
}

/// The environment variable rayon reads for the size of a pool not given one.
const RAYON_NUM_THREADS: &str = "RAYON_NUM_THREADS";

/// Checks RAYON_NUM_THREADS's `value` (None: unset) for a pool rayon sizes from it: rayon reads
/// a whole number (0: one per core) and silently ignores anything else, and it starts as many
/// threads as asked, 20,000 of them for minutes before the first run. So a value that rayon
/// would not read as 0 to [`MAX_THREADS`] is an error here, as a `threads` out of range is.
fn check_rayon_num_threads(value: Option<&std::ffi::OsStr>) -> Result<()> {
    let Some(value) = value else { return Ok(()) };
    let text = value.to_string_lossy();
    // The parse rayon does (`usize::from_str`, no trimming), so a value passes only if rayon
    // reads the count it says.
    match text.parse::<usize>() {
        Ok(n) if n <= MAX_THREADS => Ok(()),
        _ => Err(Error::invalid(
            RAYON_NUM_THREADS,
            &text,
            format!(
                "must be a whole number of threads from 1 to {MAX_THREADS} (the most ttmr \
                 starts), or 0 or unset for one per core"
            ),
        )),
    }
}

/// Whether a cancelled batch stopped (or skipped) any run, and the furthest time one reached.
#[derive(Default)]
struct Stopped(Mutex<Option<f64>>);

impl Stopped {
    fn at(&self, t: f64) {
        if let Ok(mut furthest) = self.0.lock() {
            *furthest = Some(furthest.map_or(t, |f| f.max(t)));
        }
    }

    fn result(self) -> Result<()> {
        match self.0.into_inner() {
            Ok(None) => Ok(()),
            Ok(Some(t)) => Err(Error::Interrupted { t }),
            // A poisoned lock means a run panicked while recording its stop: it was stopped.
            Err(_) => Err(Error::Interrupted { t: 0.0 }),
        }
    }
}

/// Runs simulations in parallel on `threads` threads (None: all cores); results in input order,
/// each identical to running it alone.
pub fn run_batch(
    simulations: &[Simulation],
    threads: Option<usize>,
) -> Result<Vec<Result<Record>>> {
    run_batch_until(simulations, threads, &AtomicBool::new(false))
}

/// [`run_batch`] that stops early once `cancel` is set (checked before each run and after every
/// control tick): then it returns [`Error::Interrupted`] (with the furthest time a stopped run
/// reached, 0 if none had started) instead of the results.
pub fn run_batch_until(
    simulations: &[Simulation],
    threads: Option<usize>,
    cancel: &AtomicBool,
) -> Result<Vec<Result<Record>>> {
    let stopped = Stopped::default();
    let results = thread_pool(threads)?.install(|| {
        let simulations: Vec<&Simulation> = simulations.iter().collect();
        run_batch_here(&simulations, cancel)
    });
    for result in &results {
        if let Err(Error::Interrupted { t }) = result {
            stopped.at(*t);
        }
    }
    stopped.result().map(|()| results)
}

/// The runs of [`run_batch_until`] on the rayon pool this is called in
/// (`ThreadPool::install`), for front ends that keep their pools: result i is what
/// `simulations[i]` gives alone (bit for bit but the wall time), [`Error::Interrupted`] for a
/// run that `cancel` stopped or kept from starting. Each thread runs tasks of consecutive
/// runs, through the lanes of [`run_all`] where they pay ([`lanes_pay`]: AVX2), else one by
/// one.
pub fn run_batch_here(simulations: &[&Simulation], cancel: &AtomicBool) -> Vec<Result<Record>> {
    simulations
        .par_chunks(task_size(simulations.len()))
        .flat_map_iter(|task| run_all(task, &mut stop_once(cancel)))
        .collect()
}

/// Most threads a pool starts (more only cost start-up time and memory: the work is CPU-bound).
pub const MAX_THREADS: usize = 256;

/// A rayon pool of `threads` threads (None: one per core, or RAYON_NUM_THREADS), the one place
/// every parallel front end gets its threads from; more than [`MAX_THREADS`] is an error, and so
/// is a RAYON_NUM_THREADS that is not a count from 0 (one per core) to [`MAX_THREADS`].
pub fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    if threads.is_none() {
        check_rayon_num_threads(std::env::var_os(RAYON_NUM_THREADS).as_deref())?;
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n > MAX_THREADS {
            return Err(Error::invalid(
                "threads",
                n,
                format!("at most {MAX_THREADS}, the most ttmr starts"),
            ));
        }
        builder = builder.num_threads(n.max(1));
    }
    builder
        .build()
        .map_err(|e| Error::scenario(format!("cannot start {threads:?} threads: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rayon_num_threads_passes_only_the_counts_rayon_reads_up_to_the_limit() {
        let check = |value: Option<&str>| check_rayon_num_threads(value.map(std::ffi::OsStr::new));
        for good in [None, Some("0"), Some("1"), Some("2"), Some("256")] {
            assert!(check(good).is_ok(), "{good:?}");
        }
        // Too many, or what rayon would ignore (and start one per core instead).
        for bad in [
            "257",
            "20000",
            "99999999999999999999",
            "-3",
            "abc",
            "",
            " 4",
            "4 ",
            "2.0",
        ] {
            let message = check(Some(bad)).unwrap_err().to_string();
            assert_eq!(
                message,
                format!(
                    "RAYON_NUM_THREADS = {bad}: must be a whole number of threads from 1 to 256 \
                     (the most ttmr starts), or 0 or unset for one per core"
                ),
                "{bad:?}"
            );
        }
    }
}

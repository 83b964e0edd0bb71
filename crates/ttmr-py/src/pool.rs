//! The rayon pools the wheel's calls run on: kept from call to call, and owned by the process
//! that made them, so that a child forked after a parallel call does not wait on its parent's
//! threads.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rayon::ThreadPool;
use ttmr_core::sweep::MAX_THREADS;
use ttmr_core::Error;

/// Pools kept per process (by `threads`; `None` is the default size): a planner calling
/// `Stepper.rollouts(threads=2)` at 50 Hz should not start two threads every cycle.
const KEPT: usize = 4;

/// The kept pools, and the process they belong to.
struct Kept {
    process: u32,
    pools: Vec<(Option<usize>, Arc<ThreadPool>)>,
}

static KEPT_POOLS: Mutex<Kept> = Mutex::new(Kept {
    process: 0,
    pools: Vec::new(),
});

/// A call's `threads` argument checked: from 1 to [`MAX_THREADS`] (256), else a ValueError.
pub(crate) fn thread_count(threads: Option<i64>) -> PyResult<Option<usize>> {
    match threads {
        None => Ok(None),
        Some(n) if n < 1 => Err(PyValueError::new_err(format!(
            "threads must be at least 1, got {n}"
        ))),
        Some(n) if n > MAX_THREADS as i64 => Err(PyValueError::new_err(format!(
            "threads must be at most {MAX_THREADS} (the most ttmr starts), got {n}"
        ))),
        Some(n) => Ok(Some(n as usize)),
    }
}

/// The pool of a call's `threads` argument: that many threads, or (`None`) one per core or
/// `RAYON_NUM_THREADS`; checked by [`thread_count`] (and RAYON_NUM_THREADS by the core: a
/// ValueError unless 0 to [`MAX_THREADS`]). Every parallel call of the wheel runs on
/// one of these, never on rayon's global pool: a child forked after a parallel call (what
/// `multiprocessing` does by default on Linux) has none of its parent's threads, and would wait
/// for them forever (test `test_a_child_forked_after_parallel_calls_runs_its_own`).
pub(crate) fn thread_pool(threads: Option<i64>) -> PyResult<Arc<ThreadPool>> {
    let count = thread_count(threads)?;
    let process = std::process::id();
    if let Some(pool) = find(&kept_in(process), count) {
        return Ok(pool);
    }
    // Started outside the lock: a fork while it is held would leave the child's copy locked.
    let pool = ttmr_core::sweep::thread_pool(count)
        .map(Arc::new)
        .map_err(|e| match e {
            // A RAYON_NUM_THREADS out of range: a bad value, like a bad `threads`.
            Error::InvalidParameter { .. } => PyValueError::new_err(e.to_string()),
            _ => PyRuntimeError::new_err(e.to_string()),
        })?;
    let mut kept = kept_in(process);
    // Another thread may have kept one of this size meanwhile: that one is used.
    if let Some(pool) = find(&kept, count) {
        return Ok(pool);
    }
    if kept.pools.len() == KEPT {
        kept.pools.remove(0);
    }
    kept.pools.push((count, Arc::clone(&pool)));
    Ok(pool)
}

/// The kept pools of `process`, locked. In a forked child the parent's pools have no threads:
/// they are leaked, not dropped, since dropping one signals its threads through locks they may
/// have held.
fn kept_in(process: u32) -> MutexGuard<'static, Kept> {
    let mut kept = KEPT_POOLS.lock().unwrap_or_else(PoisonError::into_inner);
    if kept.process != process {
        for (_, pool) in kept.pools.drain(..) {
            std::mem::forget(pool);
        }
        kept.process = process;
    }
    kept
}

/// The kept pool of `count` threads, if there is one.
fn find(kept: &Kept, count: Option<usize>) -> Option<Arc<ThreadPool>> {
    kept.pools
        .iter()
        .find(|(n, _)| *n == count)
        .map(|(_, pool)| Arc::clone(pool))
}

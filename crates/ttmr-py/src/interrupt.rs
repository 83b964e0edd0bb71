//! Ctrl-C during a long call. Python runs signal handlers only on the main thread and only when
//! the interpreter gets control, so a run holding the calling thread would hear SIGINT only
//! after it ended. Instead the work runs on a worker thread with the GIL released, while the
//! calling thread wakes every [`POLL`] to let Python run its handlers; when one raises
//! (KeyboardInterrupt), the work's cancel flag is set, the worker is joined and the handler's
//! exception is raised.

use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::{self, Thread};
use std::time::Duration;

use pyo3::prelude::*;

use crate::error::Failure;

/// How often the calling thread lets Python handle signals while the work runs: a Ctrl-C is
/// raised within this plus the time the work takes to notice its cancel flag (one control tick).
const POLL: Duration = Duration::from_millis(10);

/// Runs `work(cancel)` on a worker thread with the GIL released and returns its result. If a
/// Python signal handler raises meanwhile (Ctrl-C: KeyboardInterrupt), sets `cancel`, waits for
/// the worker to return and raises the handler's exception; the work's result is dropped. No
/// thread of the call is left running when this returns. `work` must stop soon after `cancel`
/// is set (`Simulation::run_until`).
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> T + Send,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let caller = thread::current();
    thread::scope(|scope| {
        let flag = &cancel;
        let worker = scope.spawn(move || {
            let _wake = WakeOnDrop(caller);
            work(flag)
        });
        while !worker.is_finished() {
            if let Err(raised) = py.check_signals() {
                cancel.store(true, Ordering::Relaxed);
                // The result (an Interrupted error or a finished run) is not wanted any more.
                let _ = py.detach(|| worker.join());
                return Err(raised);
            }
            // The worker unparks this thread when it finishes; a spurious wake-up only checks
            // signals once more.
            py.detach(|| thread::park_timeout(POLL));
        }
        py.detach(|| worker.join()).map_err(|_| {
            // The work guards its core calls (`error::guarded`), so this is a panic outside them.
            Failure::Panic("a worker thread panicked".into()).into_py_err(py)
        })
    })
}

/// Wakes the calling thread when the worker is done, also when the work panics.
struct WakeOnDrop(Thread);

impl Drop for WakeOnDrop {
    fn drop(&mut self) {
        self.0.unpark();
    }
}

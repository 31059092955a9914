//! Long library calls with the GIL released, interruptible by Ctrl-C.
//!
//! Python handles signals only on its main thread, and only when that thread runs Python
//! code or calls `PyErr_CheckSignals`. So the library call runs on a worker thread while
//! the calling thread waits for it with the GIL released, waking every [`POLL`] to check
//! for signals (with the GIL, briefly). On KeyboardInterrupt it sets the cancel flag,
//! which the library's sweep checks before each point, waits for the worker to stop and
//! raises. Other Python threads run meanwhile: the GIL is held only during the checks.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

use pyo3::prelude::*;

use kers_opt::tune::sweep::SweepObserver;

use crate::errors::internal;

/// How often the waiting thread checks for signals.
const POLL: Duration = Duration::from_millis(50);

/// The worker's stack: that of a main thread, as the command line runs the same calls.
const STACK: usize = 8 << 20;

/// Runs `work` on a worker thread, the GIL released; `cancel` is set on Ctrl-C (see the
/// module's documentation). A panic of the worker (a bug) becomes a RuntimeError.
pub fn released<T, F>(py: Python<'_>, cancel: &AtomicBool, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce() -> T + Send,
{
    std::thread::scope(|s| {
        let (tx, mut rx) = mpsc::channel();
        let worker = std::thread::Builder::new()
            .name("kers-opt".into())
            .stack_size(STACK)
            .spawn_scoped(s, move || {
                // The receiver may be gone only if the caller stopped waiting; nothing to do.
                let _ = tx.send(work());
            })
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
        loop {
            // The receiver goes into the GIL-free closure and comes back: it is Send but
            // not Sync, so it cannot be borrowed there.
            let (got, back) = py.detach(move || (rx.recv_timeout(POLL), rx));
            rx = back;
            match got {
                Ok(v) => return Ok(v),
                Err(RecvTimeoutError::Timeout) => {
                    if let Err(interrupt) = py.check_signals() {
                        cancel.store(true, Ordering::SeqCst);
                        let _ = py.detach(move || worker.join());
                        return Err(interrupt);
                    }
                }
                Err(RecvTimeoutError::Disconnected) => {
                    let joined = py.detach(move || worker.join());
                    return Err(match joined {
                        Err(payload) => internal(payload.as_ref()),
                        Ok(()) => internal(&"the worker ended without a result"),
                    });
                }
            }
        }
    })
}

/// The sweep's observer: no progress display, stopped by the cancel flag.
pub struct Cancellable<'a>(pub &'a AtomicBool);

impl SweepObserver for Cancellable<'_> {
    fn point_done(&self) {}
    fn cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

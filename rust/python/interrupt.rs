//! Ctrl-C during long Rust work (docs/model.md §7, *Interruptible batches*): the job runs on a
//! scoped thread with the GIL released, while the calling thread wakes every [`TICK`] to let
//! Python check for signals. On a signal the job's [`Cancel`] token is set, the job stops at its
//! next item, and the signal's exception (KeyboardInterrupt) is raised. One mechanism for every
//! batch entry point.
use crate::cancel::Cancel;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::sync::mpsc::{channel, RecvTimeoutError};
use std::time::Duration;

/// How often the calling thread checks for signals.
pub const TICK: Duration = Duration::from_millis(50);

/// Runs `job` with the GIL released and returns its result, or the exception of a signal that
/// arrived meanwhile (the job is then cancelled and its result discarded).
pub fn interruptible<T, F>(py: Python<'_>, job: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&Cancel) -> T + Send,
{
    let cancel = Cancel::new();
    std::thread::scope(|scope| {
        let (tx, rx) = channel::<T>();
        let token = &cancel;
        scope.spawn(move || {
            let _ = tx.send(job(token));
        });
        let mut rx = rx;
        loop {
            let (back, got) = py.detach(move || {
                let got = rx.recv_timeout(TICK);
                (rx, got)
            });
            rx = back;
            match got {
                Ok(value) => return Ok(value),
                Err(RecvTimeoutError::Timeout) => {
                    if let Err(signal) = py.check_signals() {
                        cancel.cancel();
                        // Let the job reach its next check, then drop what it returns.
                        py.detach(move || drop(rx.recv()));
                        return Err(signal);
                    }
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err(
                        "internal error: a batch job ended without a result",
                    ))
                }
            }
        }
    })
}

//! A batch that Ctrl-C can stop: the core's cancel flag, set from the Python signal check.

use std::sync::{mpsc, Mutex};
use std::time::Duration;

use ii_core::batch::{run_batch, BatchInputs, BatchOutput, BatchSpec};
use ii_core::Cancel;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use crate::errors::guarded;

/// A pending Python signal (Ctrl-C) as an error; takes the GIL for the look.
fn pending_signal() -> PyResult<()> {
    Python::attach(|py| py.check_signals())
}

/// Runs the batch so that Ctrl-C stops it (through the cancel flag) and surfaces as
/// KeyboardInterrupt. A one-row batch runs on the calling thread and looks for signals from
/// inside the integration loop; a larger one runs on another thread while this one looks.
pub(crate) fn run_interruptible(
    spec: &BatchSpec,
    inputs: &BatchInputs<'_>,
) -> PyResult<BatchOutput> {
    if inputs.rows() <= 1 {
        let signal: Mutex<Option<PyErr>> = Mutex::new(None);
        let poll = || match pending_signal() {
            Ok(()) => false,
            Err(e) => {
                *signal.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
                true
            }
        };
        let cancel = Cancel::with_poll(&poll);
        let result = guarded(|| run_batch(spec, inputs, Some(&cancel)));
        let signal = signal.into_inner().unwrap_or_else(|e| e.into_inner());
        return signal.map_or(result, Err);
    }
    let cancel = Cancel::new();
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        let cancel = &cancel;
        scope.spawn(move || {
            let _ = tx.send(guarded(|| run_batch(spec, inputs, Some(cancel))));
        });
        let mut interrupt: Option<PyErr> = None;
        loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(result) => return interrupt.map_or(result, Err),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if interrupt.is_none() {
                        if let Err(e) = pending_signal() {
                            cancel.cancel();
                            interrupt = Some(e);
                        }
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err(
                        "batch worker ended without a result",
                    ))
                }
            }
        }
    })
}

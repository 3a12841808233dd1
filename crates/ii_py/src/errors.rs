//! Core errors and Rust panics as Python exceptions: the one place where either becomes a
//! `PyErr`.

use std::panic::{catch_unwind, AssertUnwindSafe};

use ii_core::CoreError;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::PyErr;
use pyo3::PyResult;

/// The one conversion of core errors to Python exceptions.
pub(crate) fn to_py(e: CoreError) -> PyErr {
    match e {
        CoreError::Cancelled => PyKeyboardInterrupt::new_err("batch cancelled"),
        CoreError::TooLarge { .. } => PyValueError::new_err(format!("t_eval: {e}")),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Runs `f`, turning a Rust panic into a Python RuntimeError instead of a PanicException.
pub(crate) fn guarded<T>(f: impl FnOnce() -> Result<T, CoreError>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(to_py),
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(internal(&msg))
        }
    }
}

/// A bug of the core or of this module, as the RuntimeError that asks for a report.
pub(crate) fn internal(msg: &str) -> PyErr {
    PyRuntimeError::new_err(format!(
        "internal error in ii_manip's core (please report): {msg}"
    ))
}

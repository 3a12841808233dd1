//! The one error type of the core. Every variant is a bad request, or a request to stop;
//! numerical failures of a trajectory are [`crate::Status`] codes, never errors.

use std::fmt;

#[derive(Clone, Debug, PartialEq)]
pub enum CoreError {
    /// An argument is out of its domain. `arg` is the user-facing argument name.
    InvalidArgument { arg: &'static str, msg: String },
    /// One row of a batch input is invalid (e.g. holds NaN).
    InvalidRow {
        arg: &'static str,
        row: usize,
        msg: String,
    },
    /// The outputs would need more memory than the machine can give.
    TooLarge { bytes: u128, available: u64 },
    /// The caller asked the batch to stop (e.g. Ctrl-C).
    Cancelled,
}

impl CoreError {
    pub fn arg(arg: &'static str, msg: impl Into<String>) -> Self {
        CoreError::InvalidArgument {
            arg,
            msg: msg.into(),
        }
    }
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::InvalidArgument { arg, msg } => write!(f, "{arg}: {msg}"),
            CoreError::InvalidRow { arg, row, msg } => write!(f, "{arg}: row {row}: {msg}"),
            CoreError::TooLarge { bytes, available } => write!(
                f,
                "the requested outputs need {:.3} GiB but only {:.3} GiB of memory is available; \
                 use fewer rows, a coarser t_eval, or no t_eval",
                *bytes as f64 / 1073741824.0,
                *available as f64 / 1073741824.0
            ),
            CoreError::Cancelled => write!(f, "cancelled"),
        }
    }
}

impl std::error::Error for CoreError {}

/// `Ok(())` when `x` is finite and positive, else an error naming `arg`.
pub(crate) fn positive(arg: &'static str, x: f64) -> Result<(), CoreError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(CoreError::arg(
            arg,
            format!("must be finite and > 0, got {x}"),
        ))
    }
}

/// `Ok(())` when `x` is finite, else an error naming `arg`.
pub(crate) fn finite(arg: &'static str, x: f64) -> Result<(), CoreError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(CoreError::arg(arg, format!("must be finite, got {x}")))
    }
}

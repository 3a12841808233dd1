//! The checks the adaptive integrators make before every attempted step, written once for
//! Dormand–Prince, Rodas5P and their switching combination.

use super::dopri5::step_floor;
use super::{Counters, Observer, Outcome, Quad};
use crate::controller::Singular;
use crate::Status;
use nalgebra::SVector;

/// Why the last attempt was rejected, to name the status if the step then collapses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum Fault {
    #[default]
    Accuracy,
    Singular,
    NonFinite,
}

impl Fault {
    /// The status of a trajectory whose step collapsed after an attempt rejected for `self`.
    pub fn status(self) -> Status {
        match self {
            Fault::Singular => Status::SingularInput,
            Fault::NonFinite => Status::NonFinite,
            Fault::Accuracy => Status::StepTooSmall,
        }
    }
}

/// The next attempt from `t` with the step `h` the controller chose: its end `t1` and
/// whether it is the last (then `h` is shortened to land on `t_final`); or the status that
/// ends the trajectory there: the step budget (attempts, accepted or not) spent, or the step
/// fallen below the floor ([`step_floor`]) after a rejection for `fault`.
#[inline(always)]
pub(crate) fn next_attempt(
    c: &Counters,
    max_steps: u64,
    min_step: f64,
    fault: Fault,
    t: f64,
    t_final: f64,
    h: &mut f64,
) -> Result<(f64, bool), Status> {
    if c.n_steps + c.n_rejected >= max_steps {
        return Err(Status::MaxSteps);
    }
    // The floor applies to the step the controller chose, not to a last step that is
    // shortened only to land on t_final; a step covering the rest of the span is always
    // allowed.
    let h_min = step_floor(min_step, t, t_final);
    if *h < h_min || !h.is_finite() {
        return Err(fault.status());
    }
    let last = t + 1.01 * *h >= t_final;
    if last {
        *h = t_final - t;
    }
    Ok((if last { t_final } else { t + *h }, last))
}

/// The start of a trajectory from `(t0, y0)`: the observer's word on the initial point, then
/// the first evaluation there (`eval`, which counts itself); or the outcome that ends the
/// trajectory there, when the observer stops it or the evaluation fails (SINGULAR_INPUT).
#[inline(always)]
pub(crate) fn begin<const N: usize, X, O: Observer<N>>(
    c: &mut Counters,
    obs: &mut O,
    t0: f64,
    y0: &SVector<f64, N>,
    eval: impl FnOnce(&mut Counters) -> Result<X, Singular>,
) -> Result<X, Outcome<N>> {
    let q = Quad::zeros();
    if let Some(out) = c.flow(obs.start(t0, y0), t0, *y0, q) {
        return Err(out);
    }
    eval(c).map_err(|_| c.outcome(Status::SingularInput, t0, *y0, q))
}

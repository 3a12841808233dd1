//! The parallel batch runner.
//!
//! Every trajectory is computed by the same sequential code from its own inputs, and nothing is
//! shared between trajectories but read-only parameters, so a row's result cannot depend on the
//! number of threads, on which thread ran it, or on which other rows are in the batch.
//!
//! The modules depend one way: [`spec`] (settings, inputs, validation) and [`output`] stand
//! alone; `chunks` (chunking, memory check) builds on them; the scalar path (`scalar`) and
//! the lane path (`lanes`) each run a chunk; this module dispatches between the two.

mod chunks;
pub(crate) mod lanes;
pub mod output;
mod scalar;
pub mod spec;

pub use output::BatchOutput;
pub use spec::{BatchInputs, BatchSpec, MethodSpec, METHODS, OUTPUT_FIELDS};

use crate::cancel::Cancel;
use crate::error::CoreError;
use crate::{with_controller, with_lane_controller, workers};

/// Integrates every row of `inputs` under `spec`. `cancel`, when set by another thread, stops
/// the batch as soon as each worker finishes its current step, returning [`CoreError::Cancelled`].
pub fn run_batch(
    spec: &BatchSpec,
    inputs: &BatchInputs<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Result<BatchOutput, CoreError> {
    let k = spec.validate()?;
    let n = inputs.validate()?;
    chunks::check_output_size(n, spec.t_eval.len(), spec.controller.state_dim())?;
    let scalar = || {
        with_controller!(spec.controller, |c| scalar::run_scalar(
            &k, c, spec, inputs, n, cancel
        ))
    };
    // The lane path and the scalar path give identical results (tests/lanes.rs), so the
    // choice is only about speed: lanes pay off once four rows can share them. Two kinds of
    // rows run on the scalar path whatever the batch, where each row is computed by the same
    // sequential code whatever the threads, the chunks or its neighbours: Rodas5P's (it has
    // no lane runner), and those of the controllers with a load estimate (their lane runners
    // are not instantiated, for the build time). "auto" runs Dormand–Prince on the lanes and
    // hands a row that turns stiff over to the scalar "auto" where its test fires.
    if n >= 4 && !matches!(spec.method, MethodSpec::Rodas5p { .. }) {
        return with_lane_controller!(
            spec.controller,
            |c| lanes::run_lanes(&k, c, spec, inputs, n, cancel),
            else scalar()
        );
    }
    scalar()
}

/// Panics inside a worker thread. Exists only so that tests of the bindings can check that a
/// panic in a worker becomes an exception and leaves the caller usable.
#[doc(hidden)]
pub fn panic_in_worker(num_threads: usize) -> Result<(), CoreError> {
    workers::panic_in_job(num_threads);
    Ok(())
}

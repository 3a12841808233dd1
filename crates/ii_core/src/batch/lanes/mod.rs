//! The lane-parallel batch path, for every controller: four or eight trajectories (the
//! widest SIMD registers the CPU has, chosen at run time) advance together, each with its own
//! time, step size, counters and observer.
//!
//! Each lane performs exactly the operations the scalar integrators perform for one
//! trajectory, in the same order (the right-hand side is the same generic code, see
//! [`crate::real`]), so a row's result is bit-for-bit the one `Dopri5`/`Rk4` give on their own,
//! whatever lane, chunk or thread computed it; `tests/lanes.rs` checks this. A lane whose
//! trajectory ends takes the next row of its chunk at once, so lanes stay busy although
//! adaptive trajectories take different numbers of steps.
//!
//! The lanes' states, stages and quadratures live in vector registers, and so do their step
//! control ([`step_control`]: times, step sizes, the integrators' flags as masks, counters in lane
//! arrays) and the observers' metrics state ([`metrics`]). A round decides every lane's step
//! with vector operations; only lanes whose rows end, fail, sample outputs or may see
//! something happen inside the step run per-lane code.

// Lane loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

// The layers, each using only those above it.
mod dopri5;
mod drive;
mod loop_lanes;
mod metrics;
mod observe;
mod registers;
mod rk4;
mod rows;
mod step_control;

use crate::batch::chunks::{chunk_len, run_chunks, RowChunk};
use crate::batch::output::BatchOutput;
use crate::batch::spec::{BatchInputs, BatchSpec};
use crate::error::CoreError;

use std::sync::atomic::{AtomicU8, Ordering};

use self::drive::run_chunk_body;
use crate::batch::output::RowResult;
use crate::cancel::Cancel;
use crate::controller::Controller;

use crate::plant::Constants;
#[cfg(target_arch = "x86_64")]
use crate::vector::avx2::Avx4;
#[cfg(target_arch = "x86_64")]
use crate::vector::avx512::Avx8;
use crate::vector::{Vector, F4};

/// Rows in chunks, each chunk four or eight rows at a time in SIMD lanes.
pub(crate) fn run_lanes<const N: usize, C: Controller<N>>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    inputs: &BatchInputs<'_>,
    n: usize,
    cancel: Option<&Cancel<'_>>,
) -> Result<BatchOutput, CoreError> {
    let max_steps = spec.step_budget();
    // At least a row per lane, to keep the lanes busy, and 16 per lane at most: a lane that
    // finishes its last row idles until the chunk's other lanes finish theirs, so longer
    // chunks waste less (with 8 lanes, 95 % of the lanes' rounds do work at 64 rows a chunk,
    // 97 % at 128, on the benchmark workload).
    let width = width();
    run_chunks(
        spec,
        n,
        chunk_len(n, spec.num_threads, width, 16 * width),
        |c| run_chunk(k, ctrl, spec, max_steps, inputs, c, cancel),
    )
}

/// Which lanes the batch path uses.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LanePath {
    /// The widest this CPU has: AVX-512 (eight lanes), else AVX2 (four), else portable.
    Widest,
    /// AVX2 where the CPU has it, else portable.
    Avx2,
    /// The portable four lanes.
    Portable,
}

/// Set by [`set_lane_path`]: 0 widest, 1 AVX2, 2 portable.
static PATH: AtomicU8 = AtomicU8::new(0);

/// Chooses the lanes of the batch path, so that tests can check every implementation this
/// CPU runs against the scalar integrators. Results do not depend on it.
#[doc(hidden)]
pub fn set_lane_path(path: LanePath) {
    PATH.store(path as u8, Ordering::Relaxed);
}

/// The lanes in use: the requested path narrowed to what the CPU has.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

fn kind() -> Kind {
    let path = PATH.load(Ordering::Relaxed);
    #[cfg(target_arch = "x86_64")]
    {
        if path == LanePath::Widest as u8 && std::arch::is_x86_feature_detected!("avx512f") {
            return Kind::Avx512;
        }
        if path != LanePath::Portable as u8 && std::arch::is_x86_feature_detected!("avx2") {
            return Kind::Avx2;
        }
    }
    let _ = path;
    Kind::Portable
}

/// How many rows run side by side in one chunk.
pub(crate) fn width() -> usize {
    match kind() {
        Kind::Portable => F4::N,
        #[cfg(target_arch = "x86_64")]
        Kind::Avx2 => Avx4::N,
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => Avx8::N,
    }
}

/// Runs a chunk of rows [`width`] at a time, writing their samples into the chunk's part of
/// the outputs. `None` for a row means cancelled.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_chunk<const N: usize, C: Controller<N>>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowResult<N>>> {
    match kind() {
        Kind::Portable => {
            run_chunk_body::<F4, N, C>(k, ctrl, spec, max_steps, inputs, rows, cancel)
        }
        // SAFETY: `kind` returns these only when the CPU has the features.
        #[cfg(target_arch = "x86_64")]
        Kind::Avx2 => unsafe { run_chunk_avx2(k, ctrl, spec, max_steps, inputs, rows, cancel) },
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe { run_chunk_avx512(k, ctrl, spec, max_steps, inputs, rows, cancel) },
    }
}

/// The chunk runner compiled for AVX2, on [`Avx4`] registers. No fused multiply-add is
/// enabled, so every operation rounds as in the baseline build and results do not depend on
/// the CPU path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_chunk_avx2<const N: usize, C: Controller<N>>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowResult<N>>> {
    run_chunk_body::<Avx4, N, C>(k, ctrl, spec, max_steps, inputs, rows, cancel)
}

/// The chunk runner compiled for AVX-512F, on [`Avx8`] registers; no fused multiply-add, as
/// for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_chunk_avx512<const N: usize, C: Controller<N>>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowResult<N>>> {
    run_chunk_body::<Avx8, N, C>(k, ctrl, spec, max_steps, inputs, rows, cancel)
}

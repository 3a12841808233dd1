//! Splitting a batch into chunks of rows for the worker threads, and the memory check made
//! before any output is allocated. Nothing here depends on how a chunk's rows are integrated.

use std::sync::OnceLock;

use super::output::{BatchOutput, RowResult};
use super::spec::BatchSpec;
use crate::error::CoreError;
use crate::workers;

/// One worker per available core, looked up once: the lookup reads the cgroup limits from
/// files, which costs more than a small batch.
fn default_threads() -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// The rows `first..first + len` of a batch and their part of the sample outputs.
pub(crate) struct RowChunk<'a> {
    pub first: usize,
    pub len: usize,
    pub states: &'a mut [f64],
    pub u: &'a mut [f64],
}

/// Splits the rows into chunks, runs `chunk_rows` on each on the worker threads and gathers
/// the rows' summaries. `chunk_rows` gives one summary per row, `None` when cancelled.
pub(crate) fn run_chunks<const N: usize, F>(
    spec: &BatchSpec,
    n: usize,
    chunk: usize,
    chunk_rows: F,
) -> Result<BatchOutput, CoreError>
where
    F: Fn(RowChunk<'_>) -> Vec<Option<RowResult<N>>> + Sync,
{
    let n_t = spec.t_eval.len();
    let mut states = vec![f64::NAN; n * n_t * N];
    let mut u = vec![f64::NAN; n * n_t];
    let threads = spec.num_threads.unwrap_or_else(default_threads);
    let tasks: Vec<RowChunk<'_>> = if n_t == 0 {
        (0..n.div_ceil(chunk))
            .map(|c| RowChunk {
                first: c * chunk,
                len: chunk.min(n - c * chunk),
                states: &mut [],
                u: &mut [],
            })
            .collect()
    } else {
        states
            .chunks_mut(chunk * n_t * N)
            .zip(u.chunks_mut(chunk * n_t))
            .enumerate()
            .map(|(c, (states, u))| RowChunk {
                first: c * chunk,
                len: chunk.min(n - c * chunk),
                states,
                u,
            })
            .collect()
    };
    let parts = workers::map_tasks(threads, tasks, chunk_rows);
    let mut out = BatchOutput::with_capacity(n, N);
    for r in parts.iter().flatten() {
        match r {
            Some(r) => out.push(r),
            None => return Err(CoreError::Cancelled),
        }
    }
    out.states = states;
    out.u = u;
    Ok(out)
}

/// Rows per chunk: small enough to balance the threads, at most `at_most` so that a slow row
/// holds up little; the results do not depend on this choice.
pub(crate) fn chunk_len(
    n: usize,
    threads: Option<usize>,
    at_least: usize,
    at_most: usize,
) -> usize {
    let threads = threads.unwrap_or_else(default_threads);
    n.div_ceil(4 * threads).clamp(at_least, at_most)
}

/// The largest output buffer the machine can give, in bytes (`None` when unknown).
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses, before allocating anything, outputs that would not fit in memory (`state_dim`
/// values of the state per sample).
pub(crate) fn check_output_size(n: usize, n_t: usize, state_dim: usize) -> Result<(), CoreError> {
    // states, u (1) per sample plus about 12 summary values and the final state per row, 8
    // bytes each.
    let dim = state_dim as u128;
    let bytes = (n as u128) * ((n_t as u128) * (dim + 1) + 11 + dim) * 8;
    // Reading the system's figure costs more than a small batch itself; below this size a
    // request is not worth refusing.
    const ALWAYS_FITS: u128 = 64 << 20;
    if bytes <= ALWAYS_FITS {
        return Ok(());
    }
    if let Some(available) = available_memory() {
        if bytes > available as u128 {
            return Err(CoreError::TooLarge { bytes, available });
        }
    }
    if bytes > isize::MAX as u128 {
        return Err(CoreError::TooLarge {
            bytes,
            available: isize::MAX as u64,
        });
    }
    Ok(())
}

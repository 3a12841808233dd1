//! The parallel batch runner.
//!
//! Every trajectory is computed by the same sequential code from its own inputs, and nothing is
//! shared between trajectories but read-only parameters, so a row's result cannot depend on the
//! number of threads, on which thread ran it, or on which other rows are in the batch.

use std::sync::OnceLock;

use crate::cancel::Cancel;
use crate::closed_loop::ClosedLoop;
use crate::controller::{Controller, ControllerSpec};
use crate::error::{positive, CoreError};
use crate::integrate::{Dopri5, Integrator, Rk4};
use crate::observe::{RowSummary, TrajectoryObserver};
use crate::plant::{Constants, PlantParams};
use crate::{lanes, workers};
use crate::{with_controller, State, Vec3};

/// The integration methods' names, as users select them.
pub const METHODS: [&str; 2] = ["dopri5", "rk4"];

/// The per-row outputs of a batch, in the order the bindings hand them over: the summaries,
/// then the samples at the output times.
pub const OUTPUT_FIELDS: [&str; 15] = [
    "status",
    "t_reached",
    "state_final",
    "n_steps",
    "n_rejected",
    "n_rhs",
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
    "states",
    "u",
];

/// The integration method and its settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MethodSpec {
    Rk4 { dt: f64 },
    Dopri5 { rtol: f64, atol: f64, min_step: f64 },
}

impl MethodSpec {
    /// The default step budget: 100 000 attempted steps for Dormand–Prince, none for RK4.
    pub fn default_max_steps(&self) -> u64 {
        match self {
            MethodSpec::Rk4 { .. } => u64::MAX,
            MethodSpec::Dopri5 { .. } => 100_000,
        }
    }

    fn validate(&self) -> Result<(), CoreError> {
        match *self {
            MethodSpec::Rk4 { dt } => positive("dt", dt),
            MethodSpec::Dopri5 {
                rtol,
                atol,
                min_step,
            } => {
                positive("rtol", rtol)?;
                positive("atol", atol)?;
                if min_step.is_finite() && min_step >= 0.0 {
                    Ok(())
                } else {
                    Err(CoreError::arg(
                        "min_step",
                        format!("must be finite and >= 0, got {min_step}"),
                    ))
                }
            }
        }
    }
}

/// Everything about a batch except its per-row inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchSpec {
    pub controller: ControllerSpec,
    pub plant: PlantParams,
    pub method: MethodSpec,
    pub t_final: f64,
    /// Attempted-step budget per trajectory; `None` for the method's default.
    pub max_steps: Option<u64>,
    /// Output times, increasing, within `[0, t_final]`; empty for summaries only.
    pub t_eval: Vec<f64>,
    /// A state beyond this magnitude ends the trajectory as DIVERGED.
    pub diverge_above: f64,
    /// Worker threads; `None` for one per available core.
    pub num_threads: Option<usize>,
}

impl BatchSpec {
    /// The paper's plant, "ii" with default gains, Dormand–Prince at (1e-6, 1e-9), 20 s.
    pub fn new(controller: ControllerSpec, method: MethodSpec) -> Self {
        BatchSpec {
            controller,
            plant: PlantParams::default(),
            method,
            t_final: 20.0,
            max_steps: None,
            t_eval: Vec::new(),
            diverge_above: 1e4,
            num_threads: None,
        }
    }

    /// The attempted-step budget per trajectory: `max_steps`, or the method's default.
    pub fn step_budget(&self) -> u64 {
        self.max_steps
            .unwrap_or_else(|| self.method.default_max_steps())
    }

    /// Checks every setting; returns the plant constants.
    pub fn validate(&self) -> Result<Constants, CoreError> {
        let k = self.plant.constants()?;
        self.controller.validate()?;
        self.method.validate()?;
        positive("t_final", self.t_final)?;
        if self.max_steps == Some(0) {
            return Err(CoreError::arg("max_steps", "must be >= 1"));
        }
        if self.diverge_above.is_nan() || self.diverge_above <= 0.0 {
            return Err(CoreError::arg(
                "diverge_above",
                format!("must be > 0, got {}", self.diverge_above),
            ));
        }
        if self.num_threads == Some(0) {
            return Err(CoreError::arg("num_threads", "must be >= 1"));
        }
        for (j, &t) in self.t_eval.iter().enumerate() {
            if !t.is_finite() || t < 0.0 || t > self.t_final {
                return Err(CoreError::arg(
                    "t_eval",
                    format!(
                        "t_eval[{j}] = {t} is outside [0, t_final] = [0, {}]",
                        self.t_final
                    ),
                ));
            }
            if j > 0 && t <= self.t_eval[j - 1] {
                return Err(CoreError::arg(
                    "t_eval",
                    format!(
                        "must be strictly increasing; t_eval[{j}] = {t} follows {}",
                        self.t_eval[j - 1]
                    ),
                ));
            }
        }
        Ok(k)
    }
}

/// Per-row inputs, each `3·N` values in row-major order.
#[derive(Clone, Copy, Debug)]
pub struct BatchInputs<'a> {
    pub theta: &'a [f64],
    pub x0: &'a [f64],
    pub theta_hat0: &'a [f64],
}

impl BatchInputs<'_> {
    pub fn rows(&self) -> usize {
        self.theta.len() / 3
    }

    fn validate(&self) -> Result<usize, CoreError> {
        let n = self.rows();
        for (arg, v) in [
            ("theta", self.theta),
            ("x0", self.x0),
            ("theta_hat0", self.theta_hat0),
        ] {
            if v.len() != 3 * n || v.len() % 3 != 0 {
                return Err(CoreError::arg(
                    arg,
                    format!("expected {} values ({n} rows of 3), got {}", 3 * n, v.len()),
                ));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CoreError::InvalidRow {
                    arg,
                    row: i / 3,
                    msg: format!("column {} is {}; inputs must be finite", i % 3, v[i]),
                });
            }
        }
        Ok(n)
    }
}

/// Column-oriented outputs; `states` is `N × T × 6` and `u` is `N × T`, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BatchOutput {
    pub status: Vec<i8>,
    pub t_reached: Vec<f64>,
    pub state_final: Vec<f64>,
    pub n_steps: Vec<i64>,
    pub n_rejected: Vec<i64>,
    pub n_rhs: Vec<i64>,
    pub settling_time: Vec<f64>,
    pub overshoot: Vec<f64>,
    pub iae: Vec<f64>,
    pub ise: Vec<f64>,
    pub u_energy: Vec<f64>,
    pub u_peak: Vec<f64>,
    pub est_error: Vec<f64>,
    pub states: Vec<f64>,
    pub u: Vec<f64>,
}

impl BatchOutput {
    fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        BatchOutput {
            status: Vec::with_capacity(n),
            t_reached: v(),
            state_final: Vec::with_capacity(6 * n),
            n_steps: Vec::with_capacity(n),
            n_rejected: Vec::with_capacity(n),
            n_rhs: Vec::with_capacity(n),
            settling_time: v(),
            overshoot: v(),
            iae: v(),
            ise: v(),
            u_energy: v(),
            u_peak: v(),
            est_error: v(),
            states: Vec::new(),
            u: Vec::new(),
        }
    }

    fn push(&mut self, r: &RowSummary) {
        self.status.push(r.status.code());
        self.t_reached.push(r.t_reached);
        self.state_final.extend_from_slice(&r.state_final);
        self.n_steps.push(r.n_steps as i64);
        self.n_rejected.push(r.n_rejected as i64);
        self.n_rhs.push(r.n_rhs as i64);
        self.settling_time.push(r.settling_time);
        self.overshoot.push(r.overshoot);
        self.iae.push(r.iae);
        self.ise.push(r.ise);
        self.u_energy.push(r.u_energy);
        self.u_peak.push(r.u_peak);
        self.est_error.push(r.est_error);
    }
}

fn row3(v: &[f64], i: usize) -> [f64; 3] {
    [v[3 * i], v[3 * i + 1], v[3 * i + 2]]
}

/// One trajectory: integrate row `i` and write its samples into `states`/`u`.
#[allow(clippy::too_many_arguments)]
fn run_row<C: Controller, I: Integrator>(
    integrator: &I,
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    i: usize,
    states: &mut [f64],
    u: &mut [f64],
    cancel: Option<&Cancel<'_>>,
) -> Option<RowSummary> {
    let theta = Vec3::from(row3(inputs.theta, i));
    let x0 = row3(inputs.x0, i);
    let th0 = row3(inputs.theta_hat0, i);
    let sys = ClosedLoop::new(*k, theta, ctrl);
    let y0 = State::from([x0[0], x0[1], x0[2], th0[0], th0[1], th0[2]]);
    let mut obs =
        TrajectoryObserver::new(&sys, spec.diverge_above, &spec.t_eval, states, u, cancel);
    let out = integrator.integrate(&sys, 0.0, y0, spec.t_final, max_steps, &mut obs);
    if out.cancelled {
        return None;
    }
    Some(obs.finish(&out))
}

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
fn run_chunks<F>(
    spec: &BatchSpec,
    n: usize,
    chunk: usize,
    chunk_rows: F,
) -> Result<BatchOutput, CoreError>
where
    F: Fn(RowChunk<'_>) -> Vec<Option<RowSummary>> + Sync,
{
    let n_t = spec.t_eval.len();
    let mut states = vec![f64::NAN; n * n_t * 6];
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
            .chunks_mut(chunk * n_t * 6)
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
    let mut out = BatchOutput::with_capacity(n);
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
fn chunk_len(n: usize, threads: Option<usize>, at_least: usize, at_most: usize) -> usize {
    let threads = threads.unwrap_or_else(default_threads);
    n.div_ceil(4 * threads).clamp(at_least, at_most)
}

fn run_generic<C: Controller, I: Integrator>(
    integrator: &I,
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    inputs: &BatchInputs<'_>,
    n: usize,
    cancel: Option<&Cancel<'_>>,
) -> Result<BatchOutput, CoreError> {
    let n_t = spec.t_eval.len();
    let max_steps = spec.step_budget();
    run_chunks(spec, n, chunk_len(n, spec.num_threads, 1, 64), |c| {
        (0..c.len)
            .map(|r| {
                let (s, uu) = if n_t == 0 {
                    (&mut [][..], &mut [][..])
                } else {
                    (
                        &mut c.states[r * n_t * 6..(r + 1) * n_t * 6],
                        &mut c.u[r * n_t..(r + 1) * n_t],
                    )
                };
                run_row(
                    integrator,
                    k,
                    ctrl,
                    spec,
                    max_steps,
                    inputs,
                    c.first + r,
                    s,
                    uu,
                    cancel,
                )
            })
            .collect()
    })
}

/// Rows in chunks, each chunk four or eight rows at a time in SIMD lanes.
fn run_lanes<C: Controller>(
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
    let width = lanes::width();
    run_chunks(
        spec,
        n,
        chunk_len(n, spec.num_threads, width, 16 * width),
        |c| lanes::run_chunk(k, ctrl, spec, max_steps, inputs, c, cancel),
    )
}

/// The largest output buffer the machine can give, in bytes (`None` when unknown).
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses, before allocating anything, outputs that would not fit in memory.
fn check_output_size(n: usize, n_t: usize) -> Result<(), CoreError> {
    // states (6), u (1) per sample plus about 15 summary values per row, 8 bytes each.
    let bytes = (n as u128) * ((n_t as u128) * 7 + 15) * 8;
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

/// Integrates every row of `inputs` under `spec`. `cancel`, when set by another thread, stops
/// the batch as soon as each worker finishes its current step, returning [`CoreError::Cancelled`].
pub fn run_batch(
    spec: &BatchSpec,
    inputs: &BatchInputs<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Result<BatchOutput, CoreError> {
    let k = spec.validate()?;
    let n = inputs.validate()?;
    check_output_size(n, spec.t_eval.len())?;
    // The lane path and the scalar path give identical results (tests/lanes.rs), so the
    // choice is only about speed: lanes pay off once four rows can share them.
    if n >= 4 {
        return with_controller!(spec.controller, |c| run_lanes(
            &k, c, spec, inputs, n, cancel
        ));
    }
    with_controller!(spec.controller, |c| match spec.method {
        MethodSpec::Rk4 { dt } => run_generic(&Rk4 { dt }, &k, c, spec, inputs, n, cancel),
        MethodSpec::Dopri5 {
            rtol,
            atol,
            min_step,
        } => {
            let integ = Dopri5 {
                rtol,
                atol,
                min_step,
                h0: None,
            };
            run_generic(&integ, &k, c, spec, inputs, n, cancel)
        }
    })
}

/// Panics inside a worker thread. Exists only so that tests of the bindings can check that a
/// panic in a worker becomes an exception and leaves the caller usable.
#[doc(hidden)]
pub fn panic_in_worker(num_threads: usize) -> Result<(), CoreError> {
    workers::panic_in_job(num_threads);
    Ok(())
}

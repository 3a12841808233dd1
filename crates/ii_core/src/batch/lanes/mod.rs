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
//! control ([`control`]: times, step sizes, the integrators' flags as masks, counters in lane
//! arrays) and the observers' metrics state ([`watch`]). A round decides every lane's step
//! with vector operations; only lanes whose rows end, fail, sample outputs or may see
//! something happen inside the step run per-lane code.

// Lane loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

mod metrics;
mod step_control;

use super::chunks::{chunk_len, run_chunks, RowChunk};
use super::output::BatchOutput;
use super::spec::{BatchInputs, BatchSpec, MethodSpec};
use crate::error::CoreError;

use std::sync::atomic::{AtomicU8, Ordering};

use metrics::Watches;
use step_control::{add_where, Control};

use crate::cancel::Cancel;
use crate::closed_loop::ClosedLoop;
use crate::controller::Controller;
use crate::integrate::dopri5::tableau::{A, E};
use crate::integrate::dopri5::{scale_newton, scale_start, FAC_MAX, FAC_MIN};
use crate::integrate::{
    Counters, Dense, Dopri5, Flow, Observer, OdeSystem, Outcome, Quad, Rk4, StepView,
};
use crate::observe::{RowSummary, TrajectoryObserver};
use crate::plant::{Constants, Trig};
#[cfg(target_arch = "x86_64")]
use crate::vector::avx2::Avx4;
#[cfg(target_arch = "x86_64")]
use crate::vector::avx512::Avx8;
use crate::vector::{has, Mask, Vector, F4, MAX_LANES};
use crate::{State, Status, Vec3, SINGULAR_EPS};

/// Lane `l` of each of `N` vectors. Plain loops: `array::map` and `from_fn` are not always
/// inlined, and outside the SIMD-built functions the intrinsics become calls.
#[inline(always)]
fn lane_of<V: Vector, const N: usize>(v: &[V; N], l: usize) -> [f64; N] {
    let mut s = [0.0; N];
    for i in 0..N {
        s[i] = v[i].to_array()[l];
    }
    s
}

/// Sets lane `l` of each of `N` vectors to `s`.
#[inline(always)]
fn set_lane_of<V: Vector, const N: usize>(v: &mut [V; N], l: usize, s: &[f64]) {
    for i in 0..N {
        v[i] = v[i].with_lane(l, s[i]);
    }
}

#[inline(always)]
fn get6<V: Vector>(v: &[V; 6], l: usize) -> State {
    State::from(lane_of(v, l))
}

#[inline(always)]
fn get3<V: Vector>(v: &[V; 3], l: usize) -> Quad {
    Quad::from(lane_of(v, l))
}

/// `Σ c_j·v_j`, accumulated left to right like the scalar code's vector expressions.
#[inline(always)]
fn lin<V: Vector, const N: usize>(terms: &[(&[V; N], f64)]) -> [V; N] {
    let mut out = [V::splat(0.0); N];
    for i in 0..N {
        let mut acc = terms[0].0[i] * V::splat(terms[0].1);
        for (v, c) in &terms[1..] {
            acc = acc + v[i] * V::splat(*c);
        }
        out[i] = acc;
    }
    out
}

/// `y + d·h` lane by lane.
#[inline(always)]
fn step_by<V: Vector, const N: usize>(y: &[V; N], d: &[V; N], h: V) -> [V; N] {
    let mut out = *y;
    for i in 0..N {
        out[i] = y[i] + d[i] * h;
    }
    out
}

/// The lanes where some of the six values is not within `limit` in magnitude (NaN never is).
#[inline(always)]
fn beyond<V: Vector>(y: &[V; 6], limit: f64) -> Mask {
    let limit = V::splat(limit);
    V::ALL & !y.iter().fold(V::ALL, |m, v| m & v.abs().le(limit))
}

/// Lanes where some of the six values is not finite.
#[inline(always)]
fn nonfinite_lanes<V: Vector>(y: &[V; 6]) -> Mask {
    beyond(y, f64::MAX)
}

/// The lanes where some of the six values is not finite; and those where the state is not OK
/// for the observer (`state_status(..) != Ok`: not finite, beyond `diverge_above`, or the input
/// gain `1 + θ̂3·x3²` not above `SINGULAR_EPS`), computed from the registers without gathering
/// the states.
#[inline(always)]
fn checked_lanes<V: Vector>(y: &[V; 6], diverge_above: f64) -> (Mask, Mask) {
    let gain = V::splat(1.0) + y[5] * y[2] * y[2];
    // Not above: at most, or NaN.
    let low_gain = V::ALL & !V::splat(SINGULAR_EPS).lt(gain);
    let not_ok = beyond(y, diverge_above.min(f64::MAX)) | low_gain;
    (nonfinite_lanes(y), not_ok)
}

/// The closed loop of a vector's rows at once.
struct LoopLanes<V, C> {
    k: Constants,
    ctrl: C,
    theta: [V; 3],
}

/// State and quadrature derivatives of a vector's rows, and the lanes whose input gain is
/// singular (bit `l` of the mask for lane `l`).
type Rhs<V> = ([V; 6], [V; 3], Mask);

/// The lane types, with the way each calls a right-hand side out of line: in a function
/// compiled for its own instruction set, since a function without the chunk runner's target
/// features would turn every vector operation into a call.
trait LaneVector: Vector {
    fn rhs_outlined<C: Controller>(sys: &LoopLanes<Self, C>, s: &[Self; 6]) -> Rhs<Self>;
}

impl LaneVector for F4 {
    #[inline(never)]
    fn rhs_outlined<C: Controller>(sys: &LoopLanes<F4, C>, s: &[F4; 6]) -> Rhs<F4> {
        sys.rhs_inline(s)
    }
}

#[cfg(target_arch = "x86_64")]
impl LaneVector for Avx4 {
    #[inline(always)]
    fn rhs_outlined<C: Controller>(sys: &LoopLanes<Avx4, C>, s: &[Avx4; 6]) -> Rhs<Avx4> {
        // SAFETY: an `Avx4` exists only where AVX2 is available (`vector::avx2`).
        unsafe { rhs_avx2(sys, s) }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
unsafe fn rhs_avx2<C: Controller>(sys: &LoopLanes<Avx4, C>, s: &[Avx4; 6]) -> Rhs<Avx4> {
    sys.rhs_inline(s)
}

#[cfg(target_arch = "x86_64")]
impl LaneVector for Avx8 {
    #[inline(always)]
    fn rhs_outlined<C: Controller>(sys: &LoopLanes<Avx8, C>, s: &[Avx8; 6]) -> Rhs<Avx8> {
        // SAFETY: an `Avx8` exists only where AVX-512F is available (`vector::avx512`).
        unsafe { rhs_avx512(sys, s) }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline(never)]
unsafe fn rhs_avx512<C: Controller>(sys: &LoopLanes<Avx8, C>, s: &[Avx8; 6]) -> Rhs<Avx8> {
    sys.rhs_inline(s)
}

impl<V: LaneVector, C: Controller> LoopLanes<V, C> {
    /// The right-hand side of every lane: inlined into the stages, or called out of line for
    /// a controller that asks for it ([`Controller::OUTLINE`]).
    #[cfg_attr(not(debug_assertions), inline(always))]
    #[cfg_attr(debug_assertions, inline(never))]
    fn rhs(&self, s: &[V; 6]) -> Rhs<V> {
        if C::OUTLINE {
            V::rhs_outlined(self, s)
        } else {
            self.rhs_inline(s)
        }
    }

    #[inline(always)]
    fn rhs_inline(&self, s: &[V; 6]) -> Rhs<V> {
        let x1 = s[0];
        let trig = Trig::new(x1, C::COSINES);
        let a = self.ctrl.law(&self.k, s, &trig);
        let dx = self
            .k
            .plant_of([s[0], s[1], s[2]], self.theta, a.u, trig.s01, trig.s1);
        // At most SINGULAR_EPS (a NaN gain is not singular, as in `Controller::act`).
        let singular = a.gain.le(V::splat(SINGULAR_EPS));
        let [th1, th2, th3] = a.theta_hat_dot;
        (
            [dx[0], dx[1], dx[2], th1, th2, th3],
            [x1, x1 * x1, a.u * a.u],
            singular,
        )
    }
}

/// What a busy lane keeps outside the registers: its row and the row's observer.
struct Lane<'a, C> {
    row: usize,
    obs: TrajectoryObserver<'a, C>,
}

/// Everything a chunk of rows shares.
struct Chunk<'a, 'b, C> {
    spec: &'a BatchSpec,
    max_steps: u64,
    inputs: &'a BatchInputs<'b>,
    systems: &'a [ClosedLoop<C>],
    first_row: usize,
    cancel: Option<&'a Cancel<'a>>,
}

/// The lanes' vector state.
struct Regs<V, C> {
    sys: LoopLanes<V, C>,
    /// The observers' metrics state.
    w: Watches<V>,
    /// Time, steps and counts.
    ctl: Control<V>,
    y: [V; 6],
    q: [V; 3],
    k: [[V; 6]; 7],
    g: [[V; 3]; 7],
}

impl<V: LaneVector, C> Regs<V, C> {
    /// The lanes of `lanes` move to the end of their step: state, first stage of the next
    /// step, quadratures and their derivatives.
    #[inline(always)]
    fn advance(&mut self, lanes: Mask, y1: &[V; 6], f1: &[V; 6], q1: &[V; 3], g1: &[V; 3]) {
        for i in 0..6 {
            self.y[i] = self.y[i].blend(lanes, y1[i]);
            self.k[0][i] = self.k[0][i].blend(lanes, f1[i]);
        }
        for i in 0..3 {
            self.q[i] = self.q[i].blend(lanes, q1[i]);
            self.g[0][i] = self.g[0][i].blend(lanes, g1[i]);
        }
    }
}

enum Started<'a, C> {
    Running {
        lane: Lane<'a, C>,
        c: Counters,
        /// Dormand–Prince: the initial step.
        h: f64,
        y0: State,
        f0: State,
        g0: Quad,
    },
    Done(Option<RowSummary>),
}

impl<'a, C: Controller> Chunk<'a, '_, C> {
    fn row_start(&self, r: usize) -> State {
        let i = self.first_row + r;
        let x = &self.inputs.x0[3 * i..3 * i + 3];
        let th = &self.inputs.theta_hat0[3 * i..3 * i + 3];
        State::from([x[0], x[1], x[2], th[0], th[1], th[2]])
    }

    fn finish(lane: Lane<'a, C>, out: Outcome<6>) -> Option<RowSummary> {
        if out.cancelled {
            None
        } else {
            Some(lane.obs.finish(&out))
        }
    }

    /// Starts row `r`: the observer's look at the initial point, the first evaluation and, for
    /// Dormand–Prince, the initial step, all as the scalar integrators do them.
    fn start(
        &self,
        r: usize,
        states: &'a mut [f64],
        u: &'a mut [f64],
        dopri: Option<&Dopri5>,
    ) -> Started<'a, C> {
        let sys = &self.systems[r];
        let mut obs = TrajectoryObserver::new(
            sys,
            self.spec.diverge_above,
            &self.spec.t_eval,
            states,
            u,
            self.cancel,
        );
        let y0 = self.row_start(r);
        let mut c = Counters::default();
        let q0 = Quad::zeros();
        let lane = |obs| Lane { row: r, obs };
        if let Some(out) = c.flow(obs.start(0.0, &y0), 0.0, y0, q0) {
            return Started::Done(Self::finish(lane(obs), out));
        }
        c.n_rhs += 1;
        let Ok((f0, g0)) = sys.rhs_quad(0.0, &y0) else {
            let out = c.outcome(Status::SingularInput, 0.0, y0, q0);
            return Started::Done(Self::finish(lane(obs), out));
        };
        if dopri.is_some() && !f0.iter().all(|v| v.is_finite()) {
            let out = c.outcome(Status::NonFinite, 0.0, y0, q0);
            return Started::Done(Self::finish(lane(obs), out));
        }
        let h = match dopri {
            Some(d) => d.initial_step(sys, 0.0, &y0, &f0, self.spec.t_final, &mut c),
            None => 0.0,
        };
        Started::Running {
            lane: lane(obs),
            c,
            h,
            y0,
            f0,
            g0,
        }
    }
}

// The lane code is written as small functions inlined into the SIMD-built chunk runners. In
// debug builds the rounds, the driver and the right-hand side keep frames of their own
// (`cfg_attr(debug_assertions, inline(never))`): unoptimised, one function inlining them all
// gives every temporary vector its own stack slot and overflows a thread's stack.

/// Rows in chunks, each chunk four or eight rows at a time in SIMD lanes.
pub(crate) fn run_lanes<C: Controller>(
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
pub(crate) fn run_chunk<C: Controller>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowSummary>> {
    match kind() {
        Kind::Portable => run_chunk_body::<F4, C>(k, ctrl, spec, max_steps, inputs, rows, cancel),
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
unsafe fn run_chunk_avx2<C: Controller>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowSummary>> {
    run_chunk_body::<Avx4, C>(k, ctrl, spec, max_steps, inputs, rows, cancel)
}

/// The chunk runner compiled for AVX-512F, on [`Avx8`] registers; no fused multiply-add, as
/// for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_chunk_avx512<C: Controller>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowSummary>> {
    run_chunk_body::<Avx8, C>(k, ctrl, spec, max_steps, inputs, rows, cancel)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_chunk_body<V: LaneVector, C: Controller>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowSummary>> {
    let RowChunk {
        first: first_row,
        len: n,
        states,
        u,
    } = rows;
    let systems: Vec<ClosedLoop<C>> = (0..n)
        .map(|r| {
            let i = first_row + r;
            let th = &inputs.theta[3 * i..3 * i + 3];
            ClosedLoop::new(*k, Vec3::new(th[0], th[1], th[2]), ctrl)
        })
        .collect();
    let chunk = Chunk {
        spec,
        max_steps,
        inputs,
        systems: &systems,
        first_row,
        cancel,
    };
    let n_t = spec.t_eval.len();
    let mut outs: Vec<Option<(&mut [f64], &mut [f64])>> = if n_t == 0 {
        (0..n).map(|_| Some((&mut [][..], &mut [][..]))).collect()
    } else {
        states
            .chunks_mut(6 * n_t)
            .zip(u.chunks_mut(n_t))
            .map(Some)
            .collect()
    };
    let mut results: Vec<Option<RowSummary>> = vec![None; n];
    let regs = Regs {
        sys: LoopLanes {
            k: *k,
            ctrl,
            theta: [V::splat(0.0); 3],
        },
        w: Watches::new(),
        ctl: Control::new(),
        y: [V::splat(0.0); 6],
        q: [V::splat(0.0); 3],
        k: [[V::splat(0.0); 6]; 7],
        g: [[V::splat(0.0); 3]; 7],
    };
    // A call of `drive` per method, each with its method known: the compiler builds a loop
    // for each, with only that method's round in it (one loop holding both rounds ran RK4
    // 7-10 % slower on the AVX-512 path).
    match spec.method {
        MethodSpec::Dopri5 {
            rtol,
            atol,
            min_step,
        } => {
            let d = Dopri5 {
                rtol,
                atol,
                min_step,
                h0: None,
            };
            drive(&chunk, regs, &mut outs, &mut results, Method::Dopri5(&d));
        }
        MethodSpec::Rk4 { dt } => {
            let rk = Rk4 { dt };
            drive(&chunk, regs, &mut outs, &mut results, Method::Rk4(&rk));
        }
    }
    results
}

type Lanes<'a, C> = [Option<Lane<'a, C>>; MAX_LANES];
type Ended<'a, C> = [Option<(Lane<'a, C>, Outcome<6>)>; MAX_LANES];

/// The integrator of a chunk. A plain enum, not a closure: a closure would be compiled as a
/// function of its own, outside the AVX2 build of the chunk runner.
#[derive(Clone, Copy)]
enum Method<'m> {
    Dopri5(&'m Dopri5),
    Rk4(&'m Rk4),
}

/// Keeps the lanes filled with rows and advances every busy lane by one attempted step until
/// every row is done.
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
fn drive<'a, V: LaneVector, C: Controller>(
    chunk: &Chunk<'a, '_, C>,
    mut regs: Regs<V, C>,
    outs: &mut [Option<(&'a mut [f64], &'a mut [f64])>],
    results: &mut [Option<RowSummary>],
    method: Method<'_>,
) {
    let dopri = match method {
        Method::Dopri5(d) => Some(d),
        Method::Rk4(_) => None,
    };
    let n = outs.len();
    let mut next = 0;
    let mut lanes: Lanes<'a, C> = std::array::from_fn(|_| None);
    // Lanes that ended in a round, with their outcomes; kept across rounds so that a round
    // does not build and return this (large) array each time.
    let mut ended: Ended<'a, C> = std::array::from_fn(|_| None);
    loop {
        for (l, slot) in lanes.iter_mut().enumerate().take(V::N) {
            while slot.is_none() && next < n {
                let r = next;
                next += 1;
                let (s, u) = outs[r].take().expect("each row starts once");
                match chunk.start(r, s, u, dopri) {
                    Started::Done(res) => results[r] = res,
                    Started::Running {
                        lane,
                        c,
                        h,
                        y0,
                        f0,
                        g0,
                    } => {
                        regs.ctl.load(l, &c, h, lane.obs.next_sample_time());
                        set_lane_of(&mut regs.y, l, y0.as_slice());
                        set_lane_of(&mut regs.k[0], l, f0.as_slice());
                        set_lane_of(&mut regs.g[0], l, g0.as_slice());
                        set_lane_of(&mut regs.q, l, &[0.0; 3]);
                        set_lane_of(&mut regs.sys.theta, l, chunk.systems[r].theta.as_slice());
                        regs.w.load(l, &lane.obs.watch());
                        *slot = Some(lane);
                    }
                }
            }
        }
        if regs.ctl.busy == 0 {
            break;
        }
        let ending = match method {
            Method::Dopri5(d) => dopri5_round(chunk, d, &mut regs, &mut lanes, &mut ended),
            Method::Rk4(rk) => rk4_round(chunk, rk, &mut regs, &mut lanes, &mut ended),
        };
        regs.ctl.busy &= !ending;
        // Only the lanes that ended are visited: moving a (large) empty slot out costs too.
        for l in 0..V::N {
            if has(ending, l) {
                let (mut lane, out) = ended[l].take().expect("an ended lane has its outcome");
                lane.obs.set_watch(&regs.w.lane(l));
                let r = lane.row;
                results[r] = Chunk::finish(lane, out);
            }
        }
    }
}

/// Ends the row of lane `l` with `out`: the lane's bit.
#[inline(always)]
fn end_lane<'a, C>(
    lanes: &mut Lanes<'a, C>,
    ended: &mut Ended<'a, C>,
    l: usize,
    out: Outcome<6>,
) -> Mask {
    let lane = lanes[l].take().expect("an ending lane is busy");
    ended[l] = Some((lane, out));
    1 << l
}

/// Ends the row of lane `l` with `status` where the lane stands: at its time, with the state
/// `y` and quadratures `q` of the step's start.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn end_in_place<'a, V: LaneVector, C: Controller>(
    ctl: &Control<V>,
    y: &[V; 6],
    q: &[V; 3],
    lanes: &mut Lanes<'a, C>,
    ended: &mut Ended<'a, C>,
    l: usize,
    status: Status,
) -> Mask {
    let out = ctl
        .counters(l)
        .outcome(status, ctl.time(l), get6(y, l), get3(q, l));
    end_lane(lanes, ended, l, out)
}

/// The steps a round took, as the registers hold them: start and end times, states, slopes,
/// quadrature derivatives at both ends, quadratures at the end and, for Dormand–Prince, every
/// stage (for its interpolant).
struct Taken<'r, V> {
    t0: V,
    t1: V,
    y0: &'r [V; 6],
    y1: &'r [V; 6],
    f0: &'r [V; 6],
    f1: &'r [V; 6],
    g0: &'r [V; 3],
    g1: &'r [V; 3],
    q1: &'r [V; 3],
    stages: Option<&'r [[V; 6]; 7]>,
}

/// The observer's part of the steps taken in the lanes of `taken` (whose ends are not OK
/// states in `not_ok`): the observer's own `Observer::step` where a step ends outside the OK
/// states or has output times inside (the lane's numbers are gathered only then), the vector
/// observer ([`watch_steps`]) elsewhere. The lanes whose rows ended, with their outcomes in
/// `ended`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn observe<'a, V: LaneVector, C: Controller>(
    chunk: &Chunk<'a, '_, C>,
    ctl: &mut Control<V>,
    w: &mut Watches<V>,
    lanes: &mut Lanes<'a, C>,
    ended: &mut Ended<'a, C>,
    taken: Mask,
    not_ok: Mask,
    step: &Taken<'_, V>,
) -> Mask {
    let sampling = taken & ctl.next_sample.le(step.t1);
    let observed = taken & (not_ok | sampling);
    let mut ending = 0;
    if observed != 0 {
        let (t0, t1) = (step.t0.to_array(), step.t1.to_array());
        for l in 0..V::N {
            if !has(observed, l) {
                continue;
            }
            let (y0, y1, f0, f1) = (
                get6(step.y0, l),
                get6(step.y1, l),
                get6(step.f0, l),
                get6(step.f1, l),
            );
            let (g0, g1, q1) = (get3(step.g0, l), get3(step.g1, l), get3(step.q1, l));
            // Dormand–Prince samples from its interpolant, RK4 (and a step without output
            // times) from the Hermite cubic of the ends.
            let mut stages = [f0; 7];
            let dense = match step.stages {
                Some(k) if has(sampling, l) => {
                    for j in 1..7 {
                        stages[j] = get6(&k[j], l);
                    }
                    Dense::Dopri5(&stages)
                }
                _ => Dense::Hermite,
            };
            let view = StepView {
                t0: t0[l],
                t1: t1[l],
                y0: &y0,
                y1: &y1,
                f0: &f0,
                f1: &f1,
                g0: &g0,
                g1: &g1,
                q1: &q1,
                dense,
            };
            let obs = &mut lanes[l].as_mut().expect("an observed lane is busy").obs;
            let flow = w.with_observer(l, obs, |obs| obs.step(&view));
            ctl.set_next_sample(l, obs.next_sample_time());
            if let Some(out) = ctl.counters(l).flow(flow, t1[l], y1, q1) {
                ending |= end_lane(lanes, ended, l, out);
            }
        }
    }
    ending | watch_steps(chunk, w, ctl, taken & !observed, lanes, ended, step)
}

/// The observer's part of a step for the lanes in `lanes_mask`, whose steps were taken, end
/// in an OK state and have no output time inside: what `Observer::step` of
/// `TrajectoryObserver` does for such steps, for all of them at once. The metrics' quiet test
/// and update run in vector registers ([`Watches`]); lanes where something might happen
/// inside the step get the observer's full treatment. The lanes whose rows ended
/// (cancelled), with their outcomes in `ended`.
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
fn watch_steps<'a, V: LaneVector, C: Controller>(
    chunk: &Chunk<'a, '_, C>,
    w: &mut Watches<V>,
    ctl: &Control<V>,
    lanes_mask: Mask,
    lanes: &mut Lanes<'a, C>,
    ended: &mut Ended<'a, C>,
    step: &Taken<'_, V>,
) -> Mask {
    if lanes_mask == 0 {
        return 0;
    }
    let (t0, t1) = (step.t0, step.t1);
    let (p0, p1, f0, f1, q1) = (step.y0[0], step.y1[0], step.f0[0], step.f1[0], step.q1[0]);
    let quiet = w.quiet(lanes_mask, t1, t1 - t0, p0, p1, f0, f1, q1);
    let loud = lanes_mask & !quiet;
    if loud != 0 {
        let (t0, t1) = (t0.to_array(), t1.to_array());
        let (p0, p1, f0, f1, q1) = (
            p0.to_array(),
            p1.to_array(),
            f0.to_array(),
            f1.to_array(),
            q1.to_array(),
        );
        for l in 0..V::N {
            if has(loud, l) {
                let obs = &mut lanes[l].as_mut().expect("a watched lane is busy").obs;
                let h = t1[l] - t0[l];
                w.with_observer(l, obs, |obs| {
                    obs.full_metrics(t0[l], t1[l], p0[l], p1[l], h * f0[l], h * f1[l], q1[l])
                });
            }
        }
    }
    w.peak_u2(lanes_mask, step.g0[2], step.g1[2]);
    let mut ending = 0;
    // Without a poll a row's cancel check is the shared flag alone: one look serves all lanes.
    if chunk.cancel.is_some_and(|c| c.polls() || c.is_cancelled()) {
        for l in 0..V::N {
            if has(lanes_mask, l) && lanes[l].as_mut().is_some_and(|s| s.obs.cancelled()) {
                let out = ctl
                    .counters(l)
                    .flow(
                        Flow::Cancel,
                        ctl.time(l),
                        get6(step.y1, l),
                        get3(step.q1, l),
                    )
                    .expect("a cancel ends the row");
                ending |= end_lane(lanes, ended, l, out);
            }
        }
    }
    ending
}

/// One Dormand–Prince attempt in every busy lane, mirroring `Dopri5::integrate` step by step
/// (its branches as masks, see [`Control`]); the lanes whose rows ended, with their outcomes
/// in `ended`.
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
fn dopri5_round<'a, V: LaneVector, C: Controller>(
    chunk: &Chunk<'a, '_, C>,
    d: &Dopri5,
    regs: &mut Regs<V, C>,
    lanes: &mut Lanes<'a, C>,
    ended: &mut Ended<'a, C>,
) -> Mask {
    let t_final = chunk.spec.t_final;
    let tf = V::splat(t_final);
    let ctl = &mut regs.ctl;
    let busy = ctl.busy;
    let (t, h) = (ctl.t, ctl.h);

    // The checks at the top of the scalar loop, in its order: the span is covered, the
    // attempts are used up, the step is below its floor (or not finite).
    let done = busy & !t.lt(tf);
    let out_of_attempts = busy & !done & ctl.out_of_attempts(chunk.max_steps);
    let h_min = V::splat(d.min_step)
        .max(V::splat(16.0 * f64::EPSILON) * t.abs())
        .max(V::splat(f64::MIN_POSITIVE))
        .min(tf - t);
    let too_small =
        busy & !done & !out_of_attempts & (h.lt(h_min) | !h.abs().le(V::splat(f64::MAX)));
    let stop = done | out_of_attempts | too_small;
    let mut ending: Mask = 0;
    if stop != 0 {
        for l in 0..V::N {
            if !has(stop, l) {
                continue;
            }
            let status = if has(done, l) {
                Status::Ok
            } else if has(out_of_attempts, l) {
                Status::MaxSteps
            } else if has(ctl.singular, l) {
                Status::SingularInput
            } else if has(ctl.nonfinite, l) {
                Status::NonFinite
            } else {
                Status::StepTooSmall
            };
            ending |= end_in_place(ctl, &regs.y, &regs.q, lanes, ended, l, status);
        }
    }
    let attempting = busy & !stop;
    if attempting == 0 {
        return ending;
    }
    // A step that would end within 1 % of t_final is stretched to end on it.
    let last = attempting & tf.le(t + V::splat(1.01) * h);
    let h = h.blend(last, tf - t);
    let t1 = (t + h).blend(last, tf);
    // Idle lanes step by 0 from where they are: harmless values, ignored.
    let hv = V::splat(0.0).blend(attempting, h);

    // The stages, for all lanes at once; `sing[i]` has the lanes whose evaluation `i` met a
    // singular input gain.
    let mut sing: [Mask; 7] = [0; 7];
    let y = &regs.y;
    let k = &mut regs.k;
    let g = &mut regs.g;
    let sys = &regs.sys;
    let w = &mut regs.w;
    let (k1, g1, s) = sys.rhs(&step_by(y, &lin(&[(&k[0], A[1][0])]), hv));
    (k[1], g[1], sing[1]) = (k1, g1, s);
    let (k2, g2, s) = sys.rhs(&step_by(y, &lin(&[(&k[0], A[2][0]), (&k[1], A[2][1])]), hv));
    (k[2], g[2], sing[2]) = (k2, g2, s);
    let (k3, g3, s) = sys.rhs(&step_by(
        y,
        &lin(&[(&k[0], A[3][0]), (&k[1], A[3][1]), (&k[2], A[3][2])]),
        hv,
    ));
    (k[3], g[3], sing[3]) = (k3, g3, s);
    let (k4, g4, s) = sys.rhs(&step_by(
        y,
        &lin(&[
            (&k[0], A[4][0]),
            (&k[1], A[4][1]),
            (&k[2], A[4][2]),
            (&k[3], A[4][3]),
        ]),
        hv,
    ));
    (k[4], g[4], sing[4]) = (k4, g4, s);
    let (k5, g5, s) = sys.rhs(&step_by(
        y,
        &lin(&[
            (&k[0], A[5][0]),
            (&k[1], A[5][1]),
            (&k[2], A[5][2]),
            (&k[3], A[5][3]),
            (&k[4], A[5][4]),
        ]),
        hv,
    ));
    (k[5], g[5], sing[5]) = (k5, g5, s);
    let y1 = step_by(
        y,
        &lin(&[
            (&k[0], A[6][0]),
            (&k[2], A[6][2]),
            (&k[3], A[6][3]),
            (&k[4], A[6][4]),
            (&k[5], A[6][5]),
        ]),
        hv,
    );
    let (k6, g6, s) = sys.rhs(&y1);
    (k[6], g[6], sing[6]) = (k6, g6, s);
    let err_vec = lin(&[
        (&k[0], E[0]),
        (&k[2], E[2]),
        (&k[3], E[3]),
        (&k[4], E[4]),
        (&k[5], E[5]),
        (&k[6], E[6]),
    ]);
    let mut q1 = step_by(
        &regs.q,
        &lin(&[
            (&g[0], A[6][0]),
            (&g[2], A[6][2]),
            (&g[3], A[6][3]),
            (&g[4], A[6][4]),
            (&g[5], A[6][5]),
        ]),
        hv,
    );
    for v in q1.iter_mut() {
        *v = v.nan_to_inf();
    }

    // The error norm of every lane at once, in the order `Dopri5::attempt` uses.
    let mut acc = V::splat(0.0);
    for i in 0..6 {
        let sc = V::splat(d.atol) + V::splat(d.rtol) * y[i].abs().max(y1[i].abs());
        let r = (err_vec[i] * hv) / sc;
        acc = acc + r * r;
    }
    let err = (acc / V::splat(6.0)).sqrt();
    // The step factors of every lane at once (used only where the error is positive and
    // finite, as in `Dopri5::attempt`).
    let errs = err.to_array();
    let (mut xs, mut ys) = (V::Array::default(), V::Array::default());
    for l in 0..V::N {
        (xs[l], ys[l]) = scale_start(errs[l]);
    }
    let scale = scale_newton(V::from_array(xs), V::from_array(ys));

    // The verdicts of `Dopri5::integrate`, in its order.
    let singular = attempting & (sing[1] | sing[2] | sing[3] | sing[4] | sing[5] | sing[6]);
    let (nonfinite_y1, not_ok) = checked_lanes(&y1, chunk.spec.diverge_above);
    let nonfinite = attempting
        & !singular
        & (!err.abs().le(V::splat(f64::MAX)) | nonfinite_y1 | nonfinite_lanes(&k[6]));
    let inaccurate = attempting & !singular & !nonfinite & V::splat(1.0).lt(err);
    let accepted = attempting & !singular & !nonfinite & !inaccurate;
    let rejected = attempting & !accepted;
    // A singular attempt counts the evaluations up to its first singular one.
    add_where(&mut ctl.n_rhs, attempting & !singular, 6);
    if singular != 0 {
        for l in 0..V::N {
            if has(singular, l) {
                let first = (1..7).find(|&i| has(sing[i], l)).expect("a singular stage");
                ctl.n_rhs[l] += first as u64;
            }
        }
    }
    add_where(&mut ctl.n_rejected, rejected, 1);
    add_where(&mut ctl.n_steps, accepted, 1);
    ctl.singular = (ctl.singular & !attempting) | singular;
    ctl.nonfinite = (ctl.nonfinite & !attempting) | nonfinite;
    let fac_max = V::splat(FAC_MAX).blend(ctl.last_rejected, V::splat(1.0));
    let fac_min = V::splat(FAC_MIN);
    // `clamp(FAC_MIN, fac_max)` of a finite factor, and `fac_max` for a zero error.
    let grow = scale
        .max(fac_min)
        .min(fac_max)
        .blend(err.le(V::splat(0.0)), fac_max);
    let fac = fac_min
        .blend(inaccurate, scale.max(fac_min))
        .blend(accepted, grow);
    ctl.h = ctl.h.blend(attempting, h * fac);
    ctl.last_rejected = (ctl.last_rejected & !attempting) | rejected;
    ctl.t = ctl.t.blend(accepted, t1);

    let step = Taken {
        t0: t,
        t1,
        y0: y,
        y1: &y1,
        f0: &k[0],
        f1: &k[6],
        g0: &g[0],
        g1: &g[6],
        q1: &q1,
        stages: Some(k),
    };
    ending |= observe(chunk, ctl, w, lanes, ended, accepted, not_ok, &step);
    let (f1, g1) = (k[6], g[6]);
    regs.advance(accepted, &y1, &f1, &q1, &g1);
    ending
}

/// One RK4 step in every busy lane, mirroring `Rk4::integrate`; the lanes whose rows ended,
/// with their outcomes in `ended`.
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
fn rk4_round<'a, V: LaneVector, C: Controller>(
    chunk: &Chunk<'a, '_, C>,
    rk: &Rk4,
    regs: &mut Regs<V, C>,
    lanes: &mut Lanes<'a, C>,
    ended: &mut Ended<'a, C>,
) -> Mask {
    let t_final = chunk.spec.t_final;
    let n = rk.n_steps(t_final);
    let ctl = &mut regs.ctl;
    let busy = ctl.busy;
    let mut done: Mask = 0;
    // Times from the step index, as the scalar integrator computes them.
    let mut t1 = V::Array::default();
    for l in 0..V::N {
        let i = ctl.i[l];
        done |= Mask::from(i > n) << l;
        t1[l] = if i == n { t_final } else { i as f64 * rk.dt };
    }
    let done = busy & done;
    let out_of_steps = busy & !done & ctl.out_of_steps(chunk.max_steps);
    let stop = done | out_of_steps;
    let mut ending: Mask = 0;
    if stop != 0 {
        for l in 0..V::N {
            if has(stop, l) {
                let status = if has(done, l) {
                    Status::Ok
                } else {
                    Status::MaxSteps
                };
                ending |= end_in_place(ctl, &regs.y, &regs.q, lanes, ended, l, status);
            }
        }
    }
    let stepping = busy & !stop;
    if stepping == 0 {
        return ending;
    }
    let t = ctl.t;
    let t1 = V::from_array(t1);
    let full = V::splat(0.0).blend(stepping, t1 - t);
    // The scalar integrator's 0.5·h and h/6, for all lanes at once.
    let half = V::splat(0.5) * full;
    let sixth = full / V::splat(6.0);
    let sys = &regs.sys;
    let (y, q) = (&regs.y, &regs.q);
    let (f, g) = (&regs.k[0], &regs.g[0]);
    let (k2, g2, s2) = sys.rhs(&step_by(y, f, half));
    let (k3, g3, s3) = sys.rhs(&step_by(y, &k2, half));
    let (k4, g4, s4) = sys.rhs(&step_by(y, &k3, full));
    let mut dy = [V::splat(0.0); 6];
    for i in 0..6 {
        dy[i] = f[i] + (k2[i] + k3[i]) * V::splat(2.0) + k4[i];
    }
    let y1 = step_by(y, &dy, sixth);
    let mut dq = [V::splat(0.0); 3];
    for i in 0..3 {
        dq[i] = g[i] + (g2[i] + g3[i]) * V::splat(2.0) + g4[i];
    }
    let mut q1 = step_by(q, &dq, sixth);
    for v in q1.iter_mut() {
        *v = v.nan_to_inf();
    }
    let (f1, g1, s1) = sys.rhs(&y1);
    let (nonfinite, not_ok) = checked_lanes(&y1, chunk.spec.diverge_above);

    // The verdicts of `Rk4::integrate`, in its order: a singular stage or a non-finite end
    // ends the row at the step's start, a singular gain at its end ends it there.
    add_where(&mut ctl.n_rhs, stepping, 4);
    let singular_inside = stepping & (s2 | s3 | s4);
    let nonfinite = stepping & !singular_inside & nonfinite;
    let singular_end = stepping & !singular_inside & !nonfinite & s1;
    let advanced = stepping & !singular_inside & !nonfinite;
    add_where(&mut ctl.n_steps, advanced, 1);
    let failed = singular_inside | nonfinite | singular_end;
    if failed != 0 {
        for l in 0..V::N {
            if !has(failed, l) {
                continue;
            }
            ending |= if has(singular_end, l) {
                let out = ctl.counters(l).outcome(
                    Status::SingularInput,
                    t1.to_array()[l],
                    get6(&y1, l),
                    get3(&q1, l),
                );
                end_lane(lanes, ended, l, out)
            } else {
                let status = if has(nonfinite, l) {
                    Status::NonFinite
                } else {
                    Status::SingularInput
                };
                end_in_place(ctl, y, q, lanes, ended, l, status)
            };
        }
    }
    let advanced = advanced & !singular_end;
    add_where(&mut ctl.i, advanced, 1);
    ctl.t = ctl.t.blend(advanced, t1);

    let step = Taken {
        t0: t,
        t1,
        y0: y,
        y1: &y1,
        f0: f,
        f1: &f1,
        g0: g,
        g1: &g1,
        q1: &q1,
        stages: None,
    };
    ending |= observe(
        chunk,
        ctl,
        &mut regs.w,
        lanes,
        ended,
        advanced,
        not_ok,
        &step,
    );
    regs.advance(advanced, &y1, &f1, &q1, &g1);
    ending
}

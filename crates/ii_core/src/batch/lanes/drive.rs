//! The chunk runner: keeps the lanes filled with rows and advances them round by round.

use crate::batch::chunks::RowChunk;
use crate::batch::spec::{BatchInputs, BatchSpec, MethodSpec};

use super::metrics::LaneMetrics;
use super::step_control::StepControl;

use super::dopri5::dopri5_round;
use super::loop_lanes::{LaneVector, LoopLanes};
use super::registers::{set_conditions_lane, set_lane_of, LaneRegisters};
use super::rk4::rk4_round;
use super::rows::{Chunk, Ending, LaneRows, Started};
use crate::batch::output::RowResult;
use crate::cancel::Cancel;
use crate::closed_loop::ClosedLoop;
use crate::conditions::Conditions;
use crate::controller::Controller;
use crate::integrate::{Auto, Dopri5, Rk4};

use crate::plant::Constants;
use crate::vector::has;
use crate::Vec3;

// The lane code is written as small functions inlined into the SIMD-built chunk runners. In
// debug builds the rounds, the driver and the right-hand side keep frames of their own
// (`cfg_attr(debug_assertions, inline(never))`): unoptimised, one function inlining them all
// gives every temporary vector its own stack slot and overflows a thread's stack.

#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn run_chunk_body<V: LaneVector, const N: usize, C: Controller<N>>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    rows: RowChunk<'_>,
    cancel: Option<&Cancel<'_>>,
) -> Vec<Option<RowResult<N>>> {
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
            ClosedLoop::with_conditions(
                *k,
                Vec3::new(th[0], th[1], th[2]),
                ctrl,
                inputs.conditions(i, k),
            )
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
            .chunks_mut(N * n_t)
            .zip(u.chunks_mut(n_t))
            .map(Some)
            .collect()
    };
    let mut results: Vec<Option<RowResult<N>>> = vec![None; n];
    // Rows with conditions beyond the ideal plant get the lanes that evaluate them; the others
    // the ideal plant's code alone (the same bits, tests/lanes.rs; see `LoopLanes`).
    if chunk.systems.iter().any(|s| !s.conditions.is_ideal(k)) {
        run_rounds::<V, N, C, true>(&chunk, k, ctrl, spec, &mut outs, &mut results);
    } else {
        run_rounds::<V, N, C, false>(&chunk, k, ctrl, spec, &mut outs, &mut results);
    }
    results
}

/// Runs the rounds of a chunk with the lanes for conditions (`S`) or the ideal plant's.
#[inline(always)]
fn run_rounds<'a, V: LaneVector, const N: usize, C: Controller<N>, const S: bool>(
    chunk: &Chunk<'a, '_, C>,
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    outs: &mut [Option<(&'a mut [f64], &'a mut [f64])>],
    results: &mut [Option<RowResult<N>>],
) {
    let regs: LaneRegisters<V, C, N, S> = LaneRegisters {
        sys: LoopLanes {
            k: *k,
            ctrl,
            theta: [V::splat(0.0); 3],
            conditions: Conditions::ideal(k).splat(),
        },
        w: LaneMetrics::new(),
        ctl: StepControl::new(),
        y: [V::splat(0.0); N],
        q: [V::splat(0.0); 3],
        k: [[V::splat(0.0); N]; 7],
        g: [[V::splat(0.0); 3]; 7],
    };
    // A call of `drive` per round, each with its round known: the compiler builds a loop for
    // each, with only that round in it (one loop holding both rounds ran RK4 7-10 % slower on
    // the AVX-512 path). "dopri5" and "auto" share Dormand–Prince's loop.
    match spec.method {
        MethodSpec::Dopri5 {
            rtol,
            atol,
            min_step,
        }
        | MethodSpec::Auto {
            rtol,
            atol,
            min_step,
        } => {
            let a = Auto {
                rtol,
                atol,
                min_step,
                h0: None,
            };
            let d = a.explicit();
            let auto = matches!(spec.method, MethodSpec::Auto { .. }).then_some(&a);
            drive(chunk, regs, outs, results, Method::Dopri5(&d, auto));
        }
        MethodSpec::Rk4 { dt } => {
            let rk = Rk4 { dt };
            drive(chunk, regs, outs, results, Method::Rk4(&rk));
        }
        MethodSpec::Rodas5p { .. } => {
            unreachable!("the batch runner gives Rodas5P's rows to the scalar path")
        }
    }
}

/// The integrator of a chunk. A plain enum, not a closure: a closure would be compiled as a
/// function of its own, outside the AVX2 build of the chunk runner.
#[derive(Clone, Copy)]
pub(super) enum Method<'m> {
    /// Dormand–Prince; with "auto"'s settings, also its stiffness test, and a row whose test
    /// fires goes on in the scalar [`Auto`].
    Dopri5(&'m Dopri5, Option<&'m Auto>),
    Rk4(&'m Rk4),
}

/// Keeps the lanes filled with rows and advances every busy lane by one attempted step until
/// every row is done.
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
pub(super) fn drive<'a, V: LaneVector, const N: usize, C: Controller<N>, const S: bool>(
    chunk: &Chunk<'a, '_, C>,
    mut regs: LaneRegisters<V, C, N, S>,
    outs: &mut [Option<(&'a mut [f64], &'a mut [f64])>],
    results: &mut [Option<RowResult<N>>],
    method: Method<'_>,
) {
    let dopri = match method {
        Method::Dopri5(d, _) => Some(d),
        Method::Rk4(_) => None,
    };
    let n = outs.len();
    let mut next = 0;
    let mut rows: LaneRows<'a, C, N> = LaneRows::new();
    loop {
        for (l, slot) in rows.busy.iter_mut().enumerate().take(V::N) {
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
                        set_conditions_lane(
                            &mut regs.sys.conditions,
                            l,
                            &chunk.systems[r].conditions,
                        );
                        regs.w.load(l, &lane.obs.metrics_state());
                        *slot = Some(lane);
                    }
                }
            }
        }
        if regs.ctl.busy == 0 {
            break;
        }
        let ending = match method {
            Method::Dopri5(d, auto) => dopri5_round(chunk, d, auto.is_some(), &mut regs, &mut rows),
            Method::Rk4(rk) => rk4_round(chunk, rk, &mut regs, &mut rows),
        };
        regs.ctl.busy &= !ending;
        // Only the lanes that ended are visited: moving a (large) empty slot out costs too.
        for l in 0..V::N {
            if has(ending, l) {
                let (mut lane, ending) = rows.ended[l].take().expect("an ended lane has its end");
                lane.obs.set_metrics_state(&regs.w.lane(l));
                let r = lane.row;
                results[r] = match (ending, method) {
                    (Ending::Done(out), _) => Chunk::finish(lane, out),
                    (Ending::Stiff(at), Method::Dopri5(_, Some(a))) => {
                        chunk.resume_stiff(lane, at, a)
                    }
                    (Ending::Stiff(_), _) => unreachable!("only \"auto\" tests stiffness"),
                };
            }
        }
    }
}

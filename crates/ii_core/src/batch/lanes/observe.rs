//! The observer's part of the steps a round took: the row's own observer where a step needs
//! it, the vector observer elsewhere.

use super::metrics::LaneMetrics;
use super::step_control::StepControl;

use super::loop_lanes::LaneVector;
use super::registers::{get3, get_state};
use super::rows::{Chunk, LaneRows};
use crate::controller::Controller;
use crate::integrate::{Dense, Flow, Observer, StepView};
use crate::vector::{has, Mask};

/// The steps a round took, as the registers hold them: start and end times, states, slopes,
/// quadrature derivatives at both ends, quadratures at the end and, for Dormand–Prince, every
/// stage (for its interpolant).
pub(super) struct TakenSteps<'r, V, const N: usize> {
    pub(super) t0: V,
    pub(super) t1: V,
    pub(super) y0: &'r [V; N],
    pub(super) y1: &'r [V; N],
    pub(super) f0: &'r [V; N],
    pub(super) f1: &'r [V; N],
    pub(super) g0: &'r [V; 3],
    pub(super) g1: &'r [V; 3],
    pub(super) q1: &'r [V; 3],
    pub(super) stages: Option<&'r [[V; N]; 7]>,
}

/// The observer's part of the steps taken in the lanes of `taken` (whose ends are not OK
/// states in `not_ok`): the observer's own `Observer::step` where a step ends outside the OK
/// states or has output times inside (the lane's numbers are gathered only then), the vector
/// observer ([`observe_in_registers`]) elsewhere. The lanes whose rows ended, with their outcomes in
/// `rows.ended`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn observe<'a, V: LaneVector, const N: usize, C: Controller<N>>(
    chunk: &Chunk<'a, '_, C>,
    ctl: &mut StepControl<V>,
    w: &mut LaneMetrics<V>,
    rows: &mut LaneRows<'a, C, N>,
    taken: Mask,
    not_ok: Mask,
    step: &TakenSteps<'_, V, N>,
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
                get_state(step.y0, l),
                get_state(step.y1, l),
                get_state(step.f0, l),
                get_state(step.f1, l),
            );
            let (g0, g1, q1) = (get3(step.g0, l), get3(step.g1, l), get3(step.q1, l));
            // Dormand–Prince samples from its interpolant, RK4 (and a step without output
            // times) from the Hermite cubic of the ends.
            let mut stages = [f0; 7];
            let dense = match step.stages {
                Some(k) if has(sampling, l) => {
                    for j in 1..7 {
                        stages[j] = get_state(&k[j], l);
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
            let obs = rows.observer(l);
            let flow = w.with_observer(l, obs, |obs| obs.step(&view));
            ctl.set_next_sample(l, obs.next_sample_time());
            if let Some(out) = ctl.counters(l).flow(flow, t1[l], y1, q1) {
                ending |= rows.end(l, out);
            }
        }
    }
    ending | observe_in_registers(chunk, w, ctl, taken & !observed, rows, step)
}

/// The observer's part of a step for the lanes in `lanes_mask`, whose steps were taken, end
/// in an OK state and have no output time inside: what `Observer::step` of
/// `TrajectoryObserver` does for such steps, for all of them at once. The metrics' quiet test
/// and update run in vector registers ([`LaneMetrics`]); lanes where something might happen
/// inside the step get the observer's full treatment. The lanes whose rows ended
/// (cancelled), with their outcomes in `rows.ended`.
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
pub(super) fn observe_in_registers<'a, V: LaneVector, const N: usize, C: Controller<N>>(
    chunk: &Chunk<'a, '_, C>,
    w: &mut LaneMetrics<V>,
    ctl: &StepControl<V>,
    lanes_mask: Mask,
    rows: &mut LaneRows<'a, C, N>,
    step: &TakenSteps<'_, V, N>,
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
                let obs = rows.observer(l);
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
            if has(lanes_mask, l) && rows.busy[l].as_mut().is_some_and(|s| s.obs.cancelled()) {
                let out = ctl
                    .counters(l)
                    .flow(
                        Flow::Cancel,
                        ctl.time(l),
                        get_state(step.y1, l),
                        get3(step.q1, l),
                    )
                    .expect("a cancel ends the row");
                ending |= rows.end(l, out);
            }
        }
    }
    ending
}

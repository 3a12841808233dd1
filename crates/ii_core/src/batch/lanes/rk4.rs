//! One RK4 step in every busy lane.

use super::step_control::add_where;

use super::loop_lanes::LaneVector;
use super::observe::{observe, TakenSteps};
use super::registers::{checked_lanes, get3, get_state, step_by, LaneRegisters};
use super::rows::{Chunk, LaneRows};
use crate::controller::Controller;
use crate::integrate::Rk4;
use crate::vector::{has, Mask};
use crate::Status;

/// One RK4 step in every busy lane, mirroring `Rk4::integrate`; the lanes whose rows ended,
/// with their outcomes in `rows.ended`.
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
pub(super) fn rk4_round<'a, V: LaneVector, const N: usize, C: Controller<N>, const S: bool>(
    chunk: &Chunk<'a, '_, C>,
    rk: &Rk4,
    regs: &mut LaneRegisters<V, C, N, S>,
    rows: &mut LaneRows<'a, C, N>,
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
                ending |= rows.end_in_place(ctl, &regs.y, &regs.q, l, status);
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
    let (k2, g2, s2) = sys.rhs(t + half, &step_by(y, f, half));
    let (k3, g3, s3) = sys.rhs(t + half, &step_by(y, &k2, half));
    let (k4, g4, s4) = sys.rhs(t1, &step_by(y, &k3, full));
    let mut dy = [V::splat(0.0); N];
    for i in 0..N {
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
    let (f1, g1, s1) = sys.rhs(t1, &y1);
    let (nonfinite, not_ok) = checked_lanes(&regs.sys, &y1, chunk.spec.diverge_above);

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
                    get_state(&y1, l),
                    get3(&q1, l),
                );
                rows.end(l, out)
            } else {
                let status = if has(nonfinite, l) {
                    Status::NonFinite
                } else {
                    Status::SingularInput
                };
                rows.end_in_place(ctl, y, q, l, status)
            };
        }
    }
    let advanced = advanced & !singular_end;
    add_where(&mut ctl.i, advanced, 1);
    ctl.t = ctl.t.blend(advanced, t1);

    let step = TakenSteps {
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
    ending |= observe(chunk, ctl, &mut regs.w, rows, advanced, not_ok, &step);
    regs.advance(advanced, &y1, &f1, &q1, &g1);
    ending
}

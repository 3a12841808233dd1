//! One Dormand–Prince attempt in every busy lane.

use super::step_control::add_where;

use super::loop_lanes::LaneVector;
use super::observe::{observe, TakenSteps};
use super::registers::{
    checked_lanes, get3, get_state, lin, nonfinite_lanes, step_by, LaneRegisters,
};
use super::rows::{Chunk, LaneRows};
use super::step_control::StepControl;
use crate::controller::Controller;
use crate::integrate::auto::Accepted;
use crate::integrate::dopri5::tableau::{A, C, E};
use crate::integrate::dopri5::{
    error_norm, scale_newton, scale_start, step_floor, FAC_MAX, FAC_MIN,
};
use crate::integrate::Dopri5;
use crate::vector::{has, Mask};
use crate::Status;

/// One Dormand–Prince attempt in every busy lane, mirroring `Dopri5::integrate` step by step
/// (its branches as masks, see [`StepControl`]); the lanes whose rows ended, with their outcomes
/// in `rows.ended`. With `stiff` ("auto"), every accepted step also counts in DOPRI5's
/// stiffness test as `Auto::integrate` counts it, and a lane whose test fires hands its row
/// over to the scalar "auto" at the end of the step. (A flag, not a type parameter: one
/// loop serves both methods, and the chunk runners are not built twice for the test.)
#[cfg_attr(not(debug_assertions), inline(always))]
#[cfg_attr(debug_assertions, inline(never))]
pub(super) fn dopri5_round<'a, V: LaneVector, const N: usize, C: Controller<N>, const S: bool>(
    chunk: &Chunk<'a, '_, C>,
    d: &Dopri5,
    stiff: bool,
    regs: &mut LaneRegisters<V, C, N, S>,
    rows: &mut LaneRows<'a, C, N>,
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
    let h_min = step_floor(d.min_step, t, tf);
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
            ending |= rows.end_in_place(ctl, &regs.y, &regs.q, l, status);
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
    let (k1, g1, s) = sys.rhs(
        t + V::splat(C[1]) * h,
        &step_by(y, &lin(&[(&k[0], A[1][0])]), hv),
    );
    (k[1], g[1], sing[1]) = (k1, g1, s);
    let (k2, g2, s) = sys.rhs(
        t + V::splat(C[2]) * h,
        &step_by(y, &lin(&[(&k[0], A[2][0]), (&k[1], A[2][1])]), hv),
    );
    (k[2], g[2], sing[2]) = (k2, g2, s);
    let (k3, g3, s) = sys.rhs(
        t + V::splat(C[3]) * h,
        &step_by(
            y,
            &lin(&[(&k[0], A[3][0]), (&k[1], A[3][1]), (&k[2], A[3][2])]),
            hv,
        ),
    );
    (k[3], g[3], sing[3]) = (k3, g3, s);
    let (k4, g4, s) = sys.rhs(
        t + V::splat(C[4]) * h,
        &step_by(
            y,
            &lin(&[
                (&k[0], A[4][0]),
                (&k[1], A[4][1]),
                (&k[2], A[4][2]),
                (&k[3], A[4][3]),
            ]),
            hv,
        ),
    );
    (k[4], g[4], sing[4]) = (k4, g4, s);
    // The sixth stage's argument, kept for the stiffness test.
    let y5 = step_by(
        y,
        &lin(&[
            (&k[0], A[5][0]),
            (&k[1], A[5][1]),
            (&k[2], A[5][2]),
            (&k[3], A[5][3]),
            (&k[4], A[5][4]),
        ]),
        hv,
    );
    let (k5, g5, s) = sys.rhs(t + V::splat(C[5]) * h, &y5);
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
    let (k6, g6, s) = sys.rhs(t1, &y1);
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

    // The error norm of every lane at once, the scalar integrator's own.
    let err = error_norm(&err_vec, hv, y, &y1, d.atol, d.rtol);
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
    let (nonfinite_y1, not_ok) = checked_lanes(&regs.sys, &y1, chunk.spec.diverge_above);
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
    // The step-size rule of `Dopri5::integrate` as blends, a duplicate kept for speed: the
    // scalar loop branches on the verdict and computes one factor, the lanes need every
    // verdict's factor at once; tests/lanes.rs keeps the two equal bit for bit.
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

    let step = TakenSteps {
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
    ending |= observe(chunk, ctl, w, rows, accepted, not_ok, &step);
    let stiff = if stiff {
        stiff_lanes(ctl, accepted & !ending, k, &y1, &y5, hv)
    } else {
        0
    };
    let (f1, g1) = (k[6], g[6]);
    regs.advance(accepted, &y1, &f1, &q1, &g1);
    if stiff != 0 {
        for l in 0..V::N {
            if has(stiff, l) {
                let ctl = &regs.ctl;
                let at = Accepted {
                    t: ctl.time(l),
                    y: get_state(&regs.y, l),
                    q: get3(&regs.q, l),
                    f: get_state(&regs.k[0], l),
                    g: get3(&regs.g[0], l),
                    h: ctl.h.to_array()[l],
                    c: ctl.counters(l),
                };
                ending |= rows.hand_over(l, at);
            }
        }
    }
    ending
}

/// The lanes of `lanes` (steps accepted, rows going on) whose stiffness test fires with this
/// step: `h·ρ` as [`crate::integrate::auto::h_rho`] forms it (`y5` the sixth stage's argument), counted in each
/// lane's test as `Auto::integrate` counts it.
#[inline(always)]
fn stiff_lanes<V: LaneVector, const N: usize>(
    ctl: &mut StepControl<V>,
    lanes: Mask,
    k: &[[V; N]; 7],
    y1: &[V; N],
    y5: &[V; N],
    hv: V,
) -> Mask {
    if lanes == 0 {
        return 0;
    }
    let (mut num, mut den) = (V::splat(0.0), V::splat(0.0));
    for i in 0..N {
        let dk = k[6][i] - k[5][i];
        let dy = y1[i] - y5[i];
        num = num + dk * dk;
        den = den + dy * dy;
    }
    let (num, den, h) = (num.to_array(), den.to_array(), hv.to_array());
    let mut fired: Mask = 0;
    for l in 0..V::N {
        if has(lanes, l) {
            let h_rho = if den[l] > 0.0 {
                h[l] * (num[l] / den[l]).sqrt()
            } else {
                0.0
            };
            if ctl.stiffness[l].accepted(h_rho) {
                fired |= 1 << l;
            }
        }
    }
    fired
}

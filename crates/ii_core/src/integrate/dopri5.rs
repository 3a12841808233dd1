//! Dormand–Prince 5(4) with embedded error control and the 4th-order continuous extension
//! (Dormand & Prince 1980; Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4–II.6).

use super::guard::{begin, next_attempt, Fault};
use super::{
    all_finite, overflowed, Counters, Dense, Integrator, Observer, OdeSystem, Outcome, Quad,
    StepView,
};
use crate::Status;
use nalgebra::SVector;

mod control;
pub mod tableau;

pub(crate) use control::{
    accepted_factor, error_norm, scale_newton, scale_start, step_floor, step_scale, FAC_MAX,
    FAC_MIN,
};

use tableau::{A, D, E};

/// Dormand–Prince 5(4) with error tolerance `rtol`, `atol` and a floor on the step.
#[derive(Clone, Copy, Debug)]
pub struct Dopri5 {
    pub rtol: f64,
    pub atol: f64,
    /// Steps shorter than `max(min_step, 16·ε·|t|)` end the trajectory (STEP_TOO_SMALL); the
    /// floor is never below the smallest normal double, so even at t = 0 a step that keeps
    /// failing ends the run after a few hundred attempts.
    pub min_step: f64,
    /// Initial step; `None` for the automatic choice.
    pub h0: Option<f64>,
}

impl Dopri5 {
    pub fn new(rtol: f64, atol: f64) -> Self {
        Dopri5 {
            rtol,
            atol,
            min_step: 0.0,
            h0: None,
        }
    }

    /// RMS norm of `v` scaled by `atol + rtol·|w|` over the first `dim` components.
    #[inline(always)]
    fn norm<const N: usize>(&self, v: &SVector<f64, N>, w: &SVector<f64, N>, dim: usize) -> f64 {
        let mut acc = 0.0;
        for i in 0..dim {
            let sc = self.atol + self.rtol * w[i].abs();
            let r = v[i] / sc;
            acc += r * r;
        }
        (acc / dim as f64).sqrt()
    }

    /// One attempted step of length `h` from `(t, y)` with `k[0], g[0] = f, g(t, y)`, landing
    /// at `t1` (which is `t + h` up to rounding). Fills the stages `k[1..7]`, `g[1..7]` (stage 7
    /// is the new point) and returns the new point, its error norm and the evaluations made, or
    /// the evaluations made before the right-hand side failed.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn attempt<const N: usize, S: OdeSystem<N>>(
        &self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        k: &mut [SVector<f64, N>; 7],
        g: &mut [Quad; 7],
        h: f64,
        t1: f64,
    ) -> Result<(SVector<f64, N>, f64, u64), u64> {
        let stage = |i: usize, acc: SVector<f64, N>| {
            sys.rhs_quad(t + tableau::C[i] * h, &(y + acc * h))
                .map_err(|_| i as u64)
        };
        (k[1], g[1]) = stage(1, k[0] * A[1][0])?;
        (k[2], g[2]) = stage(2, k[0] * A[2][0] + k[1] * A[2][1])?;
        (k[3], g[3]) = stage(3, k[0] * A[3][0] + k[1] * A[3][1] + k[2] * A[3][2])?;
        (k[4], g[4]) = stage(
            4,
            k[0] * A[4][0] + k[1] * A[4][1] + k[2] * A[4][2] + k[3] * A[4][3],
        )?;
        (k[5], g[5]) = stage(
            5,
            k[0] * A[5][0] + k[1] * A[5][1] + k[2] * A[5][2] + k[3] * A[5][3] + k[4] * A[5][4],
        )?;
        let y1 = y
            + (k[0] * A[6][0] + k[2] * A[6][2] + k[3] * A[6][3] + k[4] * A[6][4] + k[5] * A[6][5])
                * h;
        (k[6], g[6]) = sys.rhs_quad(t1, &y1).map_err(|_| 6u64)?;
        let e = k[0] * E[0] + k[2] * E[2] + k[3] * E[3] + k[4] * E[4] + k[5] * E[5] + k[6] * E[6];
        let arr = |v: &SVector<f64, N>| -> [f64; N] { std::array::from_fn(|i| v[i]) };
        let err = error_norm(&arr(&e), h, &arr(y), &arr(&y1), self.atol, self.rtol);
        Ok((y1, err, 6))
    }

    /// Hairer's starting step: makes the first explicit-Euler step's error about `tol`.
    pub(crate) fn initial_step<const N: usize, S: OdeSystem<N>>(
        &self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        f0: &SVector<f64, N>,
        span: f64,
        c: &mut Counters,
    ) -> f64 {
        let dim = N;
        let d0 = self.norm(y0, y0, dim);
        let d1 = self.norm(f0, y0, dim);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(span);
        let y1 = y0 + f0 * h0;
        c.n_rhs += 1;
        let d2 = match sys.rhs(t0 + h0, &y1) {
            Ok(f1) => self.norm(&(f1 - f0), y0, dim) / h0,
            Err(_) => f64::INFINITY,
        };
        let dmax = d1.max(d2);
        let h1 = if dmax <= 1e-15 || !dmax.is_finite() {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dmax).powf(1.0 / 5.0)
        };
        // Never below the floor: a guess under min_step would end the run before it starts.
        (100.0 * h0).min(h1).max(self.min_step).min(span)
    }
}

/// The DOPRI5 continuous extension at `s ∈ [0, 1]` of a step of length `h`.
#[inline]
pub(super) fn dense<const N: usize>(
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    k: &[SVector<f64, N>; 7],
    h: f64,
    s: f64,
) -> SVector<f64, N> {
    let r2 = y1 - y0;
    let r3 = k[0] * h - r2;
    let r4 = r2 - k[6] * h - r3;
    let r5 =
        (k[0] * D[0] + k[2] * D[2] + k[3] * D[3] + k[4] * D[4] + k[5] * D[5] + k[6] * D[6]) * h;
    let s1 = 1.0 - s;
    y0 + (r2 + (r3 + (r4 + r5 * s1) * s) * s1) * s
}

impl Dopri5 {
    /// An attempt from `(t, y)` judged: the new point and its error norm, or why it was
    /// rejected and the factor on its step. Counts the evaluations made.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn try_step<const N: usize, S: OdeSystem<N>>(
        &self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        k: &mut [SVector<f64, N>; 7],
        g: &mut [Quad; 7],
        h: f64,
        t1: f64,
        c: &mut Counters,
    ) -> Result<(SVector<f64, N>, f64), (Fault, f64)> {
        let (y1, err) = match self.attempt(sys, t, y, k, g, h, t1) {
            Ok((y1, err, n)) => {
                c.n_rhs += n;
                (y1, err)
            }
            Err(n) => {
                c.n_rhs += n;
                return Err((Fault::Singular, FAC_MIN));
            }
        };
        if !err.is_finite() || !all_finite(&y1) || !all_finite(&k[6]) {
            return Err((Fault::NonFinite, FAC_MIN));
        }
        if err > 1.0 {
            return Err((Fault::Accuracy, step_scale(err).max(FAC_MIN)));
        }
        Ok((y1, err))
    }
}

/// The quadratures at the end of an accepted step of length `h` from `q`, whose stages'
/// integrands are `g`.
#[inline(always)]
pub(crate) fn quad_step(q: &Quad, g: &[Quad; 7], h: f64) -> Quad {
    (q + (g[0] * A[6][0] + g[2] * A[6][2] + g[3] * A[6][3] + g[4] * A[6][4] + g[5] * A[6][5]) * h)
        .map(overflowed)
}

impl Integrator for Dopri5 {
    fn integrate<const N: usize, S: OdeSystem<N>, O: Observer<N>>(
        &self,
        sys: &S,
        t0: f64,
        y0: SVector<f64, N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N> {
        let mut c = Counters::default();
        let mut y = y0;
        let mut q = Quad::zeros();
        let (f0, g0, mut h) = match self.start(sys, t0, &y, t_final, &mut c, obs) {
            Ok(start) => start,
            Err(out) => return out,
        };
        let mut k = [f0; 7];
        let mut g = [g0; 7];
        let mut t = t0;
        let mut last_rejected = false;
        let mut fault = Fault::Accuracy;
        while t < t_final {
            let t1 = match next_attempt(&c, max_steps, self.min_step, fault, t, t_final, &mut h) {
                Ok((t1, _)) => t1,
                Err(status) => return c.outcome(status, t, y, q),
            };
            let (y1, err) = match self.try_step(sys, t, &y, &mut k, &mut g, h, t1, &mut c) {
                Ok(accepted) => accepted,
                Err((cause, fac)) => {
                    c.n_rejected += 1;
                    (fault, last_rejected) = (cause, true);
                    h *= fac;
                    continue;
                }
            };
            c.n_steps += 1;
            let q1 = quad_step(&q, &g, h);
            let view = StepView {
                t0: t,
                t1,
                y0: &y,
                y1: &y1,
                f0: &k[0],
                f1: &k[6],
                g0: &g[0],
                g1: &g[6],
                q1: &q1,
                dense: Dense::Dopri5(&k),
            };
            let flow = obs.step(&view);
            (t, y, q) = (t1, y1, q1);
            k[0] = k[6];
            g[0] = g[6];
            if let Some(out) = c.flow(flow, t, y, q) {
                return out;
            }
            h *= accepted_factor(err, last_rejected);
            last_rejected = false;
            fault = Fault::Accuracy;
        }
        c.outcome(Status::Ok, t, y, q)
    }
}

impl Dopri5 {
    /// The start of a trajectory: the observer's word on the initial point, the slope and
    /// quadrature integrands there and the first step; or the outcome that ends it there.
    #[allow(clippy::type_complexity)]
    pub(crate) fn start<const N: usize, S: OdeSystem<N>, O: Observer<N>>(
        &self,
        sys: &S,
        t0: f64,
        y: &SVector<f64, N>,
        t_final: f64,
        c: &mut Counters,
        obs: &mut O,
    ) -> Result<(SVector<f64, N>, Quad, f64), Outcome<N>> {
        let (f0, g0) = begin(c, obs, t0, y, |c| {
            c.n_rhs += 1;
            sys.rhs_quad(t0, y)
        })?;
        if !all_finite(&f0) {
            // Every stage of every attempt would start from this slope: no step can succeed.
            return Err(c.outcome(Status::NonFinite, t0, *y, Quad::zeros()));
        }
        let span = t_final - t0;
        let h = match self.h0 {
            Some(h) => h.min(span),
            None => self.initial_step(sys, t0, y, &f0, span, c),
        };
        Ok((f0, g0, h))
    }
}

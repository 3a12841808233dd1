//! Rodas5P: a stiffly accurate Rosenbrock method of order 5 with an embedded 4th-order
//! solution (Steinebach 2023), on the exact Jacobian ([`linearize`]).
//!
//! A step solves eight linear systems with one matrix `W = I/(hγ) − J` (one LU factorisation
//! per attempt, [`Lu`]) and evaluates the right-hand side seven times; the Jacobian and the
//! right-hand side at the step's start come from one evaluation in dual numbers, made once
//! per accepted point and reused by the attempts from it. There is no Newton iteration, so
//! every step performs the same operations whatever the state.
//!
//! The step control is Dormand–Prince's ([`super::dopri5`]): the same error norm on the
//! embedded estimate, safety factor, clamps, floor and step budget. The quadratures are
//! integrated as further components of the system (they do not feed back into `f`, so their
//! rows of `W` are solved in closed form) and stay out of the error norm. Between accepted
//! points the output is the method's own continuous extension ([`Dense::Rodas5p`], [`dense`]),
//! a polynomial in the stages: a cubic Hermite on the end slopes carries a slope error `λ`
//! times a rounding-sized departure from the slow solution along a direction damped at rate
//! `λ` (on the stiff "ii_ext" rows its samples were a median 854 times the tolerance off in
//! the transient, the extension's are 227; the steps themselves are within 1 to 5).

// Matrices are indexed by row and column.
#![allow(clippy::needless_range_loop)]

pub mod tableau;

use super::dopri5::{accepted_factor, error_norm, step_scale, FAC_MIN};
use super::guard::{begin, next_attempt, Fault};
use super::linearize::{linearize, Field, Linearization};
use super::lu::Lu;
use super::{
    all_finite, overflowed, Counters, Dense, Dopri5, Observer, OdeSystem, Outcome, Quad, StepView,
};
use crate::Status;
use nalgebra::SVector;
use tableau::{A, C, D, GAMMA, H, M, NODES, S};

/// Rodas5P with error tolerance `rtol`, `atol` and a floor on the step, as [`Dopri5`].
#[derive(Clone, Copy, Debug)]
pub struct Rodas5p {
    pub rtol: f64,
    pub atol: f64,
    /// The floor on the step, as [`Dopri5::min_step`].
    pub min_step: f64,
    /// Initial step; `None` for the automatic choice (Dormand–Prince's).
    pub h0: Option<f64>,
}

/// One attempted step: the new point, the quadratures' increment, the error norm, the right-
/// hand side evaluations made and the continuous extension's vectors (`K_j = Σ H_ji·u_i`).
#[derive(Clone, Copy, Debug)]
pub struct Attempt<const N: usize> {
    pub y1: SVector<f64, N>,
    pub dq: Quad,
    pub err: f64,
    pub n_rhs: u64,
    pub k: [SVector<f64, N>; 3],
}

/// Rodas5P's continuous extension at `s = (t − t0)/h` of a step from `y0` to `y1` with the
/// vectors `k` ([`Attempt::k`]), written on the increment: `y0 + s·((y1 − y0) + (1 − s)·(k0 +
/// s·(k1 + s·k2)))`, which equals the published `(1 − s)·y0 + s·(y1 + (1 − s)·(…))` and, where
/// a step moves nothing, interpolates to its start exactly.
#[inline]
pub fn dense<const N: usize>(
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    k: &[SVector<f64, N>; 3],
    s: f64,
) -> SVector<f64, N> {
    let p = k[0] + (k[1] + k[2] * s) * s;
    y0 + ((y1 - y0) + p * (1.0 - s)) * s
}

impl Rodas5p {
    pub fn new(rtol: f64, atol: f64) -> Self {
        Rodas5p {
            rtol,
            atol,
            min_step: 0.0,
            h0: None,
        }
    }

    /// One attempted step of length `h` from `(t, y)`, whose linearization is `lin`; or the
    /// evaluations made before the right-hand side failed.
    #[inline(always)]
    pub fn attempt<const N: usize, Sys: OdeSystem<N>>(
        &self,
        sys: &Sys,
        t: f64,
        y: &SVector<f64, N>,
        lin: &Linearization<N>,
        h: f64,
    ) -> Result<Attempt<N>, u64> {
        // The stage equations `(I/(hγ) − J)·uᵢ = f(Yᵢ) + Σ (cᵢⱼ/h)·uⱼ + h·dᵢ·f_t`, multiplied
        // by `hγ`: no division by the step, so that a step too short for `1/(hγ)` to be
        // finite (a subnormal span) moves the state by nothing instead of overflowing.
        let hg = h * GAMMA;
        let mut w = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                w[i][j] = -(hg * lin.fy[i][j]);
            }
            w[i][i] = 1.0 - hg * lin.fy[i][i];
        }
        let lu = Lu::new(w);
        let mut u = [SVector::<f64, N>::zeros(); S];
        let mut uq = [Quad::zeros(); S];
        let mut n = 0;
        for i in 0..S {
            let (f, g) = if i == 0 {
                (lin.f, lin.g)
            } else {
                let mut yi = *y;
                for j in 0..i {
                    yi += u[j] * A[i][j];
                }
                n += 1;
                sys.rhs_quad(t + NODES[i] * h, &yi).map_err(|_| n)?
            };
            let mut r = f * hg;
            let mut rq = g * hg;
            for j in 0..i {
                let cg = C[i][j] * GAMMA;
                r += u[j] * cg;
                rq += uq[j] * cg;
            }
            if D[i] != 0.0 {
                let hd = hg * (h * D[i]);
                r += SVector::from(lin.ft) * hd;
                rq += Quad::from(lin.gt) * hd;
            }
            u[i] = SVector::from(lu.solve(&r.into()));
            // The quadratures' rows of the same system (their columns of J are zero).
            for k in 0..3 {
                let mut acc = 0.0;
                for m in 0..N {
                    acc += lin.gy[k][m] * u[i][m];
                }
                uq[i][k] = rq[k] + hg * acc;
            }
        }
        let (mut y1, mut dq) = (*y, Quad::zeros());
        for i in 0..S {
            y1 += u[i] * M[i];
            dq += uq[i] * M[i];
        }
        let arr = |v: &SVector<f64, N>| -> [f64; N] { std::array::from_fn(|i| v[i]) };
        let err = error_norm(
            &arr(&u[S - 1]),
            1.0,
            &arr(y),
            &arr(&y1),
            self.atol,
            self.rtol,
        );
        let k = H.map(|h| {
            let mut kj = SVector::<f64, N>::zeros();
            for i in 0..S {
                kj += u[i] * h[i];
            }
            kj
        });
        Ok(Attempt {
            y1,
            dq,
            err,
            n_rhs: n,
            k,
        })
    }

    /// An attempt from `(t, y)`, whose linearization is `lin`, judged: the attempt and the
    /// new point's linearization (the next step's Jacobian and the slope at the end of this
    /// one), or why it was rejected and the factor on its step. Counts the evaluations,
    /// Jacobians and factorisations made.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn try_step<const N: usize, Sys: OdeSystem<N> + Field<N>>(
        &self,
        sys: &Sys,
        t: f64,
        y: &SVector<f64, N>,
        lin: &Linearization<N>,
        h: f64,
        t1: f64,
        c: &mut Counters,
    ) -> Result<(Attempt<N>, Linearization<N>), (Fault, f64)> {
        c.n_lu += 1;
        let a = match self.attempt(sys, t, y, lin, h) {
            Ok(a) => a,
            Err(n) => {
                c.n_rhs += n;
                return Err((Fault::Singular, FAC_MIN));
            }
        };
        c.n_rhs += a.n_rhs;
        if !a.err.is_finite() || !all_finite(&a.y1) {
            return Err((Fault::NonFinite, FAC_MIN));
        }
        if a.err > 1.0 {
            return Err((Fault::Accuracy, step_scale(a.err).max(FAC_MIN)));
        }
        // Where the new point's linearization fails the step is rejected, as Dormand–Prince
        // rejects a step whose last stage fails.
        c.n_jac += 1;
        match linearize(sys, t1, &a.y1) {
            Ok(l) if all_finite(&l.f) => Ok((a, l)),
            Ok(_) => Err((Fault::NonFinite, FAC_MIN)),
            Err(_) => Err((Fault::Singular, FAC_MIN)),
        }
    }

    /// The step view of an accepted step from `(t, y)` with linearization `lin` to `t1`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn view<'a, const N: usize>(
        t: f64,
        t1: f64,
        y: &'a SVector<f64, N>,
        step: &'a Attempt<N>,
        lin: &'a Linearization<N>,
        lin1: &'a Linearization<N>,
        q1: &'a Quad,
    ) -> StepView<'a, N> {
        StepView {
            t0: t,
            t1,
            y0: y,
            y1: &step.y1,
            f0: &lin.f,
            f1: &lin1.f,
            g0: &lin.g,
            g1: &lin1.g,
            q1,
            dense: Dense::Rodas5p(&step.k),
        }
    }

    /// Integrates `sys` from `(t0, y0)` to `t_final`, as [`super::Integrator::integrate`]:
    /// the same statuses, step budget (attempts) and counters, plus the Jacobians (`n_jac`)
    /// and LU factorisations (`n_lu`) made.
    pub fn integrate<const N: usize, Sys: OdeSystem<N> + Field<N>, O: Observer<N>>(
        &self,
        sys: &Sys,
        t0: f64,
        y0: SVector<f64, N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N> {
        let mut c = Counters::default();
        let mut y = y0;
        let mut q = Quad::zeros();
        let start = begin(&mut c, obs, t0, &y, |c| {
            c.n_jac += 1;
            linearize(sys, t0, &y)
        });
        let mut lin = match start {
            Ok(lin) => lin,
            Err(out) => return out,
        };
        if !all_finite(&lin.f) {
            return c.outcome(Status::NonFinite, t0, y, q);
        }
        let span = t_final - t0;
        let mut h = match self.h0 {
            Some(h) => h.min(span),
            None => self
                .explicit()
                .initial_step(sys, t0, &y, &lin.f, span, &mut c),
        };
        let mut t = t0;
        let mut last_rejected = false;
        let mut fault = Fault::Accuracy;
        while t < t_final {
            let t1 = match next_attempt(&c, max_steps, self.min_step, fault, t, t_final, &mut h) {
                Ok((t1, _)) => t1,
                Err(status) => return c.outcome(status, t, y, q),
            };
            let (step, lin1) = match self.try_step(sys, t, &y, &lin, h, t1, &mut c) {
                Ok(accepted) => accepted,
                Err((cause, fac)) => {
                    c.n_rejected += 1;
                    (fault, last_rejected) = (cause, true);
                    h *= fac;
                    continue;
                }
            };
            c.n_steps += 1;
            let q1 = (q + step.dq).map(overflowed);
            let flow = obs.step(&Self::view(t, t1, &y, &step, &lin, &lin1, &q1));
            (t, y, q, lin) = (t1, step.y1, q1, lin1);
            if let Some(out) = c.flow(flow, t, y, q) {
                return out;
            }
            h *= accepted_factor(step.err, last_rejected);
            last_rejected = false;
            fault = Fault::Accuracy;
        }
        c.outcome(Status::Ok, t, y, q)
    }

    /// Dormand–Prince with the same settings, whose starting step Rodas5P takes.
    pub(crate) fn explicit(&self) -> Dopri5 {
        Dopri5 {
            rtol: self.rtol,
            atol: self.atol,
            min_step: self.min_step,
            h0: None,
        }
    }
}

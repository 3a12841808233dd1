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
//! points the output is the cubic Hermite interpolant on the end values and slopes, written
//! on the step's increment ([`Dense::HermiteIncrement`], so that an equilibrium's samples are
//! exact), accurate to O(h⁴) within a step.

// Matrices are indexed by row and column.
#![allow(clippy::needless_range_loop)]

pub mod tableau;

use super::dopri5::{error_norm, step_floor, step_scale, FAC_MAX, FAC_MIN};
use super::linearize::{linearize, Field, Linearization};
use super::lu::Lu;
use super::StepView;
use super::{all_finite, overflowed, Counters, Dense, Dopri5, Observer, OdeSystem, Outcome, Quad};
use crate::Status;
use nalgebra::SVector;
use tableau::{A, C, D, GAMMA, M, NODES, S};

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

/// One attempted step: the new point, the quadratures' increment, the error norm and the
/// right-hand side evaluations made.
#[derive(Clone, Copy, Debug)]
pub struct Attempt<const N: usize> {
    pub y1: SVector<f64, N>,
    pub dq: Quad,
    pub err: f64,
    pub n_rhs: u64,
}

/// Why the last attempt was rejected, to name the status if the step then collapses.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Fault {
    Accuracy,
    Singular,
    NonFinite,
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
        let hg = h * GAMMA;
        let inv = 1.0 / hg;
        let mut w = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                w[i][j] = -lin.fy[i][j];
            }
            w[i][i] = inv - lin.fy[i][i];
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
            let mut r = f;
            let mut rq = g;
            for j in 0..i {
                let ch = C[i][j] / h;
                r += u[j] * ch;
                rq += uq[j] * ch;
            }
            if D[i] != 0.0 {
                let hd = h * D[i];
                r += SVector::from(lin.ft) * hd;
                rq += Quad::from(lin.gt) * hd;
            }
            u[i] = SVector::from(lu.solve(&r.into()));
            for k in 0..3 {
                let mut acc = rq[k];
                for m in 0..N {
                    acc += lin.gy[k][m] * u[i][m];
                }
                uq[i][k] = hg * acc;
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
        Ok(Attempt {
            y1,
            dq,
            err,
            n_rhs: n,
        })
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
        if let Some(out) = c.flow(obs.start(t0, &y), t0, y, q) {
            return out;
        }
        c.n_jac += 1;
        let Ok(mut lin) = linearize(sys, t0, &y) else {
            return c.outcome(Status::SingularInput, t0, y, q);
        };
        if !all_finite(&lin.f) {
            return c.outcome(Status::NonFinite, t0, y, q);
        }
        let span = t_final - t0;
        let mut h = match self.h0 {
            Some(h) => h.min(span),
            None => Dopri5 {
                rtol: self.rtol,
                atol: self.atol,
                min_step: self.min_step,
                h0: None,
            }
            .initial_step(sys, t0, &y, &lin.f, span, &mut c),
        };
        let mut t = t0;
        let mut last_rejected = false;
        let mut fault = Fault::Accuracy;
        while t < t_final {
            if c.n_steps + c.n_rejected >= max_steps {
                return c.outcome(Status::MaxSteps, t, y, q);
            }
            let h_min = step_floor(self.min_step, t, t_final);
            if h < h_min || !h.is_finite() {
                let status = match fault {
                    Fault::Singular => Status::SingularInput,
                    Fault::NonFinite => Status::NonFinite,
                    Fault::Accuracy => Status::StepTooSmall,
                };
                return c.outcome(status, t, y, q);
            }
            let last = t + 1.01 * h >= t_final;
            if last {
                h = t_final - t;
            }
            let t1 = if last { t_final } else { t + h };

            c.n_lu += 1;
            let rejected = match self.attempt(sys, t, &y, &lin, h) {
                Err(n) => {
                    c.n_rhs += n;
                    Err((Fault::Singular, FAC_MIN))
                }
                Ok(a) => {
                    c.n_rhs += a.n_rhs;
                    if !a.err.is_finite() || !all_finite(&a.y1) {
                        Err((Fault::NonFinite, FAC_MIN))
                    } else if a.err > 1.0 {
                        Err((Fault::Accuracy, step_scale(a.err).max(FAC_MIN)))
                    } else {
                        // The new point's linearization: the next step's Jacobian and the
                        // slope at the end of this one. Where it fails the step is rejected,
                        // as Dormand–Prince rejects a step whose last stage fails.
                        c.n_jac += 1;
                        match linearize(sys, t1, &a.y1) {
                            Ok(l) if all_finite(&l.f) => Ok((a, l)),
                            Ok(_) => Err((Fault::NonFinite, FAC_MIN)),
                            Err(_) => Err((Fault::Singular, FAC_MIN)),
                        }
                    }
                }
            };
            let (step, lin1) = match rejected {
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
            let view = StepView {
                t0: t,
                t1,
                y0: &y,
                y1: &step.y1,
                f0: &lin.f,
                f1: &lin1.f,
                g0: &lin.g,
                g1: &lin1.g,
                q1: &q1,
                dense: Dense::HermiteIncrement,
            };
            let flow = obs.step(&view);
            (t, y, q, lin) = (t1, step.y1, q1, lin1);
            if let Some(out) = c.flow(flow, t, y, q) {
                return out;
            }
            let fac_max = if last_rejected { 1.0 } else { FAC_MAX };
            let fac = if step.err == 0.0 {
                fac_max
            } else {
                step_scale(step.err).clamp(FAC_MIN, fac_max)
            };
            h *= fac;
            last_rejected = false;
            fault = Fault::Accuracy;
        }
        c.outcome(Status::Ok, t, y, q)
    }
}

//! Classic fourth-order Runge–Kutta with a fixed step.

use super::guard::begin;
use super::{
    all_finite, overflowed, Counters, Dense, Integrator, Observer, OdeSystem, Outcome, Quad,
    StepView,
};
use crate::controller::Singular;
use crate::Status;
use nalgebra::SVector;

/// Classic RK4 with step `dt`; the last step is shortened to land on `t_final`.
#[derive(Clone, Copy, Debug)]
pub struct Rk4 {
    pub dt: f64,
}

impl Rk4 {
    /// Number of steps to cover `span`: `span/dt` rounded up, where a ratio within rounding of
    /// an integer counts as that integer (so `t_final = 20, dt = 1e-3` is 20 000 steps, not 20 001).
    pub fn n_steps(&self, span: f64) -> u64 {
        let r = span / self.dt;
        let n = r.round();
        let n = if (r - n).abs() <= 1e-9 * n.max(1.0) {
            n
        } else {
            r.ceil()
        };
        (n as u64).max(1)
    }
}

impl Integrator for Rk4 {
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
        let (mut f, mut g) = match begin(&mut c, obs, t0, &y, |c| {
            c.n_rhs += 1;
            sys.rhs_quad(t0, &y)
        }) {
            Ok(start) => start,
            Err(out) => return out,
        };
        let n = self.n_steps(t_final - t0);
        let mut t = t0;
        for i in 1..=n {
            if c.n_steps >= max_steps {
                return c.outcome(Status::MaxSteps, t, y, q);
            }
            // Times from the step index, not by accumulation, so the grid does not drift.
            let t1 = if i == n {
                t_final
            } else {
                t0 + i as f64 * self.dt
            };
            let h = t1 - t;
            c.n_rhs += 4;
            let stages: Result<_, Singular> = (|| {
                let (k2, g2) = sys.rhs_quad(t + 0.5 * h, &(y + f * (0.5 * h)))?;
                let (k3, g3) = sys.rhs_quad(t + 0.5 * h, &(y + k2 * (0.5 * h)))?;
                let (k4, g4) = sys.rhs_quad(t1, &(y + k3 * h))?;
                let y1 = y + (f + (k2 + k3) * 2.0 + k4) * (h / 6.0);
                let q1 = (q + (g + (g2 + g3) * 2.0 + g4) * (h / 6.0)).map(overflowed);
                Ok((y1, q1, sys.rhs_quad(t1, &y1)))
            })();
            let Ok((y1, q1, end)) = stages else {
                return c.outcome(Status::SingularInput, t, y, q);
            };
            if !all_finite(&y1) {
                return c.outcome(Status::NonFinite, t, y, q);
            }
            let Ok((f1, g1)) = end else {
                c.n_steps += 1;
                return c.outcome(Status::SingularInput, t1, y1, q1);
            };
            c.n_steps += 1;
            let view = StepView {
                t0: t,
                t1,
                y0: &y,
                y1: &y1,
                f0: &f,
                f1: &f1,
                g0: &g,
                g1: &g1,
                q1: &q1,
                dense: Dense::Hermite,
            };
            let flow = obs.step(&view);
            (t, y, q, f, g) = (t1, y1, q1, f1, g1);
            if let Some(out) = c.flow(flow, t, y, q) {
                return out;
            }
        }
        c.outcome(Status::Ok, t, y, q)
    }
}

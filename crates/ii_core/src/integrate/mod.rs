//! Integrators and their contract with the observer.
//!
//! An integrator advances an [`OdeSystem`] from `t0` to `t_final` and hands every accepted
//! step to an [`Observer`] as a [`StepView`] (both ends, both slopes and a dense interpolant).
//! The observer decides whether the trajectory goes on; the integrator decides only on its
//! own failures (step budget, minimum step, a right-hand side it cannot evaluate).

pub mod auto;
pub mod dopri5;
mod guard;
pub mod linearize;
pub mod lu;
mod rk4;
pub mod rodas5p;

pub use auto::Auto;
pub use dopri5::Dopri5;
pub use linearize::{linearize, Field, Linearization};
pub use rk4::Rk4;
pub use rodas5p::Rodas5p;

use crate::controller::Singular;
use crate::Status;
use nalgebra::SVector;

/// Integrands of quadratures carried along with the state: `Q' = g(t, y)`.
pub type Quad = SVector<f64, 3>;

/// An ODE system `y' = f(t, y)` of dimension `N`, with up to three quadratures `Q' = g(t, y)`.
///
/// Quadratures are integrated with the same weights as the state but do not enter the stages
/// or the error norm: they follow the steps the dynamics choose.
pub trait OdeSystem<const N: usize>: Sync {
    /// `f(t, y)`, or [`Singular`] where it is undefined.
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> Result<SVector<f64, N>, Singular>;

    /// `f(t, y)` and the quadrature integrands `g(t, y)`; no quadratures by default.
    #[inline(always)]
    fn rhs_quad(&self, t: f64, y: &SVector<f64, N>) -> Result<(SVector<f64, N>, Quad), Singular> {
        Ok((self.rhs(t, y)?, Quad::zeros()))
    }
}

/// What the observer tells the integrator after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// End the trajectory at the end of this step with this status.
    Stop(Status),
    /// The caller asked everything to stop.
    Cancel,
}

/// The interpolant of one step.
#[derive(Clone, Copy, Debug)]
pub enum Dense<'a, const N: usize> {
    /// Cubic Hermite on the end values and slopes (4th-order accurate locally).
    Hermite,
    /// The continuous extension of Dormand–Prince 5(4); holds the seven stage slopes.
    Dopri5(&'a [SVector<f64, N>; 7]),
    /// The continuous extension of Rodas5P; holds its three vectors ([`rodas5p::dense`]).
    Rodas5p(&'a [SVector<f64, N>; 3]),
}

/// One accepted step, from `(t0, y0)` to `(t1, y1)` with slopes `f0`, `f1`, quadrature
/// integrands `g0`, `g1` at its ends and quadratures `q1` at its end.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a, const N: usize> {
    pub t0: f64,
    pub t1: f64,
    pub y0: &'a SVector<f64, N>,
    pub y1: &'a SVector<f64, N>,
    pub f0: &'a SVector<f64, N>,
    pub f1: &'a SVector<f64, N>,
    pub g0: &'a Quad,
    pub g1: &'a Quad,
    pub q1: &'a Quad,
    pub dense: Dense<'a, N>,
}

impl<const N: usize> StepView<'_, N> {
    /// The interpolated state at `t` in `[t0, t1]`; exactly `y1` at `t1`.
    pub fn eval(&self, t: f64) -> SVector<f64, N> {
        if t == self.t1 {
            return *self.y1;
        }
        let h = self.t1 - self.t0;
        let s = (t - self.t0) / h;
        match self.dense {
            Dense::Hermite => hermite(self.y0, self.y1, &(self.f0 * h), &(self.f1 * h), s),
            Dense::Dopri5(k) => dopri5::dense(self.y0, self.y1, k, h, s),
            Dense::Rodas5p(k) => rodas5p::dense(self.y0, self.y1, k, s),
        }
    }
}

/// Cubic Hermite interpolation on `[0, 1]` with end values `y0`, `y1` and scaled slopes
/// `m0 = h·f0`, `m1 = h·f1`.
#[inline]
pub fn hermite<const N: usize>(
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    m0: &SVector<f64, N>,
    m1: &SVector<f64, N>,
    s: f64,
) -> SVector<f64, N> {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    y0 * h00 + m0 * h10 + y1 * h01 + m1 * h11
}

/// Receives the trajectory as it is computed.
pub trait Observer<const N: usize> {
    /// The initial point, before any evaluation; may stop the trajectory there.
    fn start(&mut self, t0: f64, y0: &SVector<f64, N>) -> Flow;
    /// An accepted step.
    fn step(&mut self, step: &StepView<'_, N>) -> Flow;
}

/// An observer that only lets the trajectory run (for tests of the integrators).
pub struct NoObserver;

impl<const N: usize> Observer<N> for NoObserver {
    fn start(&mut self, _: f64, _: &SVector<f64, N>) -> Flow {
        Flow::Continue
    }
    fn step(&mut self, _: &StepView<'_, N>) -> Flow {
        Flow::Continue
    }
}

/// How one integration ended.
#[derive(Clone, Copy, Debug)]
pub struct Outcome<const N: usize> {
    pub status: Status,
    /// True when the observer asked to cancel; `status` is then meaningless.
    pub cancelled: bool,
    /// Time, state and quadratures of the last accepted point.
    pub t: f64,
    pub y: SVector<f64, N>,
    pub q: Quad,
    pub n_steps: u64,
    pub n_rejected: u64,
    pub n_rhs: u64,
    /// Jacobians evaluated (implicit methods; zero for the explicit ones).
    pub n_jac: u64,
    /// LU factorisations made (implicit methods; zero for the explicit ones).
    pub n_lu: u64,
    /// Switches between an explicit and an implicit method ("auto"; zero for the others).
    pub n_switch: u64,
}

/// A one-step method with its settings.
pub trait Integrator: Sync {
    fn integrate<const N: usize, S: OdeSystem<N>, O: Observer<N>>(
        &self,
        sys: &S,
        t0: f64,
        y0: SVector<f64, N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N>;
}

/// Counters shared by the integrators' loops.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Counters {
    pub n_steps: u64,
    pub n_rejected: u64,
    pub n_rhs: u64,
    pub n_jac: u64,
    pub n_lu: u64,
    pub n_switch: u64,
}

impl Counters {
    pub fn outcome<const N: usize>(
        &self,
        status: Status,
        t: f64,
        y: SVector<f64, N>,
        q: Quad,
    ) -> Outcome<N> {
        Outcome {
            status,
            cancelled: false,
            t,
            y,
            q,
            n_steps: self.n_steps,
            n_rejected: self.n_rejected,
            n_rhs: self.n_rhs,
            n_jac: self.n_jac,
            n_lu: self.n_lu,
            n_switch: self.n_switch,
        }
    }

    pub fn flow<const N: usize>(
        &self,
        flow: Flow,
        t: f64,
        y: SVector<f64, N>,
        q: Quad,
    ) -> Option<Outcome<N>> {
        match flow {
            Flow::Continue => None,
            Flow::Stop(status) => Some(self.outcome(status, t, y, q)),
            Flow::Cancel => Some(Outcome {
                cancelled: true,
                ..self.outcome(Status::Ok, t, y, q)
            }),
        }
    }
}

pub(crate) fn all_finite<const N: usize>(y: &SVector<f64, N>) -> bool {
    y.iter().all(|v| v.is_finite())
}

/// A quadrature whose integrand overflowed: the weights of opposite signs turn ∞ − ∞ into NaN,
/// but the integral of an overflowing integrand is +∞ (the integrands of quadratures that can
/// overflow, x1² and u², are nonnegative; x1 itself is finite on every accepted step). RK4
/// meets it as ∞ · 0 when a subnormal step's weight h/6 underflows.
#[inline(always)]
pub(crate) fn overflowed(q: f64) -> f64 {
    if q.is_nan() {
        f64::INFINITY
    } else {
        q
    }
}

//! The closed loop: plant + controller + true parameters θ, as one ODE system.

use crate::controller::{Controller, Singular};
use crate::integrate::{OdeSystem, Quad};
use crate::plant::{Constants, Trig};
use crate::{State, Vec3};

/// Plant and controller with the true parameters `theta`; immutable, shared by all threads.
pub struct ClosedLoop<C> {
    pub k: Constants,
    pub theta: Vec3,
    pub ctrl: C,
}

/// Derivative of the closed-loop state and the input applied there.
#[derive(Clone, Copy, Debug)]
pub struct Evaluation {
    pub ds: State,
    pub u: f64,
}

impl<C: Controller> ClosedLoop<C> {
    pub fn new(k: Constants, theta: Vec3, ctrl: C) -> Self {
        ClosedLoop { k, theta, ctrl }
    }

    /// The 6-state right-hand side and the control at `s`.
    #[inline(always)]
    pub fn eval(&self, s: &State) -> Result<Evaluation, Singular> {
        let trig = Trig::new(s[0], C::COSINES);
        let a = self.ctrl.act(&self.k, s, &trig)?;
        let th = &self.theta;
        let dx = self.k.plant_of(
            [s[0], s[1], s[2]],
            [th[0], th[1], th[2]],
            a.u,
            trig.s01,
            trig.s1,
        );
        let th = a.theta_hat_dot;
        Ok(Evaluation {
            ds: State::new(dx[0], dx[1], dx[2], th[0], th[1], th[2]),
            u: a.u,
        })
    }

    /// The control at `s`.
    pub fn control(&self, s: &State) -> Result<f64, Singular> {
        let trig = Trig::new(s[0], C::COSINES);
        Ok(self.ctrl.act(&self.k, s, &trig)?.u)
    }
}

impl<C: Controller> OdeSystem<6> for ClosedLoop<C> {
    #[inline(always)]
    fn rhs(&self, _t: f64, s: &State) -> Result<State, Singular> {
        Ok(self.eval(s)?.ds)
    }

    /// The metrics' integrands: `x1` (its magnitude per step gives the IAE, see the observer),
    /// `x1²` and `u²`.
    #[inline(always)]
    fn rhs_quad(&self, _t: f64, s: &State) -> Result<(State, Quad), Singular> {
        let e = self.eval(s)?;
        let x1 = s[0];
        Ok((e.ds, Quad::new(x1, x1 * x1, e.u * e.u)))
    }
}

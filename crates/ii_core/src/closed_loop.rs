//! The closed loop: plant + controller + true parameters θ, as one ODE system.

use crate::controller::{Controller, Singular};
use crate::integrate::OdeSystem;
use crate::plant::{Constants, Trig};
use crate::{Augmented, State, Vec3};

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
        let trig = Trig::new(s[0]);
        let a = self.ctrl.act(&self.k, s, &trig)?;
        let dx = self.k.plant([s[0], s[1], s[2]], &self.theta, a.u, &trig);
        let th = a.theta_hat_dot;
        Ok(Evaluation {
            ds: State::new(dx[0], dx[1], dx[2], th[0], th[1], th[2]),
            u: a.u,
        })
    }

    /// The control at `s`.
    pub fn control(&self, s: &State) -> Result<f64, Singular> {
        let trig = Trig::new(s[0]);
        Ok(self.ctrl.act(&self.k, s, &trig)?.u)
    }
}

#[inline(always)]
pub(crate) fn head(y: &Augmented) -> State {
    y.fixed_rows::<6>(0).into_owned()
}

impl<C: Controller> OdeSystem<9> for ClosedLoop<C> {
    /// Only the closed-loop state enters the error norm: the quadratures follow the step the
    /// dynamics choose (|x1| has kinks that would otherwise force rejections at no gain).
    const ERR_DIM: usize = 6;

    #[inline(always)]
    fn rhs(&self, _t: f64, y: &Augmented) -> Result<Augmented, Singular> {
        let s = head(y);
        let e = self.eval(&s)?;
        let x1 = s[0];
        let d = e.ds;
        Ok(Augmented::from([
            d[0],
            d[1],
            d[2],
            d[3],
            d[4],
            d[5],
            x1.abs(),
            x1 * x1,
            e.u * e.u,
        ]))
    }
}

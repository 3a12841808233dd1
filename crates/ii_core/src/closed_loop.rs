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
pub struct Evaluation<const N: usize> {
    pub ds: State<N>,
    pub u: f64,
}

impl<C> ClosedLoop<C> {
    pub fn new(k: Constants, theta: Vec3, ctrl: C) -> Self {
        ClosedLoop { k, theta, ctrl }
    }

    /// The right-hand side and the control at `s`.
    #[inline(always)]
    pub fn eval<const N: usize>(&self, s: &State<N>) -> Result<Evaluation<N>, Singular>
    where
        C: Controller<N>,
    {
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
        let mut ds = a.ds;
        ds[0] = dx[0];
        ds[1] = dx[1];
        ds[2] = dx[2];
        Ok(Evaluation { ds, u: a.u })
    }

    /// The control at `s`.
    pub fn control<const N: usize>(&self, s: &State<N>) -> Result<f64, Singular>
    where
        C: Controller<N>,
    {
        let trig = Trig::new(s[0], C::COSINES);
        Ok(self.ctrl.act(&self.k, s, &trig)?.u)
    }
}

impl<const N: usize, C: Controller<N>> OdeSystem<N> for ClosedLoop<C> {
    #[inline(always)]
    fn rhs(&self, _t: f64, s: &State<N>) -> Result<State<N>, Singular> {
        Ok(self.eval(s)?.ds)
    }

    /// The metrics' integrands: `x1` (its magnitude per step gives the IAE, see the observer),
    /// `x1²` and `u²`.
    #[inline(always)]
    fn rhs_quad(&self, _t: f64, s: &State<N>) -> Result<(State<N>, Quad), Singular> {
        let e = self.eval(s)?;
        let x1 = s[0];
        Ok((e.ds, Quad::new(x1, x1 * x1, e.u * e.u)))
    }
}

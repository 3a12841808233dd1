//! The closed loop: plant + controller + true parameters θ + the plant's conditions (true
//! constants, voltage limit, load torque), as one ODE system.

use crate::conditions::Conditions;
use crate::controller::{Controller, Singular};
use crate::integrate::{OdeSystem, Quad};
use crate::plant::{Constants, Trig};
use crate::{State, Vec3};

/// Plant and controller with the true parameters `theta`; immutable, shared by all threads.
pub struct ClosedLoop<C> {
    /// The nominal plant's constants, the controller's model.
    pub k: Constants,
    pub theta: Vec3,
    pub ctrl: C,
    /// What the plant really is and meets.
    pub conditions: Conditions,
}

/// Derivative of the closed-loop state and the input applied there.
#[derive(Clone, Copy, Debug)]
pub struct Evaluation<const N: usize> {
    pub ds: State<N>,
    /// The input the plant received.
    pub u: f64,
}

impl<C> ClosedLoop<C> {
    /// The ideal plant: the true plant is the nominal one, no voltage limit, no load.
    pub fn new(k: Constants, theta: Vec3, ctrl: C) -> Self {
        Self::with_conditions(k, theta, ctrl, Conditions::ideal(&k))
    }

    pub fn with_conditions(k: Constants, theta: Vec3, ctrl: C, conditions: Conditions) -> Self {
        ClosedLoop {
            k,
            theta,
            ctrl,
            conditions,
        }
    }

    /// The right-hand side at `(t, s)` and the input the plant received there.
    #[inline(always)]
    pub fn eval<const N: usize>(&self, t: f64, s: &State<N>) -> Result<Evaluation<N>, Singular>
    where
        C: Controller<N>,
    {
        let trig = Trig::new(s[0], C::COSINES);
        let a = self.ctrl.act(&self.k, s, &trig, self.conditions.u_max)?;
        let th = &self.theta;
        let (dx, u) = self.conditions.plant_of(
            t,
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
        Ok(Evaluation { ds, u })
    }

    /// The input the plant receives at `s` (the control law's, within the voltage limit).
    pub fn control<const N: usize>(&self, s: &State<N>) -> Result<f64, Singular>
    where
        C: Controller<N>,
    {
        let trig = Trig::new(s[0], C::COSINES);
        Ok(self
            .conditions
            .saturate(self.ctrl.act(&self.k, s, &trig, self.conditions.u_max)?.u))
    }
}

impl<const N: usize, C: Controller<N>> OdeSystem<N> for ClosedLoop<C> {
    #[inline(always)]
    fn rhs(&self, t: f64, s: &State<N>) -> Result<State<N>, Singular> {
        Ok(self.eval(t, s)?.ds)
    }

    /// The metrics' integrands: `x1` (its magnitude per step gives the IAE, see the observer),
    /// `x1²` and `u²` of the received input.
    #[inline(always)]
    fn rhs_quad(&self, t: f64, s: &State<N>) -> Result<(State<N>, Quad), Singular> {
        let e = self.eval(t, s)?;
        let x1 = s[0];
        Ok((e.ds, Quad::new(x1, x1 * x1, e.u * e.u)))
    }
}

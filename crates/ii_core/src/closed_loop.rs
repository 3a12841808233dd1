//! The closed loop: plant + controller + true parameters θ + the plant's conditions (true
//! constants, voltage limit, load torque), as one ODE system.

use crate::conditions::Conditions;
use crate::controller::{Controller, Singular};
use crate::integrate::{Field, OdeSystem, Quad};
use crate::plant::{Constants, Trig};
use crate::real::Real;
use crate::{State, Vec3, SINGULAR_EPS};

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
        let (ds, u) = self.field_of(t, &(*s).into(), &self.conditions)?;
        Ok(Evaluation {
            ds: State::from(ds),
            u,
        })
    }

    /// The closed loop over any [`Real`] with plain comparisons (`f64`, or its duals for the
    /// Jacobian): the derivative of `s` under `conditions` (those of this loop, in `T`) and
    /// the input the plant received.
    #[inline(always)]
    fn field_of<T: Real<Cond = bool>, const N: usize>(
        &self,
        t: T,
        s: &[T; N],
        conditions: &Conditions<T>,
    ) -> Result<([T; N], T), Singular>
    where
        C: Controller<N>,
    {
        let trig = Trig::new(s[0], C::COSINES);
        let a = self.ctrl.law(&self.k, s, &trig, conditions.u_max);
        if a.gain.le(T::splat(SINGULAR_EPS)) {
            return Err(Singular);
        }
        let th = &self.theta;
        let theta = [T::splat(th[0]), T::splat(th[1]), T::splat(th[2])];
        let (dx, u) = conditions.plant_of(t, [s[0], s[1], s[2]], theta, a.u, trig.s01, trig.s1);
        let mut ds = a.ds;
        ds[0] = dx[0];
        ds[1] = dx[1];
        ds[2] = dx[2];
        Ok((ds, u))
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

/// The closed loop over duals, for the Jacobians of the implicit methods: the same law,
/// plant and conditions as [`ClosedLoop::eval`], with the quadratures' integrands.
impl<const N: usize, C: Controller<N>> Field<N> for ClosedLoop<C> {
    /// Only a load torque depends on time.
    fn time_dependent(&self) -> bool {
        self.conditions.loaded
    }

    #[inline(always)]
    fn field<T: Real<Cond = bool>>(&self, t: T, s: &[T; N]) -> Result<([T; N], [T; 3]), Singular> {
        let (ds, u) = self.field_of(t, s, &self.conditions.splat())?;
        let x1 = s[0];
        Ok((ds, [x1, x1 * x1, u * u]))
    }
}

//! Immersion-and-Invariance adaptive controller (model specification §2).
//!
//! Adjustment functions β1 = k1·x1³, β2 = k2·x2³, β3 = 0; the estimate of θ is θ̂ + β(x).
//! The two laws differ in one term only: the paper differentiates x2²·(θ̂2 + β2) as if θ̂2 were
//! absent, which drops 2·x2·θ̂2·f̂2/D0 from the cancellation.

use super::{Controller, Law};
use crate::error::{positive, CoreError};
use crate::plant::{Constants, Trig};
use crate::real::Real;
use crate::{State, Vec3};

/// Design gains of the I&I controller (paper: δ = k1 = k2 = 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IiGains {
    /// Convergence rate of the off-manifold coordinate: ζ' = −δ·ζ.
    pub delta: f64,
    /// Gain of β1 = k1·x1³.
    pub k1: f64,
    /// Gain of β2 = k2·x2³.
    pub k2: f64,
}

impl Default for IiGains {
    fn default() -> Self {
        IiGains {
            delta: 1.0,
            k1: 1.0,
            k2: 1.0,
        }
    }
}

impl IiGains {
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("gains.delta", self.delta)?;
        positive("gains.k1", self.k1)?;
        positive("gains.k2", self.k2)
    }

    /// The gains from plain numbers in the order of [`INFO_II`]'s names.
    pub(super) fn from_values(g: &[f64]) -> Result<Self, CoreError> {
        Ok(IiGains {
            delta: g[0],
            k1: g[1],
            k2: g[2],
        })
    }
}

const GAIN_NAMES: &[&str] = &["delta", "k1", "k2"];
const GAIN_DEFAULTS: &[f64] = &[1.0, 1.0, 1.0];

/// The re-derived law's entry in [`super::CONTROLLERS`].
pub(super) const INFO_II: super::ControllerInfo = super::ControllerInfo {
    name: "ii",
    gains: GAIN_NAMES,
    defaults: GAIN_DEFAULTS,
    state_dim: 6,
};

/// The printed law's entry in [`super::CONTROLLERS`].
pub(super) const INFO_II_PAPER: super::ControllerInfo = super::ControllerInfo {
    name: "ii_paper",
    ..INFO_II
};

/// Which of the two published forms of the control law.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IiLaw {
    /// ζ' = −δ·ζ holds exactly when the estimates are exact ("ii").
    Corrected,
    /// The final law as printed at the end of the paper's section 3.4 ("ii_paper").
    Paper,
}

#[derive(Clone, Copy, Debug)]
pub struct IiController {
    gains: IiGains,
    law: IiLaw,
}

impl IiController {
    pub fn new(gains: IiGains, law: IiLaw) -> Self {
        IiController { gains, law }
    }

    #[inline(always)]
    fn beta(&self, s: &State<6>) -> Vec3 {
        Vec3::new(
            self.gains.k1 * s[0].powi(3),
            self.gains.k2 * s[1].powi(3),
            0.0,
        )
    }
}

impl Controller<6> for IiController {
    const COSINES: bool = false;

    /// θ̂3' = 0: the I&I laws never adapt θ3.
    #[inline(always)]
    fn law<T: Real>(&self, k: &Constants, s: &[T; 6], trig: &Trig<T>, _u_max: T) -> Law<T, 6> {
        let IiGains { delta, k1, k2 } = self.gains;
        let c = T::splat;
        let (x1, x2, x3) = (s[0], s[1], s[2]);
        let (x1sq, x2sq) = (x1 * x1, x2 * x2);
        let gain = self.input_gain(k, s);
        let est1 = s[3] + c(k1) * x1sq * x1;
        let est2 = s[4] + c(k2) * x2sq * x2;
        let f1 = x2 + x1sq * est1 + c(0.2) * trig.s01;
        let f2 = c(k.d0) * x3 + x2sq * est2 - c(k.b0) * x2 - c(k.n0) * trig.s1;
        let zeta = x3 + x2sq * est2 / c(k.d0);
        // ∂(x2²·(θ̂2 + β2))/∂x2 without its β2' part, which cancels against the estimator.
        let dterm = match self.law {
            IiLaw::Corrected => x2 * est2,
            IiLaw::Paper => c(k2) * x2sq * x2sq,
        };
        let u = (c(-delta) * zeta + c(k.km0) * x2 + c(k.h0) * x3 - c(2.0 / k.d0) * dterm * f2)
            / (c(k.m0) * gain);
        let th1_dot = c(-3.0 * k1) * x1sq * f1;
        let th2_dot = c(-3.0 * k2) * x2sq * f2;
        let zero = c(0.0);
        Law {
            u,
            ds: [zero, zero, zero, th1_dot, th2_dot, zero],
            gain,
        }
    }

    fn lyapunov(&self, k: &Constants, s: &State<6>, theta: &Vec3) -> f64 {
        let z = self.estimate(k, s) - theta;
        0.5 * z.norm_squared()
    }

    fn estimate(&self, _k: &Constants, s: &State<6>) -> Vec3 {
        Vec3::new(s[3], s[4], s[5]) + self.beta(s)
    }
}

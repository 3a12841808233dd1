//! Immersion-and-Invariance adaptive controller (model specification §2).
//!
//! Adjustment functions β1 = k1·x1³, β2 = k2·x2³, β3 = 0; the estimate of θ is θ̂ + β(x).
//! The two laws differ in one term only: the paper differentiates x2²·(θ̂2 + β2) as if θ̂2 were
//! absent, which drops 2·x2·θ̂2·f̂2/D0 from the cancellation.
//!
//! Load estimation ("ii" with `k_load` > 0): a constant load torque d0 (N·m) enters
//! ẋ2 = … + D0·d0 as one more unknown with the regressor D0. Its estimate is
//! ϑ4 = θ̂4 + β4, β4 = k_load·x2, with θ̂4 the seventh state, and f̂2 gains D0·ϑ4:
//!
//! - estimator θ̂4' = −k_load·f̂2 (θ̂1', θ̂2' as before, with this f̂2); then z4 = ϑ4 − d0
//!   and z2 obey z2' = −3k2·x2²·(x2²·z2 + D0·z4), z4' = −k_load·(x2²·z2 + D0·z4);
//! - manifold ζ = x3 + x2²·ϑ2/D0 + ϑ4 (x3 = −(x2²·ϑ2 + D0·ϑ4)/D0 cancels the estimated
//!   θ2- and load terms), and the same law u with this ζ and f̂2: ζ' = −δ·ζ plus terms in z;
//! - V = z1²/2 + z2²/(6k2) + z3²/2 + D0·z4²/(2k_load) has
//!   V' = −3k1·x1⁴·z1² − (x2²·z2 + D0·z4)² ≤ 0.
//!
//! The controller type is `IiController<N>`: N = 6 is the law without a load estimate (bit for
//! bit the law before it existed), N = 7 the one with it (the table builds it where
//! `k_load > 0`); the law is written once, the load's terms present where N = 7.

use super::{nonnegative, Controller, Law};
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
    /// Gain of the load estimate's β4 = k_load·x2; 0 (the default) estimates no load.
    pub k_load: f64,
}

impl Default for IiGains {
    fn default() -> Self {
        IiGains {
            delta: 1.0,
            k1: 1.0,
            k2: 1.0,
            k_load: 0.0,
        }
    }
}

impl IiGains {
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("gains.delta", self.delta)?;
        positive("gains.k1", self.k1)?;
        positive("gains.k2", self.k2)?;
        nonnegative("gains.k_load", self.k_load)
    }

    /// The law as printed has no load estimate: `k_load` must be 0.
    pub(crate) fn validate_printed(&self) -> Result<(), CoreError> {
        if self.k_load == 0.0 {
            Ok(())
        } else {
            Err(CoreError::arg(
                "gains.k_load",
                format!(
                    "\"ii_paper\" is the law as printed, without a load estimate: must be 0, \
                     got {}",
                    self.k_load
                ),
            ))
        }
    }

    /// The gains from plain numbers in the order of [`INFO_II`]'s names.
    pub(super) fn from_values(g: &[f64]) -> Result<Self, CoreError> {
        Ok(IiGains {
            delta: g[0],
            k1: g[1],
            k2: g[2],
            k_load: g[3],
        })
    }
}

const GAIN_NAMES: &[&str] = &["delta", "k1", "k2", "k_load"];
const GAIN_DEFAULTS: &[f64] = &[1.0, 1.0, 1.0, 0.0];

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

/// The I&I controller with a closed-loop state of `N` values: 6, or 7 with the load
/// estimator's state θ̂4 last.
#[derive(Clone, Copy, Debug)]
pub struct IiController<const N: usize> {
    gains: IiGains,
    law: IiLaw,
}

impl<const N: usize> IiController<N> {
    /// Whether the state holds the load estimator's θ̂4 (the seventh column).
    const LOAD: bool = N == 7;
    const DIM: () = assert!(N == 6 || N == 7, "an I&I state has 6 or 7 values");

    pub fn new(gains: IiGains, law: IiLaw) -> Self {
        let () = Self::DIM;
        IiController { gains, law }
    }

    #[inline(always)]
    fn beta(&self, s: &State<N>) -> Vec3 {
        Vec3::new(
            self.gains.k1 * s[0].powi(3),
            self.gains.k2 * s[1].powi(3),
            0.0,
        )
    }
}

impl<const N: usize> Controller<N> for IiController<N> {
    const COSINES: bool = false;

    /// θ̂3' = 0: the I&I laws never adapt θ3.
    #[inline(always)]
    fn law<T: Real>(&self, k: &Constants, s: &[T; N], trig: &Trig<T>, _u_max: T) -> Law<T, N> {
        let IiGains {
            delta,
            k1,
            k2,
            k_load,
        } = self.gains;
        let c = T::splat;
        let (x1, x2, x3) = (s[0], s[1], s[2]);
        let (x1sq, x2sq) = (x1 * x1, x2 * x2);
        let gain = self.input_gain(k, s);
        let est1 = s[3] + c(k1) * x1sq * x1;
        let est2 = s[4] + c(k2) * x2sq * x2;
        let f1 = x2 + x1sq * est1 + c(0.2) * trig.s01;
        let mut f2 = c(k.d0) * x3 + x2sq * est2 - c(k.b0) * x2 - c(k.n0) * trig.s1;
        let mut zeta = x3 + x2sq * est2 / c(k.d0);
        if Self::LOAD {
            // ϑ4 = θ̂4 + k_load·x2, in f̂2 through its regressor D0 and on the manifold.
            let est4 = s[N - 1] + c(k_load) * x2;
            f2 = f2 + c(k.d0) * est4;
            zeta = zeta + est4;
        }
        // ∂(x2²·(θ̂2 + β2))/∂x2 without its β2' part, which cancels against the estimator.
        let dterm = match self.law {
            IiLaw::Corrected => x2 * est2,
            IiLaw::Paper => c(k2) * x2sq * x2sq,
        };
        let u = (c(-delta) * zeta + c(k.km0) * x2 + c(k.h0) * x3 - c(2.0 / k.d0) * dterm * f2)
            / (c(k.m0) * gain);
        let zero = c(0.0);
        let mut ds = [zero; N];
        ds[3] = c(-3.0 * k1) * x1sq * f1;
        ds[4] = c(-3.0 * k2) * x2sq * f2;
        if Self::LOAD {
            ds[N - 1] = c(-k_load) * f2;
        }
        Law { u, ds, gain }
    }

    /// ½|z|²; with the load estimate z1²/2 + z2²/(6k2) + z3²/2 + D0·z4²/(2k_load),
    /// z4 = ϑ4 − d0, each weighted square written as (z/√a)², without forming 1/a (it
    /// overflows for the smallest gains).
    fn lyapunov(&self, k: &Constants, s: &State<N>, theta: &Vec3, d0: f64) -> f64 {
        let z = self.estimate(k, s) - theta;
        if !Self::LOAD {
            return 0.5 * z.norm_squared();
        }
        let z4 = self.load_estimate(k, s) - d0;
        let IiGains { k2, k_load, .. } = self.gains;
        let sq = |z: f64, a: f64| {
            let w = z / a.sqrt();
            w * w
        };
        0.5 * (z[0] * z[0] + z[2] * z[2]) + sq(z[1], 6.0 * k2) + sq(z4, 2.0 * k_load / k.d0)
    }

    fn estimate(&self, _k: &Constants, s: &State<N>) -> Vec3 {
        Vec3::new(s[3], s[4], s[5]) + self.beta(s)
    }

    /// ϑ4 = θ̂4 + k_load·x2.
    fn load_estimate(&self, _k: &Constants, s: &State<N>) -> f64 {
        if Self::LOAD {
            s[N - 1] + self.gains.k_load * s[1]
        } else {
            f64::NAN
        }
    }
}

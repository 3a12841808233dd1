//! The gains of "ii_ext": their type, names and defaults.

use crate::controller::nonnegative;
use crate::error::{positive, CoreError};

/// Gains of the θ3-adaptive I&I controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IiExtGains {
    /// Convergence rate of the off-manifold coordinate ζ (as in "ii").
    pub delta: f64,
    /// Gain of β1 = k1·x1³.
    pub k1: f64,
    /// Gain of β2 = k2·x2³.
    pub k2: f64,
    /// Adaptation gain of θ3: β3 = γ3·M0·x3³·x4/3.
    pub gamma3: f64,
    /// Nonlinear damping of the estimation errors' effect on ζ and e4.
    pub kappa: f64,
    /// Rate of the input error e4 = x4 − α.
    pub c4: f64,
    /// Whether x4 is confined to the row's voltage limit (see the `ii_ext` module's doc).
    pub anti_windup: bool,
    /// Gain of the load estimate's β4 = k_load·x2; 0 (the default) estimates no load.
    pub k_load: f64,
}

pub(super) const GAIN_NAMES: &[&str] = &[
    "delta",
    "k1",
    "k2",
    "gamma3",
    "kappa",
    "c4",
    "anti_windup",
    "k_load",
];
/// δ = k1 = k2 = 1 as for "ii"; γ3, κ and c4 chosen by measurement on the default sweep box
/// (`benches/ii_ext_tuning.py`, the README's "ii_ext" section): larger γ3 learns θ3 better and
/// makes the loop stiffer, κ ≥ 0.01 costs steps for nothing, c4 = 5 is cheaper than 2.
/// `anti_windup` is a flag, 1 for on (the default) and 0 for off; `k_load` = 0 estimates no
/// load.
pub(super) const GAIN_DEFAULTS: &[f64] = &[1.0, 1.0, 1.0, 0.1, 0.001, 5.0, 1.0, 0.0];

impl Default for IiExtGains {
    fn default() -> Self {
        IiExtGains {
            delta: 1.0,
            k1: 1.0,
            k2: 1.0,
            gamma3: 0.1,
            kappa: 0.001,
            c4: 5.0,
            anti_windup: true,
            k_load: 0.0,
        }
    }
}

impl IiExtGains {
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("gains.delta", self.delta)?;
        positive("gains.k1", self.k1)?;
        positive("gains.k2", self.k2)?;
        positive("gains.gamma3", self.gamma3)?;
        positive("gains.kappa", self.kappa)?;
        positive("gains.c4", self.c4)?;
        nonnegative("gains.k_load", self.k_load)
    }

    /// The gains from plain numbers in the order of [`super::INFO`]'s names; `anti_windup` must be
    /// 0 or 1.
    pub(in crate::controller) fn from_values(g: &[f64]) -> Result<Self, CoreError> {
        let anti_windup = match g[6] {
            0.0 => false,
            1.0 => true,
            other => {
                return Err(CoreError::arg(
                    "gains.anti_windup",
                    format!("gains.anti_windup: expected 0 (off) or 1 (on), got {other}"),
                ))
            }
        };
        Ok(IiExtGains {
            delta: g[0],
            k1: g[1],
            k2: g[2],
            gamma3: g[3],
            kappa: g[4],
            c4: g[5],
            anti_windup,
            k_load: g[7],
        })
    }
}

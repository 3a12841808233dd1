//! The conditions a real drive meets beyond the paper's idealised plant, per row: a voltage
//! limit, a true plant that differs from the controllers' nominal model, and a load torque on
//! the joint.
//!
//! ```text
//! u_p = sat(u) = clip(u, −u_max, u_max)                  (what the plant receives)
//! ẋ1 = x2 + θ1·x1² + 0.2·sin(0.1·x1)
//! ẋ2 = D0·x3 + θ2·x2² − B0·x2 − N0·sin(x1) + D0·τ_d(t),   τ_d(t) = d0 + d1·sin(ω·t)
//! ẋ3 = M0·(1 + θ3·x3²)·u_p − Km0·x2 − H0·x3
//! ```
//!
//! with the true plant's constants `D0 … H0`, while the controller computes `u` from the
//! nominal plant's. The controllers' own equations (estimators, controller states) see the
//! commanded `u`, not `u_p`.
//!
//! Every condition has a neutral value (`u_max = ∞`, the true plant equal to the nominal one, no
//! load) under which the arithmetic is exactly that of the ideal plant, so a row without
//! conditions gives the same bits whichever rows share its lanes.

use crate::plant::Constants;
use crate::real::Real;

/// The true plant, the voltage limit and the load torque of one row (over `f64`) or of a lane
/// vector's rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conditions<T = f64> {
    /// The true plant's constants.
    pub plant: Constants<T>,
    /// The largest voltage magnitude the drive delivers; ∞ for none.
    pub u_max: T,
    /// The load torque's `(d0, d1, ω)`.
    pub load: [T; 3],
    /// Whether any row here has a voltage limit, and whether any has a load torque: without
    /// them the selects and the sine of `ω·t` are skipped (the result is the same bits either
    /// way; the ideal plant's evaluation stays as cheap as before the conditions existed).
    pub limited: bool,
    pub loaded: bool,
}

impl Conditions {
    /// The ideal plant: the nominal constants, no voltage limit, no load.
    pub fn ideal(k: &Constants) -> Self {
        Conditions {
            plant: *k,
            u_max: f64::INFINITY,
            load: [0.0; 3],
            limited: false,
            loaded: false,
        }
    }

    /// No condition beyond the ideal plant of the nominal constants `k`: no limit, no load,
    /// the true plant's constants those of the model.
    pub fn is_ideal(&self, k: &Constants) -> bool {
        !self.limited && !self.loaded && self.plant == *k
    }

    /// The same conditions in every lane of `T`.
    pub fn splat<T: Real>(&self) -> Conditions<T> {
        Conditions {
            plant: self.plant.splat(),
            u_max: T::splat(self.u_max),
            load: self.load.map(T::splat),
            limited: self.limited,
            loaded: self.loaded,
        }
    }
}

impl<T: Real> Conditions<T> {
    /// The input the plant receives, `clip(u, −u_max, u_max)`; `u` itself where it is within
    /// the limit or NaN (a NaN command stays NaN, so the integrator still sees the failure).
    #[inline(always)]
    pub fn saturate(&self, u: T) -> T {
        if !self.limited {
            return u;
        }
        let u = T::select(self.u_max.lt(u), self.u_max, u);
        T::select(u.lt(-self.u_max), -self.u_max, u)
    }

    /// The plant's derivative at time `t` under these conditions for the commanded input `u`,
    /// with the sines `s01 = sin(0.1·x1)`, `s1 = sin(x1)`; and the input the plant received.
    #[inline(always)]
    pub fn plant_of(&self, t: T, x: [T; 3], theta: [T; 3], u: T, s01: T, s1: T) -> ([T; 3], T) {
        let u = self.saturate(u);
        let mut dx = self.plant.plant_of(x, theta, u, s01, s1);
        if self.loaded {
            let [d0, d1, omega] = self.load;
            // Only rows with a load add it: `x + 0` is not `x` for x = −0.
            let has_load = T::splat(0.0).lt(d0.abs().max(d1.abs()));
            let tau = d0 + d1 * (omega * t).sin();
            dx[1] = T::select(has_load, dx[1] + self.plant.d0 * tau, dx[1]);
        }
        (dx, u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::PlantParams;

    #[test]
    fn saturation_clips_and_keeps_nan() {
        let k = PlantParams::default().derive();
        let c = Conditions {
            u_max: 2.0,
            limited: true,
            ..Conditions::ideal(&k)
        };
        assert_eq!(c.saturate(3.0), 2.0);
        assert_eq!(c.saturate(-3.0), -2.0);
        assert_eq!(c.saturate(1.5), 1.5);
        assert!(c.saturate(f64::NAN).is_nan());
        let unlimited = Conditions {
            limited: true,
            ..Conditions::ideal(&k)
        };
        assert_eq!(unlimited.saturate(f64::MAX), f64::MAX);
        assert_eq!(unlimited.saturate(-0.0).to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn a_zero_load_is_the_ideal_plant_bit_for_bit() {
        let k = PlantParams::default().derive();
        let ideal = Conditions::ideal(&k);
        let zero = Conditions {
            loaded: true,
            load: [0.0, 0.0, 3.0],
            ..ideal
        };
        // x2' of the ideal plant is −0 here; adding a zero torque would make it +0.
        let x = [0.0, -0.0, 0.0];
        let (a, _) = ideal.plant_of(0.5, x, [0.0; 3], 0.0, 0.0, -0.0);
        let (b, _) = zero.plant_of(0.5, x, [0.0; 3], 0.0, 0.0, -0.0);
        for i in 0..3 {
            assert_eq!(a[i].to_bits(), b[i].to_bits());
        }
    }

    #[test]
    fn the_load_enters_the_joint_through_the_true_inertia() {
        let p = PlantParams {
            d: 2.0,
            ..Default::default()
        };
        let k = p.derive();
        let c = Conditions {
            loaded: true,
            load: [0.5, 1.0, 2.0],
            ..Conditions::ideal(&k)
        };
        let t = 0.3;
        let (dx, _) = c.plant_of(t, [0.1, 0.2, 0.3], [0.0; 3], 1.0, 0.0, 0.0);
        let (dx0, _) = Conditions::ideal(&k).plant_of(t, [0.1, 0.2, 0.3], [0.0; 3], 1.0, 0.0, 0.0);
        let tau = 0.5 + 1.0 * crate::real::sin(2.0 * t);
        assert!((dx[1] - dx0[1] - tau / 2.0).abs() < 1e-15);
        assert_eq!((dx[0], dx[2]), (dx0[0], dx0[2]));
    }
}

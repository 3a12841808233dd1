//! The plant: a one-link manipulator driven by a DC motor (model specification §1).
//!
//! ```text
//! ẋ1 = x2 + θ1·x1² + 0.2·sin(0.1·x1)
//! ẋ2 = D0·x3 + θ2·x2² − B0·x2 − N0·sin(x1)
//! ẋ3 = M0·(1 + θ3·x3²)·u − Km0·x2 − H0·x3
//! ```

use crate::error::{finite, positive, CoreError};
use crate::real::Real;
use crate::Vec3;

/// Physical parameters of the manipulator and its motor (the paper's section 4 by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantParams {
    /// Inertia.
    pub d: f64,
    /// Motor inductance term.
    pub m: f64,
    /// Viscous friction.
    pub b: f64,
    /// Back-EMF coupling.
    pub km: f64,
    /// Motor resistance term.
    pub h: f64,
    /// Gravity load.
    pub n: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        PlantParams {
            d: 1.0,
            m: 0.05,
            b: 1.0,
            km: 10.0,
            h: 0.5,
            n: 10.0,
        }
    }
}

/// The constants that appear in the equations, derived once from [`PlantParams`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Constants {
    pub d0: f64,
    pub b0: f64,
    pub n0: f64,
    pub m0: f64,
    pub km0: f64,
    pub h0: f64,
}

impl PlantParams {
    /// Validates the parameters and derives `D0 = 1/D, B0 = B/D, N0 = N/D, M0 = 1/M,
    /// Km0 = Km/M, H0 = H/M`.
    pub fn constants(&self) -> Result<Constants, CoreError> {
        positive("plant.D", self.d)?;
        positive("plant.M", self.m)?;
        finite("plant.B", self.b)?;
        finite("plant.Km", self.km)?;
        finite("plant.H", self.h)?;
        finite("plant.N", self.n)?;
        Ok(Constants {
            d0: 1.0 / self.d,
            b0: self.b / self.d,
            n0: self.n / self.d,
            m0: 1.0 / self.m,
            km0: self.km / self.m,
            h0: self.h / self.m,
        })
    }
}

/// The two sines of `x1` that the plant and the I&I laws share; computed once per evaluation.
#[derive(Clone, Copy, Debug)]
pub struct Trig {
    /// `sin(0.1·x1)`
    pub s01: f64,
    /// `sin(x1)`
    pub s1: f64,
}

impl Trig {
    #[inline(always)]
    pub fn new(x1: f64) -> Self {
        Trig {
            s01: crate::real::sin(0.1 * x1),
            s1: crate::real::sin(x1),
        }
    }
}

impl Constants {
    /// The plant vector field at `x` with true parameters `theta` and input `u`.
    #[inline(always)]
    pub fn plant(&self, x: [f64; 3], theta: &Vec3, u: f64, trig: &Trig) -> [f64; 3] {
        self.plant_of(x, [theta[0], theta[1], theta[2]], u, trig.s01, trig.s1)
    }

    /// The vector field over any [`Real`], with the sines `s01 = sin(0.1·x1)`, `s1 = sin(x1)`.
    #[inline(always)]
    pub fn plant_of<T: Real>(&self, x: [T; 3], theta: [T; 3], u: T, s01: T, s1: T) -> [T; 3] {
        let c = T::splat;
        let [x1, x2, x3] = x;
        [
            x2 + theta[0] * x1 * x1 + c(0.2) * s01,
            c(self.d0) * x3 + theta[1] * x2 * x2 - c(self.b0) * x2 - c(self.n0) * s1,
            c(self.m0) * (c(1.0) + theta[2] * x3 * x3) * u - c(self.km0) * x2 - c(self.h0) * x3,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_constants() {
        let k = PlantParams::default().constants().unwrap();
        assert_eq!(
            (k.d0, k.b0, k.n0, k.m0, k.km0, k.h0),
            (1.0, 1.0, 10.0, 20.0, 200.0, 10.0)
        );
    }

    #[test]
    fn rejects_zero_inertia() {
        let p = PlantParams {
            d: 0.0,
            ..Default::default()
        };
        assert!(matches!(
            p.constants(),
            Err(CoreError::InvalidArgument { arg: "plant.D", .. })
        ));
    }
}

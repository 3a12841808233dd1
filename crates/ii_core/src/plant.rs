//! The plant: a one-link manipulator driven by a DC motor (model specification §1).
//!
//! ```text
//! ẋ1 = x2 + θ1·x1² + 0.2·sin(0.1·x1)
//! ẋ2 = D0·x3 + θ2·x2² − B0·x2 − N0·sin(x1)
//! ẋ3 = M0·(1 + θ3·x3²)·u − Km0·x2 − H0·x3
//! ```

use crate::error::{finite, positive, CoreError};
use crate::real::Real;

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

/// The constants that appear in the equations, derived once from [`PlantParams`]; over a lane
/// vector, one plant per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Constants<T = f64> {
    pub d0: T,
    pub b0: T,
    pub n0: T,
    pub m0: T,
    pub km0: T,
    pub h0: T,
}

impl PlantParams {
    /// The parameters in the order `(D, M, B, Km, H, N)`, as the bindings and per-row inputs
    /// hold them.
    pub fn from_array(p: [f64; 6]) -> Self {
        PlantParams {
            d: p[0],
            m: p[1],
            b: p[2],
            km: p[3],
            h: p[4],
            n: p[5],
        }
    }

    /// Validates the parameters and derives `D0 = 1/D, B0 = B/D, N0 = N/D, M0 = 1/M,
    /// Km0 = Km/M, H0 = H/M`.
    pub fn constants(&self) -> Result<Constants, CoreError> {
        positive("plant.D", self.d)?;
        positive("plant.M", self.m)?;
        finite("plant.B", self.b)?;
        finite("plant.Km", self.km)?;
        finite("plant.H", self.h)?;
        finite("plant.N", self.n)?;
        Ok(self.derive())
    }

    /// `D0, B0, N0, M0, Km0, H0` without the checks of [`PlantParams::constants`].
    pub(crate) fn derive(&self) -> Constants {
        Constants {
            d0: 1.0 / self.d,
            b0: self.b / self.d,
            n0: self.n / self.d,
            m0: 1.0 / self.m,
            km0: self.km / self.m,
            h0: self.h / self.m,
        }
    }
}

/// The sines (and, for the controllers that differentiate through them, the cosines) of `x1`
/// and `0.1·x1` that the plant and the laws share; computed once per evaluation, over any
/// [`Real`].
#[derive(Clone, Copy, Debug)]
pub struct Trig<T = f64> {
    /// `sin(0.1·x1)`
    pub s01: T,
    /// `sin(x1)`
    pub s1: T,
    /// `cos(0.1·x1)`; NaN unless asked for.
    pub c01: T,
    /// `cos(x1)`; NaN unless asked for.
    pub c1: T,
}

impl<T: Real> Trig<T> {
    /// The sines of `x1`, and the cosines too when `cosines` (a constant of the controller, so
    /// the branch is decided at compile time).
    #[inline(always)]
    pub fn new(x1: T, cosines: bool) -> Self {
        let x01 = T::splat(0.1) * x1;
        if cosines {
            let ((s01, c01), (s1, c1)) = (x01.sin_cos(), x1.sin_cos());
            Trig { s01, s1, c01, c1 }
        } else {
            let nan = T::splat(f64::NAN);
            Trig {
                s01: x01.sin(),
                s1: x1.sin(),
                c01: nan,
                c1: nan,
            }
        }
    }
}

impl Constants {
    /// The same constants in every lane of `T`.
    #[inline(always)]
    pub fn splat<T: Real>(&self) -> Constants<T> {
        Constants {
            d0: T::splat(self.d0),
            b0: T::splat(self.b0),
            n0: T::splat(self.n0),
            m0: T::splat(self.m0),
            km0: T::splat(self.km0),
            h0: T::splat(self.h0),
        }
    }
}

impl<T: Real> Constants<T> {
    /// The vector field over any [`Real`], with the sines `s01 = sin(0.1·x1)`, `s1 = sin(x1)`.
    #[inline(always)]
    pub fn plant_of(&self, x: [T; 3], theta: [T; 3], u: T, s01: T, s1: T) -> [T; 3] {
        let c = T::splat;
        let [x1, x2, x3] = x;
        [
            x2 + theta[0] * x1 * x1 + c(0.2) * s01,
            self.d0 * x3 + theta[1] * x2 * x2 - self.b0 * x2 - self.n0 * s1,
            self.m0 * (c(1.0) + theta[2] * x3 * x3) * u - self.km0 * x2 - self.h0 * x3,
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

//! The Lyapunov function of "ii_ext".

use super::{IiExtController, IiExtGains};
use crate::controller::Controller;
use crate::plant::Constants;
use crate::{State, Vec3};

impl<const N: usize> IiExtController<N> {
    /// U = ζ²/2 + e4²/2 + p1·z1²/2 + p2·z2²/2 + p3·z3²/2 with p1 = 1/(12κk1),
    /// p2 = 1/(6κk2), p3 = (1/(2δ) + 1/(4κ))/γ3, each weighted term written as a square of z
    /// divided by the square roots of the gains in turn: the weights themselves overflow for
    /// gains near the smallest positive number (1/(12κk1) = ∞), and ∞·0 would make U NaN
    /// where z = 0. With the load estimate also p4·z4²/2, p4 = D0/(2κ·k_load), z4 = ϑ4 − d0.
    pub(super) fn lyapunov_of(&self, k: &Constants, s: &State<N>, theta: &Vec3, d0: f64) -> f64 {
        let IiExtGains {
            delta,
            k1,
            k2,
            gamma3,
            kappa,
            ..
        } = self.gains;
        let (zeta, e4) = self.errors(k, s);
        let z = self.estimate(k, s) - theta;
        // (z/√a/√b)² = z²/(a·b), without forming a·b or its reciprocal.
        let sq = |z: f64, a: f64, b: f64| {
            let w = z / a.sqrt() / b.sqrt();
            w * w
        };
        let u = 0.5 * (zeta * zeta + e4 * e4)
            + sq(z[0], 24.0 * kappa, k1)
            + sq(z[1], 12.0 * kappa, k2)
            + sq(z[2], 4.0 * delta, gamma3)
            + sq(z[2], 8.0 * kappa, gamma3);
        if !Self::LOAD {
            return u;
        }
        let z4 = self.load_estimate(k, s) - d0;
        u + sq(z4, 4.0 * kappa, self.gains.k_load / k.d0)
    }
}

#[cfg(test)]
mod tests {
    use crate::controller::ii_ext::STATE_DIM;
    use crate::controller::{Controller, IiExtController, IiExtGains};
    use crate::plant::PlantParams;
    use crate::{State, Vec3};

    #[test]
    fn lyapunov_with_the_smallest_gains_is_finite() {
        let k = PlantParams::default().derive();
        let tiny = 5e-324;
        let mut g = [tiny; 8];
        g[6] = 1.0;
        let c = IiExtController::<STATE_DIM>::new(IiExtGains::from_values(&g).unwrap());
        let s = State::<STATE_DIM>::zeros();
        assert_eq!(c.lyapunov(&k, &s, &Vec3::zeros(), 0.0), 0.0);
        let u = c.lyapunov(&k, &s, &Vec3::new(0.0, 0.0, 1e-300), 0.0);
        assert!(!u.is_nan(), "{u}");
    }

    #[test]
    fn lyapunov_is_the_weighted_sum() {
        let k = PlantParams::default().derive();
        let g = IiExtGains::from_values(&[1.5, 0.7, 1.2, 0.3, 0.02, 4.0, 1.0, 0.0]).unwrap();
        let c = IiExtController::<STATE_DIM>::new(g);
        let s = State::<STATE_DIM>::from([0.3, -0.2, 0.4, 0.1, 0.05, 0.2, 1.3]);
        let theta = Vec3::new(0.1, 0.2, 0.3);
        let (zeta, e4) = c.errors(&k, &s);
        let z = c.estimate(&k, &s) - theta;
        let p = [
            1.0 / (12.0 * g.kappa * g.k1),
            1.0 / (6.0 * g.kappa * g.k2),
            (0.5 / g.delta + 0.25 / g.kappa) / g.gamma3,
        ];
        let want = 0.5
            * (zeta * zeta
                + e4 * e4
                + p[0] * z[0] * z[0]
                + p[1] * z[1] * z[1]
                + p[2] * z[2] * z[2]);
        let got = c.lyapunov(&k, &s, &theta, 0.0);
        assert!((got - want).abs() <= 1e-14 * want, "{got} vs {want}");
    }
}

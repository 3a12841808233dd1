//! The desired input α of "ii_ext", with its partial derivatives in dual numbers, and the
//! errors ζ and e4 it defines.

use super::{IiExtController, IiExtGains};
use crate::dual::Dual;
use crate::plant::Constants;
use crate::real::Real;
use crate::State;

/// The desired input α and what the law needs of it, at one state.
pub(super) struct Desired<T> {
    /// ∂α/∂(x1, x2, x3, θ̂2, ϑ3), x2 also through ϑ4 = θ̂4 + k_load·x2.
    pub(super) d: [T; 5],
    /// ∂α/∂θ̂4 (zero without the load estimate).
    pub(super) d_th4: T,
    /// α's value.
    pub(super) alpha: T,
    /// ζ = x3 + x2²·ϑ2/D0.
    pub(super) zeta: T,
    /// f̂2 = D0·x3 + ϑ2·x2² − B0·x2 − N0·sin x1 (+ D0·ϑ4).
    pub(super) f2: T,
}

impl<const N: usize> IiExtController<N> {
    /// α(x1, x2, x3, θ̂2, ϑ3, θ̂4) in dual numbers seeded on its first five arguments (θ̂4's
    /// partial in closed form, see the `ii_ext` module's doc; `th4` unused without the load
    /// estimate); `sin_x1` and `cos_x1` are those of x1.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn desired<T: Real>(
        &self,
        k: &Constants,
        x: [T; 3],
        th2: T,
        est3: T,
        th4: T,
        sin_x1: T,
        cos_x1: T,
    ) -> Desired<T> {
        type D5<T> = Dual<T, 5>;
        let IiExtGains {
            delta,
            k2,
            kappa,
            k_load,
            ..
        } = self.gains;
        let x1 = D5::variable(x[0], 0);
        let x2 = D5::variable(x[1], 1);
        let x3 = D5::variable(x[2], 2);
        let th2 = D5::variable(th2, 3);
        let est3 = D5::variable(est3, 4);
        let one = D5::constant(T::splat(1.0));

        let x2sq = x2 * x2;
        let est2 = th2 + x2sq * x2 * k2;
        let mut f2 = x3 * k.d0 + est2 * x2sq - x2 * k.b0 - x1.sin_from(sin_x1, cos_x1) * k.n0;
        let mut zeta = x3 + x2sq * est2 / k.d0;
        // φ' = ∂(x2²·ϑ2/D0 + ϑ4)/∂x2.
        let mut dphi = (x2 * est2 * 2.0 + x2sq * x2sq * (3.0 * k2)) / k.d0;
        if Self::LOAD {
            let est4 = D5::constant(th4) + x2 * k_load;
            f2 = f2 + est4 * k.d0;
            zeta = zeta + est4;
            dphi = dphi + D5::constant(T::splat(k_load));
        }
        let num = -(zeta * delta) - dphi * dphi * zeta * kappa + x2 * k.km0 + x3 * k.h0
            - x2 * est2 * f2 * (2.0 / k.d0);
        let gain = (one + est3 * x3 * x3) * k.m0;
        let alpha = num / gain;
        let d_th4 = if Self::LOAD {
            let c = T::splat;
            (c(-delta) - c(kappa) * dphi.v * dphi.v - c(2.0) * x[1] * est2.v) / gain.v
        } else {
            T::splat(0.0)
        };
        Desired {
            d: alpha.d,
            d_th4,
            alpha: alpha.v,
            zeta: zeta.v,
            f2: f2.v,
        }
    }

    /// ζ and e4 at a state, in f64.
    pub(super) fn errors(&self, k: &Constants, s: &State<N>) -> (f64, f64) {
        let s: [f64; N] = (*s).into();
        let (sin_x1, cos_x1) = crate::real::sin_cos(s[0]);
        let a = self.desired(
            k,
            [s[0], s[1], s[2]],
            s[4],
            self.est3(k, &s),
            Self::th4(&s),
            sin_x1,
            cos_x1,
        );
        (a.zeta, s[6] - a.alpha)
    }
}

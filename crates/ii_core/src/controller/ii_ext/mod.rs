//! I&I that also adapts θ3, by dynamic extension ("ii_ext").
//!
//! θ3's regressor in ẋ3 = M0·(1 + θ3·x3²)·u − Km0·x2 − H0·x3 is M0·x3²·u: it contains the input,
//! so no adjustment function of the state can follow it and the I&I laws of the paper leave θ3
//! alone. Making the input a state, x4 = u, with the controller's output v = u̇, turns the
//! regressor into a function of the state, φ3 = M0·x3²·x4, and the I&I construction goes
//! through for θ3 as for θ1, θ2:
//!
//! - adjustment functions β1 = k1·x1³, β2 = k2·x2³, β3 = γ3·M0·x3³·x4/3; estimates ϑ = θ̂ + β;
//! - estimator θ̂1' = −3k1·x1²·f̂1, θ̂2' = −3k2·x2²·f̂2, θ̂3' = −γ3·φ3·f̂3 − (γ3·M0·x3³/3)·v, where
//!   f̂ is the plant's right-hand side with ϑ in place of θ; then z = ϑ − θ obeys
//!   z1' = −3k1·x1⁴·z1, z2' = −3k2·x2⁴·z2, z3' = −γ3·φ3²·z3 whatever v is;
//! - the "ii" law with ϑ3 for θ̂3 and nonlinear damping κ·φ'²·ζ is the desired input α, and one
//!   backstepping step drives e4 = x4 − α to zero:
//!   v = α̇_known − c4·e4 − M0·(1 + ϑ3·x3²)·ζ − κ·e4·(ψ1² + ψ2² + ψ3²).
//!
//! The Lyapunov function U = ζ²/2 + e4²/2 + Σ pi·zi²/2 has U' ≤ −(δ/2)·ζ² − c4·e4² everywhere;
//! as in the paper, x1 has no control of its own and its guarantee stays local.
//!
//! Load estimation (`k_load` > 0), as for "ii": ϑ4 = θ̂4 + k_load·x2 estimates a constant load
//! torque d0 (N·m, regressor D0 in ẋ2), θ̂4' = −k_load·f̂2 with f̂2 = … + D0·ϑ4, and ζ gains ϑ4;
//! θ̂4 is the eighth state, after x4. With w = x2²·z2 + D0·z4, z2' = −3k2·x2²·w and
//! z4' = −k_load·w, and w enters ζ' and e4' where x2²·z2 did (φ' = ∂ζ/∂x2 gains k_load), so the
//! design is unchanged with the weight p4 = D0/(2κ·k_load) of z4²/2 in U. α depends on θ̂4
//! through ϑ4 only, linearly in ζ and f̂2: ∂α/∂θ̂4 = −(δ + κφ'² + 2x2·ϑ2)/(M0·(1 + ϑ3·x3²)).
//! The type is `IiExtController<N>`, N = 7 without the load estimate (the law before it,
//! bit for bit) and 8 with it.
//!
//! Anti-windup (the default, `anti_windup`): where the row has a voltage limit u_max, x4 (the
//! voltage the plant receives) is kept in [−u_max, u_max] by projecting v smoothly: within a
//! layer of width `AW_LAYER·u_max` below the limit that v pushes towards, x4' = v·room/layer,
//! where room is the distance to that limit, so x4' = 0 on the limit and x4 approaches it
//! without crossing (beyond it, x4' points back). θ̂3's update uses that same x4', so
//! z3' = −γ3·φ3²·z3 still holds exactly (it holds for any x4' the controller knows), and x4 is
//! the received voltage, so φ3 = M0·x3²·x4 is the true regressor under the limit; x4(0) is
//! clipped to the limit. U' ≤ −(δ/2)·ζ² − c4·e4² holds where the projection passes v through.
//! A hard projection (x4' = 0 at the limit) would make x4' switch there, and the explicit step
//! control both chatter on the switch and leave x4 wherever a step crossing it ended, beyond
//! the limit. Without anti-windup, x4 follows the commanded voltage past the limit while the
//! plant receives the clipped one (the law of the ideal plant).

mod desired;
mod gains;
mod initial;
mod lyapunov;
mod projection;

pub use gains::IiExtGains;
pub use projection::AW_LAYER;

use super::{Controller, ControllerInfo, Law};
use crate::plant::{Constants, Trig};
use crate::real::Real;
use crate::{State, Vec3};
use gains::{GAIN_DEFAULTS, GAIN_NAMES};
use projection::project;

/// The closed-loop state: the six of "ii", then x4 = u (then θ̂4 with a load estimate).
pub const STATE_DIM: usize = 7;

/// The entry in [`super::CONTROLLERS`].
pub(super) const INFO: ControllerInfo = ControllerInfo {
    name: "ii_ext",
    gains: GAIN_NAMES,
    defaults: GAIN_DEFAULTS,
    state_dim: STATE_DIM,
};

/// The controller with a closed-loop state of `N` values: 7, or 8 with the load estimator's
/// θ̂4 last.
#[derive(Clone, Copy, Debug)]
pub struct IiExtController<const N: usize> {
    gains: IiExtGains,
}

impl<const N: usize> IiExtController<N> {
    /// Whether the state holds the load estimator's θ̂4 (the eighth column).
    const LOAD: bool = N == 8;
    const DIM: () = assert!(N == 7 || N == 8, "an \"ii_ext\" state has 7 or 8 values");

    pub fn new(gains: IiExtGains) -> Self {
        let () = Self::DIM;
        IiExtController { gains }
    }

    /// θ̂4, the last state, where there is a load estimate (else a zero that is never used).
    #[inline(always)]
    fn th4<T: Real>(s: &[T; N]) -> T {
        if Self::LOAD {
            s[N - 1]
        } else {
            T::splat(0.0)
        }
    }

    /// ϑ3 = θ̂3 + γ3·M0·x3³·x4/3, x4 first and the gain last: where x4 = 0 it is θ̂3 whatever
    /// x3 and γ3 are (an overflowing x3³ or γ3·M0 would otherwise make ∞·0 = NaN).
    #[inline(always)]
    fn est3<T: Real>(&self, k: &Constants, s: &[T; N]) -> T {
        let x3 = s[2];
        s[5] + s[6] * x3 * x3 * x3 * T::splat(k.m0 / 3.0) * T::splat(self.gains.gamma3)
    }

    /// The input gain `1 + ϑ3·x3²` from ϑ3.
    #[inline(always)]
    fn gain_of<T: Real>(est3: T, x3: T) -> T {
        T::splat(1.0) + est3 * x3 * x3
    }
}

impl<const N: usize> Controller<N> for IiExtController<N> {
    const COSINES: bool = true;
    const OUTLINE: bool = true;

    /// `1 + ϑ3·x3²`, which α divides by.
    #[inline(always)]
    fn input_gain<T: Real>(&self, k: &Constants, s: &[T; N]) -> T {
        Self::gain_of(self.est3(k, s), s[2])
    }

    /// The plant receives u = x4; the law is v = x4' (projected onto the voltage limit with
    /// anti-windup) and the estimator.
    #[inline(always)]
    fn law<T: Real>(&self, k: &Constants, s: &[T; N], trig: &Trig<T>, u_max: T) -> Law<T, N> {
        let IiExtGains {
            k1,
            k2,
            gamma3,
            kappa,
            c4,
            anti_windup,
            k_load,
            ..
        } = self.gains;
        let c = T::splat;
        let (x1, x2, x3, x4) = (s[0], s[1], s[2], s[6]);
        let est1 = s[3] + c(k1) * x1 * x1 * x1;
        let est3 = self.est3(k, s);
        let gain = Self::gain_of(est3, x3);
        let a = self.desired(k, [x1, x2, x3], s[4], est3, Self::th4(s), trig.s1, trig.c1);
        let [a_x1, a_x2, a_x3, a_th2, a_est3] = a.d;

        let f1 = x2 + est1 * x1 * x1 + c(0.2) * trig.s01;
        let f2 = a.f2;
        let phi3 = c(k.m0) * x3 * x3 * x4;
        let f3 = c(k.m0) * gain * x4 - c(k.km0) * x2 - c(k.h0) * x3;
        let th1_dot = c(-3.0 * k1) * x1 * x1 * f1;
        let th2_dot = c(-3.0 * k2) * x2 * x2 * f2;

        let e4 = x4 - a.alpha;
        let psi3 = a_x3 + c(gamma3) * phi3 * a_est3;
        let damping = a_x1 * a_x1 + a_x2 * a_x2 + psi3 * psi3;
        let mut v = a_x1 * f1 + a_x2 * f2 + a_x3 * f3 + a_th2 * th2_dot;
        let th4_dot = c(-k_load) * f2;
        if Self::LOAD {
            v = v + a.d_th4 * th4_dot;
        }
        let v = v - c(c4) * e4 - c(k.m0) * gain * a.zeta - c(kappa) * e4 * damping;
        let v = if anti_windup {
            project(x4, v, u_max)
        } else {
            v
        };
        // The second term cancels ∂β3/∂x4 · x4' in ϑ3', with the x4' the state gets.
        let th3_dot = c(-gamma3) * phi3 * f3 - c(gamma3 * k.m0 / 3.0) * x3 * x3 * x3 * v;
        let mut ds = [c(0.0); N];
        ds[3] = th1_dot;
        ds[4] = th2_dot;
        ds[5] = th3_dot;
        ds[6] = v;
        if Self::LOAD {
            ds[N - 1] = th4_dot;
        }
        Law { u: x4, ds, gain }
    }

    /// U = ζ²/2 + e4²/2 + Σ pi·zi²/2 (its weights and their care in `lyapunov.rs`).
    fn lyapunov(&self, k: &Constants, s: &State<N>, theta: &Vec3, d0: f64) -> f64 {
        self.lyapunov_of(k, s, theta, d0)
    }

    /// ϑ4 = θ̂4 + k_load·x2.
    fn load_estimate(&self, _k: &Constants, s: &State<N>) -> f64 {
        if Self::LOAD {
            s[N - 1] + self.gains.k_load * s[1]
        } else {
            f64::NAN
        }
    }

    /// ϑ = θ̂ + β(x).
    fn estimate(&self, k: &Constants, s: &State<N>) -> Vec3 {
        let g = &self.gains;
        Vec3::new(
            s[3] + g.k1 * s[0].powi(3),
            s[4] + g.k2 * s[1].powi(3),
            self.est3(k, &(*s).into()),
        )
    }

    /// x4(0) such that e4(0) = 0, or of least |e4(0)| (the rule in `initial.rs`).
    fn initial_state(
        &self,
        k: &Constants,
        x0: &[f64; 3],
        theta_hat0: &[f64; 3],
        u_max: f64,
    ) -> State<N> {
        self.start(k, x0, theta_hat0, u_max)
    }
}

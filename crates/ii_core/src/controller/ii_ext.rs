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

use super::{nonnegative, Controller, ControllerInfo, Law};
use crate::dual::Dual;
use crate::error::{positive, CoreError};
use crate::plant::{Constants, Trig};
use crate::real::Real;
use crate::{State, Vec3};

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
    /// Whether x4 is confined to the row's voltage limit (see the module's doc).
    pub anti_windup: bool,
    /// Gain of the load estimate's β4 = k_load·x2; 0 (the default) estimates no load.
    pub k_load: f64,
}

const GAIN_NAMES: &[&str] = &[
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
const GAIN_DEFAULTS: &[f64] = &[1.0, 1.0, 1.0, 0.1, 0.001, 5.0, 1.0, 0.0];

/// The anti-windup's layer, as a fraction of u_max: x4 slows down towards the limit over its
/// last 1 %.
pub const AW_LAYER: f64 = 0.01;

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

    /// The gains from plain numbers in the order of [`INFO`]'s names; `anti_windup` must be
    /// 0 or 1.
    pub(super) fn from_values(g: &[f64]) -> Result<Self, CoreError> {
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

/// The desired input α and what the law needs of it, at one state.
struct Desired<T> {
    /// ∂α/∂(x1, x2, x3, θ̂2, ϑ3), x2 also through ϑ4 = θ̂4 + k_load·x2.
    d: [T; 5],
    /// ∂α/∂θ̂4 (zero without the load estimate).
    d_th4: T,
    /// α's value.
    alpha: T,
    /// ζ = x3 + x2²·ϑ2/D0.
    zeta: T,
    /// f̂2 = D0·x3 + ϑ2·x2² − B0·x2 − N0·sin x1 (+ D0·ϑ4).
    f2: T,
}

impl<const N: usize> IiExtController<N> {
    /// Whether the state holds the load estimator's θ̂4 (the eighth column).
    const LOAD: bool = N == 8;
    const DIM: () = assert!(N == 7 || N == 8, "an \"ii_ext\" state has 7 or 8 values");

    pub fn new(gains: IiExtGains) -> Self {
        let () = Self::DIM;
        IiExtController { gains }
    }

    /// α(x1, x2, x3, θ̂2, ϑ3, θ̂4) in dual numbers seeded on its first five arguments (θ̂4's
    /// partial in closed form, see the module's doc; `th4` unused without the load estimate);
    /// `sin_x1` and `cos_x1` are those of x1.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn desired<T: Real>(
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

    /// The anti-windup's x4' from the law's v: v itself where x4 is farther than the layer
    /// `AW_LAYER·u_max` from the limit that v pushes towards (and wherever v points inward);
    /// within the layer v scaled by the room left, `room/layer`, which reaches 0 on the limit
    /// and turns negative beyond it (an integration error there is pulled back). Continuous in
    /// x4 and v, so the step control sees no switch. A NaN v stays NaN; with u_max = ∞ it is
    /// v bit for bit (the room is never less than the layer).
    #[inline(always)]
    fn project<T: Real>(x4: T, v: T, u_max: T) -> T {
        let zero = T::splat(0.0);
        let room = T::select(zero.lt(v), u_max - x4, u_max + x4);
        let layer = u_max * T::splat(AW_LAYER);
        T::select(room.lt(layer), v * (room / layer), v)
    }

    /// The input gain `1 + ϑ3·x3²` from ϑ3.
    #[inline(always)]
    fn gain_of<T: Real>(est3: T, x3: T) -> T {
        T::splat(1.0) + est3 * x3 * x3
    }

    /// ζ and e4 at a state, in f64.
    fn errors(&self, k: &Constants, s: &State<N>) -> (f64, f64) {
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
            Self::project(x4, v, u_max)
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

    /// U = ζ²/2 + e4²/2 + p1·z1²/2 + p2·z2²/2 + p3·z3²/2 with p1 = 1/(12κk1),
    /// p2 = 1/(6κk2), p3 = (1/(2δ) + 1/(4κ))/γ3, each weighted term written as a square of z
    /// divided by the square roots of the gains in turn: the weights themselves overflow for
    /// gains near the smallest positive number (1/(12κk1) = ∞), and ∞·0 would make U NaN
    /// where z = 0. With the load estimate also p4·z4²/2, p4 = D0/(2κ·k_load), z4 = ϑ4 − d0.
    fn lyapunov(&self, k: &Constants, s: &State<N>, theta: &Vec3, d0: f64) -> f64 {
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

    /// x4(0) such that e4(0) = 0: α depends on x4 only through ϑ3, and with
    /// w = M0·(1 + ϑ3·x3²) = b + a·x4 (b = M0·(1 + θ̂3·x3²), a = γ3·M0²·x3⁵/3) the condition
    /// x4·w = n(x, θ̂2) is the quadratic a·x4² + b·x4 − n = 0 (linear when a = 0, e.g. x3 = 0);
    /// x4(0) is its root that tends to the static law n/b as γ3 → 0, on the side of the input
    /// gain's zero where the gain is w = (b + √(b² + 4an))/2 > 0.
    ///
    /// Where it has no real root (b² + 4an < 0, so a·n < 0), no x4 makes e4(0) = 0, and x4(0)
    /// is the x4 of least |e4(0)| on that same side: e4 = (w − b)/a − n/w is stationary at
    /// w = √(−a·n) > b/2, so x4 = (√(−a·n) − b)/a, which meets the root where the
    /// discriminant vanishes (w = b/2), and keeps the input gain above half of 1 + θ̂3·x3²: a
    /// regular start stays regular (the static law n/b, the rule before, can make the gain
    /// negative there). e4 is then steered to zero like any other error. Where neither is
    /// finite, x4(0) is the static law, or 0 where that is not finite either (1 + θ̂3·x3² = 0,
    /// a singular start, or gains so large that α overflows): the initial state is always
    /// finite, as the rows' final states promise. With anti-windup, x4(0) is then clipped to
    /// [−u_max, u_max].
    fn initial_state(
        &self,
        k: &Constants,
        x0: &[f64; 3],
        theta_hat0: &[f64; 3],
        u_max: f64,
    ) -> State<N> {
        let [x1, x2, x3] = *x0;
        let (sin_x1, cos_x1) = crate::real::sin_cos(x1);
        // n = α·M0·(1 + ϑ3·x3²), from α at ϑ3 = 0 (where the divisor is M0), with θ̂4(0) = 0.
        let n = self
            .desired(k, *x0, theta_hat0[1], 0.0, 0.0, sin_x1, cos_x1)
            .alpha
            * k.m0;
        let a = self.gains.gamma3 * k.m0 * k.m0 * x3.powi(5) / 3.0;
        let b = k.m0 * (1.0 + theta_hat0[2] * x3 * x3);
        let disc = b * b + 4.0 * a * n;
        let x4 = if disc >= 0.0 {
            2.0 * n / (b + b.signum() * disc.sqrt())
        } else if disc < 0.0 {
            // (√|a|·√|n| − b)/a, without forming a·n (it may overflow where the quotient
            // does not).
            let ra = a.abs().sqrt();
            (n.abs().sqrt() / ra - b / ra / ra) * a.signum()
        } else {
            f64::NAN
        };
        let x4 = if x4.is_finite() {
            x4
        } else if (n / b).is_finite() {
            n / b
        } else {
            0.0
        };
        let x4 = if self.gains.anti_windup {
            x4.max(-u_max).min(u_max)
        } else {
            x4
        };
        let mut s = State::<N>::zeros();
        for (i, v) in [x1, x2, x3, theta_hat0[0], theta_hat0[1], theta_hat0[2], x4]
            .into_iter()
            .enumerate()
        {
            s[i] = v;
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::PlantParams;

    fn e4_at(c: &IiExtController<STATE_DIM>, k: &Constants, s: &State<STATE_DIM>) -> f64 {
        c.errors(k, s).1
    }

    /// x0 = (0, 1, −1), θ̂(0) = 0, default gains: the quadratic for x4(0) has no real root
    /// (b² + 4an = 400 − 10240), and the static law 9.6 V would give the input gain
    /// 1 + ϑ3·x3² = −5.4, a singular state at a regular start.
    #[test]
    fn without_a_real_root_the_start_is_regular_and_of_least_e4() {
        let k = PlantParams::default().derive();
        let c = IiExtController::<STATE_DIM>::new(IiExtGains::default());
        let s = c.initial_state(&k, &[0.0, 1.0, -1.0], &[0.0; 3], f64::INFINITY);
        let sa: [f64; STATE_DIM] = s.into();
        let gain = c.input_gain(&k, &sa);
        assert!(gain >= 0.5, "input gain {gain} at the start");
        let trig = Trig::new(s[0], true);
        let a = c
            .act(&k, &s, &trig, f64::INFINITY)
            .expect("a regular start");
        assert!(a.u.is_finite() && a.ds.iter().all(|v| v.is_finite()));
        // |e4| is least there among the inputs of positive gain (it has one sign on them).
        let e4 = e4_at(&c, &k, &s);
        assert!(e4 != 0.0 && e4.is_finite());
        for dx in [-1e-3, 1e-3, -0.1, 0.1] {
            let mut t = s;
            t[6] += dx;
            assert!(e4_at(&c, &k, &t).abs() > e4.abs(), "x4 + {dx}");
        }
    }

    /// Where the quadratic has a real root, e4(0) = 0 (to rounding), as before.
    #[test]
    fn with_a_real_root_the_start_zeroes_e4() {
        let k = PlantParams::default().derive();
        let c = IiExtController::<STATE_DIM>::new(IiExtGains::default());
        for x0 in [[0.3, 0.2, -0.4], [-0.5, 0.1, 0.6], [0.2, -0.3, 0.0]] {
            let s = c.initial_state(&k, &x0, &[0.1, 0.0, 0.2], f64::INFINITY);
            let e4 = e4_at(&c, &k, &s);
            assert!(e4.abs() <= 1e-12 * s[6].abs().max(1.0), "{x0:?}: e4 = {e4}");
        }
    }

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

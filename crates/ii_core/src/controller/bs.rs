//! Adaptive backstepping with tuning functions (model specification §3; Krstić, Kanellakopoulos
//! and Kokotović 1995, ch. 4), with a projection that keeps θ̂3 ≥ θ3_min.
//!
//! The stabilising functions α1(x1, θ̂1) and α2(x1, x2, θ̂1, θ̂2) are evaluated once in dual
//! numbers seeded on (x1, x2, θ̂1, θ̂2), which yields every partial derivative the law needs;
//! over lane vectors the duals differentiate every lane at once.
//! Neither depends on θ̂3, so the u-dependent third components of w3 and τ3 never enter v.
//!
//! Load estimation (`gamma_load` > 0): a constant load torque d0 (N·m) enters ẋ2 with the
//! regressor D0, one more unknown of step 2: w2 and w3 gain the components D0 and
//! −∂α2/∂x2·D0, α2 gains −d̂ (∂α2/∂d̂ = −1, α1 has no d̂), the update law d̂' = γ_load·τ3,4
//! with τ3,4 = D0·z2 − ∂α2/∂x2·D0·z3, and V_bs gains (d0 − d̂)²/(2γ_load), so that
//! V_bs' = −c1·z1² − c2·z2² − c3·z3² still. d̂ is the seventh state: the type is
//! `BsController<N>`, N = 6 without it (the law before it, bit for bit) and 7 with it.

use super::{nonnegative, Controller, Law};
use crate::dual::Dual;
use crate::error::{finite, positive, CoreError};
use crate::plant::{Constants, Trig};
use crate::real::Real;
use crate::{State, Vec3};

/// Gains of the backstepping design: c = (c1, c2, c3), Γ = diag(γ), projection bound θ3_min.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsGains {
    pub c: [f64; 3],
    pub gamma: [f64; 3],
    pub theta3_min: f64,
    /// Adaptation gain of the load estimate d̂; 0 (the default) estimates no load.
    pub gamma_load: f64,
}

impl Default for BsGains {
    fn default() -> Self {
        BsGains {
            c: [1.0; 3],
            gamma: [1.0; 3],
            theta3_min: 0.0,
            gamma_load: 0.0,
        }
    }
}

impl BsGains {
    pub fn validate(&self) -> Result<(), CoreError> {
        const C: [&str; 3] = ["gains.c[0]", "gains.c[1]", "gains.c[2]"];
        const G: [&str; 3] = ["gains.gamma[0]", "gains.gamma[1]", "gains.gamma[2]"];
        for i in 0..3 {
            positive(C[i], self.c[i])?;
            positive(G[i], self.gamma[i])?;
        }
        finite("gains.theta3_min", self.theta3_min)?;
        nonnegative("gains.gamma_load", self.gamma_load)
    }

    /// The gains from plain numbers in the order of [`INFO`]'s names.
    pub(super) fn from_values(g: &[f64]) -> Result<Self, CoreError> {
        Ok(BsGains {
            c: [g[0], g[1], g[2]],
            gamma: [g[3], g[4], g[5]],
            theta3_min: g[6],
            gamma_load: g[7],
        })
    }
}

/// Backstepping's entry in [`super::CONTROLLERS`].
pub(super) const INFO: super::ControllerInfo = super::ControllerInfo {
    name: "bs",
    gains: &[
        "c1",
        "c2",
        "c3",
        "gamma1",
        "gamma2",
        "gamma3",
        "theta3_min",
        "gamma_load",
    ],
    defaults: &[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0],
    state_dim: 6,
};

/// Backstepping with a closed-loop state of `N` values: 6, or 7 with the load estimate d̂
/// last.
#[derive(Clone, Copy, Debug)]
pub struct BsController<const N: usize> {
    gains: BsGains,
}

/// The error coordinates and the pieces of steps 1 and 2 that step 3 reuses.
struct Steps<T> {
    z1: T,
    z2: T,
    z3: T,
    g1: T,
    g2: T,
    /// τ2: its first two components (the third is zero), then the load's D0·z2.
    tau2: [T; 3],
    /// ∂α2/∂(x1, x2, θ̂1, θ̂2).
    da2: [T; 4],
}

impl<const N: usize> BsController<N> {
    /// Whether the state holds the load estimate d̂ (the seventh column).
    const LOAD: bool = N == 7;
    const DIM: () = assert!(N == 6 || N == 7, "a backstepping state has 6 or 7 values");

    pub fn new(gains: BsGains) -> Self {
        let () = Self::DIM;
        BsController { gains }
    }

    /// Steps 1 and 2 in dual numbers seeded on (x1, x2, θ̂1, θ̂2) (α2's partial in d̂ is −1);
    /// `trig` must hold the cosines.
    #[inline(always)]
    fn steps<T: Real>(&self, k: &Constants, s: &[T; N], trig: &Trig<T>) -> Steps<T> {
        type D4<T> = Dual<T, 4>;
        let BsGains { c, gamma, .. } = self.gains;
        let x1 = D4::variable(s[0], 0);
        let x2 = D4::variable(s[1], 1);
        let th1 = D4::variable(s[3], 2);
        let th2 = D4::variable(s[4], 3);

        // Step 1: z1 = x1.
        let phi1 = x1 * x1;
        let phi2 = x2 * x2;
        let x01 = x1 * 0.1;
        let g1 = x01.sin_from(trig.s01, trig.c01) * 0.2;
        let alpha1 = -(x1 * c[0]) - g1 - th1 * phi1;
        let da1_dx1 = D4::constant(T::splat(-c[0]))
            - x01.cos_from(trig.s01, trig.c01) * 0.02
            - th1 * x1 * 2.0;
        let da1_dth1 = -phi1;

        // Step 2.
        let z2 = x2 - alpha1;
        let w21 = -(da1_dx1 * phi1);
        let w22 = phi2;
        let tau21 = phi1 * x1 + w21 * z2;
        let tau22 = w22 * z2;
        let g2 = -(x2 * k.b0) - x1.sin_from(trig.s1, trig.c1) * k.n0;
        let mut estimated = w21 * th1 + w22 * th2;
        let mut tau24 = T::splat(0.0);
        if Self::LOAD {
            // w2's load component is D0: −w2ᵀθ̂ gains −D0·d̂, τ2 gains D0·z2.
            estimated = estimated + D4::constant(s[N - 1] * T::splat(k.d0));
            tau24 = z2.v * T::splat(k.d0);
        }
        let alpha2 = (-x1 - z2 * c[1] - g2 + da1_dx1 * (x2 + g1) - estimated
            + da1_dth1 * tau21 * gamma[0])
            / k.d0;

        Steps {
            z1: s[0],
            z2: z2.v,
            z3: s[2] - alpha2.v,
            g1: g1.v,
            g2: g2.v,
            tau2: [tau21.v, tau22.v, tau24],
            da2: alpha2.d,
        }
    }
}

impl<const N: usize> Controller<N> for BsController<N> {
    const COSINES: bool = true;
    const OUTLINE: bool = true;

    /// Step 3 and the update law θ̂' = Γ·τ3, with the projection as a selection (a mask in
    /// the lanes): θ̂3' = 0 where θ̂3 ≤ θ3_min and (Γ·τ3)3 < 0.
    #[inline(always)]
    fn law<T: Real>(&self, k: &Constants, s: &[T; N], trig: &Trig<T>, _u_max: T) -> Law<T, N> {
        let BsGains {
            c,
            gamma,
            theta3_min,
            gamma_load,
        } = self.gains;
        let r = T::splat;
        let (x1, x2, x3) = (s[0], s[1], s[2]);
        let gain = self.input_gain(k, s);
        let st = self.steps(k, s, trig);
        let [da2_dx1, da2_dx2, da2_dth1, da2_dth2] = st.da2;

        // Step 3.
        let w31 = -da2_dx1 * x1 * x1;
        let w32 = -da2_dx2 * x2 * x2;
        let tau31 = st.tau2[0] + w31 * st.z3;
        let tau32 = st.tau2[1] + w32 * st.z3;
        let g3 = r(-k.km0) * x2 - r(k.h0) * x3;
        let da1_dth1 = -x1 * x1;
        let mut v = r(-k.d0) * st.z2 - r(c[2]) * st.z3 - g3
            + da2_dx1 * (x2 + st.g1)
            + da2_dx2 * (r(k.d0) * x3 + st.g2)
            - (w31 * s[3] + w32 * s[4])
            + da2_dth1 * r(gamma[0]) * tau31
            + da2_dth2 * r(gamma[1]) * tau32
            + st.z2 * da1_dth1 * r(gamma[0]) * w31;
        // The load: w3,4 = −∂α2/∂x2·D0, τ3,4 = τ2,4 + w3,4·z3 and ∂α2/∂d̂ = −1, so v gains
        // −w3,4·d̂ − γ_load·τ3,4 (α1 has no d̂: no term of z2·∂α1/∂d̂).
        let mut tau34 = r(0.0);
        if Self::LOAD {
            let w34 = -da2_dx2 * r(k.d0);
            tau34 = st.tau2[2] + w34 * st.z3;
            v = v - w34 * s[N - 1] - r(gamma_load) * tau34;
        }
        let u = v / (r(k.m0) * gain);

        let tau33 = r(k.m0) * x3 * x3 * u * st.z3;
        let th3_dot = r(gamma[2]) * tau33;
        let hold = s[5].le(r(theta3_min)) & th3_dot.lt(r(0.0));
        let zero = r(0.0);
        let mut ds = [zero; N];
        ds[3] = r(gamma[0]) * tau31;
        ds[4] = r(gamma[1]) * tau32;
        ds[5] = T::select(hold, zero, th3_dot);
        if Self::LOAD {
            ds[N - 1] = r(gamma_load) * tau34;
        }
        Law { u, ds, gain }
    }

    /// V_bs, with (d0 − d̂)²/(2γ_load) for the load estimate.
    fn lyapunov(&self, k: &Constants, s: &State<N>, theta: &Vec3, d0: f64) -> f64 {
        let trig = Trig::new(s[0], true);
        let st = self.steps(k, &(*s).into(), &trig);
        let g = self.gains.gamma;
        let mut v = 0.5 * (st.z1 * st.z1 + st.z2 * st.z2 + st.z3 * st.z3);
        for i in 0..3 {
            let e = theta[i] - s[3 + i];
            v += 0.5 * e * e / g[i];
        }
        if Self::LOAD {
            let e = d0 - s[N - 1];
            v += 0.5 * e * e / self.gains.gamma_load;
        }
        v
    }

    fn estimate(&self, _k: &Constants, s: &State<N>) -> Vec3 {
        Vec3::new(s[3], s[4], s[5])
    }

    /// d̂, the last state.
    fn load_estimate(&self, _k: &Constants, s: &State<N>) -> f64 {
        if Self::LOAD {
            s[N - 1]
        } else {
            f64::NAN
        }
    }
}

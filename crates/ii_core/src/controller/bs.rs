//! Adaptive backstepping with tuning functions (model specification §3; Krstić, Kanellakopoulos
//! and Kokotović 1995, ch. 4), with a projection that keeps θ̂3 ≥ θ3_min.
//!
//! The stabilising functions α1(x1, θ̂1) and α2(x1, x2, θ̂1, θ̂2) are evaluated once in dual
//! numbers seeded on (x1, x2, θ̂1, θ̂2), which yields every partial derivative the law needs;
//! over lane vectors the duals differentiate every lane at once.
//! Neither depends on θ̂3, so the u-dependent third components of w3 and τ3 never enter v.

use super::{Controller, Law};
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
}

impl Default for BsGains {
    fn default() -> Self {
        BsGains {
            c: [1.0; 3],
            gamma: [1.0; 3],
            theta3_min: 0.0,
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
        finite("gains.theta3_min", self.theta3_min)
    }

    /// The gains from plain numbers in the order of [`INFO`]'s names.
    pub(super) fn from_values(g: &[f64]) -> Result<Self, CoreError> {
        Ok(BsGains {
            c: [g[0], g[1], g[2]],
            gamma: [g[3], g[4], g[5]],
            theta3_min: g[6],
        })
    }
}

/// Backstepping's entry in [`super::CONTROLLERS`].
pub(super) const INFO: super::ControllerInfo = super::ControllerInfo {
    name: "bs",
    gains: &["c1", "c2", "c3", "gamma1", "gamma2", "gamma3", "theta3_min"],
    defaults: &[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
    state_dim: 6,
};

#[derive(Clone, Copy, Debug)]
pub struct BsController {
    gains: BsGains,
}

/// The error coordinates and the pieces of steps 1 and 2 that step 3 reuses.
struct Steps<T> {
    z1: T,
    z2: T,
    z3: T,
    g1: T,
    g2: T,
    /// τ2, first two components (the third is zero).
    tau2: [T; 2],
    /// ∂α2/∂(x1, x2, θ̂1, θ̂2).
    da2: [T; 4],
}

impl BsController {
    pub fn new(gains: BsGains) -> Self {
        BsController { gains }
    }

    /// Steps 1 and 2 in dual numbers seeded on (x1, x2, θ̂1, θ̂2); `trig` must hold the
    /// cosines.
    #[inline(always)]
    fn steps<T: Real>(&self, k: &Constants, s: &[T; 6], trig: &Trig<T>) -> Steps<T> {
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
        let alpha2 = (-x1 - z2 * c[1] - g2 + da1_dx1 * (x2 + g1) - (w21 * th1 + w22 * th2)
            + da1_dth1 * tau21 * gamma[0])
            / k.d0;

        Steps {
            z1: s[0],
            z2: z2.v,
            z3: s[2] - alpha2.v,
            g1: g1.v,
            g2: g2.v,
            tau2: [tau21.v, tau22.v],
            da2: alpha2.d,
        }
    }
}

impl Controller<6> for BsController {
    const COSINES: bool = true;
    const OUTLINE: bool = true;

    /// Step 3 and the update law θ̂' = Γ·τ3, with the projection as a selection (a mask in
    /// the lanes): θ̂3' = 0 where θ̂3 ≤ θ3_min and (Γ·τ3)3 < 0.
    #[inline(always)]
    fn law<T: Real>(&self, k: &Constants, s: &[T; 6], trig: &Trig<T>, _u_max: T) -> Law<T, 6> {
        let BsGains {
            c,
            gamma,
            theta3_min,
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
        let v = r(-k.d0) * st.z2 - r(c[2]) * st.z3 - g3
            + da2_dx1 * (x2 + st.g1)
            + da2_dx2 * (r(k.d0) * x3 + st.g2)
            - (w31 * s[3] + w32 * s[4])
            + da2_dth1 * r(gamma[0]) * tau31
            + da2_dth2 * r(gamma[1]) * tau32
            + st.z2 * da1_dth1 * r(gamma[0]) * w31;
        let u = v / (r(k.m0) * gain);

        let tau33 = r(k.m0) * x3 * x3 * u * st.z3;
        let th3_dot = r(gamma[2]) * tau33;
        let hold = s[5].le(r(theta3_min)) & th3_dot.lt(r(0.0));
        let zero = r(0.0);
        Law {
            u,
            ds: [
                zero,
                zero,
                zero,
                r(gamma[0]) * tau31,
                r(gamma[1]) * tau32,
                T::select(hold, zero, th3_dot),
            ],
            gain,
        }
    }

    fn lyapunov(&self, k: &Constants, s: &State<6>, theta: &Vec3, _d0: f64) -> f64 {
        let trig = Trig::new(s[0], true);
        let st = self.steps(k, &[s[0], s[1], s[2], s[3], s[4], s[5]], &trig);
        let g = self.gains.gamma;
        let mut v = 0.5 * (st.z1 * st.z1 + st.z2 * st.z2 + st.z3 * st.z3);
        for i in 0..3 {
            let e = theta[i] - s[3 + i];
            v += 0.5 * e * e / g[i];
        }
        v
    }

    fn estimate(&self, _k: &Constants, s: &State<6>) -> Vec3 {
        Vec3::new(s[3], s[4], s[5])
    }
}

//! The initial state of "ii_ext": x4(0) from e4(0) = 0.

use super::IiExtController;
use crate::plant::Constants;
use crate::State;

impl<const N: usize> IiExtController<N> {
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
    pub(super) fn start(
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
    use crate::controller::ii_ext::STATE_DIM;
    use crate::controller::{Controller, IiExtController, IiExtGains};
    use crate::plant::{Constants, PlantParams, Trig};
    use crate::State;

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
}

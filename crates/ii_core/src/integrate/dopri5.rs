//! Dormand–Prince 5(4) with embedded error control and the 4th-order continuous extension
//! (Dormand & Prince 1980; Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4–II.6).

use super::{
    all_finite, overflowed, Counters, Dense, Integrator, Observer, OdeSystem, Outcome, Quad,
    StepView,
};
use crate::real::Real;
use crate::Status;
use nalgebra::SVector;

/// The Butcher tableau, published so that tests can check its order conditions.
pub mod tableau {
    pub const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
    pub const A: [[f64; 6]; 7] = [
        [0.0; 6],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
        ],
        [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
    ];
    /// 5th-order weights (the last row of A: the method is FSAL).
    pub const B: [f64; 7] = [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
        0.0,
    ];
    /// Embedded 4th-order weights.
    pub const BHAT: [f64; 7] = [
        5179.0 / 57600.0,
        0.0,
        7571.0 / 16695.0,
        393.0 / 640.0,
        -92097.0 / 339200.0,
        187.0 / 2100.0,
        1.0 / 40.0,
    ];
    /// `B − BHAT`, as exact fractions.
    pub const E: [f64; 7] = [
        71.0 / 57600.0,
        0.0,
        -71.0 / 16695.0,
        71.0 / 1920.0,
        -17253.0 / 339200.0,
        22.0 / 525.0,
        -1.0 / 40.0,
    ];
    /// Coefficients of the continuous extension (Hairer's `d`).
    pub const D: [f64; 7] = [
        -12715105075.0 / 11282082432.0,
        0.0,
        87487479700.0 / 32700410799.0,
        -10690763975.0 / 1880347072.0,
        701980252875.0 / 199316789632.0,
        -1453857185.0 / 822651844.0,
        69997945.0 / 29380423.0,
    ];
}

use tableau::{A, D, E};

pub(crate) const SAFETY: f64 = 0.9;
pub(crate) const FAC_MIN: f64 = 0.2;
pub(crate) const FAC_MAX: f64 = 10.0;

/// Outside `[ERR_LO, ERR_HI]` the clamps alone decide the step factor: `SAFETY·ERR_LO^(-1/5)`
/// is above `FAC_MAX` and `SAFETY·ERR_HI^(-1/5)` below `FAC_MIN`.
const ERR_LO: f64 = 1e-6;
const ERR_HI: f64 = 1e4;

/// `SAFETY · err^(-1/5)`, the step factor before its clamps, for `err > 0`.
///
/// libm's `pow` cost as much as a right-hand side evaluation per step. On the bounded range
/// that matters, five Newton steps for `y⁻⁵ = x` from an exponent-bit estimate (within 7 %)
/// give `x^(-1/5)` to a few ulps; the same code runs on every path, so results stay
/// identical across them.
#[inline(always)]
pub(crate) fn step_scale(err: f64) -> f64 {
    let (x, y) = scale_start(err);
    scale_newton(x, y)
}

/// The clamped error and the starting estimate of its `-1/5` power.
#[inline(always)]
pub(crate) fn scale_start(err: f64) -> (f64, f64) {
    // bits(y) ≈ 1.2·bits(1.0) − bits(x)/5, from log2 y = −(log2 x)/5 on the biased exponents.
    const MAGIC: u64 = (1023u64 << 52) / 5 * 6;
    let x = err.clamp(ERR_LO, ERR_HI);
    (x, f64::from_bits(MAGIC - x.to_bits() / 5))
}

/// Newton's steps from [`scale_start`], then the safety factor; over any [`Real`] so that the
/// lane path runs them for all lanes at once with the same arithmetic.
#[inline(always)]
pub(crate) fn scale_newton<T: Real>(x: T, mut y: T) -> T {
    let c = T::splat;
    for _ in 0..5 {
        let y2 = y * y;
        y = y * (c(6.0) - x * (y2 * y2 * y)) * c(0.2);
    }
    c(SAFETY) * y
}

/// The smallest step the controller may choose at `t`: `min_step`, but never below 16 ulps of
/// `t` nor the smallest normal double; a step covering the rest of the span to `t_final` is
/// always allowed. Over any [`Real`]: the scalar integrator and the lanes apply this one rule.
#[inline(always)]
pub(crate) fn step_floor<T: Real>(min_step: f64, t: T, t_final: T) -> T {
    T::splat(min_step)
        .max(T::splat(16.0 * f64::EPSILON) * t.abs())
        .max(T::splat(f64::MIN_POSITIVE))
        .min(t_final - t)
}

/// The RMS error norm of a step of length `h` from `y` to `y1`, whose embedded error estimate
/// is `e·h`, each component scaled by `atol + rtol·max(|y|, |y1|)`. Over any [`Real`]: the
/// scalar integrator and the lanes compute this one norm, in this order.
#[inline(always)]
pub(crate) fn error_norm<T: Real, const N: usize>(
    e: &[T; N],
    h: T,
    y: &[T; N],
    y1: &[T; N],
    atol: f64,
    rtol: f64,
) -> T {
    let mut acc = T::splat(0.0);
    for i in 0..N {
        let sc = T::splat(atol) + T::splat(rtol) * y[i].abs().max(y1[i].abs());
        let r = (e[i] * h) / sc;
        acc = acc + r * r;
    }
    (acc / T::splat(N as f64)).sqrt()
}

/// Dormand–Prince 5(4) with error tolerance `rtol`, `atol` and a floor on the step.
#[derive(Clone, Copy, Debug)]
pub struct Dopri5 {
    pub rtol: f64,
    pub atol: f64,
    /// Steps shorter than `max(min_step, 16·ε·|t|)` end the trajectory (STEP_TOO_SMALL); the
    /// floor is never below the smallest normal double, so even at t = 0 a step that keeps
    /// failing ends the run after a few hundred attempts.
    pub min_step: f64,
    /// Initial step; `None` for the automatic choice.
    pub h0: Option<f64>,
}

impl Dopri5 {
    pub fn new(rtol: f64, atol: f64) -> Self {
        Dopri5 {
            rtol,
            atol,
            min_step: 0.0,
            h0: None,
        }
    }

    /// RMS norm of `v` scaled by `atol + rtol·|w|` over the first `dim` components.
    #[inline(always)]
    fn norm<const N: usize>(&self, v: &SVector<f64, N>, w: &SVector<f64, N>, dim: usize) -> f64 {
        let mut acc = 0.0;
        for i in 0..dim {
            let sc = self.atol + self.rtol * w[i].abs();
            let r = v[i] / sc;
            acc += r * r;
        }
        (acc / dim as f64).sqrt()
    }

    /// One attempted step of length `h` from `(t, y)` with `k[0], g[0] = f, g(t, y)`, landing
    /// at `t1` (which is `t + h` up to rounding). Fills the stages `k[1..7]`, `g[1..7]` (stage 7
    /// is the new point) and returns the new point, its error norm and the evaluations made, or
    /// the evaluations made before the right-hand side failed.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn attempt<const N: usize, S: OdeSystem<N>>(
        &self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        k: &mut [SVector<f64, N>; 7],
        g: &mut [Quad; 7],
        h: f64,
        t1: f64,
    ) -> Result<(SVector<f64, N>, f64, u64), u64> {
        let stage = |i: usize, acc: SVector<f64, N>| {
            sys.rhs_quad(t + tableau::C[i] * h, &(y + acc * h))
                .map_err(|_| i as u64)
        };
        (k[1], g[1]) = stage(1, k[0] * A[1][0])?;
        (k[2], g[2]) = stage(2, k[0] * A[2][0] + k[1] * A[2][1])?;
        (k[3], g[3]) = stage(3, k[0] * A[3][0] + k[1] * A[3][1] + k[2] * A[3][2])?;
        (k[4], g[4]) = stage(
            4,
            k[0] * A[4][0] + k[1] * A[4][1] + k[2] * A[4][2] + k[3] * A[4][3],
        )?;
        (k[5], g[5]) = stage(
            5,
            k[0] * A[5][0] + k[1] * A[5][1] + k[2] * A[5][2] + k[3] * A[5][3] + k[4] * A[5][4],
        )?;
        let y1 = y
            + (k[0] * A[6][0] + k[2] * A[6][2] + k[3] * A[6][3] + k[4] * A[6][4] + k[5] * A[6][5])
                * h;
        (k[6], g[6]) = sys.rhs_quad(t1, &y1).map_err(|_| 6u64)?;
        let e = k[0] * E[0] + k[2] * E[2] + k[3] * E[3] + k[4] * E[4] + k[5] * E[5] + k[6] * E[6];
        let arr = |v: &SVector<f64, N>| -> [f64; N] { std::array::from_fn(|i| v[i]) };
        let err = error_norm(&arr(&e), h, &arr(y), &arr(&y1), self.atol, self.rtol);
        Ok((y1, err, 6))
    }

    /// Hairer's starting step: makes the first explicit-Euler step's error about `tol`.
    pub(crate) fn initial_step<const N: usize, S: OdeSystem<N>>(
        &self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        f0: &SVector<f64, N>,
        span: f64,
        c: &mut Counters,
    ) -> f64 {
        let dim = N;
        let d0 = self.norm(y0, y0, dim);
        let d1 = self.norm(f0, y0, dim);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(span);
        let y1 = y0 + f0 * h0;
        c.n_rhs += 1;
        let d2 = match sys.rhs(t0 + h0, &y1) {
            Ok(f1) => self.norm(&(f1 - f0), y0, dim) / h0,
            Err(_) => f64::INFINITY,
        };
        let dmax = d1.max(d2);
        let h1 = if dmax <= 1e-15 || !dmax.is_finite() {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dmax).powf(1.0 / 5.0)
        };
        // Never below the floor: a guess under min_step would end the run before it starts.
        (100.0 * h0).min(h1).max(self.min_step).min(span)
    }
}

/// The DOPRI5 continuous extension at `s ∈ [0, 1]` of a step of length `h`.
#[inline]
pub(super) fn dense<const N: usize>(
    y0: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    k: &[SVector<f64, N>; 7],
    h: f64,
    s: f64,
) -> SVector<f64, N> {
    let r2 = y1 - y0;
    let r3 = k[0] * h - r2;
    let r4 = r2 - k[6] * h - r3;
    let r5 =
        (k[0] * D[0] + k[2] * D[2] + k[3] * D[3] + k[4] * D[4] + k[5] * D[5] + k[6] * D[6]) * h;
    let s1 = 1.0 - s;
    y0 + (r2 + (r3 + (r4 + r5 * s1) * s) * s1) * s
}

/// Why the last attempt was rejected, to name the status if the step then collapses.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Fault {
    Accuracy,
    Singular,
    NonFinite,
}

impl Integrator for Dopri5 {
    fn integrate<const N: usize, S: OdeSystem<N>, O: Observer<N>>(
        &self,
        sys: &S,
        t0: f64,
        y0: SVector<f64, N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N> {
        let mut c = Counters::default();
        let mut y = y0;
        let mut q = Quad::zeros();
        if let Some(out) = c.flow(obs.start(t0, &y), t0, y, q) {
            return out;
        }
        c.n_rhs += 1;
        let Ok((f0, g0)) = sys.rhs_quad(t0, &y) else {
            return c.outcome(Status::SingularInput, t0, y, q);
        };
        if !all_finite(&f0) {
            // Every stage of every attempt would start from this slope: no step can succeed.
            return c.outcome(Status::NonFinite, t0, y, q);
        }
        let span = t_final - t0;
        let mut h = match self.h0 {
            Some(h) => h.min(span),
            None => self.initial_step(sys, t0, &y, &f0, span, &mut c),
        };
        let mut k = [f0; 7];
        let mut g = [g0; 7];
        let mut t = t0;
        let mut last_rejected = false;
        let mut fault = Fault::Accuracy;
        while t < t_final {
            if c.n_steps + c.n_rejected >= max_steps {
                return c.outcome(Status::MaxSteps, t, y, q);
            }
            // The floor applies to the step the controller chose, not to a last step that is
            // shortened only to land on t_final; a step covering the rest of the span is
            // always allowed.
            let h_min = step_floor(self.min_step, t, t_final);
            if h < h_min || !h.is_finite() {
                let status = match fault {
                    Fault::Singular => Status::SingularInput,
                    Fault::NonFinite => Status::NonFinite,
                    Fault::Accuracy => Status::StepTooSmall,
                };
                return c.outcome(status, t, y, q);
            }
            let last = t + 1.01 * h >= t_final;
            if last {
                h = t_final - t;
            }
            let t1 = if last { t_final } else { t + h };

            let (y1, err) = match self.attempt(sys, t, &y, &mut k, &mut g, h, t1) {
                Ok((y1, err, n)) => {
                    c.n_rhs += n;
                    (y1, err)
                }
                Err(n) => {
                    c.n_rhs += n;
                    c.n_rejected += 1;
                    fault = Fault::Singular;
                    last_rejected = true;
                    h *= FAC_MIN;
                    continue;
                }
            };
            if !err.is_finite() || !all_finite(&y1) || !all_finite(&k[6]) {
                c.n_rejected += 1;
                fault = Fault::NonFinite;
                last_rejected = true;
                h *= FAC_MIN;
                continue;
            }
            if err > 1.0 {
                c.n_rejected += 1;
                fault = Fault::Accuracy;
                last_rejected = true;
                h *= step_scale(err).max(FAC_MIN);
                continue;
            }

            c.n_steps += 1;
            let q1 = (q
                + (g[0] * A[6][0]
                    + g[2] * A[6][2]
                    + g[3] * A[6][3]
                    + g[4] * A[6][4]
                    + g[5] * A[6][5])
                    * h)
                .map(overflowed);
            let view = StepView {
                t0: t,
                t1,
                y0: &y,
                y1: &y1,
                f0: &k[0],
                f1: &k[6],
                g0: &g[0],
                g1: &g[6],
                q1: &q1,
                dense: Dense::Dopri5(&k),
            };
            let flow = obs.step(&view);
            (t, y, q) = (t1, y1, q1);
            k[0] = k[6];
            g[0] = g[6];
            if let Some(out) = c.flow(flow, t, y, q) {
                return out;
            }
            let fac_max = if last_rejected { 1.0 } else { FAC_MAX };
            let fac = if err == 0.0 {
                fac_max
            } else {
                step_scale(err).clamp(FAC_MIN, fac_max)
            };
            h *= fac;
            last_rejected = false;
            fault = Fault::Accuracy;
        }
        c.outcome(Status::Ok, t, y, q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_scale_is_the_fifth_root_to_a_few_ulps_on_its_range() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            // Log-spaced over [ERR_LO, ERR_HI], both ends included.
            let err = ERR_LO * (ERR_HI / ERR_LO).powf(i as f64 / 200_000.0);
            let exact = SAFETY * err.powf(-0.2);
            worst = worst.max(((step_scale(err) - exact) / exact).abs());
        }
        assert!(worst < 4.0 * f64::EPSILON, "relative error {worst:e}");
    }

    #[test]
    fn beyond_its_range_the_clamps_decide_as_with_the_exact_power() {
        for err in [1e-300, 1e-12, 5e-7, 0.999e-6, 1.001e4, 1e6, 1e300, f64::MAX] {
            let exact = SAFETY * err.powf(-0.2);
            // Accepted steps clamp to [FAC_MIN, fac_max]; rejected ones (err > 1) floor at FAC_MIN.
            for fac_max in [1.0, FAC_MAX] {
                let got = step_scale(err).clamp(FAC_MIN, fac_max);
                assert_eq!(got, exact.clamp(FAC_MIN, fac_max), "err = {err:e}");
            }
            if err > 1.0 {
                assert_eq!(
                    step_scale(err).max(FAC_MIN),
                    exact.max(FAC_MIN),
                    "err = {err:e}"
                );
            }
        }
        assert!(SAFETY * ERR_LO.powf(-0.2) > FAC_MAX && SAFETY * ERR_HI.powf(-0.2) < FAC_MIN);
    }
}

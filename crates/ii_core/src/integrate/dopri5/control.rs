//! Dormand–Prince's step control: the step factor, the floor on the step and the error norm,
//! over any [`Real`] where the lanes share them, so that every path applies one rule.

use crate::real::Real;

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

/// The factor on the step after an accepted step with error norm `err`; no growth right
/// after a rejection.
#[inline(always)]
pub(crate) fn accepted_factor(err: f64, last_rejected: bool) -> f64 {
    let fac_max = if last_rejected { 1.0 } else { FAC_MAX };
    if err == 0.0 {
        fac_max
    } else {
        step_scale(err).clamp(FAC_MIN, fac_max)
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

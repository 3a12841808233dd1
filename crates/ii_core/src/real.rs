//! Arithmetic shared by the scalar and the lane-parallel paths.
//!
//! The I&I right-hand side is written once, generic over [`Real`], and instantiated for `f64`
//! (pointwise functions, tests) and for the lane vectors of the batch path. Every
//! operation is an IEEE operation applied lane by lane, in the same order, so a trajectory's
//! result does not depend on which lane, or which path, computed it.

// `!(a <= b)` is meant: it is true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Sub};

/// The operations the right-hand sides need.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The result of a comparison: `bool` for one value, a lane mask for vectors.
    type Cond: Copy + BitAnd<Output = Self::Cond> + BitOr<Output = Self::Cond>;

    fn splat(v: f64) -> Self;
    fn abs(self) -> Self;
    /// [`sin`] lane by lane.
    fn sin(self) -> Self;
    /// [`sin_cos`] lane by lane.
    fn sin_cos(self) -> (Self, Self);
    /// `self < o` (false for NaN).
    fn lt(self, o: Self) -> Self::Cond;
    /// `self <= o` (false for NaN).
    fn le(self, o: Self) -> Self::Cond;
    /// `a` where `c` holds, else `b`.
    fn select(c: Self::Cond, a: Self, b: Self) -> Self;
    /// `f64::max` (NaN in one operand gives the other).
    fn max(self, o: Self) -> Self;
    /// `f64::min` (NaN in one operand gives the other).
    fn min(self, o: Self) -> Self;
    /// `f64::sqrt`.
    fn sqrt(self) -> Self;
}

impl Real for f64 {
    type Cond = bool;

    #[inline(always)]
    fn splat(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn sin(self) -> f64 {
        sin(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (f64, f64) {
        sin_cos(self)
    }
    #[inline(always)]
    fn lt(self, o: f64) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: f64) -> bool {
        self <= o
    }
    #[inline(always)]
    fn max(self, o: f64) -> f64 {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: f64) -> f64 {
        f64::min(self, o)
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn select(c: bool, a: f64, b: f64) -> f64 {
        if c {
            a
        } else {
            b
        }
    }
}

/// π/2 = P1 + P2 + P3; P1 and P2 have 33 significant bits, so k·P1 and k·P2 are exact.
const P1: f64 = 1.570_796_326_734_125_6;
const P2: f64 = 6.077_100_506_303_966e-11;
const P3: f64 = 2.022_266_248_795_950_6e-21;
/// Largest |x| reduced by the three-part π/2; beyond it, and for NaN and ±inf, the C library.
pub(crate) const REDUCE_MAX: f64 = 1e5;
/// Below this, x³/6 is under half an ulp of x and sin(x) rounds to x (keeping the sign of zero).
pub(crate) const TINY: f64 = 1e-8;
/// Up to here the reduction is the identity (k = 0, so r = x exactly, quadrant 0): the
/// kernel alone gives the same bits and skips the reduction and the cosine kernel.
/// 0.785 · 2/π < 0.4998 rounds to k = 0 with room to spare; π/4 ≈ 0.7854.
pub(crate) const NO_REDUCTION: f64 = 0.785;
/// 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;

/// sin(r) for |r| ≤ π/4: Taylor terms through r^17 (the next is below 2^-60 relative).
///
/// The polynomial in `z = r²` is evaluated by Estrin's scheme: in the RK4 and Dormand–Prince
/// stages each evaluation waits for the previous one, so the sine's latency is on the critical
/// path, and Estrin's pairs shorten its chain of dependent operations from eight
/// multiply-adds (Horner) to three levels.
#[inline(always)]
pub(crate) fn sin_kernel<T: Real>(r: T) -> T {
    let c = T::splat;
    let z = r * r;
    let z2 = z * z;
    let z4 = z2 * z2;
    let p01 = c(1.0 / 6.0) - c(1.0 / 120.0) * z;
    let p23 = c(1.0 / 5_040.0) - c(1.0 / 362_880.0) * z;
    let p45 = c(1.0 / 39_916_800.0) - c(1.0 / 6_227_020_800.0) * z;
    let p67 = c(1.0 / 1_307_674_368_000.0) - c(1.0 / 355_687_428_096_000.0) * z;
    let p03 = p01 + z2 * p23;
    let p47 = p45 + z2 * p67;
    let p = p03 + z4 * p47;
    r - (r * z) * p
}

/// cos(r) for |r| ≤ π/4: Taylor terms through r^18, with 1 − z/2 formed last.
#[inline(always)]
pub(crate) fn cos_kernel<T: Real>(r: T) -> T {
    let c = T::splat;
    let z = r * r;
    let p = c(1.0 / 6_402_373_705_728_000.0);
    let p = p * z - c(1.0 / 20_922_789_888_000.0);
    let p = p * z + c(1.0 / 87_178_291_200.0);
    let p = p * z - c(1.0 / 479_001_600.0);
    let p = p * z + c(1.0 / 3_628_800.0);
    let p = p * z - c(1.0 / 40_320.0);
    let p = p * z + c(1.0 / 720.0);
    let p = p * z - c(1.0 / 24.0);
    let h = c(0.5) * z;
    let w = c(1.0) - h;
    w + (((c(1.0) - w) - h) - z * z * p)
}

/// The reduced argument `r`, both kernels at it, and the shifted value whose low mantissa bits
/// hold the quadrant.
#[inline(always)]
pub(crate) fn reduce<T: Real>(x: T) -> (T, T, T) {
    let c = T::splat;
    let shifted = x * c(std::f64::consts::FRAC_2_PI) + c(SHIFT);
    let k = shifted - c(SHIFT);
    let r = ((x - k * c(P1)) - k * c(P2)) - k * c(P3);
    (sin_kernel(r), cos_kernel(r), shifted)
}

/// Picks the kernel and sign for the quadrant `q` (the low bits of the shifted value).
#[inline(always)]
pub(crate) fn quadrant(s: f64, c: f64, shifted: f64) -> f64 {
    let q = shifted.to_bits();
    let v = if q & 1 == 0 { s } else { c };
    // Quadrants 2 and 3 negate: the sign bit flipped, as `-v` does.
    f64::from_bits(v.to_bits() ^ ((q & 2) << 62))
}

/// The reduced-range formula, valid for `TINY ≤ |x| ≤ REDUCE_MAX`.
#[inline(always)]
fn sin_reduced(x: f64) -> f64 {
    let (s, c, shifted) = reduce(x);
    quadrant(s, c, shifted)
}

/// The shifted value of `x + π/2`: one more quadrant (exact, the quadrant sits in the low
/// mantissa bits whose unit is 1), so that [`quadrant`] of it picks the cosine.
#[inline(always)]
pub(crate) fn next_quadrant<T: Real>(shifted: T) -> T {
    shifted + T::splat(1.0)
}

/// The cosine outside the reduced range (the C library's, for huge, infinite or NaN `x`),
/// `reduced` inside it; below [`TINY`] the kernel's 1 is already the rounded cosine.
#[inline(always)]
pub(crate) fn cos_outside(x: f64, reduced: f64) -> f64 {
    if !(x.abs() <= REDUCE_MAX) {
        x.cos()
    } else {
        reduced
    }
}

/// sin(x) and cos(x) from one reduction, each bit for bit what [`sin`] and [`cos`] give.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let a = x.abs();
    if (TINY..=NO_REDUCTION).contains(&a) {
        return (sin_kernel(x), cos_kernel(x));
    }
    let (s, c, shifted) = reduce(x);
    (
        sin_outside(x, quadrant(s, c, shifted)),
        cos_outside(x, quadrant(s, c, next_quadrant(shifted))),
    )
}

/// cos(x), with the arithmetic of [`sin`] (the same reduction and kernels, one quadrant on).
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    sin_cos(x).1
}

/// The value outside the reduced range, `reduced` inside it.
#[inline(always)]
pub(crate) fn sin_outside(x: f64, reduced: f64) -> f64 {
    let a = x.abs();
    if !(a <= REDUCE_MAX) {
        x.sin()
    } else if a < TINY {
        x
    } else {
        reduced
    }
}

/// sin(x) within one ulp of the C library for |x| ≤ 20 and two up to 1e5 (see the tests).
///
/// The plant needs two sines per evaluation; the C library's is an out-of-line call, so in the
/// lane path it could not run in SIMD registers. This one runs the same arithmetic in both
/// paths: Cody–Waite reduction by π/2, Taylor kernels on [−π/4, π/4].
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    let a = x.abs();
    if (TINY..=NO_REDUCTION).contains(&a) {
        return sin_kernel(x);
    }
    sin_outside(x, sin_reduced(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let key = |x: f64| {
            let i = x.to_bits() as i64;
            if i < 0 {
                i64::MIN - i
            } else {
                i
            }
        };
        key(a).abs_diff(key(b))
    }

    fn worst(xs: impl Iterator<Item = f64>) -> (u64, f64) {
        xs.map(|x| (ulps(sin(x), x.sin()), x))
            .max_by_key(|p| p.0)
            .unwrap()
    }

    #[test]
    fn sine_agrees_with_the_c_library() {
        let near = (0..400_000).map(|i| -20.0 + 40.0 * (i as f64 + 0.5) / 400_000.0);
        let (u, x) = worst(near);
        assert!(u <= 1, "{u} ulps at x = {x}");
        let far = (0..200_000).map(|i| -1e5 + 2e5 * (i as f64 + 0.37) / 200_000.0);
        let (u, x) = worst(far);
        assert!(u <= 2, "{u} ulps at x = {x}");
        let edges = (1..2000).flat_map(|k| {
            let c = k as f64 * std::f64::consts::FRAC_PI_2;
            [c * (1.0 - 1e-12), c, c * (1.0 + 1e-12)]
        });
        let (u, x) = worst(edges);
        assert!(u <= 2, "{u} ulps at x = {x}");
    }

    #[test]
    fn cosine_agrees_with_the_c_library_and_shares_the_sine_s_reduction() {
        let near = (0..400_000).map(|i| -20.0 + 40.0 * (i as f64 + 0.5) / 400_000.0);
        let (mut worst, mut at) = (0, 0.0);
        for x in near.chain((1..2000).map(|k| k as f64 * std::f64::consts::FRAC_PI_2)) {
            let u = ulps(cos(x), x.cos());
            if u > worst {
                (worst, at) = (u, x);
            }
            let (s, c) = sin_cos(x);
            assert_eq!(s.to_bits(), sin(x).to_bits(), "x = {x}");
            assert_eq!(c.to_bits(), cos(x).to_bits(), "x = {x}");
        }
        assert!(worst <= 2, "{worst} ulps at x = {at}");
        // The shortcut's kernel is the reduction's quadrant 0, bit for bit.
        for i in 0..=100_000 {
            let x = TINY + (NO_REDUCTION - TINY) * i as f64 / 100_000.0;
            for x in [x, -x, x * 1e-3] {
                let (s, c, shifted) = reduce(x);
                let full = cos_outside(x, quadrant(s, c, next_quadrant(shifted)));
                assert_eq!(cos_kernel(x).to_bits(), full.to_bits(), "x = {x}");
            }
        }
        assert_eq!(cos(0.0), 1.0);
        assert_eq!(cos(-0.0), 1.0);
        assert!(cos(f64::NAN).is_nan() && cos(f64::INFINITY).is_nan());
        assert_eq!(cos(1e300), 1e300f64.cos());
    }

    #[test]
    fn the_shortcut_near_zero_is_the_reduction_bit_for_bit() {
        // Every double in a sample of [TINY, NO_REDUCTION] and its negative, the ends included.
        let n = 200_000;
        let xs = (0..=n)
            .map(|i| TINY + (NO_REDUCTION - TINY) * i as f64 / n as f64)
            .chain([
                TINY,
                NO_REDUCTION,
                f64::from_bits(NO_REDUCTION.to_bits() - 1),
            ]);
        for x in xs {
            for x in [x, -x] {
                assert_eq!(sin_kernel(x).to_bits(), sin_reduced(x).to_bits(), "x = {x}");
            }
        }
        // Just beyond the shortcut the reduction is still the identity, so the two agree there
        // too; the bound has room.
        let past = f64::from_bits(NO_REDUCTION.to_bits() + 1);
        assert_eq!(sin_kernel(past).to_bits(), sin_reduced(past).to_bits());
    }

    #[test]
    fn sine_special_values() {
        assert_eq!(sin(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(sin(-0.0).to_bits(), (-0.0f64).to_bits());
        assert!(sin(f64::NAN).is_nan());
        assert!(sin(f64::INFINITY).is_nan());
        assert_eq!(sin(1e300), 1e300f64.sin());
        assert_eq!(sin(1e-300), 1e-300);
        for x in [0.1, 0.5, 1.0, 2.0, 3.0] {
            assert_eq!(sin(-x), -sin(x));
        }
    }
}

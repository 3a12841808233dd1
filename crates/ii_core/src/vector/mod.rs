//! `f64` lanes for the batch path: one trait, a portable implementation of four lanes and, on
//! x86-64, four lanes in AVX2 registers and eight in AVX-512 registers, chosen at run time.
//!
//! Both perform the same IEEE operations lane by lane, in the same order as the scalar code, so
//! a trajectory's result does not depend on which implementation, lane or thread computed it.
//! The explicit ones exist because the compiler, left to vectorise plain `[f64; 4]`
//! arithmetic, splits the arrays into scalars wherever single lanes are read and then spends
//! more instructions rebuilding vectors than the arithmetic itself takes.

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512;
mod portable;

pub(crate) use portable::F4;

use crate::real::{self, Real};

use std::ops::{Index, IndexMut};

/// Lanes as bits: bit `l` stands for lane `l`.
pub(crate) type Mask = u8;

/// The most lanes of any implementation.
pub(crate) const MAX_LANES: usize = 8;

/// Whether lane `l` is in `mask`.
#[inline(always)]
pub(crate) fn has(mask: Mask, l: usize) -> bool {
    mask >> l & 1 != 0
}

/// `N` `f64` lanes: the arithmetic of [`Real`] lane by lane, plus what the batch path needs to
/// read single lanes, select between vectors and test ranges.
pub(crate) trait Vector: Real<Cond = Mask> {
    /// The number of lanes, at most [`MAX_LANES`].
    const N: usize;
    /// Every lane.
    const ALL: Mask = (((1u16) << Self::N) - 1) as Mask;
    /// `[f64; N]`.
    type Array: Copy + Default + Index<usize, Output = f64> + IndexMut<usize>;

    fn from_array(a: Self::Array) -> Self;
    fn to_array(self) -> Self::Array;

    #[inline(always)]
    fn with_lane(self, l: usize, v: f64) -> Self {
        let mut a = self.to_array();
        a[l] = v;
        Self::from_array(a)
    }

    /// Lane `l` of `a` where `take` has bit `l`, else of `self`.
    fn blend(self, take: Mask, a: Self) -> Self;

    /// Whether `lo <= self <= hi` in every lane (false for NaN).
    fn all_within(self, lo: f64, hi: f64) -> bool;

    /// NaN lanes replaced by +∞ (see [`crate::integrate::overflowed`]).
    fn nan_to_inf(self) -> Self;

    /// The sine's quadrant select: `s` or `c` by bit 0 of the shifted value's bit pattern,
    /// negated by bit 1 (see [`real::quadrant`]).
    fn quadrant(s: Self, c: Self, shifted: Self) -> Self;
}

/// [`real::sin`] lane by lane, with the same arithmetic per lane: the kernel alone when every
/// lane is in the range where the reduction is the identity, else the reduction and the
/// quadrant select for all lanes, and the C library or the identity for lanes outside the
/// reduced range.
#[inline(always)]
pub(crate) fn sin<V: Vector>(x: V) -> V {
    let a = x.abs();
    if a.all_within(real::TINY, real::NO_REDUCTION) {
        return real::sin_kernel(x);
    }
    let (s, c, shifted) = real::reduce(x);
    let r = V::quadrant(s, c, shifted);
    if a.all_within(real::TINY, real::REDUCE_MAX) {
        return r;
    }
    let (x, mut r) = (x.to_array(), r.to_array());
    for i in 0..V::N {
        r[i] = real::sin_outside(x[i], r[i]);
    }
    V::from_array(r)
}

/// [`real::sin_cos`] lane by lane, with the same arithmetic per lane (see [`sin`]).
#[inline(always)]
pub(crate) fn sin_cos<V: Vector>(x: V) -> (V, V) {
    let a = x.abs();
    if a.all_within(real::TINY, real::NO_REDUCTION) {
        return (real::sin_kernel(x), real::cos_kernel(x));
    }
    let (s, c, shifted) = real::reduce(x);
    let rs = V::quadrant(s, c, shifted);
    let rc = V::quadrant(s, c, real::next_quadrant(shifted));
    if a.all_within(real::TINY, real::REDUCE_MAX) {
        return (rs, rc);
    }
    let (x, mut rs, mut rc) = (x.to_array(), rs.to_array(), rc.to_array());
    for i in 0..V::N {
        rs[i] = real::sin_outside(x[i], rs[i]);
        rc[i] = real::cos_outside(x[i], rc[i]);
    }
    (V::from_array(rs), V::from_array(rc))
}

/// The [`Real`] items every lane type implements the same way: comparisons as masks, a
/// selection as a blend, the sines by the shared lane code.
macro_rules! real_lane_items {
    () => {
        type Cond = $crate::vector::Mask;
        #[inline(always)]
        fn sin(self) -> Self {
            $crate::vector::sin(self)
        }
        #[inline(always)]
        fn sin_cos(self) -> (Self, Self) {
            $crate::vector::sin_cos(self)
        }
        #[inline(always)]
        fn select(c: $crate::vector::Mask, a: Self, b: Self) -> Self {
            $crate::vector::Vector::blend(b, c, a)
        }
    };
}
pub(crate) use real_lane_items;

#[cfg(test)]
mod tests {
    use super::*;

    fn vector<V: Vector>(xs: &[f64]) -> V {
        let mut a = V::Array::default();
        for i in 0..V::N {
            a[i] = xs[i];
        }
        V::from_array(a)
    }

    fn check<V: Vector>() {
        // Mixed groups (general path) and groups all near zero (the shortcut).
        let xs = [
            0.3,
            -1e-9,
            2e5,
            f64::NAN,
            -7.25,
            1e-300,
            3.0,
            -0.0,
            0.1,
            -0.5,
            0.785,
            1e-8,
            f64::INFINITY,
            -1e5,
            1e5,
            -3.5,
            0.2,
            -0.1,
            1e-3,
            0.7,
            -0.01,
            0.05,
            -0.6,
            0.33,
        ];
        for a in xs.chunks(V::N) {
            let v: V = vector(a);
            let s = Real::sin(v).to_array();
            let (sv, cv) = Real::sin_cos(v);
            let (sv, cv) = (sv.to_array(), cv.to_array());
            let sel = V::select(v.lt(V::splat(0.3)), V::splat(1.0), v).to_array();
            let w = (v * v + v / V::splat(3.0) - (-v)).to_array();
            let m = v.abs().max(V::splat(0.2)).to_array();
            let q = v.sqrt().to_array();
            let lo = v.min(V::splat(0.2)).to_array();
            let (lt, le) = (v.lt(V::splat(0.3)), v.le(V::splat(0.3)));
            for i in 0..V::N {
                let x = a[i];
                assert_eq!(s[i].to_bits(), real::sin(x).to_bits(), "lane {i}: {x}");
                assert_eq!(sv[i].to_bits(), real::sin(x).to_bits(), "lane {i}: {x}");
                assert_eq!(cv[i].to_bits(), real::cos(x).to_bits(), "lane {i}: {x}");
                let want = if x < 0.3 { 1.0 } else { x };
                assert_eq!(sel[i].to_bits(), want.to_bits(), "lane {i}: {x}");
                assert_eq!(w[i].to_bits(), (x * x + x / 3.0 - (-x)).to_bits());
                assert_eq!(m[i].to_bits(), x.abs().max(0.2).to_bits());
                assert_eq!(q[i].to_bits(), x.sqrt().to_bits());
                assert_eq!(lo[i].to_bits(), x.min(0.2).to_bits());
                assert_eq!(has(lt, i), x < 0.3, "lane {i}: {x}");
                assert_eq!(has(le, i), x <= 0.3, "lane {i}: {x}");
            }
            for take in 0..=V::ALL {
                let b = v.blend(take, V::splat(9.0)).to_array();
                for i in 0..V::N {
                    let want = if has(take, i) { 9.0 } else { a[i] };
                    assert_eq!(b[i].to_bits(), want.to_bits());
                }
            }
            let inf = v.nan_to_inf().to_array();
            for i in 0..V::N {
                let want = if a[i].is_nan() { f64::INFINITY } else { a[i] };
                assert_eq!(inf[i].to_bits(), want.to_bits());
            }
            assert_eq!(
                v.all_within(-1.0, 1.0),
                a.iter().all(|&x| (-1.0..=1.0).contains(&x))
            );
            assert_eq!(v.with_lane(2, 7.0).to_array()[2], 7.0);
        }
        // NaN in either operand of max or min gives the other, as f64::max and min do.
        let pattern = [f64::NAN, 1.0, f64::NAN, -2.0];
        let other = [3.0, f64::NAN, f64::NAN, -1.0];
        let n: V = vector(&[pattern, pattern].concat());
        let o: V = vector(&[other, other].concat());
        let (m, lo) = (n.max(o).to_array(), n.min(o).to_array());
        for i in 0..V::N {
            let want = pattern[i % 4].max(other[i % 4]);
            assert!(m[i] == want || (m[i].is_nan() && want.is_nan()), "lane {i}");
            let want = pattern[i % 4].min(other[i % 4]);
            assert!(
                lo[i] == want || (lo[i].is_nan() && want.is_nan()),
                "lane {i}"
            );
        }
    }

    #[test]
    fn portable_lanes_equal_the_scalar_code_bit_for_bit() {
        check::<F4>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_lanes_equal_the_scalar_code_bit_for_bit() {
        if std::arch::is_x86_feature_detected!("avx2") {
            check::<avx2::Avx4>();
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_lanes_equal_the_scalar_code_bit_for_bit() {
        if std::arch::is_x86_feature_detected!("avx512f") {
            check::<avx512::Avx8>();
        }
    }
}

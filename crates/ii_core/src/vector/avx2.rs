//! The lanes in one AVX2 register.
//!
//! Only the AVX2 build of the chunk runner (`batch::lanes::run_chunk_avx2`, entered after run-time
//! detection) creates these values; its callees are inlined into it, so the intrinsics below
//! run as single instructions there. That is also why the `unsafe` blocks are sound: no
//! `Avx4` exists on a CPU without AVX2. The operations are the IEEE ones of the scalar code
//! (no fused multiply-add), so results are bit for bit those of [`super::F4`].

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Mask, Vector};
use crate::real::Real;

/// Four `f64` lanes in a 256-bit register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct Avx4(__m256d);

/// The blend masks of the 16 lane sets: lane `l` all ones where bit `l` is set.
#[repr(C, align(32))]
struct Masks([[i64; 4]; 16]);

static MASKS: Masks = Masks({
    let mut m = [[0i64; 4]; 16];
    let mut k = 0;
    while k < 16 {
        let mut l = 0;
        while l < 4 {
            m[k][l] = -((k >> l & 1) as i64);
            l += 1;
        }
        k += 1;
    }
    m
});

macro_rules! binary {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for Avx4 {
            type Output = Avx4;
            #[inline(always)]
            fn $f(self, o: Avx4) -> Avx4 {
                // SAFETY: an `Avx4` exists only where AVX2 is available (module docs).
                Avx4(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
binary!(Add, add, _mm256_add_pd);
binary!(Sub, sub, _mm256_sub_pd);
binary!(Mul, mul, _mm256_mul_pd);
binary!(Div, div, _mm256_div_pd);

// SAFETY (every block below): an `Avx4` exists only where AVX2 is available (module docs).

impl Neg for Avx4 {
    type Output = Avx4;
    #[inline(always)]
    fn neg(self) -> Avx4 {
        // The sign bit flipped, as `-v` does.
        Avx4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

impl Real for Avx4 {
    #[inline(always)]
    fn splat(v: f64) -> Avx4 {
        Avx4(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn abs(self) -> Avx4 {
        Avx4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    super::real_lane_items!();
    #[inline(always)]
    fn max(self, o: Avx4) -> Avx4 {
        unsafe {
            // maxpd gives its second operand when either is NaN; f64::max gives the other
            // operand when one is NaN, so lanes where `o` is NaN take `self`.
            let m = _mm256_max_pd(self.0, o.0);
            let o_nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0);
            Avx4(_mm256_blendv_pd(m, self.0, o_nan))
        }
    }
    #[inline(always)]
    fn min(self, o: Avx4) -> Avx4 {
        unsafe {
            // As for `max`: minpd gives its second operand when either is NaN.
            let m = _mm256_min_pd(self.0, o.0);
            let o_nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0);
            Avx4(_mm256_blendv_pd(m, self.0, o_nan))
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Avx4 {
        Avx4(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn lt(self, o: Avx4) -> Mask {
        unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0)) as Mask }
    }
    #[inline(always)]
    fn le(self, o: Avx4) -> Mask {
        unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0)) as Mask }
    }
}

impl Vector for Avx4 {
    const N: usize = 4;
    type Array = [f64; 4];

    #[inline(always)]
    fn from_array(a: [f64; 4]) -> Avx4 {
        Avx4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        let mut a = [0.0; 4];
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    #[inline(always)]
    fn with_lane(self, l: usize, v: f64) -> Avx4 {
        // A blend with a broadcast: no round trip through memory.
        self.blend(1 << l, Avx4::splat(v))
    }
    #[inline(always)]
    fn blend(self, take: Mask, a: Avx4) -> Avx4 {
        unsafe {
            let m = _mm256_load_si256(MASKS.0[take as usize & 15].as_ptr().cast());
            Avx4(_mm256_blendv_pd(self.0, a.0, _mm256_castsi256_pd(m)))
        }
    }
    #[inline(always)]
    fn all_within(self, lo: f64, hi: f64) -> bool {
        unsafe {
            let above = _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, _mm256_set1_pd(lo));
            let below = _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, _mm256_set1_pd(hi));
            _mm256_movemask_pd(_mm256_and_pd(above, below)) == 0b1111
        }
    }
    #[inline(always)]
    fn nan_to_inf(self) -> Avx4 {
        unsafe {
            let nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0);
            Avx4(_mm256_blendv_pd(self.0, _mm256_set1_pd(f64::INFINITY), nan))
        }
    }
    #[inline(always)]
    fn quadrant(s: Avx4, c: Avx4, shifted: Avx4) -> Avx4 {
        unsafe {
            let q = _mm256_castpd_si256(shifted.0);
            // Bit 0 of q to the sign bit, which blendv reads: the cosine kernel where it is set.
            let odd = _mm256_castsi256_pd(_mm256_slli_epi64::<63>(q));
            let v = _mm256_blendv_pd(s.0, c.0, odd);
            // Bit 1 of q to the sign bit: quadrants 2 and 3 negate.
            let flip = _mm256_slli_epi64::<62>(_mm256_and_si256(q, _mm256_set1_epi64x(2)));
            Avx4(_mm256_xor_pd(v, _mm256_castsi256_pd(flip)))
        }
    }
}

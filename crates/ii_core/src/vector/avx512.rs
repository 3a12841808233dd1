//! Eight lanes in one AVX-512 register.
//!
//! Only the AVX-512 build of the chunk runner (`batch::lanes::run_chunk_avx512`, entered after
//! run-time detection of AVX-512F) creates these values; its callees are inlined into it, so
//! the intrinsics below run as single instructions there, and the `unsafe` blocks are sound:
//! no `Avx8` exists on a CPU without AVX-512F. Only AVX-512F instructions are used. The
//! operations are the IEEE ones of the scalar code (no fused multiply-add), so results are bit
//! for bit those of the four-lane implementations.

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Mask, Vector};
use crate::real::Real;

/// Eight `f64` lanes in a 512-bit register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct Avx8(__m512d);

macro_rules! binary {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for Avx8 {
            type Output = Avx8;
            #[inline(always)]
            fn $f(self, o: Avx8) -> Avx8 {
                // SAFETY: an `Avx8` exists only where AVX-512F is available (module docs).
                Avx8(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
binary!(Add, add, _mm512_add_pd);
binary!(Sub, sub, _mm512_sub_pd);
binary!(Mul, mul, _mm512_mul_pd);
binary!(Div, div, _mm512_div_pd);

// SAFETY (every block below): an `Avx8` exists only where AVX-512F is available (module docs).

/// The bits of `v` XOR-ed with `bits` (AVX-512F has the XOR on integers only).
#[inline(always)]
fn xor_bits(v: __m512d, bits: __m512i) -> __m512d {
    unsafe { _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(v), bits)) }
}

impl Neg for Avx8 {
    type Output = Avx8;
    #[inline(always)]
    fn neg(self) -> Avx8 {
        // The sign bit flipped, as `-v` does.
        Avx8(xor_bits(self.0, unsafe { _mm512_set1_epi64(i64::MIN) }))
    }
}

impl Real for Avx8 {
    #[inline(always)]
    fn splat(v: f64) -> Avx8 {
        Avx8(unsafe { _mm512_set1_pd(v) })
    }
    #[inline(always)]
    fn abs(self) -> Avx8 {
        // The sign bit cleared.
        Avx8(unsafe {
            _mm512_castsi512_pd(_mm512_and_si512(
                _mm512_castpd_si512(self.0),
                _mm512_set1_epi64(i64::MAX),
            ))
        })
    }
    super::real_lane_items!();
    #[inline(always)]
    fn max(self, o: Avx8) -> Avx8 {
        unsafe {
            // maxpd gives its second operand when either is NaN; f64::max gives the other
            // operand when one is NaN, so lanes where `o` is NaN take `self`.
            let m = _mm512_max_pd(self.0, o.0);
            let o_nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(o.0, o.0);
            Avx8(_mm512_mask_blend_pd(o_nan, m, self.0))
        }
    }
    #[inline(always)]
    fn min(self, o: Avx8) -> Avx8 {
        unsafe {
            // As for `max`: minpd gives its second operand when either is NaN.
            let m = _mm512_min_pd(self.0, o.0);
            let o_nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(o.0, o.0);
            Avx8(_mm512_mask_blend_pd(o_nan, m, self.0))
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Avx8 {
        Avx8(unsafe { _mm512_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn lt(self, o: Avx8) -> Mask {
        unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn le(self, o: Avx8) -> Mask {
        unsafe { _mm512_cmp_pd_mask::<_CMP_LE_OQ>(self.0, o.0) }
    }
}

impl Vector for Avx8 {
    const N: usize = 8;
    type Array = [f64; 8];

    #[inline(always)]
    fn from_array(a: [f64; 8]) -> Avx8 {
        Avx8(unsafe { _mm512_loadu_pd(a.as_ptr()) })
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 8] {
        let mut a = [0.0; 8];
        unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    #[inline(always)]
    fn with_lane(self, l: usize, v: f64) -> Avx8 {
        // A masked move from a broadcast: no round trip through memory.
        Avx8(unsafe { _mm512_mask_mov_pd(self.0, 1 << l, _mm512_set1_pd(v)) })
    }
    #[inline(always)]
    fn blend(self, take: Mask, a: Avx8) -> Avx8 {
        Avx8(unsafe { _mm512_mask_blend_pd(take, self.0, a.0) })
    }
    #[inline(always)]
    fn all_within(self, lo: f64, hi: f64) -> bool {
        unsafe {
            let above = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(self.0, _mm512_set1_pd(lo));
            let below = _mm512_cmp_pd_mask::<_CMP_LE_OQ>(self.0, _mm512_set1_pd(hi));
            above & below == 0xff
        }
    }
    #[inline(always)]
    fn nan_to_inf(self) -> Avx8 {
        unsafe {
            let nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(self.0, self.0);
            Avx8(_mm512_mask_blend_pd(
                nan,
                self.0,
                _mm512_set1_pd(f64::INFINITY),
            ))
        }
    }
    #[inline(always)]
    fn quadrant(s: Avx8, c: Avx8, shifted: Avx8) -> Avx8 {
        unsafe {
            let q = _mm512_castpd_si512(shifted.0);
            // Bit 0 of q: the cosine kernel where it is set.
            let odd = _mm512_test_epi64_mask(q, _mm512_set1_epi64(1));
            let v = _mm512_mask_blend_pd(odd, s.0, c.0);
            // Bit 1 of q to the sign bit: quadrants 2 and 3 negate.
            let flip = _mm512_slli_epi64::<62>(_mm512_and_si512(q, _mm512_set1_epi64(2)));
            Avx8(xor_bits(v, flip))
        }
    }
}

//! The portable lanes: plain per-lane loops, for CPUs without AVX2 and other architectures.

// Lane loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Mask, Vector};
use crate::real::{quadrant, Real};

/// Four `f64` lanes as an array.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct F4(pub [f64; 4]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                let mut r = [0.0; 4];
                for i in 0..4 {
                    r[i] = self.0[i] $op o.0[i];
                }
                F4(r)
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        let mut r = self.0;
        for v in r.iter_mut() {
            *v = -*v;
        }
        F4(r)
    }
}

impl Real for F4 {
    #[inline(always)]
    fn splat(v: f64) -> F4 {
        F4([v; 4])
    }
    #[inline(always)]
    fn abs(self) -> F4 {
        let mut r = self.0;
        for v in r.iter_mut() {
            *v = v.abs();
        }
        F4(r)
    }
    super::real_lane_items!();
    #[inline(always)]
    fn max(self, o: F4) -> F4 {
        let mut r = self.0;
        for i in 0..4 {
            r[i] = r[i].max(o.0[i]);
        }
        F4(r)
    }
    #[inline(always)]
    fn min(self, o: F4) -> F4 {
        let mut r = self.0;
        for i in 0..4 {
            r[i] = r[i].min(o.0[i]);
        }
        F4(r)
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        let mut r = self.0;
        for v in r.iter_mut() {
            *v = v.sqrt();
        }
        F4(r)
    }
    #[inline(always)]
    fn lt(self, o: F4) -> Mask {
        let mut m = 0;
        for i in 0..4 {
            m |= ((self.0[i] < o.0[i]) as Mask) << i;
        }
        m
    }
    #[inline(always)]
    fn le(self, o: F4) -> Mask {
        let mut m = 0;
        for i in 0..4 {
            m |= ((self.0[i] <= o.0[i]) as Mask) << i;
        }
        m
    }
}

impl Vector for F4 {
    const N: usize = 4;
    type Array = [f64; 4];

    #[inline(always)]
    fn from_array(a: [f64; 4]) -> F4 {
        F4(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        self.0
    }
    #[inline(always)]
    fn blend(self, take: Mask, a: F4) -> F4 {
        // On the bits with an all-ones or all-zeros mask per lane: a select without branches.
        let mut r = [0.0; 4];
        for i in 0..4 {
            let m = ((take >> i & 1) as u64).wrapping_neg();
            r[i] = f64::from_bits((a.0[i].to_bits() & m) | (self.0[i].to_bits() & !m));
        }
        F4(r)
    }
    #[inline(always)]
    fn all_within(self, lo: f64, hi: f64) -> bool {
        self.0.iter().all(|&v| lo <= v && v <= hi)
    }
    #[inline(always)]
    fn nan_to_inf(self) -> F4 {
        let mut r = self.0;
        for v in r.iter_mut() {
            *v = crate::integrate::overflowed(*v);
        }
        F4(r)
    }
    #[inline(always)]
    fn quadrant(s: F4, c: F4, shifted: F4) -> F4 {
        F4(std::array::from_fn(|i| {
            quadrant(s.0[i], c.0[i], shifted.0[i])
        }))
    }
}

//! The closed loop of a vector's rows: the right-hand side of every lane at once.

use crate::conditions::Conditions;
use crate::controller::Controller;
use crate::plant::{Constants, Trig};
#[cfg(target_arch = "x86_64")]
use crate::vector::avx2::Avx4;
#[cfg(target_arch = "x86_64")]
use crate::vector::avx512::Avx8;
use crate::vector::{Mask, Vector, F4};
use crate::SINGULAR_EPS;

/// The closed loop of a vector's rows at once. `S`: some row has conditions beyond the ideal
/// plant (a limit, a load or another true plant); without, the ideal plant's code is compiled
/// alone (the conditions' code beside it cost 7 % more instructions on "ii", measured with
/// callgrind, even where it did not run).
pub(super) struct LoopLanes<V, C, const S: bool> {
    pub(super) k: Constants,
    pub(super) ctrl: C,
    pub(super) theta: [V; 3],
    pub(super) conditions: Conditions<V>,
}

/// State and quadrature derivatives of a vector's rows, and the lanes whose input gain is
/// singular (bit `l` of the mask for lane `l`).
pub(super) type Rhs<V, const N: usize> = ([V; N], [V; 3], Mask);

/// The lane types, with the way each calls a right-hand side out of line: in a function
/// compiled for its own instruction set, since a function without the chunk runner's target
/// features would turn every vector operation into a call.
pub(super) trait LaneVector: Vector {
    fn rhs_outlined<const N: usize, C: Controller<N>, const S: bool>(
        sys: &LoopLanes<Self, C, S>,
        t: Self,
        s: &[Self; N],
    ) -> Rhs<Self, N>;
}

impl LaneVector for F4 {
    #[inline(never)]
    fn rhs_outlined<const N: usize, C: Controller<N>, const S: bool>(
        sys: &LoopLanes<F4, C, S>,
        t: F4,
        s: &[F4; N],
    ) -> Rhs<F4, N> {
        sys.rhs_inline(t, s)
    }
}

#[cfg(target_arch = "x86_64")]
impl LaneVector for Avx4 {
    #[inline(always)]
    fn rhs_outlined<const N: usize, C: Controller<N>, const S: bool>(
        sys: &LoopLanes<Avx4, C, S>,
        t: Avx4,
        s: &[Avx4; N],
    ) -> Rhs<Avx4, N> {
        // SAFETY: an `Avx4` exists only where AVX2 is available (`vector::avx2`).
        unsafe { rhs_avx2(sys, t, s) }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
pub(super) unsafe fn rhs_avx2<const N: usize, C: Controller<N>, const S: bool>(
    sys: &LoopLanes<Avx4, C, S>,
    t: Avx4,
    s: &[Avx4; N],
) -> Rhs<Avx4, N> {
    sys.rhs_inline(t, s)
}

#[cfg(target_arch = "x86_64")]
impl LaneVector for Avx8 {
    #[inline(always)]
    fn rhs_outlined<const N: usize, C: Controller<N>, const S: bool>(
        sys: &LoopLanes<Avx8, C, S>,
        t: Avx8,
        s: &[Avx8; N],
    ) -> Rhs<Avx8, N> {
        // SAFETY: an `Avx8` exists only where AVX-512F is available (`vector::avx512`).
        unsafe { rhs_avx512(sys, t, s) }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline(never)]
pub(super) unsafe fn rhs_avx512<const N: usize, C: Controller<N>, const S: bool>(
    sys: &LoopLanes<Avx8, C, S>,
    t: Avx8,
    s: &[Avx8; N],
) -> Rhs<Avx8, N> {
    sys.rhs_inline(t, s)
}

impl<V: LaneVector, C, const S: bool> LoopLanes<V, C, S> {
    /// The right-hand side of every lane: inlined into the stages, or called out of line for
    /// a controller that asks for it ([`Controller::OUTLINE`]).
    #[cfg_attr(not(debug_assertions), inline(always))]
    #[cfg_attr(debug_assertions, inline(never))]
    pub(super) fn rhs<const N: usize>(&self, t: V, s: &[V; N]) -> Rhs<V, N>
    where
        C: Controller<N>,
    {
        if C::OUTLINE {
            V::rhs_outlined(self, t, s)
        } else {
            self.rhs_inline(t, s)
        }
    }

    #[inline(always)]
    pub(super) fn rhs_inline<const N: usize>(&self, t: V, s: &[V; N]) -> Rhs<V, N>
    where
        C: Controller<N>,
    {
        let x1 = s[0];
        let trig = Trig::new(x1, C::COSINES);
        // ∞ in every lane of the ideal plant's loop (`S` false).
        let a = self.ctrl.law(&self.k, s, &trig, self.conditions.u_max);
        let x = [s[0], s[1], s[2]];
        let (dx, u) = if S {
            self.conditions
                .plant_of(t, x, self.theta, a.u, trig.s01, trig.s1)
        } else {
            let plant = self.k.splat::<V>();
            (plant.plant_of(x, self.theta, a.u, trig.s01, trig.s1), a.u)
        };
        // At most SINGULAR_EPS (a NaN gain is not singular, as in `Controller::act`).
        let singular = a.gain.le(V::splat(SINGULAR_EPS));
        let mut ds = a.ds;
        ds[0] = dx[0];
        ds[1] = dx[1];
        ds[2] = dx[2];
        (ds, [x1, x1 * x1, u * u], singular)
    }
}

//! The lanes' vector state ([`LaneRegisters`]) and the helpers that read, write and test lanes.

use super::metrics::LaneMetrics;
use super::step_control::StepControl;

use super::loop_lanes::{LaneVector, LoopLanes};
use crate::conditions::Conditions;
use crate::controller::Controller;
use crate::integrate::Quad;
use crate::vector::{Mask, Vector};
use crate::{State, SINGULAR_EPS};

/// Lane `l` of each of `N` vectors. Plain loops: `array::map` and `from_fn` are not always
/// inlined, and outside the SIMD-built functions the intrinsics become calls.
#[inline(always)]
pub(super) fn lane_of<V: Vector, const N: usize>(v: &[V; N], l: usize) -> [f64; N] {
    let mut s = [0.0; N];
    for i in 0..N {
        s[i] = v[i].to_array()[l];
    }
    s
}

/// Sets lane `l` of each of `N` vectors to `s`.
#[inline(always)]
pub(super) fn set_lane_of<V: Vector, const N: usize>(v: &mut [V; N], l: usize, s: &[f64]) {
    for i in 0..N {
        v[i] = v[i].with_lane(l, s[i]);
    }
}

/// The state of lane `l`.
#[inline(always)]
pub(super) fn get_state<V: Vector, const N: usize>(v: &[V; N], l: usize) -> State<N> {
    State::from(lane_of(v, l))
}

#[inline(always)]
pub(super) fn get3<V: Vector>(v: &[V; 3], l: usize) -> Quad {
    Quad::from(lane_of(v, l))
}

/// `Σ c_j·v_j`, accumulated left to right like the scalar code's vector expressions.
#[inline(always)]
pub(super) fn lin<V: Vector, const N: usize>(terms: &[(&[V; N], f64)]) -> [V; N] {
    let mut out = [V::splat(0.0); N];
    for i in 0..N {
        let mut acc = terms[0].0[i] * V::splat(terms[0].1);
        for (v, c) in &terms[1..] {
            acc = acc + v[i] * V::splat(*c);
        }
        out[i] = acc;
    }
    out
}

/// `y + d·h` lane by lane.
#[inline(always)]
pub(super) fn step_by<V: Vector, const N: usize>(y: &[V; N], d: &[V; N], h: V) -> [V; N] {
    let mut out = *y;
    for i in 0..N {
        out[i] = y[i] + d[i] * h;
    }
    out
}

/// The lanes where some of the values is not within `limit` in magnitude (NaN never is).
#[inline(always)]
pub(super) fn beyond<V: Vector, const N: usize>(y: &[V; N], limit: f64) -> Mask {
    let limit = V::splat(limit);
    V::ALL & !y.iter().fold(V::ALL, |m, v| m & v.abs().le(limit))
}

/// Lanes where some of the values is not finite.
#[inline(always)]
pub(super) fn nonfinite_lanes<V: Vector, const N: usize>(y: &[V; N]) -> Mask {
    beyond(y, f64::MAX)
}

/// The lanes where some of the state's values is not finite; and those where the state is not OK
/// for the observer (`state_status(..) != Ok`: not finite, beyond `diverge_above`, or the
/// controller's input gain not above `SINGULAR_EPS`), computed from the registers without
/// gathering the states.
#[inline(always)]
pub(super) fn checked_lanes<V: Vector, const N: usize, C: Controller<N>, const S: bool>(
    sys: &LoopLanes<V, C, S>,
    y: &[V; N],
    diverge_above: f64,
) -> (Mask, Mask) {
    let gain = sys.ctrl.input_gain(&sys.k, y);
    // Not above: at most, or NaN.
    let low_gain = V::ALL & !V::splat(SINGULAR_EPS).lt(gain);
    let not_ok = beyond(y, diverge_above.min(f64::MAX)) | low_gain;
    (nonfinite_lanes(y), not_ok)
}

/// Lane `l` takes the conditions of one row; `limited` and `loaded` hold once any row loaded
/// has a limit or a load.
#[inline(always)]
pub(super) fn set_conditions_lane<V: Vector>(v: &mut Conditions<V>, l: usize, c: &Conditions) {
    let p = &mut v.plant;
    p.d0 = p.d0.with_lane(l, c.plant.d0);
    p.b0 = p.b0.with_lane(l, c.plant.b0);
    p.n0 = p.n0.with_lane(l, c.plant.n0);
    p.m0 = p.m0.with_lane(l, c.plant.m0);
    p.km0 = p.km0.with_lane(l, c.plant.km0);
    p.h0 = p.h0.with_lane(l, c.plant.h0);
    v.u_max = v.u_max.with_lane(l, c.u_max);
    for i in 0..3 {
        v.load[i] = v.load[i].with_lane(l, c.load[i]);
    }
    v.limited |= c.limited;
    v.loaded |= c.loaded;
}

/// The lanes' vector state, for an `N`-state closed loop.
pub(super) struct LaneRegisters<V, C, const N: usize, const S: bool> {
    pub(super) sys: LoopLanes<V, C, S>,
    /// The observers' metrics state.
    pub(super) w: LaneMetrics<V>,
    /// Time, steps and counts.
    pub(super) ctl: StepControl<V>,
    pub(super) y: [V; N],
    pub(super) q: [V; 3],
    pub(super) k: [[V; N]; 7],
    pub(super) g: [[V; 3]; 7],
}

impl<V: LaneVector, C, const N: usize, const S: bool> LaneRegisters<V, C, N, S> {
    /// The lanes of `lanes` move to the end of their step: state, first stage of the next
    /// step, quadratures and their derivatives.
    #[inline(always)]
    pub(super) fn advance(
        &mut self,
        lanes: Mask,
        y1: &[V; N],
        f1: &[V; N],
        q1: &[V; 3],
        g1: &[V; 3],
    ) {
        for i in 0..N {
            self.y[i] = self.y[i].blend(lanes, y1[i]);
            self.k[0][i] = self.k[0][i].blend(lanes, f1[i]);
        }
        for i in 0..3 {
            self.q[i] = self.q[i].blend(lanes, q1[i]);
            self.g[0][i] = self.g[0][i].blend(lanes, g1[i]);
        }
    }
}

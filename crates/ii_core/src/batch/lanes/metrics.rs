//! The observer's metrics state of every lane, in vector registers.
//!
//! Most steps end in an OK state with no output time inside and nothing happening between
//! their ends (no sign change of x1, no new overshoot, no crossing of the settling band):
//! `TrajectoryObserver::quiet_metrics` then decides the metrics from the ends alone. Here that
//! test and its update run for all lanes at once, with the same operations in the same order,
//! so each lane's metrics stay bit for bit the scalar observer's. Any other call of a lane's
//! observer goes through [`LaneMetrics::with_observer`], which hands the lane's state to the
//! observer for the call and takes it back after; a row's summary gets it through
//! [`LaneMetrics::lane`].

use crate::controller::Controller;
use crate::observe::{MetricsState, TrajectoryObserver, THIRD};
use crate::vector::{has, Mask, Vector};

pub(super) struct LaneMetrics<V> {
    x1_0: V,
    band: V,
    overshoot: V,
    u2_peak: V,
    iae: V,
    q0_prev: V,
    /// The time of `MetricsState::last_outside` in the lanes of `seen`.
    last_outside: V,
    seen: Mask,
}

impl<V: Vector> LaneMetrics<V> {
    pub(super) fn new() -> Self {
        let z = V::splat(0.0);
        LaneMetrics {
            x1_0: z,
            band: z,
            overshoot: z,
            u2_peak: z,
            iae: z,
            q0_prev: z,
            last_outside: z,
            seen: 0,
        }
    }

    /// Lane `l` takes the state `w`.
    #[inline(always)]
    pub(super) fn load(&mut self, l: usize, w: &MetricsState) {
        self.x1_0 = self.x1_0.with_lane(l, w.x1_0);
        self.band = self.band.with_lane(l, w.band);
        self.overshoot = self.overshoot.with_lane(l, w.overshoot);
        self.u2_peak = self.u2_peak.with_lane(l, w.u2_peak);
        self.iae = self.iae.with_lane(l, w.iae);
        self.q0_prev = self.q0_prev.with_lane(l, w.q0_prev);
        let bit = 1 << l;
        match w.last_outside {
            Some(t) => {
                self.last_outside = self.last_outside.with_lane(l, t);
                self.seen |= bit;
            }
            None => self.seen &= !bit,
        }
    }

    /// The state of lane `l`.
    #[inline(always)]
    pub(super) fn lane(&self, l: usize) -> MetricsState {
        MetricsState {
            x1_0: self.x1_0.to_array()[l],
            band: self.band.to_array()[l],
            last_outside: has(self.seen, l).then(|| self.last_outside.to_array()[l]),
            overshoot: self.overshoot.to_array()[l],
            u2_peak: self.u2_peak.to_array()[l],
            iae: self.iae.to_array()[l],
            q0_prev: self.q0_prev.to_array()[l],
        }
    }

    /// `f` on the observer of lane `l`, which holds the lane's state meanwhile.
    #[inline(always)]
    pub(super) fn with_observer<const N: usize, C: Controller<N>, R>(
        &mut self,
        l: usize,
        obs: &mut TrajectoryObserver<'_, C, N>,
        f: impl FnOnce(&mut TrajectoryObserver<'_, C, N>) -> R,
    ) -> R {
        obs.set_metrics_state(&self.lane(l));
        let r = f(obs);
        self.load(l, &obs.metrics_state());
        r
    }

    /// `TrajectoryObserver::quiet_metrics` in the lanes of `lanes`, for steps of length `h`
    /// ending at `t1`, with x1 `p0`, `p1` and its slope `f0`, `f1` at the ends and ∫x1 `q1` at
    /// the end: the lanes where it succeeded (and updated their state); the others are left
    /// unchanged for the observer's full treatment.
    ///
    /// A duplicate kept for speed: the observer keeps one trajectory's metrics state with an
    /// `Option` and branches, the lanes keep every lane's in registers with masks, so that a
    /// step in which nothing happens never gathers a lane's numbers; tests/lanes.rs keeps the
    /// two equal bit for bit.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn quiet(
        &mut self,
        lanes: Mask,
        t1: V,
        h: V,
        p0: V,
        p1: V,
        f0: V,
        f1: V,
        q1: V,
    ) -> Mask {
        let zero = V::splat(0.0);
        let (m0, m1) = (h * f0, h * f1);
        let third = V::splat(THIRD);
        let (b1, b2) = (p0 + m0 * third, p1 - m1 * third);
        let finite = (b1 - b2).abs().le(V::splat(f64::MAX));
        let lo = p0.min(p1).min(b1.min(b2));
        let hi = p0.max(p1).max(b1.max(b2));
        let one_sign = zero.lt(lo) | hi.lt(zero);
        let no_new_peak = (zero.lt(self.x1_0) & (-lo).le(self.overshoot))
            | (self.x1_0.lt(zero) & hi.le(self.overshoot));
        let at_zero = self.x1_0.le(zero) & zero.le(self.x1_0);
        let outside = self.band.lt(p1.abs());
        let band_decided = outside | (lo.abs().le(self.band) & hi.abs().le(self.band));
        let quiet = lanes & finite & one_sign & (no_new_peak | at_zero) & band_decided;
        self.iae = self.iae.blend(quiet, self.iae + (q1 - self.q0_prev).abs());
        self.q0_prev = self.q0_prev.blend(quiet, q1);
        let out = quiet & outside;
        self.last_outside = self.last_outside.blend(out, t1);
        self.seen |= out;
        quiet
    }

    /// The largest u² so far, in the lanes of `lanes`, after a step with `u2_0`, `u2_1` at
    /// its ends (as `Observer::step` of `TrajectoryObserver`).
    #[inline(always)]
    pub(super) fn peak_u2(&mut self, lanes: Mask, u2_0: V, u2_1: V) {
        self.u2_peak = self.u2_peak.blend(lanes, self.u2_peak.max(u2_0.max(u2_1)));
    }
}

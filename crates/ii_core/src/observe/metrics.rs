//! The metrics of the model specification §6: their names, their state along a trajectory
//! and its update from each step's cubic Hermite interpolant of x1.

use super::cubic::{hull, monotone, Cubic, CROSSING_TOL, ROOT_TOL};
use super::TrajectoryObserver;
use crate::controller::Controller;

/// The per-trajectory metrics of the model specification §6, in its order: the fields of
/// [`super::RowSummary`] after the step counters, and the names the bindings export.
pub const METRICS: [&str; 7] = [
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
];

/// The metrics' state of a trajectory, which the lane path keeps in vector registers between
/// the steps that need the observer itself (see [`TrajectoryObserver::metrics_state`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct MetricsState {
    pub x1_0: f64,
    /// Half-width of the settling band around 0.
    pub band: f64,
    /// Last time |x1| was outside the settling band (None: never).
    pub last_outside: Option<f64>,
    /// Largest excursion of x1 to the side opposite x1(0).
    pub overshoot: f64,
    /// The largest u² so far: its square root at the end is the largest |u| (the root is
    /// monotone and correctly rounded), without a root per step.
    pub u2_peak: f64,
    /// ∫|x1| so far, and the signed quadrature ∫x1 at the previous step's end.
    pub iae: f64,
    pub q0_prev: f64,
}

impl<const N: usize, C: Controller<N>> TrajectoryObserver<'_, C, N> {
    /// Opposite-side excursion relative to x1(0) (positive when past zero).
    #[inline]
    fn excursion(&self, x1: f64) -> f64 {
        if self.m.x1_0 > 0.0 {
            -x1
        } else {
            x1
        }
    }

    /// The metrics' update for a step in which nothing can happen between its ends; `false`,
    /// changing nothing, when something might.
    ///
    /// On [0, 1] the cubic Hermite interpolant is the Bernstein polynomial with control points
    /// `p0`, `p0 + m0/3`, `p1 − m1/3`, `p1`, and stays within their range (the convex hull
    /// property). When that range rules out a sign change, an excursion to the side opposite
    /// x1(0) beyond the largest so far and a crossing of the settling band inside the step,
    /// the end values decide every metric. A non-finite control point decides nothing.
    #[inline(always)]
    fn quiet_metrics(&mut self, t1: f64, p0: f64, p1: f64, m0: f64, m1: f64, q1_0: f64) -> bool {
        let Some((lo, hi)) = hull(p0, p1, m0, m1) else {
            return false;
        };
        let one_sign = lo > 0.0 || hi < 0.0;
        // No excursion past the largest one so far (which is >= 0): overshoot cannot change.
        let no_new_peak = (self.m.x1_0 > 0.0 && -lo <= self.m.overshoot)
            || (self.m.x1_0 < 0.0 && hi <= self.m.overshoot);
        let outside = p1.abs() > self.m.band;
        let band_decided = outside || (lo.abs() <= self.m.band && hi.abs() <= self.m.band);
        if !(one_sign && (no_new_peak || self.m.x1_0 == 0.0) && band_decided) {
            return false;
        }
        self.m.iae += (q1_0 - self.m.q0_prev).abs();
        self.m.q0_prev = q1_0;
        if outside {
            self.m.last_outside = Some(t1);
        }
        true
    }

    /// Updates overshoot, IAE and settling time from the x1-component of a step (x1 `p0`,
    /// `p1` and slope `f0`, `f1` at its ends, ∫x1 `q1_0` at its end), using its cubic
    /// Hermite interpolant so that extrema and band crossings inside a step are not missed.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn metrics(
        &mut self,
        t0: f64,
        t1: f64,
        p0: f64,
        p1: f64,
        f0: f64,
        f1: f64,
        q1_0: f64,
    ) {
        let h = t1 - t0;
        let (m0, m1) = (h * f0, h * f1);
        if !self.quiet_metrics(t1, p0, p1, m0, m1, q1_0) {
            self.full_metrics(t0, t1, p0, p1, m0, m1, q1_0);
        }
    }

    /// [`Self::metrics`] for a step in which something might happen.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    pub(crate) fn full_metrics(
        &mut self,
        t0: f64,
        t1: f64,
        p0: f64,
        p1: f64,
        m0: f64,
        m1: f64,
        q1_0: f64,
    ) {
        let h = t1 - t0;

        let cubic = Cubic {
            a: 2.0 * p0 + m0 - 2.0 * p1 + m1,
            b: -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
            c: m0,
            d: p0,
        };
        // Candidate points in increasing order: start, interior extrema (none to look for
        // where the cubic is monotone), end.
        let mut pts = [0.0f64; 4];
        let mut n = 0;
        pts[n] = 0.0;
        n += 1;
        if !monotone(p0, p1, m0, m1) {
            for e in cubic.extrema() {
                pts[n] = e;
                n += 1;
            }
        }
        pts[n] = 1.0;
        n += 1;
        let pts = &pts[..n];
        let mut at = [0.0f64; 4];
        for (v, &s) in at.iter_mut().zip(pts) {
            *v = cubic.at(s);
        }
        let at = &at[..n];

        if self.m.x1_0 != 0.0 {
            for &v in at {
                self.m.overshoot = self.m.overshoot.max(self.excursion(v));
            }
        }

        // IAE: the signed quadrature of x1 is 5th-order accurate, and its magnitude is the
        // step's ∫|x1| unless x1 changes sign inside the step. There |x1| has a kink that no
        // quadrature rule resolves, so integrate |cubic| piecewise between its roots instead.
        let signed = q1_0 - self.m.q0_prev;
        self.m.q0_prev = q1_0;
        let mut roots = [0.0f64; 3];
        let mut n_roots = 0;
        for j in 1..n {
            let (va, vb) = (at[j - 1], at[j]);
            if (va < 0.0 && vb > 0.0) || (va > 0.0 && vb < 0.0) {
                // ∫p is stationary at a root: a root within δ moves the integral by O(δ²).
                roots[n_roots] = cubic.solve((pts[j - 1], va), (pts[j], vb), 0.0, ROOT_TOL);
                n_roots += 1;
            }
        }
        if n_roots == 0 {
            self.m.iae += signed.abs();
        } else {
            let mut a = 0.0;
            for &r in roots[..n_roots].iter().chain(std::iter::once(&1.0)) {
                self.m.iae += (cubic.integral(r) - cubic.integral(a)).abs() * h;
                a = r;
            }
        }

        let band = self.m.band;
        if p1.abs() > band {
            self.m.last_outside = Some(t1);
            return;
        }
        // Ends inside: find the last candidate outside; the crossing lies before the next one,
        // where p (monotone in between) meets the band edge on the side it was outside.
        if let Some(i) = at.iter().rposition(|v| v.abs() > band) {
            let edge = if at[i] > 0.0 { band } else { -band };
            let s = cubic.solve((pts[i], at[i]), (pts[i + 1], at[i + 1]), edge, CROSSING_TOL);
            self.m.last_outside = Some(t0 + s * h);
        }
    }
}

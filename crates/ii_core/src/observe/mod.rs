//! The per-trajectory observer: failure detection, the metrics of the model specification §6
//! and sampling at the requested output times, written straight into the caller's buffers.

use crate::cancel::{Cancel, POLL_EVERY};

use crate::closed_loop::ClosedLoop;
use crate::controller::Controller;
use crate::integrate::{Flow, Observer, Outcome, StepView};
use crate::{State, Status, SINGULAR_EPS};

mod cubic;

pub(crate) use cubic::THIRD;
use cubic::{hull, monotone, Cubic, CROSSING_TOL, ROOT_TOL};

/// The per-trajectory metrics of the model specification §6, in its order: the fields of
/// [`RowSummary`] after the step counters, and the names the bindings export.
pub const METRICS: [&str; 7] = [
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
];

/// The summary of one trajectory (one row of the batch outputs); its metrics are [`METRICS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowSummary<const N: usize> {
    pub status: Status,
    pub t_reached: f64,
    pub state_final: [f64; N],
    pub n_steps: u64,
    pub n_rejected: u64,
    pub n_rhs: u64,
    /// Jacobians and LU factorisations (implicit methods; zero for the explicit ones).
    pub n_jac: u64,
    pub n_lu: u64,
    pub settling_time: f64,
    pub overshoot: f64,
    pub iae: f64,
    pub ise: f64,
    pub u_energy: f64,
    pub u_peak: f64,
    pub est_error: f64,
    /// The controller's estimate of the load torque d0 at `state_final`
    /// ([`crate::controller::Controller::load_estimate`]; NaN where it estimates none).
    pub load_estimate: f64,
}

/// The status of a closed-loop state on its own (no integration involved), with the
/// controller's input gain `gain` there.
#[inline]
pub fn state_status<const N: usize>(s: &State<N>, gain: f64, diverge_above: f64) -> Status {
    // One pass without early exits: this runs after every step.
    let (mut finite, mut beyond) = (true, false);
    for i in 0..N {
        let a = s[i].abs();
        finite &= a.is_finite();
        beyond |= a > diverge_above;
    }
    if !finite {
        Status::NonFinite
    } else if beyond {
        Status::Diverged
    } else if gain <= SINGULAR_EPS {
        Status::SingularInput
    } else {
        Status::Ok
    }
}

/// The observer of one trajectory of the `N`-state closed loop of controller `C`.
pub struct TrajectoryObserver<'a, C, const N: usize> {
    sys: &'a ClosedLoop<C>,
    diverge_above: f64,
    t_eval: &'a [f64],
    next_sample: usize,
    /// `len(t_eval) × N` states, row-major; left untouched (NaN) after a failure.
    states_out: &'a mut [f64],
    /// `len(t_eval)` inputs.
    u_out: &'a mut [f64],
    cancel: Option<&'a Cancel<'a>>,
    /// Steps to the next poll of `cancel`.
    countdown: u32,
    m: MetricsState,
}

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

impl<'a, const N: usize, C: Controller<N>> TrajectoryObserver<'a, C, N> {
    /// The metrics' state, for a caller that updates it itself on steps in which
    /// `quiet_metrics` would succeed (the lane path, for steps ending in an OK state with no
    /// output time inside) and hands it back with [`Self::set_metrics_state`] before any other call.
    pub(crate) fn metrics_state(&self) -> MetricsState {
        self.m
    }

    pub(crate) fn set_metrics_state(&mut self, w: &MetricsState) {
        self.m = *w;
    }

    /// The cancel check that ends [`Observer::step`]: whether the row should stop here.
    #[inline(always)]
    pub(crate) fn cancelled(&mut self) -> bool {
        match self.cancel {
            Some(c) => c.should_stop(&mut self.countdown),
            None => false,
        }
    }

    pub fn new(
        sys: &'a ClosedLoop<C>,
        diverge_above: f64,
        t_eval: &'a [f64],
        states_out: &'a mut [f64],
        u_out: &'a mut [f64],
        cancel: Option<&'a Cancel<'a>>,
    ) -> Self {
        TrajectoryObserver {
            sys,
            diverge_above,
            t_eval,
            next_sample: 0,
            states_out,
            u_out,
            cancel,
            countdown: POLL_EVERY,
            m: MetricsState {
                x1_0: 0.0,
                band: 1e-3,
                last_outside: None,
                overshoot: 0.0,
                u2_peak: 0.0,
                iae: 0.0,
                q0_prev: 0.0,
            },
        }
    }

    /// The controller's input gain at `s`.
    #[inline(always)]
    fn gain(&self, s: &State<N>) -> f64 {
        self.sys.ctrl.input_gain(&self.sys.k, &(*s).into())
    }

    /// The next requested output time not yet written, if any.
    pub fn next_sample_time(&self) -> Option<f64> {
        self.t_eval.get(self.next_sample).copied()
    }

    fn record(&mut self, s: &State<N>) {
        let j = self.next_sample;
        // A sample is a whole state or nothing: an interpolant with a non-finite slope in it
        // (the step on which a row fails) can give partly finite garbage.
        if s.iter().all(|v| v.is_finite()) {
            self.states_out[N * j..N * j + N].copy_from_slice(s.as_slice());
            self.u_out[j] = self.sys.control(s).unwrap_or(f64::NAN);
        } else {
            self.states_out[N * j..N * j + N].fill(f64::NAN);
            self.u_out[j] = f64::NAN;
        }
        self.next_sample += 1;
    }

    /// Samples every requested time up to `t1` (inclusive or not) from the step's interpolant.
    fn sample(&mut self, step: &StepView<'_, N>, inclusive: bool) {
        while let Some(&t) = self.t_eval.get(self.next_sample) {
            if t > step.t1 || (!inclusive && t == step.t1) {
                break;
            }
            let y = step.eval(t);
            self.record(&y);
        }
    }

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
    fn metrics(&mut self, t0: f64, t1: f64, p0: f64, p1: f64, f0: f64, f1: f64, q1_0: f64) {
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

    /// The row summary once the integrator has finished.
    pub fn finish(self, out: &Outcome<N>) -> RowSummary<N> {
        let s = out.y;
        let ok = out.status.is_ok();
        let settling_time = if ok && s[0].abs() <= self.m.band {
            self.m.last_outside.unwrap_or(0.0)
        } else {
            f64::NAN
        };
        let overshoot = if self.m.x1_0 == 0.0 {
            0.0
        } else {
            self.m.overshoot.max(0.0) / self.m.x1_0.abs()
        };
        // Scaled so that a huge (but finite) error does not overflow when squared.
        let e = self.sys.ctrl.estimate(&self.sys.k, &s) - self.sys.theta;
        let m = e.amax();
        let est_error = if m == 0.0 || !m.is_finite() {
            m
        } else {
            m * (e / m).norm()
        };
        RowSummary {
            status: out.status,
            t_reached: out.t,
            state_final: s.into(),
            n_steps: out.n_steps,
            n_rejected: out.n_rejected,
            n_rhs: out.n_rhs,
            n_jac: out.n_jac,
            n_lu: out.n_lu,
            settling_time,
            overshoot,
            iae: self.m.iae,
            ise: nonnegative(out.q[1]),
            u_energy: nonnegative(out.q[2]),
            u_peak: self.m.u2_peak.sqrt(),
            est_error,
            load_estimate: self.sys.ctrl.load_estimate(&self.sys.k, &s),
        }
    }
}

impl<const N: usize, C: Controller<N>> Observer<N> for TrajectoryObserver<'_, C, N> {
    fn start(&mut self, t0: f64, y0: &State<N>) -> Flow {
        let s = *y0;
        self.m.x1_0 = s[0];
        self.m.band = (0.02 * s[0].abs()).max(1e-3);
        if s[0].abs() > self.m.band {
            self.m.last_outside = Some(t0);
        }
        // The initial state is data even when the run cannot leave it.
        while self.t_eval.get(self.next_sample) == Some(&t0) {
            self.record(y0);
        }
        match state_status(&s, self.gain(&s), self.diverge_above) {
            Status::Ok => Flow::Continue,
            status => Flow::Stop(status),
        }
    }

    fn step(&mut self, step: &StepView<'_, N>) -> Flow {
        let status = state_status(step.y1, self.gain(step.y1), self.diverge_above);
        self.sample(step, status == Status::Ok);
        // Metrics cover [0, t_reached], the failing step included, like the quadratures.
        self.metrics(
            step.t0, step.t1, step.y0[0], step.y1[0], step.f0[0], step.f1[0], step.q1[0],
        );
        // f0 of the first step is the initial point's; later f0s repeat the previous f1.
        self.m.u2_peak = self.m.u2_peak.max(step.g0[2].max(step.g1[2]));
        if status != Status::Ok {
            return Flow::Stop(status);
        }
        if self.cancelled() {
            return Flow::Cancel;
        }
        Flow::Continue
    }
}

/// The integral of a nonnegative integrand, which cannot be negative. Dormand–Prince's
/// quadrature has a negative weight, and can leave a negative sum by rounding (seen with
/// subnormal integrands, about -1e-307) or where the integrand varies too fast within a step
/// (the quadratures are not part of the error norm); 0 is then the nearest possible value.
/// NaN stays NaN.
fn nonnegative(q: f64) -> f64 {
    if q <= 0.0 {
        0.0
    } else {
        q
    }
}

//! The per-trajectory observer: failure detection, the metrics of the model specification §6
//! and sampling at the requested output times, written straight into the caller's buffers.

use crate::cancel::{Cancel, POLL_EVERY};

use crate::closed_loop::ClosedLoop;
use crate::controller::Controller;
use crate::integrate::{Flow, Observer, Outcome, StepView};
use crate::{State, Status, SINGULAR_EPS};

mod cubic;
mod metrics;

pub(crate) use cubic::THIRD;
pub(crate) use metrics::MetricsState;
pub use metrics::METRICS;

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

//! What a busy lane keeps outside the registers (its row and observer), what a chunk of rows
//! shares, and how a row starts and ends.

use crate::batch::spec::{BatchInputs, BatchSpec};

use super::step_control::StepControl;

use super::loop_lanes::LaneVector;
use super::registers::{get3, get_state};
use crate::batch::output::RowResult;
use crate::cancel::Cancel;
use crate::closed_loop::ClosedLoop;
use crate::controller::Controller;
use crate::integrate::auto::Accepted;
use crate::integrate::{Auto, Counters, Dopri5, Observer, OdeSystem, Outcome, Quad};
use crate::observe::TrajectoryObserver;
use crate::vector::{Mask, MAX_LANES};
use crate::{State, Status};

/// What a busy lane keeps outside the registers: its row and the row's observer.
pub(super) struct Lane<'a, C, const N: usize> {
    pub(super) row: usize,
    pub(super) obs: TrajectoryObserver<'a, C, N>,
}

/// Everything a chunk of rows shares.
pub(super) struct Chunk<'a, 'b, C> {
    pub(super) spec: &'a BatchSpec,
    pub(super) max_steps: u64,
    pub(super) inputs: &'a BatchInputs<'b>,
    pub(super) systems: &'a [ClosedLoop<C>],
    pub(super) first_row: usize,
    pub(super) cancel: Option<&'a Cancel<'a>>,
}

pub(super) enum Started<'a, C, const N: usize> {
    Running {
        lane: Lane<'a, C, N>,
        c: Counters,
        /// Dormand–Prince: the initial step.
        h: f64,
        y0: State<N>,
        f0: State<N>,
        g0: Quad,
    },
    Done(Option<RowResult<N>>),
}

/// How a lane's row left the lanes: ended with an outcome, or handed over to the scalar
/// "auto" at an accepted point where its stiffness test fired.
pub(super) enum Ending<const N: usize> {
    Done(Outcome<N>),
    Stiff(Accepted<N>),
}

impl<'a, C> Chunk<'a, '_, C> {
    pub(super) fn row_start<const N: usize>(&self, r: usize) -> State<N>
    where
        C: Controller<N>,
    {
        let i = self.first_row + r;
        let x = &self.inputs.x0[3 * i..3 * i + 3];
        let th = &self.inputs.theta_hat0[3 * i..3 * i + 3];
        let sys = &self.systems[r];
        sys.ctrl.initial_state(
            &sys.k,
            &[x[0], x[1], x[2]],
            &[th[0], th[1], th[2]],
            sys.conditions.u_max,
        )
    }

    pub(super) fn finish<const N: usize>(
        lane: Lane<'a, C, N>,
        out: Outcome<N>,
    ) -> Option<RowResult<N>>
    where
        C: Controller<N>,
    {
        if out.cancelled {
            None
        } else {
            Some(RowResult {
                summary: lane.obs.finish(&out),
                n_switch: out.n_switch,
            })
        }
    }

    /// The rest of a row the lanes handed over at `at`, where its stiffness test fired: the
    /// scalar "auto" from there, with the lane's observer (its metrics state restored).
    /// Never inlined: the chunk runners are built once per SIMD width and the scalar
    /// integrators (Rodas5P's dual-number Jacobians among them) would be built into each;
    /// out of line they are the scalar path's own code.
    #[inline(never)]
    pub(super) fn resume_stiff<const N: usize>(
        &self,
        mut lane: Lane<'a, C, N>,
        at: Accepted<N>,
        auto: &Auto,
    ) -> Option<RowResult<N>>
    where
        C: Controller<N>,
    {
        let sys = &self.systems[lane.row];
        let (t_final, max_steps) = (self.spec.t_final, self.max_steps);
        let out = auto.resume_stiff(sys, at, t_final, max_steps, &mut lane.obs);
        Self::finish(lane, out)
    }

    /// Starts row `r`: the observer's look at the initial point, the first evaluation and, for
    /// Dormand–Prince, the initial step, all as the scalar integrators do them.
    pub(super) fn start<const N: usize>(
        &self,
        r: usize,
        states: &'a mut [f64],
        u: &'a mut [f64],
        dopri: Option<&Dopri5>,
    ) -> Started<'a, C, N>
    where
        C: Controller<N>,
    {
        let sys = &self.systems[r];
        let mut obs = TrajectoryObserver::new(
            sys,
            self.spec.diverge_above,
            &self.spec.t_eval,
            states,
            u,
            self.cancel,
        );
        let y0 = self.row_start(r);
        let mut c = Counters::default();
        let q0 = Quad::zeros();
        let lane = |obs| Lane { row: r, obs };
        if let Some(out) = c.flow(obs.start(0.0, &y0), 0.0, y0, q0) {
            return Started::Done(Self::finish(lane(obs), out));
        }
        c.n_rhs += 1;
        let Ok((f0, g0)) = sys.rhs_quad(0.0, &y0) else {
            let out = c.outcome(Status::SingularInput, 0.0, y0, q0);
            return Started::Done(Self::finish(lane(obs), out));
        };
        if dopri.is_some() && !f0.iter().all(|v| v.is_finite()) {
            let out = c.outcome(Status::NonFinite, 0.0, y0, q0);
            return Started::Done(Self::finish(lane(obs), out));
        }
        let h = match dopri {
            Some(d) => d.initial_step(sys, 0.0, &y0, &f0, self.spec.t_final, &mut c),
            None => 0.0,
        };
        Started::Running {
            lane: lane(obs),
            c,
            h,
            y0,
            f0,
            g0,
        }
    }
}

/// The rows in the lanes, outside the registers: each busy lane's row and observer, and the
/// lanes whose rows ended in the current round, with their outcomes (kept across rounds so
/// that a round does not build and return this large array each time).
pub(super) struct LaneRows<'a, C, const N: usize> {
    pub(super) busy: [Option<Lane<'a, C, N>>; MAX_LANES],
    pub(super) ended: [Option<(Lane<'a, C, N>, Ending<N>)>; MAX_LANES],
}

impl<'a, C, const N: usize> LaneRows<'a, C, N> {
    pub(super) fn new() -> Self {
        LaneRows {
            busy: std::array::from_fn(|_| None),
            ended: std::array::from_fn(|_| None),
        }
    }

    /// The observer of busy lane `l`.
    #[inline(always)]
    pub(super) fn observer(&mut self, l: usize) -> &mut TrajectoryObserver<'a, C, N> {
        &mut self.busy[l].as_mut().expect("an observed lane is busy").obs
    }

    /// Ends the row of lane `l` with `out`: the lane's bit.
    #[inline(always)]
    pub(super) fn end(&mut self, l: usize, out: Outcome<N>) -> Mask {
        let lane = self.busy[l].take().expect("an ending lane is busy");
        self.ended[l] = Some((lane, Ending::Done(out)));
        1 << l
    }

    /// Hands the row of lane `l` over to the scalar "auto" at the accepted point `at`: the
    /// lane's bit.
    #[inline(always)]
    pub(super) fn hand_over(&mut self, l: usize, at: Accepted<N>) -> Mask {
        let lane = self.busy[l].take().expect("a stiff lane is busy");
        self.ended[l] = Some((lane, Ending::Stiff(at)));
        1 << l
    }

    /// Ends the row of lane `l` with `status` where the lane stands: at its time, with the
    /// state `y` and quadratures `q` of the step's start.
    #[inline(always)]
    pub(super) fn end_in_place<V: LaneVector>(
        &mut self,
        ctl: &StepControl<V>,
        y: &[V; N],
        q: &[V; 3],
        l: usize,
        status: Status,
    ) -> Mask {
        let out = ctl
            .counters(l)
            .outcome(status, ctl.time(l), get_state(y, l), get3(q, l));
        self.end(l, out)
    }
}

//! The step control of every lane: time, step size, counters and the integrator's flags,
//! kept in vector registers and lane arrays so that a round decides every lane's step with a
//! few vector operations instead of a branchy pass over the lanes.
//!
//! The operations are the scalar integrators' own, lane by lane and in the same order
//! (comparisons become masks, branches become blends), so a lane's step sizes and counts
//! stay bit for bit those of `Dopri5::integrate` and `Rk4::integrate`.

use crate::integrate::auto::StiffnessTest;
use crate::integrate::Counters;
use crate::vector::{Mask, Vector, MAX_LANES};

/// `a[l] += by` in the lanes of `lanes`, without a branch per lane.
#[inline(always)]
pub(super) fn add_where(a: &mut [u64; MAX_LANES], lanes: Mask, by: u64) {
    for (l, v) in a.iter_mut().enumerate() {
        *v += by * u64::from(lanes >> l & 1);
    }
}

pub(super) struct StepControl<V> {
    /// The lanes with a row in progress.
    pub busy: Mask,
    /// Each lane's time.
    pub t: V,
    /// Dormand–Prince: the step to attempt next.
    pub h: V,
    /// The next output time of each lane's row (+∞ when it has none left).
    pub next_sample: V,
    /// Dormand–Prince: lanes whose last attempt was rejected.
    pub last_rejected: Mask,
    /// Dormand–Prince: lanes whose last rejection came from a singular input gain, and those
    /// where it came from a non-finite value (any other cause: the error norm). They name the
    /// status if the step then falls below its floor.
    pub singular: Mask,
    pub nonfinite: Mask,
    pub n_steps: [u64; MAX_LANES],
    pub n_rejected: [u64; MAX_LANES],
    pub n_rhs: [u64; MAX_LANES],
    /// RK4: index of each lane's next step.
    pub i: [u64; MAX_LANES],
    /// "auto": each lane's count of DOPRI5's stiffness test.
    pub stiffness: [StiffnessTest; MAX_LANES],
}

impl<V: Vector> StepControl<V> {
    pub(super) fn new() -> Self {
        let z = V::splat(0.0);
        StepControl {
            busy: 0,
            t: z,
            h: z,
            next_sample: z,
            last_rejected: 0,
            singular: 0,
            nonfinite: 0,
            n_steps: [0; MAX_LANES],
            n_rejected: [0; MAX_LANES],
            n_rhs: [0; MAX_LANES],
            i: [0; MAX_LANES],
            stiffness: [StiffnessTest::default(); MAX_LANES],
        }
    }

    /// Lane `l` starts a row at time 0 with counts `c`, first step `h` (Dormand–Prince) and
    /// next output time `next_sample`.
    #[inline(always)]
    pub(super) fn load(&mut self, l: usize, c: &Counters, h: f64, next_sample: Option<f64>) {
        let bit: Mask = 1 << l;
        self.busy |= bit;
        self.t = self.t.with_lane(l, 0.0);
        self.h = self.h.with_lane(l, h);
        self.set_next_sample(l, next_sample);
        self.last_rejected &= !bit;
        self.singular &= !bit;
        self.nonfinite &= !bit;
        self.n_steps[l] = c.n_steps;
        self.n_rejected[l] = c.n_rejected;
        self.n_rhs[l] = c.n_rhs;
        self.i[l] = 1;
        self.stiffness[l] = StiffnessTest::default();
    }

    #[inline(always)]
    pub(super) fn set_next_sample(&mut self, l: usize, t: Option<f64>) {
        self.next_sample = self.next_sample.with_lane(l, t.unwrap_or(f64::INFINITY));
    }

    /// The counts of lane `l`.
    #[inline(always)]
    pub(super) fn counters(&self, l: usize) -> Counters {
        Counters {
            n_steps: self.n_steps[l],
            n_rejected: self.n_rejected[l],
            n_rhs: self.n_rhs[l],
            ..Counters::default()
        }
    }

    /// The time of lane `l`.
    #[inline(always)]
    pub(super) fn time(&self, l: usize) -> f64 {
        self.t.to_array()[l]
    }

    /// The busy lanes whose attempts (steps and rejections) have used up `max_steps`.
    #[inline(always)]
    pub(super) fn out_of_attempts(&self, max_steps: u64) -> Mask {
        let mut m: Mask = 0;
        for l in 0..V::N {
            m |= Mask::from(self.n_steps[l] + self.n_rejected[l] >= max_steps) << l;
        }
        m & self.busy
    }

    /// The busy lanes whose steps have used up `max_steps` (RK4 rejects nothing).
    #[inline(always)]
    pub(super) fn out_of_steps(&self, max_steps: u64) -> Mask {
        let mut m: Mask = 0;
        for l in 0..V::N {
            m |= Mask::from(self.n_steps[l] >= max_steps) << l;
        }
        m & self.busy
    }
}

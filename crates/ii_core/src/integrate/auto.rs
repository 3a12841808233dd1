//! Method "auto": Dormand–Prince 5(4) that hands a row to Rodas5P where the row turns stiff,
//! and back where the stiffness ends.
//!
//! **Stiff** (Hairer & Wanner, *Solving ODEs II*, §IV.2, and their DOPRI5): after every
//! accepted Dormand–Prince step of length `h`, `ρ = ‖k7 − k6‖ / ‖y7 − y6‖` estimates the
//! dominant eigenvalue's modulus from the last two stages, whose nodes coincide (`c6 = c7 =
//! 1`). Where `h·ρ` exceeds [`STIFF_H_RHO`] the step is held at the edge of the method's
//! stability region (its real interval ends near −3.3) rather than by accuracy. After
//! [`STIFF_STEPS`] such steps, not interrupted by [`CALM_RESET`] consecutive steps below the
//! threshold, the row switches to Rodas5P at the end of the step, with the step Dormand–Prince
//! would have taken next.
//!
//! **Not stiff any more**: after every accepted Rodas5P step, the next step `h` and the new
//! point's Jacobian `J` give `h·ρ̂`, with `ρ̂` the spectral radius of `J` estimated by
//! [`POWER_STEPS`] steps of the power method ([`spectral_radius`]). After [`CALM_STEPS`]
//! consecutive steps with `h·ρ̂ ≤` [`BACK_H_RHO`] the row switches back, with that step. The
//! threshold is half the stiff one: inside the left half disk of radius 1.625 Dormand–Prince's
//! amplification factor stays within 1 + 0.006 (its real stability interval ends near −3.3),
//! and the gap keeps a row from switching to and fro. (The norm `‖J‖∞`, a strict bound on
//! `ρ`, is no test: on "ii_ext" with default gains after its transient, `ρ(J) ≈ 20` and
//! `‖J‖∞ ≈ 230`, and the row would stay on Rodas5P to its end.)
//!
//! Each switch is counted (`n_switch`). The counters, the step budget (attempts of either
//! method) and the statuses are those of the row as a whole; every step reports its own
//! method's dense output.

use super::dopri5::tableau::A;
use super::dopri5::{accepted_factor, quad_step};
use super::guard::{next_attempt, Fault};
use super::linearize::{linearize, Field, Linearization};
use super::{
    all_finite, overflowed, Counters, Dense, Dopri5, Observer, OdeSystem, Outcome, Quad, Rodas5p,
    StepView,
};
use crate::Status;
use nalgebra::SVector;

/// `h·ρ` above which a Dormand–Prince step counts as limited by stability (DOPRI5's value).
pub const STIFF_H_RHO: f64 = 3.25;
/// Steps above [`STIFF_H_RHO`] that make a row stiff (DOPRI5's value).
pub const STIFF_STEPS: u32 = 15;
/// Consecutive steps below [`STIFF_H_RHO`] that clear the count of stiff steps (DOPRI5's).
pub const CALM_RESET: u32 = 6;
/// `h·ρ̂` at or below which a Rodas5P step would be stable for Dormand–Prince.
pub const BACK_H_RHO: f64 = STIFF_H_RHO / 2.0;
/// Consecutive Rodas5P steps at or below [`BACK_H_RHO`] that end the stiffness.
pub const CALM_STEPS: u32 = 15;

/// Dormand–Prince switching to Rodas5P and back, with the settings both take.
#[derive(Clone, Copy, Debug)]
pub struct Auto {
    pub rtol: f64,
    pub atol: f64,
    /// The floor on the step, as [`Dopri5::min_step`].
    pub min_step: f64,
    /// Initial step; `None` for the automatic choice (Dormand–Prince's).
    pub h0: Option<f64>,
}

/// `h·ρ` of an accepted Dormand–Prince step of length `h` from `y` to `y1` with stages `k`:
/// `ρ = ‖k7 − k6‖ / ‖y7 − y6‖`, with `y6` the sixth stage's argument as the step formed it;
/// zero where the two arguments coincide.
#[inline(always)]
pub fn h_rho<const N: usize>(
    k: &[SVector<f64, N>; 7],
    y: &SVector<f64, N>,
    y1: &SVector<f64, N>,
    h: f64,
) -> f64 {
    let y6 = y
        + (k[0] * A[5][0] + k[1] * A[5][1] + k[2] * A[5][2] + k[3] * A[5][3] + k[4] * A[5][4]) * h;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..N {
        let dk = k[6][i] - k[5][i];
        let dy = y1[i] - y6[i];
        num += dk * dk;
        den += dy * dy;
    }
    if den > 0.0 {
        h * (num / den).sqrt()
    } else {
        0.0
    }
}

/// The count of DOPRI5's stiffness test over the accepted Dormand–Prince steps.
#[derive(Clone, Copy, Debug, Default)]
pub struct StiffnessTest {
    stiff: u32,
    calm: u32,
}

impl StiffnessTest {
    /// Counts an accepted step with `h·ρ = h_rho`; true when the row is now stiff.
    #[inline(always)]
    pub fn accepted(&mut self, h_rho: f64) -> bool {
        if h_rho > STIFF_H_RHO {
            self.calm = 0;
            self.stiff += 1;
        } else {
            self.calm += 1;
            if self.calm == CALM_RESET {
                self.stiff = 0;
            }
        }
        self.stiff >= STIFF_STEPS
    }
}

/// Steps of the power method in [`spectral_radius`].
pub const POWER_STEPS: usize = 8;

/// An estimate of the spectral radius of `j`: the mean growth `(‖jᵏv‖/‖v‖)^(1/k)` over
/// [`POWER_STEPS`] steps from `v = (1, …, 1)`. It tends to `ρ(j)` from above as `k` grows,
/// for a dominant pair of complex eigenvalues too; on the "ii_ext" loop's Jacobians it is
/// within +20 % (ρ ≈ 20) to +50 % (ρ ≈ 2.6·10⁴) of the true radius. Zero where `jᵏv`
/// vanishes, infinite where it overflows or is not finite.
pub fn spectral_radius<const N: usize>(j: &[[f64; N]; N]) -> f64 {
    let mut v = [1.0; N];
    let mut log_growth = 0.0;
    for _ in 0..POWER_STEPS {
        let w: [f64; N] = std::array::from_fn(|r| (0..N).map(|c| j[r][c] * v[c]).sum());
        let norm = |x: &[f64; N]| x.iter().map(|a| a * a).sum::<f64>().sqrt();
        let (nw, nv) = (norm(&w), norm(&v));
        if nw == 0.0 {
            return 0.0;
        }
        if !nw.is_finite() {
            return f64::INFINITY;
        }
        log_growth += (nw / nv).ln();
        v = w.map(|a| a / nw);
    }
    (log_growth / POWER_STEPS as f64).exp()
}

/// Where the row is: on Dormand–Prince's stages, or on Rodas5P's linearization with the
/// count of steps that would be stable for Dormand–Prince.
enum Phase<const N: usize> {
    Explicit(StiffnessTest),
    Implicit(Linearization<N>, u32),
}

impl Auto {
    pub fn new(rtol: f64, atol: f64) -> Self {
        Auto {
            rtol,
            atol,
            min_step: 0.0,
            h0: None,
        }
    }

    pub(crate) fn explicit(&self) -> Dopri5 {
        Dopri5 {
            rtol: self.rtol,
            atol: self.atol,
            min_step: self.min_step,
            h0: self.h0,
        }
    }

    fn implicit(&self) -> Rodas5p {
        Rodas5p {
            rtol: self.rtol,
            atol: self.atol,
            min_step: self.min_step,
            h0: self.h0,
        }
    }

    /// Integrates `sys` from `(t0, y0)` to `t_final`, as [`Rodas5p::integrate`], and counts
    /// the switches between the methods (`n_switch`).
    pub fn integrate<const N: usize, Sys: OdeSystem<N> + Field<N>, O: Observer<N>>(
        &self,
        sys: &Sys,
        t0: f64,
        y0: SVector<f64, N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N> {
        let mut c = Counters::default();
        let (f, g, h) = match self.explicit().start(sys, t0, &y0, t_final, &mut c, obs) {
            Ok(start) => start,
            Err(out) => return out,
        };
        let at = Accepted {
            t: t0,
            y: y0,
            q: Quad::zeros(),
            f,
            g,
            h,
            c,
        };
        let phase = Phase::Explicit(StiffnessTest::default());
        self.run(sys, at, phase, t_final, max_steps, obs)
    }

    /// Takes up a row at a point `at` that Dormand–Prince accepted and where the stiffness
    /// test has just fired (the lanes hand such rows over): the switch to Rodas5P that
    /// [`Auto::integrate`] makes there, and the rest of the row, with the same bits.
    pub(crate) fn resume_stiff<const N: usize, Sys: OdeSystem<N> + Field<N>, O: Observer<N>>(
        &self,
        sys: &Sys,
        mut at: Accepted<N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N> {
        let phase = switch_to_implicit(sys, at.t, &at.y, &mut at.c);
        self.run(sys, at, phase, t_final, max_steps, obs)
    }

    /// The steps from the accepted point `at` on, in `phase`.
    fn run<const N: usize, Sys: OdeSystem<N> + Field<N>, O: Observer<N>>(
        &self,
        sys: &Sys,
        at: Accepted<N>,
        mut phase: Phase<N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N> {
        let (dp, ro) = (self.explicit(), self.implicit());
        let Accepted {
            mut t,
            mut y,
            mut q,
            f,
            g: g0,
            mut h,
            mut c,
        } = at;
        let mut k = [f; 7];
        let mut g = [g0; 7];
        let mut last_rejected = false;
        let mut fault = Fault::Accuracy;
        while t < t_final {
            let t1 = match next_attempt(&c, max_steps, self.min_step, fault, t, t_final, &mut h) {
                Ok((t1, _)) => t1,
                Err(status) => return c.outcome(status, t, y, q),
            };
            let tried = match &phase {
                Phase::Explicit(_) => dp
                    .try_step(sys, t, &y, &mut k, &mut g, h, t1, &mut c)
                    .map(|(y1, err)| (y1, err, None)),
                Phase::Implicit(lin, _) => ro
                    .try_step(sys, t, &y, lin, h, t1, &mut c)
                    .map(|(step, lin1)| (step.y1, step.err, Some((step, lin1)))),
            };
            let (y1, err, implicit) = match tried {
                Ok(accepted) => accepted,
                Err((cause, fac)) => {
                    c.n_rejected += 1;
                    (fault, last_rejected) = (cause, true);
                    h *= fac;
                    continue;
                }
            };
            c.n_steps += 1;
            let (q1, flow) = match (&phase, &implicit) {
                (Phase::Implicit(lin, _), Some((step, lin1))) => {
                    let q1 = (q + step.dq).map(overflowed);
                    (
                        q1,
                        obs.step(&Rodas5p::view(t, t1, &y, step, lin, lin1, &q1)),
                    )
                }
                _ => {
                    let q1 = quad_step(&q, &g, h);
                    let view = StepView {
                        t0: t,
                        t1,
                        y0: &y,
                        y1: &y1,
                        f0: &k[0],
                        f1: &k[6],
                        g0: &g[0],
                        g1: &g[6],
                        q1: &q1,
                        dense: Dense::Dopri5(&k),
                    };
                    (q1, obs.step(&view))
                }
            };
            let hr = match implicit {
                None => h_rho(&k, &y, &y1, h),
                Some(_) => 0.0,
            };
            (t, y, q) = (t1, y1, q1);
            if let Some(out) = c.flow(flow, t, y, q) {
                return out;
            }
            h *= accepted_factor(err, last_rejected);
            last_rejected = false;
            fault = Fault::Accuracy;
            // The tests on the step just taken: Dormand–Prince's stiffness, or the calm that
            // ends it.
            phase = match (phase, implicit) {
                (Phase::Explicit(mut test), None) => {
                    (k[0], g[0]) = (k[6], g[6]);
                    if test.accepted(hr) {
                        switch_to_implicit(sys, t, &y, &mut c)
                    } else {
                        Phase::Explicit(test)
                    }
                }
                (Phase::Implicit(_, calm), Some((_, lin1))) => {
                    let calm = if h * spectral_radius(&lin1.fy) <= BACK_H_RHO {
                        calm + 1
                    } else {
                        0
                    };
                    if calm < CALM_STEPS {
                        Phase::Implicit(lin1, calm)
                    } else {
                        c.n_switch += 1;
                        (k[0], g[0]) = (lin1.f, lin1.g);
                        Phase::Explicit(StiffnessTest::default())
                    }
                }
                _ => unreachable!("a step is taken by the phase's method"),
            };
        }
        c.outcome(Status::Ok, t, y, q)
    }
}

/// A point Dormand–Prince accepted: time, state, quadratures, the slope and quadrature
/// integrands there, the step to attempt next and the counts so far.
pub(crate) struct Accepted<const N: usize> {
    pub t: f64,
    pub y: SVector<f64, N>,
    pub q: Quad,
    pub f: SVector<f64, N>,
    pub g: Quad,
    pub h: f64,
    pub c: Counters,
}

/// Where the stiffness test fired at `(t, y)`: the linearization Rodas5P starts from, or
/// Dormand–Prince once more where there is none (Rodas5P cannot start there).
fn switch_to_implicit<const N: usize, Sys: Field<N>>(
    sys: &Sys,
    t: f64,
    y: &SVector<f64, N>,
    c: &mut Counters,
) -> Phase<N> {
    c.n_jac += 1;
    match linearize(sys, t, y) {
        Ok(lin) if all_finite(&lin.f) => {
            c.n_switch += 1;
            Phase::Implicit(lin, 0)
        }
        _ => Phase::Explicit(StiffnessTest::default()),
    }
}

//! The scalar path: each row of a chunk integrated on its own by [`Dopri5`], [`Rk4`],
//! [`Rodas5p`] or [`Auto`].

use super::chunks::{chunk_len, run_chunks};
use super::output::{BatchOutput, RowResult};
use super::spec::{BatchInputs, BatchSpec, MethodSpec};
use crate::cancel::Cancel;
use crate::closed_loop::ClosedLoop;
use crate::controller::Controller;
use crate::error::CoreError;
use crate::integrate::{Auto, Dopri5, Integrator, Observer, Outcome, Rk4, Rodas5p};
use crate::observe::TrajectoryObserver;
use crate::plant::Constants;
use crate::{State, Vec3};

/// The method of a row on the scalar path, with its settings.
#[derive(Clone, Copy)]
enum RowMethod {
    Rk4(Rk4),
    Dopri5(Dopri5),
    Rodas5p(Rodas5p),
    Auto(Auto),
}

impl RowMethod {
    fn new(spec: MethodSpec) -> Self {
        match spec {
            MethodSpec::Rk4 { dt } => RowMethod::Rk4(Rk4 { dt }),
            MethodSpec::Dopri5 {
                rtol,
                atol,
                min_step,
            } => RowMethod::Dopri5(Dopri5 {
                rtol,
                atol,
                min_step,
                h0: None,
            }),
            MethodSpec::Rodas5p {
                rtol,
                atol,
                min_step,
            } => RowMethod::Rodas5p(Rodas5p {
                rtol,
                atol,
                min_step,
                h0: None,
            }),
            MethodSpec::Auto {
                rtol,
                atol,
                min_step,
            } => RowMethod::Auto(Auto {
                rtol,
                atol,
                min_step,
                h0: None,
            }),
        }
    }

    /// Integrates one row's closed loop from `y0` at `t = 0`.
    fn run<const N: usize, C: Controller<N>, O: Observer<N>>(
        &self,
        sys: &ClosedLoop<C>,
        y0: State<N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N> {
        match self {
            RowMethod::Rk4(m) => m.integrate(sys, 0.0, y0, t_final, max_steps, obs),
            RowMethod::Dopri5(m) => m.integrate(sys, 0.0, y0, t_final, max_steps, obs),
            RowMethod::Rodas5p(m) => m.integrate(sys, 0.0, y0, t_final, max_steps, obs),
            RowMethod::Auto(m) => m.integrate(sys, 0.0, y0, t_final, max_steps, obs),
        }
    }
}

fn row3(v: &[f64], i: usize) -> [f64; 3] {
    [v[3 * i], v[3 * i + 1], v[3 * i + 2]]
}

/// One trajectory: integrate row `i` and write its samples into `states`/`u`.
#[allow(clippy::too_many_arguments)]
fn run_row<const N: usize, C: Controller<N>>(
    method: &RowMethod,
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    max_steps: u64,
    inputs: &BatchInputs<'_>,
    i: usize,
    states: &mut [f64],
    u: &mut [f64],
    cancel: Option<&Cancel<'_>>,
) -> Option<RowResult<N>> {
    let theta = Vec3::from(row3(inputs.theta, i));
    let x0 = row3(inputs.x0, i);
    let th0 = row3(inputs.theta_hat0, i);
    let sys = ClosedLoop::with_conditions(*k, theta, ctrl, inputs.conditions(i, k));
    let y0 = ctrl.initial_state(k, &x0, &th0, sys.conditions.u_max);
    let mut obs =
        TrajectoryObserver::new(&sys, spec.diverge_above, &spec.t_eval, states, u, cancel);
    let out = method.run(&sys, y0, spec.t_final, max_steps, &mut obs);
    if out.cancelled {
        return None;
    }
    Some(RowResult {
        summary: obs.finish(&out),
        n_switch: out.n_switch,
    })
}

/// Every row on the scalar path, with the integrator `spec` names.
pub(crate) fn run_scalar<const N: usize, C: Controller<N>>(
    k: &Constants,
    ctrl: C,
    spec: &BatchSpec,
    inputs: &BatchInputs<'_>,
    n: usize,
    cancel: Option<&Cancel<'_>>,
) -> Result<BatchOutput, CoreError> {
    let method = RowMethod::new(spec.method);
    let n_t = spec.t_eval.len();
    let max_steps = spec.step_budget();
    run_chunks(spec, n, chunk_len(n, spec.num_threads, 1, 64), |c| {
        (0..c.len)
            .map(|r| {
                let (s, uu) = if n_t == 0 {
                    (&mut [][..], &mut [][..])
                } else {
                    (
                        &mut c.states[r * n_t * N..(r + 1) * n_t * N],
                        &mut c.u[r * n_t..(r + 1) * n_t],
                    )
                };
                run_row(
                    &method,
                    k,
                    ctrl,
                    spec,
                    max_steps,
                    inputs,
                    c.first + r,
                    s,
                    uu,
                    cancel,
                )
            })
            .collect()
    })
}

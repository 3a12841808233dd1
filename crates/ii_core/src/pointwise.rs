//! Single-state building blocks (right-hand side, control, Lyapunov function, estimate of θ),
//! computed by the
//! same code the integrators call, for tests and for users who analyse the laws directly.
//!
//! A state is `(x1, x2, x3, θ̂1, θ̂2, θ̂3)` followed by the controller's own states: its length
//! is [`ControllerSpec::state_dim`] (the entry's `state_dim` in
//! [`crate::controller::CONTROLLERS`], and one more column, last, for a load estimate).

use crate::batch::BatchInputs;
use crate::closed_loop::ClosedLoop;
use crate::conditions::Conditions;
use crate::controller::{Controller, ControllerSpec};
use crate::error::CoreError;
use crate::plant::{Constants, PlantParams};
use crate::{with_controller, State, Vec3};

fn checked(arg: &'static str, v: &[f64]) -> Result<(), CoreError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(CoreError::arg(
            arg,
            format!("{arg}[{i}] = {} is not finite", v[i]),
        )),
    }
}

fn singular() -> CoreError {
    CoreError::arg(
        "state",
        "the controller's input gain is singular (<= 1e-8) at this state",
    )
}

fn prepare(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64],
    theta: &[f64; 3],
) -> Result<Constants, CoreError> {
    let dim = spec.state_dim();
    if state.len() != dim {
        return Err(CoreError::arg(
            "state",
            format!(
                "controller {:?} has a state of {dim} values with these gains, got {}",
                spec.info().name,
                state.len()
            ),
        ));
    }
    checked("state", state)?;
    checked("theta", theta)?;
    spec.validate()?;
    plant.constants()
}

/// The conditions at one state: those of a row of a batch ([`BatchInputs`]' `u_max`,
/// `plant_true` and `disturbance`, `None` for none), at the time `t`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct At<'a> {
    /// The time, for the load's sin(ω·t).
    pub t: f64,
    pub u_max: Option<f64>,
    /// `(D, M, B, Km, H, N)`.
    pub plant_true: Option<&'a [f64]>,
    /// `(d0, d1, ω)`.
    pub disturbance: Option<&'a [f64]>,
}

/// The [`Conditions`] of `at`, checked as a batch checks a row's (naming the argument).
fn conditions(at: &At<'_>, k: &Constants) -> Result<Conditions, CoreError> {
    checked("t", &[at.t])?;
    let u_max = at.u_max.map(|u| [u]);
    let inputs = BatchInputs {
        theta: &[0.0; 3],
        x0: &[0.0; 3],
        theta_hat0: &[0.0; 3],
        u_max: u_max.as_ref().map(|u| &u[..]),
        plant_true: at.plant_true,
        disturbance: at.disturbance,
    };
    inputs.validate()?;
    Ok(inputs.conditions(0, k))
}

/// `state` as the controller's state vector (its length checked by [`prepare`]).
fn state_of<const N: usize, C: Controller<N>>(_c: &C, state: &[f64]) -> State<N> {
    State::from_column_slice(state)
}

/// d/dt of the closed-loop state at `state` for true parameters `theta`, under the
/// conditions `at` (the batch's right-hand side of such a row).
pub fn rhs(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64],
    theta: &[f64; 3],
    at: &At<'_>,
) -> Result<Vec<f64>, CoreError> {
    let k = prepare(spec, plant, state, theta)?;
    let cond = conditions(at, &k)?;
    with_controller!(*spec, |c| {
        let s = state_of(&c, state);
        let sys = ClosedLoop::with_conditions(k, Vec3::from(*theta), c, cond);
        let e = sys.eval(at.t, &s).map_err(|_| singular())?;
        Ok(e.ds.as_slice().to_vec())
    })
}

/// The control the plant receives at `state` under the conditions `at` (the law's within the
/// voltage limit; the true plant and the load do not enter it).
pub fn control(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64],
    at: &At<'_>,
) -> Result<f64, CoreError> {
    let k = prepare(spec, plant, state, &[0.0; 3])?;
    let cond = conditions(at, &k)?;
    with_controller!(*spec, |c| {
        let s = state_of(&c, state);
        let sys = ClosedLoop::with_conditions(k, Vec3::zeros(), c, cond);
        sys.control(&s).map_err(|_| singular())
    })
}

/// The controller's Lyapunov function at `state` for true parameters `theta` and the true
/// constant load torque `d0` (N·m; it enters only where the controller estimates a load).
pub fn lyapunov(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64],
    theta: &[f64; 3],
    d0: f64,
) -> Result<f64, CoreError> {
    let k = prepare(spec, plant, state, theta)?;
    checked("d0", &[d0])?;
    with_controller!(*spec, |c| {
        let s = state_of(&c, state);
        Ok(c.lyapunov(&k, &s, &Vec3::from(*theta), d0))
    })
}

/// The closed loop's initial state for `x0` and `theta_hat0` under the controller: the six
/// given values, then the controller's own states as it chooses them.
pub fn initial_state(
    spec: &ControllerSpec,
    plant: &PlantParams,
    x0: &[f64; 3],
    theta_hat0: &[f64; 3],
) -> Result<Vec<f64>, CoreError> {
    checked("x0", x0)?;
    checked("theta_hat0", theta_hat0)?;
    spec.validate()?;
    let k = plant.constants()?;
    with_controller!(*spec, |c| Ok(c
        .initial_state(&k, x0, theta_hat0, f64::INFINITY)
        .as_slice()
        .to_vec()))
}

/// The controller's estimate of θ at each of the states `states`, laid out row after row
/// (`states.len()` a multiple of the controller's `state_dim`): θ̂ + β(x) for I&I, θ̂ for
/// backstepping, the same function the metric `est_error` is computed from. Three values per
/// state, row after row. A non-finite value in a state is refused, naming its row.
pub fn estimate(
    spec: &ControllerSpec,
    plant: &PlantParams,
    states: &[f64],
) -> Result<Vec<f64>, CoreError> {
    let (k, dim) = prepare_rows(spec, plant, states)?;
    with_controller!(*spec, |c| {
        let mut out = Vec::with_capacity(states.len() / dim * 3);
        for s in states.chunks_exact(dim) {
            out.extend_from_slice(c.estimate(&k, &state_of(&c, s)).as_slice());
        }
        Ok(out)
    })
}

/// The controller's estimate of the constant load torque d0 (N·m) at each of the states
/// `states`, laid out as for [`estimate`]: one value per state, NaN for a controller (or
/// gains) without a load estimate; the function `load_estimate` of the batch outputs is
/// computed from.
pub fn load_estimate(
    spec: &ControllerSpec,
    plant: &PlantParams,
    states: &[f64],
) -> Result<Vec<f64>, CoreError> {
    let (k, dim) = prepare_rows(spec, plant, states)?;
    with_controller!(*spec, |c| Ok(states
        .chunks_exact(dim)
        .map(|s| c.load_estimate(&k, &state_of(&c, s)))
        .collect()))
}

/// The checks of [`estimate`] and [`load_estimate`]: the states' length a multiple of the
/// controller's, every value finite (an error names its row), the gains and the plant valid.
fn prepare_rows(
    spec: &ControllerSpec,
    plant: &PlantParams,
    states: &[f64],
) -> Result<(Constants, usize), CoreError> {
    let dim = spec.state_dim();
    if !states.len().is_multiple_of(dim) {
        return Err(CoreError::arg(
            "states",
            format!(
                "controller {:?} has a state of {dim} values with these gains; got {} values, \
                 not a multiple",
                spec.info().name,
                states.len()
            ),
        ));
    }
    spec.validate()?;
    let k = plant.constants()?;
    for (row, s) in states.chunks_exact(dim).enumerate() {
        if let Some(i) = s.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::arg(
                "states",
                format!("states[{row}, {i}] = {} is not finite", s[i]),
            ));
        }
    }
    Ok((k, dim))
}

//! Single-state building blocks (right-hand side, control, Lyapunov function), computed by the
//! same code the integrators call, for tests and for users who analyse the laws directly.

use crate::closed_loop::ClosedLoop;
use crate::controller::{Controller, ControllerSpec};
use crate::error::CoreError;
use crate::plant::PlantParams;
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
        "the input gain 1 + theta_hat3*x3^2 is singular (<= 1e-8) at this state",
    )
}

fn prepare(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64; 6],
    theta: &[f64; 3],
) -> Result<crate::plant::Constants, CoreError> {
    checked("state", state)?;
    checked("theta", theta)?;
    spec.validate()?;
    plant.constants()
}

/// d/dt of `(x1, x2, x3, θ̂1, θ̂2, θ̂3)` at `state` for true parameters `theta`.
pub fn rhs(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64; 6],
    theta: &[f64; 3],
) -> Result<[f64; 6], CoreError> {
    let k = prepare(spec, plant, state, theta)?;
    let s = State::from(*state);
    with_controller!(*spec, |c| {
        let sys = ClosedLoop::new(k, Vec3::from(*theta), c);
        let e = sys.eval(&s).map_err(|_| singular())?;
        Ok(e.ds.into())
    })
}

/// The control `u` at `state`.
pub fn control(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64; 6],
) -> Result<f64, CoreError> {
    let k = prepare(spec, plant, state, &[0.0; 3])?;
    let s = State::from(*state);
    with_controller!(*spec, |c| {
        let sys = ClosedLoop::new(k, Vec3::zeros(), c);
        sys.control(&s).map_err(|_| singular())
    })
}

/// The controller's Lyapunov function at `state` for true parameters `theta`.
pub fn lyapunov(
    spec: &ControllerSpec,
    plant: &PlantParams,
    state: &[f64; 6],
    theta: &[f64; 3],
) -> Result<f64, CoreError> {
    let k = prepare(spec, plant, state, theta)?;
    let s = State::from(*state);
    with_controller!(*spec, |c| Ok(c.lyapunov(&k, &s, &Vec3::from(*theta))))
}

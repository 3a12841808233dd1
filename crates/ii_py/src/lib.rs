//! `ii_manip._ii_core`: the Python face of `ii_core`. Each function converts its inputs once,
//! releases the GIL around the core call, and converts the outputs once. No mathematics here:
//! the conversions are in `convert`, the exceptions in `errors`, Ctrl-C in `interrupt`.

mod convert;
mod errors;
mod interrupt;

use ii_core::batch::{BatchSpec, METHODS, OUTPUT_FIELDS};
use ii_core::controller::CONTROLLERS;
use ii_core::observe::METRICS;
use ii_core::{pointwise, PlantParams, Status};
use numpy::ndarray::Array;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use convert::{batch_inputs, controller_spec, method_spec, output_dict, sample_times, state_rows};
use errors::guarded;
use interrupt::run_interruptible;

#[pyfunction]
#[pyo3(signature = (theta, x0, theta_hat0, *, controller, gains, plant, method, t_final, rtol,
                    atol, dt, min_step, max_steps, t_eval, diverge_above, num_threads,
                    u_max=None, plant_true=None, disturbance=None))]
#[allow(clippy::too_many_arguments)]
fn batch_sim<'py>(
    py: Python<'py>,
    theta: PyReadonlyArray2<'py, f64>,
    x0: PyReadonlyArray2<'py, f64>,
    theta_hat0: PyReadonlyArray2<'py, f64>,
    controller: &str,
    gains: Option<Vec<f64>>,
    plant: [f64; 6],
    method: &str,
    t_final: f64,
    rtol: f64,
    atol: f64,
    dt: f64,
    min_step: f64,
    max_steps: Option<u64>,
    t_eval: Option<PyReadonlyArray1<'py, f64>>,
    diverge_above: f64,
    num_threads: Option<usize>,
    u_max: Option<PyReadonlyArray1<'py, f64>>,
    plant_true: Option<PyReadonlyArray2<'py, f64>>,
    disturbance: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let method = method_spec(method, rtol, atol, dt, min_step)?;
    let spec = BatchSpec {
        controller: controller_spec(controller, gains.as_deref())?,
        plant: PlantParams::from_array(plant),
        method,
        t_final,
        max_steps,
        t_eval: sample_times(t_eval.as_ref())?,
        diverge_above,
        num_threads,
    };
    let inputs = batch_inputs(
        &theta,
        &x0,
        &theta_hat0,
        u_max.as_ref(),
        plant_true.as_ref(),
        disturbance.as_ref(),
    )?;
    let n = inputs.rows();
    let n_t = spec.t_eval.len();
    let out = py.detach(|| run_interruptible(&spec, &inputs))?;
    output_dict(py, out, n, n_t, t_eval.is_some())
}

#[pyfunction]
#[pyo3(signature = (
    state, theta, *, controller, gains, plant, u_max=None, plant_true=None, disturbance=None,
    t=0.0
))]
#[allow(clippy::too_many_arguments)]
fn closed_loop_rhs<'py>(
    py: Python<'py>,
    state: Vec<f64>,
    theta: [f64; 3],
    controller: &str,
    gains: Option<Vec<f64>>,
    plant: [f64; 6],
    u_max: Option<f64>,
    plant_true: Option<[f64; 6]>,
    disturbance: Option<[f64; 3]>,
    t: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let spec = controller_spec(controller, gains.as_deref())?;
    let at = pointwise::At {
        t,
        u_max,
        plant_true: plant_true.as_ref().map(|p| &p[..]),
        disturbance: disturbance.as_ref().map(|d| &d[..]),
    };
    let plant = PlantParams::from_array(plant);
    let ds = guarded(|| pointwise::rhs(&spec, &plant, &state, &theta, &at))?;
    Ok(PyArray1::from_slice(py, &ds))
}

#[pyfunction]
#[pyo3(signature = (state, *, controller, gains, plant, u_max=None))]
fn control(
    state: Vec<f64>,
    controller: &str,
    gains: Option<Vec<f64>>,
    plant: [f64; 6],
    u_max: Option<f64>,
) -> PyResult<f64> {
    let spec = controller_spec(controller, gains.as_deref())?;
    let at = pointwise::At {
        u_max,
        ..Default::default()
    };
    guarded(|| pointwise::control(&spec, &PlantParams::from_array(plant), &state, &at))
}

#[pyfunction]
#[pyo3(signature = (state, theta, *, controller, gains, plant, d0=0.0))]
fn lyapunov(
    state: Vec<f64>,
    theta: [f64; 3],
    controller: &str,
    gains: Option<Vec<f64>>,
    plant: [f64; 6],
    d0: f64,
) -> PyResult<f64> {
    let spec = controller_spec(controller, gains.as_deref())?;
    guarded(|| pointwise::lyapunov(&spec, &PlantParams::from_array(plant), &state, &theta, d0))
}

#[pyfunction]
#[pyo3(signature = (x0, theta_hat0, *, controller, gains, plant))]
fn initial_state<'py>(
    py: Python<'py>,
    x0: [f64; 3],
    theta_hat0: [f64; 3],
    controller: &str,
    gains: Option<Vec<f64>>,
    plant: [f64; 6],
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let spec = controller_spec(controller, gains.as_deref())?;
    let s = guarded(|| {
        pointwise::initial_state(&spec, &PlantParams::from_array(plant), &x0, &theta_hat0)
    })?;
    Ok(PyArray1::from_slice(py, &s))
}

#[pyfunction]
#[pyo3(signature = (states, *, controller, gains, plant))]
fn estimate<'py>(
    py: Python<'py>,
    states: PyReadonlyArray2<'py, f64>,
    controller: &str,
    gains: Option<Vec<f64>>,
    plant: [f64; 6],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let spec = controller_spec(controller, gains.as_deref())?;
    let flat = state_rows(&spec, controller, &states)?;
    let rows = states.shape()[0];
    let est = guarded(|| pointwise::estimate(&spec, &PlantParams::from_array(plant), flat))?;
    let est = Array::from_shape_vec((rows, 3), est).expect("shape");
    Ok(est.into_pyarray(py))
}

#[pyfunction]
#[pyo3(signature = (states, *, controller, gains, plant))]
fn load_estimate<'py>(
    py: Python<'py>,
    states: PyReadonlyArray2<'py, f64>,
    controller: &str,
    gains: Option<Vec<f64>>,
    plant: [f64; 6],
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let spec = controller_spec(controller, gains.as_deref())?;
    let flat = state_rows(&spec, controller, &states)?;
    let est = guarded(|| pointwise::load_estimate(&spec, &PlantParams::from_array(plant), flat))?;
    Ok(PyArray1::from_vec(py, est))
}

/// The length of the closed-loop state of `controller` under `gains` (one more than
/// `CONTROLLER_STATE_DIM` where the gains estimate a load torque).
#[pyfunction]
#[pyo3(signature = (*, controller, gains))]
fn state_dim(controller: &str, gains: Option<Vec<f64>>) -> PyResult<usize> {
    let spec = controller_spec(controller, gains.as_deref())?;
    Ok(spec.state_dim())
}

/// Test hook: a panic inside a worker thread must surface as RuntimeError, not abort.
#[pyfunction]
fn _panic_in_worker(py: Python<'_>) -> PyResult<()> {
    py.detach(|| guarded(|| ii_core::batch::panic_in_worker(2)))
}

/// The core's lists, as the module's constants: the one source of the names on both sides.
fn add_registries(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let names: Vec<&str> = CONTROLLERS.iter().map(|c| c.name).collect();
    m.add("CONTROLLERS", PyTuple::new(py, names)?)?;
    let gains = PyDict::new(py);
    let state_dim = PyDict::new(py);
    for c in CONTROLLERS {
        gains.set_item(c.name, PyTuple::new(py, c.gains)?)?;
        state_dim.set_item(c.name, c.state_dim)?;
    }
    m.add("CONTROLLER_GAINS", gains)?;
    m.add("CONTROLLER_STATE_DIM", state_dim)?;
    m.add("METHODS", PyTuple::new(py, METHODS)?)?;
    let statuses: Vec<&str> = Status::ALL.iter().map(|s| s.name()).collect();
    m.add("STATUS_NAMES", PyTuple::new(py, statuses)?)?;
    m.add("OUTPUT_FIELDS", PyTuple::new(py, OUTPUT_FIELDS)?)?;
    m.add("METRICS", PyTuple::new(py, METRICS)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

#[pymodule]
fn _ii_core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(batch_sim, m)?)?;
    m.add_function(wrap_pyfunction!(closed_loop_rhs, m)?)?;
    m.add_function(wrap_pyfunction!(control, m)?)?;
    m.add_function(wrap_pyfunction!(lyapunov, m)?)?;
    m.add_function(wrap_pyfunction!(initial_state, m)?)?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(load_estimate, m)?)?;
    m.add_function(wrap_pyfunction!(state_dim, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_in_worker, m)?)?;
    m.add("SINGULAR_EPS", ii_core::SINGULAR_EPS)?;
    add_registries(m)
}

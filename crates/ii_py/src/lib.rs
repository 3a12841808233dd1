//! `ii_manip._ii_core`: the Python face of `ii_core`. Each function converts its inputs once,
//! releases the GIL around the core call, and converts the outputs once. No mathematics here.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{mpsc, Mutex};
use std::time::Duration;

use ii_core::batch::{
    run_batch, BatchInputs, BatchOutput, BatchSpec, MethodSpec, METHODS, OUTPUT_FIELDS,
};
use ii_core::controller::CONTROLLERS;
use ii_core::observe::METRICS;
use ii_core::{pointwise, Cancel, ControllerSpec, CoreError, PlantParams, Status};
use numpy::ndarray::Array;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

/// The one conversion of core errors to Python exceptions.
fn to_py(e: CoreError) -> PyErr {
    match e {
        CoreError::Cancelled => PyKeyboardInterrupt::new_err("batch cancelled"),
        CoreError::TooLarge { .. } => PyValueError::new_err(format!("t_eval: {e}")),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Runs `f`, turning a Rust panic into a Python RuntimeError instead of a PanicException.
fn guarded<T>(f: impl FnOnce() -> Result<T, CoreError>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(to_py),
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "internal error in ii_manip's core (please report): {msg}"
            )))
        }
    }
}

fn slice<'a>(arg: &'static str, a: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{arg}: must be a C-contiguous array")))
}

/// A pending Python signal (Ctrl-C) as an error; takes the GIL for the look.
fn pending_signal() -> PyResult<()> {
    Python::attach(|py| py.check_signals())
}

/// Runs the batch so that Ctrl-C stops it (through the cancel flag) and surfaces as
/// KeyboardInterrupt. A one-row batch runs on the calling thread and looks for signals from
/// inside the integration loop; a larger one runs on another thread while this one looks.
fn run_interruptible(spec: &BatchSpec, inputs: &BatchInputs<'_>) -> PyResult<BatchOutput> {
    if inputs.rows() <= 1 {
        let signal: Mutex<Option<PyErr>> = Mutex::new(None);
        let poll = || match pending_signal() {
            Ok(()) => false,
            Err(e) => {
                *signal.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
                true
            }
        };
        let cancel = Cancel::with_poll(&poll);
        let result = guarded(|| run_batch(spec, inputs, Some(&cancel)));
        let signal = signal.into_inner().unwrap_or_else(|e| e.into_inner());
        return signal.map_or(result, Err);
    }
    let cancel = Cancel::new();
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        let cancel = &cancel;
        scope.spawn(move || {
            let _ = tx.send(guarded(|| run_batch(spec, inputs, Some(cancel))));
        });
        let mut interrupt: Option<PyErr> = None;
        loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(result) => return interrupt.map_or(result, Err),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if interrupt.is_none() {
                        if let Err(e) = pending_signal() {
                            cancel.cancel();
                            interrupt = Some(e);
                        }
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err(
                        "batch worker ended without a result",
                    ))
                }
            }
        }
    })
}

/// `name` (one of [`METHODS`]) with its settings; an unknown name is an error listing them.
fn method_spec(name: &str, rtol: f64, atol: f64, dt: f64, min_step: f64) -> PyResult<MethodSpec> {
    let spec = match METHODS.iter().find(|&&m| m == name) {
        Some(&"dopri5") => Some(MethodSpec::Dopri5 {
            rtol,
            atol,
            min_step,
        }),
        Some(&"rk4") => Some(MethodSpec::Rk4 { dt }),
        Some(&"rodas5p") => Some(MethodSpec::Rodas5p {
            rtol,
            atol,
            min_step,
        }),
        Some(&"auto") => Some(MethodSpec::Auto {
            rtol,
            atol,
            min_step,
        }),
        _ => None,
    };
    spec.ok_or_else(|| {
        let names: Vec<String> = METHODS.iter().map(|m| format!("{m:?}")).collect();
        PyValueError::new_err(format!(
            "method: unknown method {name:?}; expected one of {}",
            names.join(", ")
        ))
    })
}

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
        controller: ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?,
        plant: PlantParams::from_array(plant),
        method,
        t_final,
        max_steps,
        t_eval: match &t_eval {
            Some(t) => t
                .as_slice()
                .map_err(|_| PyValueError::new_err("t_eval: must be contiguous"))?
                .to_vec(),
            None => Vec::new(),
        },
        diverge_above,
        num_threads,
    };
    let inputs = BatchInputs {
        theta: slice("theta", &theta)?,
        x0: slice("x0", &x0)?,
        theta_hat0: slice("theta_hat0", &theta_hat0)?,
        u_max: u_max
            .as_ref()
            .map(|a| {
                a.as_slice()
                    .map_err(|_| PyValueError::new_err("u_max: must be contiguous"))
            })
            .transpose()?,
        plant_true: plant_true
            .as_ref()
            .map(|a| slice("plant_true", a))
            .transpose()?,
        disturbance: disturbance
            .as_ref()
            .map(|a| slice("disturbance", a))
            .transpose()?,
    };
    let n = inputs.rows();
    let n_t = spec.t_eval.len();
    let out = py.detach(|| run_interruptible(&spec, &inputs))?;

    let dim = out.state_dim;
    let state_final = Array::from_shape_vec((n, dim), out.state_final).expect("shape");
    let mut values = vec![
        ("status", out.status.into_pyarray(py).into_any()),
        ("t_reached", out.t_reached.into_pyarray(py).into_any()),
        ("state_final", state_final.into_pyarray(py).into_any()),
        ("n_steps", out.n_steps.into_pyarray(py).into_any()),
        ("n_rejected", out.n_rejected.into_pyarray(py).into_any()),
        ("n_rhs", out.n_rhs.into_pyarray(py).into_any()),
        ("n_jac", out.n_jac.into_pyarray(py).into_any()),
        ("n_lu", out.n_lu.into_pyarray(py).into_any()),
        ("n_switch", out.n_switch.into_pyarray(py).into_any()),
        (
            "settling_time",
            out.settling_time.into_pyarray(py).into_any(),
        ),
        ("overshoot", out.overshoot.into_pyarray(py).into_any()),
        ("iae", out.iae.into_pyarray(py).into_any()),
        ("ise", out.ise.into_pyarray(py).into_any()),
        ("u_energy", out.u_energy.into_pyarray(py).into_any()),
        ("u_peak", out.u_peak.into_pyarray(py).into_any()),
        ("est_error", out.est_error.into_pyarray(py).into_any()),
        (
            "load_estimate",
            out.load_estimate.into_pyarray(py).into_any(),
        ),
    ];
    if t_eval.is_some() {
        let states = Array::from_shape_vec((n, n_t, dim), out.states).expect("shape");
        let u = Array::from_shape_vec((n, n_t), out.u).expect("shape");
        values.push(("states", states.into_pyarray(py).into_any()));
        values.push(("u", u.into_pyarray(py).into_any()));
    }
    // The dict holds the outputs in the order of OUTPUT_FIELDS (without the samples when no
    // t_eval was given); an output the list does not name is a bug of this function.
    let d = PyDict::new(py);
    for field in OUTPUT_FIELDS {
        if let Some(i) = values.iter().position(|(name, _)| *name == field) {
            d.set_item(field, values.swap_remove(i).1)?;
        }
    }
    if let Some((name, _)) = values.first() {
        return Err(PyRuntimeError::new_err(format!(
            "internal error in ii_manip's core (please report): output {name:?} is not in \
             OUTPUT_FIELDS"
        )));
    }
    Ok(d)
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
    let spec = ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?;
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
    let spec = ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?;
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
    let spec = ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?;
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
    let spec = ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?;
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
    let spec = ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?;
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
    let spec = ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?;
    let flat = state_rows(&spec, controller, &states)?;
    let est = guarded(|| pointwise::load_estimate(&spec, &PlantParams::from_array(plant), flat))?;
    Ok(PyArray1::from_vec(py, est))
}

/// The rows of `states`, contiguous, checked to have the controller's state length.
fn state_rows<'a>(
    spec: &ControllerSpec,
    controller: &str,
    states: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<&'a [f64]> {
    let dim = spec.state_dim();
    let cols = states.shape()[1];
    if cols != dim {
        return Err(PyValueError::new_err(format!(
            "states: controller {controller:?} has a state of {dim} values with these gains, \
             got {cols} columns"
        )));
    }
    slice("states", states)
}

/// The length of the closed-loop state of `controller` under `gains` (one more than
/// `CONTROLLER_STATE_DIM` where the gains estimate a load torque).
#[pyfunction]
#[pyo3(signature = (*, controller, gains))]
fn state_dim(controller: &str, gains: Option<Vec<f64>>) -> PyResult<usize> {
    let spec = ControllerSpec::from_values(controller, gains.as_deref()).map_err(to_py)?;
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

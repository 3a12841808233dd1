//! The conversions between Python's arguments and the core's types: arrays as checked slices,
//! names as specs, and the batch's outputs as the dict `batch_sim` returns.

use ii_core::batch::{BatchInputs, BatchOutput, MethodSpec, METHODS, OUTPUT_FIELDS};
use ii_core::ControllerSpec;
use numpy::ndarray::Array;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{internal, to_py};

/// The controller `name` with `gains` (its defaults when `None`), or the core's error.
pub(crate) fn controller_spec(name: &str, gains: Option<&[f64]>) -> PyResult<ControllerSpec> {
    ControllerSpec::from_values(name, gains).map_err(to_py)
}

/// The values of the 2-D argument `arg`, row after row.
pub(crate) fn slice<'a>(
    arg: &'static str,
    a: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{arg}: must be a C-contiguous array")))
}

/// The values of the 1-D argument `arg`.
fn slice1<'a>(arg: &'static str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{arg}: must be contiguous")))
}

/// The sample times: `t_eval`'s values, none when it is not given.
pub(crate) fn sample_times(t_eval: Option<&PyReadonlyArray1<'_, f64>>) -> PyResult<Vec<f64>> {
    Ok(match t_eval {
        Some(t) => slice1("t_eval", t)?.to_vec(),
        None => Vec::new(),
    })
}

/// The per-row arrays of a batch, borrowed from the Python arrays.
pub(crate) fn batch_inputs<'a>(
    theta: &'a PyReadonlyArray2<'_, f64>,
    x0: &'a PyReadonlyArray2<'_, f64>,
    theta_hat0: &'a PyReadonlyArray2<'_, f64>,
    u_max: Option<&'a PyReadonlyArray1<'_, f64>>,
    plant_true: Option<&'a PyReadonlyArray2<'_, f64>>,
    disturbance: Option<&'a PyReadonlyArray2<'_, f64>>,
) -> PyResult<BatchInputs<'a>> {
    Ok(BatchInputs {
        theta: slice("theta", theta)?,
        x0: slice("x0", x0)?,
        theta_hat0: slice("theta_hat0", theta_hat0)?,
        u_max: u_max.map(|a| slice1("u_max", a)).transpose()?,
        plant_true: plant_true.map(|a| slice("plant_true", a)).transpose()?,
        disturbance: disturbance.map(|a| slice("disturbance", a)).transpose()?,
    })
}

/// `name` (one of [`METHODS`]) with its settings; an unknown name is an error listing them.
pub(crate) fn method_spec(
    name: &str,
    rtol: f64,
    atol: f64,
    dt: f64,
    min_step: f64,
) -> PyResult<MethodSpec> {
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

/// The rows of `states`, contiguous, checked to have the controller's state length.
pub(crate) fn state_rows<'a>(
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

/// The outputs of a batch of `n` rows as the dict of NumPy arrays that `batch_sim` returns,
/// with the samples at `n_t` times when `samples` (a `t_eval` was given).
pub(crate) fn output_dict<'py>(
    py: Python<'py>,
    out: BatchOutput,
    n: usize,
    n_t: usize,
    samples: bool,
) -> PyResult<Bound<'py, PyDict>> {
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
    if samples {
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
        return Err(internal(&format!(
            "output {name:?} is not in OUTPUT_FIELDS"
        )));
    }
    Ok(d)
}

//! What a batch is: its settings ([`BatchSpec`], [`MethodSpec`]) and its per-row inputs
//! ([`BatchInputs`]), with their validation, and the lists of methods and output fields that
//! the bindings export.

use crate::controller::ControllerSpec;
use crate::error::{positive, CoreError};
use crate::plant::{Constants, PlantParams};

/// The integration methods' names, as users select them.
pub const METHODS: [&str; 2] = ["dopri5", "rk4"];

/// The per-row outputs of a batch, in the order the bindings hand them over: the summaries,
/// then the samples at the output times.
pub const OUTPUT_FIELDS: [&str; 15] = [
    "status",
    "t_reached",
    "state_final",
    "n_steps",
    "n_rejected",
    "n_rhs",
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
    "states",
    "u",
];

/// The integration method and its settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MethodSpec {
    Rk4 { dt: f64 },
    Dopri5 { rtol: f64, atol: f64, min_step: f64 },
}

impl MethodSpec {
    /// The default step budget: 100 000 attempted steps for Dormand–Prince, none for RK4.
    pub fn default_max_steps(&self) -> u64 {
        match self {
            MethodSpec::Rk4 { .. } => u64::MAX,
            MethodSpec::Dopri5 { .. } => 100_000,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), CoreError> {
        match *self {
            MethodSpec::Rk4 { dt } => positive("dt", dt),
            MethodSpec::Dopri5 {
                rtol,
                atol,
                min_step,
            } => {
                positive("rtol", rtol)?;
                positive("atol", atol)?;
                if min_step.is_finite() && min_step >= 0.0 {
                    Ok(())
                } else {
                    Err(CoreError::arg(
                        "min_step",
                        format!("must be finite and >= 0, got {min_step}"),
                    ))
                }
            }
        }
    }
}

/// Everything about a batch except its per-row inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchSpec {
    pub controller: ControllerSpec,
    pub plant: PlantParams,
    pub method: MethodSpec,
    pub t_final: f64,
    /// Attempted-step budget per trajectory; `None` for the method's default.
    pub max_steps: Option<u64>,
    /// Output times, increasing, within `[0, t_final]`; empty for summaries only.
    pub t_eval: Vec<f64>,
    /// A state beyond this magnitude ends the trajectory as DIVERGED.
    pub diverge_above: f64,
    /// Worker threads; `None` for one per available core.
    pub num_threads: Option<usize>,
}

impl BatchSpec {
    /// The paper's plant, "ii" with default gains, Dormand–Prince at (1e-6, 1e-9), 20 s.
    pub fn new(controller: ControllerSpec, method: MethodSpec) -> Self {
        BatchSpec {
            controller,
            plant: PlantParams::default(),
            method,
            t_final: 20.0,
            max_steps: None,
            t_eval: Vec::new(),
            diverge_above: 1e4,
            num_threads: None,
        }
    }

    /// The attempted-step budget per trajectory: `max_steps`, or the method's default.
    pub fn step_budget(&self) -> u64 {
        self.max_steps
            .unwrap_or_else(|| self.method.default_max_steps())
    }

    /// Checks every setting; returns the plant constants.
    pub fn validate(&self) -> Result<Constants, CoreError> {
        let k = self.plant.constants()?;
        self.controller.validate()?;
        self.method.validate()?;
        positive("t_final", self.t_final)?;
        if self.max_steps == Some(0) {
            return Err(CoreError::arg("max_steps", "must be >= 1"));
        }
        if self.diverge_above.is_nan() || self.diverge_above <= 0.0 {
            return Err(CoreError::arg(
                "diverge_above",
                format!("must be > 0, got {}", self.diverge_above),
            ));
        }
        if self.num_threads == Some(0) {
            return Err(CoreError::arg("num_threads", "must be >= 1"));
        }
        for (j, &t) in self.t_eval.iter().enumerate() {
            if !t.is_finite() || t < 0.0 || t > self.t_final {
                return Err(CoreError::arg(
                    "t_eval",
                    format!(
                        "t_eval[{j}] = {t} is outside [0, t_final] = [0, {}]",
                        self.t_final
                    ),
                ));
            }
            if j > 0 && t <= self.t_eval[j - 1] {
                return Err(CoreError::arg(
                    "t_eval",
                    format!(
                        "must be strictly increasing; t_eval[{j}] = {t} follows {}",
                        self.t_eval[j - 1]
                    ),
                ));
            }
        }
        Ok(k)
    }
}

/// Per-row inputs, each `3·N` values in row-major order.
#[derive(Clone, Copy, Debug)]
pub struct BatchInputs<'a> {
    pub theta: &'a [f64],
    pub x0: &'a [f64],
    pub theta_hat0: &'a [f64],
}

impl BatchInputs<'_> {
    pub fn rows(&self) -> usize {
        self.theta.len() / 3
    }

    pub(crate) fn validate(&self) -> Result<usize, CoreError> {
        let n = self.rows();
        for (arg, v) in [
            ("theta", self.theta),
            ("x0", self.x0),
            ("theta_hat0", self.theta_hat0),
        ] {
            if v.len() != 3 * n || v.len() % 3 != 0 {
                return Err(CoreError::arg(
                    arg,
                    format!("expected {} values ({n} rows of 3), got {}", 3 * n, v.len()),
                ));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CoreError::InvalidRow {
                    arg,
                    row: i / 3,
                    msg: format!("column {} is {}; inputs must be finite", i % 3, v[i]),
                });
            }
        }
        Ok(n)
    }
}

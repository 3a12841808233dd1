//! What a batch is: its settings ([`BatchSpec`], [`MethodSpec`]) and its per-row inputs
//! ([`BatchInputs`]), with their validation, and the lists of methods and output fields that
//! the bindings export.

use crate::conditions::Conditions;
use crate::controller::ControllerSpec;
use crate::error::{positive, CoreError};
use crate::integrate::Rk4;
use crate::plant::{Constants, PlantParams};

/// The integration methods' names, as users select them.
pub const METHODS: [&str; 4] = ["dopri5", "rk4", "rodas5p", "auto"];

/// The per-row outputs of a batch, in the order the bindings hand them over: the summaries,
/// then the samples at the output times.
pub const OUTPUT_FIELDS: [&str; 19] = [
    "status",
    "t_reached",
    "state_final",
    "n_steps",
    "n_rejected",
    "n_rhs",
    "n_jac",
    "n_lu",
    "n_switch",
    "settling_time",
    "overshoot",
    "iae",
    "ise",
    "u_energy",
    "u_peak",
    "est_error",
    "load_estimate",
    "states",
    "u",
];

/// The integration method and its settings (Rodas5P and "auto", Dormand–Prince switching to
/// Rodas5P where a row turns stiff, take those of Dormand–Prince).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MethodSpec {
    Rk4 { dt: f64 },
    Dopri5 { rtol: f64, atol: f64, min_step: f64 },
    Rodas5p { rtol: f64, atol: f64, min_step: f64 },
    Auto { rtol: f64, atol: f64, min_step: f64 },
}

/// RK4's default step budget per row: 10⁷ steps (about 4·10⁷ evaluations, seconds per row).
/// A fixed-step request beyond it without an explicit `max_steps` is refused before any work:
/// it is far more likely a typo in `dt` than an intended hours-long run.
pub const RK4_DEFAULT_MAX_STEPS: u64 = 10_000_000;

impl MethodSpec {
    /// The default step budget: 100 000 attempted steps for the adaptive methods, 10⁷ for
    /// RK4.
    pub fn default_max_steps(&self) -> u64 {
        match self {
            MethodSpec::Rk4 { .. } => RK4_DEFAULT_MAX_STEPS,
            MethodSpec::Dopri5 { .. } | MethodSpec::Rodas5p { .. } | MethodSpec::Auto { .. } => {
                100_000
            }
        }
    }

    pub(crate) fn validate(&self) -> Result<(), CoreError> {
        match *self {
            MethodSpec::Rk4 { dt } => positive("dt", dt),
            MethodSpec::Dopri5 {
                rtol,
                atol,
                min_step,
            }
            | MethodSpec::Rodas5p {
                rtol,
                atol,
                min_step,
            }
            | MethodSpec::Auto {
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
        if let (MethodSpec::Rk4 { dt }, None) = (self.method, self.max_steps) {
            let steps = Rk4 { dt }.n_steps(self.t_final);
            if steps > RK4_DEFAULT_MAX_STEPS {
                return Err(CoreError::arg(
                    "dt",
                    format!(
                        "dt = {dt:?} needs {steps} RK4 steps per row over t_final = {:?}, beyond \
                         the default budget max_steps = {RK4_DEFAULT_MAX_STEPS}; use a larger \
                         dt, or pass max_steps to allow that many",
                        self.t_final
                    ),
                ));
            }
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

/// Per-row inputs, in row-major order: `theta`, `x0` and `theta_hat0` with 3 values per row;
/// optionally the plant's conditions (`None` for the ideal plant in every row).
#[derive(Clone, Copy, Debug, Default)]
pub struct BatchInputs<'a> {
    pub theta: &'a [f64],
    pub x0: &'a [f64],
    pub theta_hat0: &'a [f64],
    /// The voltage limit of each row (1 value per row; `∞` for none).
    pub u_max: Option<&'a [f64]>,
    /// The true plant `(D, M, B, Km, H, N)` of each row (6 values); the spec's plant otherwise.
    pub plant_true: Option<&'a [f64]>,
    /// The load torque `(d0, d1, ω)` of each row (3 values): `τ_d(t) = d0 + d1·sin(ω·t)`.
    pub disturbance: Option<&'a [f64]>,
}

impl BatchInputs<'_> {
    pub fn rows(&self) -> usize {
        self.theta.len() / 3
    }

    /// The conditions of row `i` (validated inputs), `k` being the nominal plant's constants.
    pub(crate) fn conditions(&self, i: usize, k: &Constants) -> Conditions {
        let mut c = Conditions::ideal(k);
        if let Some(u) = self.u_max {
            c.u_max = u[i];
            c.limited = c.u_max != f64::INFINITY;
        }
        if let Some(p) = self.plant_true {
            c.plant = plant_of_row(&p[6 * i..6 * i + 6]).derive();
        }
        if let Some(d) = self.disturbance {
            c.load = [d[3 * i], d[3 * i + 1], d[3 * i + 2]];
            c.loaded = c.load[0] != 0.0 || c.load[1] != 0.0;
        }
        c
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
        self.validate_conditions(n)?;
        Ok(n)
    }

    fn validate_conditions(&self, n: usize) -> Result<(), CoreError> {
        let sized = |arg: &'static str, v: &[f64], width: usize| {
            if v.len() == width * n {
                Ok(())
            } else {
                Err(CoreError::arg(
                    arg,
                    format!(
                        "expected {} values ({n} rows of {width}), got {}",
                        width * n,
                        v.len()
                    ),
                ))
            }
        };
        if let Some(u) = self.u_max {
            sized("u_max", u, 1)?;
            if let Some(row) = u.iter().position(|&v| v.is_nan() || v <= 0.0) {
                return Err(CoreError::InvalidRow {
                    arg: "u_max",
                    row,
                    msg: format!("must be > 0 (inf for no limit), got {}", u[row]),
                });
            }
        }
        if let Some(p) = self.plant_true {
            sized("plant_true", p, 6)?;
            for row in 0..n {
                let invalid = |msg: String| CoreError::InvalidRow {
                    arg: "plant_true",
                    row,
                    msg,
                };
                match plant_of_row(&p[6 * row..6 * row + 6]).constants() {
                    // "plant.D: must be ..." becomes "plant_true: row 3: D must be ...".
                    Err(CoreError::InvalidArgument { arg, msg }) => {
                        return Err(invalid(format!(
                            "{} {msg}",
                            arg.trim_start_matches("plant.")
                        )))
                    }
                    Err(e) => return Err(e),
                    Ok(k) => {
                        let derived = [k.d0, k.b0, k.n0, k.m0, k.km0, k.h0];
                        if derived.iter().any(|c| !c.is_finite()) {
                            return Err(invalid(
                                "a derived constant (1/D, B/D, N/D, 1/M, Km/M, H/M) is not \
                                 finite"
                                    .into(),
                            ));
                        }
                    }
                }
            }
        }
        if let Some(d) = self.disturbance {
            sized("disturbance", d, 3)?;
            if let Some(i) = d.iter().position(|v| !v.is_finite()) {
                const NAMES: [&str; 3] = ["d0", "d1", "omega"];
                return Err(CoreError::InvalidRow {
                    arg: "disturbance",
                    row: i / 3,
                    msg: format!("{} is {}; it must be finite", NAMES[i % 3], d[i]),
                });
            }
        }
        Ok(())
    }
}

/// The plant of one row of `plant_true`: `(D, M, B, Km, H, N)`.
fn plant_of_row(p: &[f64]) -> PlantParams {
    PlantParams::from_array([p[0], p[1], p[2], p[3], p[4], p[5]])
}

//! The outputs of a batch, column by column.

use crate::observe::RowSummary;

/// What a chunk gives for one row: its summary, and the switches between methods the
/// summary does not carry (zero for the methods that do not switch).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RowResult<const N: usize> {
    pub summary: RowSummary<N>,
    pub n_switch: u64,
}

/// Column-oriented outputs, row-major: `state_final` is `rows × state_dim`, `states`
/// `rows × T × state_dim` and `u` `rows × T`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BatchOutput {
    /// The length of the controller's closed-loop state (six, or more for a controller with
    /// states of its own).
    pub state_dim: usize,
    pub status: Vec<i8>,
    pub t_reached: Vec<f64>,
    pub state_final: Vec<f64>,
    pub n_steps: Vec<i64>,
    pub n_rejected: Vec<i64>,
    pub n_rhs: Vec<i64>,
    pub n_jac: Vec<i64>,
    pub n_lu: Vec<i64>,
    /// Switches between Dormand–Prince and Rodas5P ("auto"; zero for the other methods).
    pub n_switch: Vec<i64>,
    pub settling_time: Vec<f64>,
    pub overshoot: Vec<f64>,
    pub iae: Vec<f64>,
    pub ise: Vec<f64>,
    pub u_energy: Vec<f64>,
    pub u_peak: Vec<f64>,
    pub est_error: Vec<f64>,
    /// The controller's estimate of the load torque d0 at the row's final state; NaN for a
    /// controller that estimates none.
    pub load_estimate: Vec<f64>,
    pub states: Vec<f64>,
    pub u: Vec<f64>,
}

impl BatchOutput {
    pub(crate) fn with_capacity(n: usize, state_dim: usize) -> Self {
        let v = || Vec::with_capacity(n);
        BatchOutput {
            state_dim,
            status: Vec::with_capacity(n),
            t_reached: v(),
            state_final: Vec::with_capacity(state_dim * n),
            n_steps: Vec::with_capacity(n),
            n_rejected: Vec::with_capacity(n),
            n_rhs: Vec::with_capacity(n),
            n_jac: Vec::with_capacity(n),
            n_lu: Vec::with_capacity(n),
            n_switch: Vec::with_capacity(n),
            settling_time: v(),
            overshoot: v(),
            iae: v(),
            ise: v(),
            u_energy: v(),
            u_peak: v(),
            est_error: v(),
            load_estimate: v(),
            states: Vec::new(),
            u: Vec::new(),
        }
    }

    pub(crate) fn push<const N: usize>(&mut self, row: &RowResult<N>) {
        debug_assert_eq!(N, self.state_dim);
        let r = &row.summary;
        self.status.push(r.status.code());
        self.t_reached.push(r.t_reached);
        self.state_final.extend_from_slice(&r.state_final);
        self.n_steps.push(r.n_steps as i64);
        self.n_rejected.push(r.n_rejected as i64);
        self.n_rhs.push(r.n_rhs as i64);
        self.n_jac.push(r.n_jac as i64);
        self.n_lu.push(r.n_lu as i64);
        self.n_switch.push(row.n_switch as i64);
        self.settling_time.push(r.settling_time);
        self.overshoot.push(r.overshoot);
        self.iae.push(r.iae);
        self.ise.push(r.ise);
        self.u_energy.push(r.u_energy);
        self.u_peak.push(r.u_peak);
        self.est_error.push(r.est_error);
        self.load_estimate.push(r.load_estimate);
    }
}

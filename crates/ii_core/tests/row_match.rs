//! What the lane tests share: rows that exercise every ending, every controller with default
//! and other gains, a plant other than the paper's, per-row conditions, and the check that
//! runs rows as one batch and compares every row with the scalar integrator run alone.

#![allow(clippy::needless_range_loop)]

use ii_core::batch::{run_batch, BatchInputs, BatchOutput, BatchSpec, MethodSpec};
use ii_core::closed_loop::ClosedLoop;
use ii_core::conditions::Conditions;
use ii_core::controller::{BsGains, Controller, IiExtGains, IiGains, CONTROLLERS};
use ii_core::integrate::{Auto, Dopri5, Integrator, Observer, Outcome, Rk4, Rodas5p};
use ii_core::observe::{RowSummary, TrajectoryObserver};
use ii_core::{with_controller, ControllerSpec, PlantParams, Vec3};
use std::sync::Mutex;

/// Rows chosen to exercise every ending: regulation, escape (θ̂3 = 0), a singular input gain
/// (θ̂3 < 0), a tiny step budget is set per spec, plus odd starts.
pub(crate) fn rows() -> Vec<([f64; 3], [f64; 3], [f64; 3])> {
    let mut v = vec![
        ([0.1, 0.2, 0.3], [0.5, 0.0, 0.0], [0.0, 0.0, 0.3]),
        ([0.1, 0.2, 0.3], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([0.1, 0.2, 0.3], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([0.4, 0.1, 0.2], [-0.45, 0.3, 0.1], [0.05, -0.05, 0.2]),
        ([0.1, 0.2, 0.3], [0.2, 0.0, 0.5], [0.0, 0.0, -2.0]),
    ];
    for i in 0..13 {
        let a = (i as f64 * 0.618_033_988_75).fract();
        let b = (i as f64 * 0.414_213_562_37).fract();
        v.push((
            [0.5 * a, 0.5 * b, 0.25],
            [a - 0.5, b - 0.5, 0.0],
            [0.0, 0.0, 0.25],
        ));
    }
    v
}

/// A row's summary with its final state of whatever length.
struct Row {
    summary: RowSummary<6>,
    state_final: Vec<f64>,
    /// Switches between Dormand–Prince and Rodas5P ("auto").
    n_switch: u64,
}

impl Row {
    fn of<const N: usize>(r: RowSummary<N>) -> Row {
        let mut head = [0.0; 6];
        head.copy_from_slice(&r.state_final[..6]);
        Row {
            summary: RowSummary {
                state_final: head,
                status: r.status,
                t_reached: r.t_reached,
                n_steps: r.n_steps,
                n_rejected: r.n_rejected,
                n_rhs: r.n_rhs,
                n_jac: r.n_jac,
                n_lu: r.n_lu,
                settling_time: r.settling_time,
                overshoot: r.overshoot,
                iae: r.iae,
                ise: r.ise,
                u_energy: r.u_energy,
                u_peak: r.u_peak,
                est_error: r.est_error,
                load_estimate: r.load_estimate,
            },
            state_final: r.state_final.to_vec(),
            n_switch: 0,
        }
    }
}

/// A method run on one row's closed loop: the explicit integrators, Rodas5P and "auto".
trait RowMethod {
    fn run<const N: usize, C: Controller<N>, O: Observer<N>>(
        &self,
        sys: &ClosedLoop<C>,
        y0: ii_core::State<N>,
        t_final: f64,
        max_steps: u64,
        obs: &mut O,
    ) -> Outcome<N>;
}

macro_rules! row_method {
    ($($t:ty),*) => {$(
        impl RowMethod for $t {
            fn run<const N: usize, C: Controller<N>, O: Observer<N>>(
                &self,
                sys: &ClosedLoop<C>,
                y0: ii_core::State<N>,
                t_final: f64,
                max_steps: u64,
                obs: &mut O,
            ) -> Outcome<N> {
                self.integrate(sys, 0.0, y0, t_final, max_steps, obs)
            }
        }
    )*};
}
row_method!(Dopri5, Rk4, Rodas5p, Auto);

fn scalar_row<I: RowMethod>(
    integ: &I,
    spec: &BatchSpec,
    max_steps: u64,
    row: &([f64; 3], [f64; 3], [f64; 3]),
    conditions: Option<Conditions>,
) -> (Row, Vec<f64>, Vec<f64>) {
    let k = spec.plant.constants().unwrap();
    with_controller!(spec.controller, |c| {
        let conditions = conditions.unwrap_or(Conditions::ideal(&k));
        let sys = ClosedLoop::with_conditions(k, Vec3::from(row.0), c, conditions);
        let n_t = spec.t_eval.len();
        let y0 = c.initial_state(&k, &row.1, &row.2, conditions.u_max);
        let (mut s, mut u) = (vec![f64::NAN; y0.len() * n_t], vec![f64::NAN; n_t]);
        let summary = {
            let mut obs = TrajectoryObserver::new(
                &sys,
                spec.diverge_above,
                &spec.t_eval,
                &mut s,
                &mut u,
                None,
            );
            let out = integ.run(&sys, y0, spec.t_final, max_steps, &mut obs);
            Row {
                n_switch: out.n_switch,
                ..Row::of(obs.finish(&out))
            }
        };
        (summary, s, u)
    })
}

/// Every controller with its default gains, then with gains none of which is the default.
pub(crate) fn controllers() -> Vec<ControllerSpec> {
    let mut v: Vec<ControllerSpec> = CONTROLLERS
        .iter()
        .map(|c| ControllerSpec::by_name(c.name).unwrap())
        .collect();
    let ii = IiGains {
        delta: 1.7,
        k1: 0.6,
        k2: 1.4,
        k_load: 0.0,
    };
    v.push(ControllerSpec::Ii(ii));
    v.push(ControllerSpec::IiPaper(ii));
    v.push(ControllerSpec::Bs(BsGains {
        c: [1.3, 0.8, 2.1],
        gamma: [0.7, 1.6, 0.4],
        theta3_min: 0.05,
        gamma_load: 0.0,
    }));
    let ext = IiExtGains {
        delta: 1.7,
        k1: 0.6,
        k2: 1.4,
        gamma3: 0.05,
        kappa: 0.03,
        c4: 2.5,
        anti_windup: true,
        k_load: 0.0,
    };
    v.push(ControllerSpec::IiExt(ext));
    // The law that does not know the voltage limit.
    v.push(ControllerSpec::IiExt(IiExtGains {
        anti_windup: false,
        ..ext
    }));
    v
}

/// A plant none of whose parameters is the paper's (so D0, B0, N0, M0, Km0, H0 all differ).
pub(crate) fn other_plant() -> PlantParams {
    PlantParams {
        d: 1.3,
        m: 0.06,
        b: 0.8,
        km: 9.0,
        h: 0.6,
        n: 8.5,
    }
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

/// The tests that switch lane paths take turns: the switch is process-wide (harmless to other
/// tests, whose results do not depend on it, but each of these means to check every path).
pub(crate) static PATHS: Mutex<()> = Mutex::new(());

/// Runs `rows` as one batch and checks every row against the scalar integrator run alone.
pub(crate) fn assert_rows_match(
    spec: &BatchSpec,
    rows: &[([f64; 3], [f64; 3], [f64; 3])],
) -> BatchOutput {
    assert_rows_match_under(spec, rows, &RowConditions::default())
}

/// Per-row conditions, as the batch takes them.
#[derive(Default)]
pub(crate) struct RowConditions {
    pub(crate) u_max: Option<Vec<f64>>,
    pub(crate) plant_true: Option<Vec<f64>>,
    pub(crate) disturbance: Option<Vec<f64>>,
}

impl RowConditions {
    /// Row `i`'s conditions, built here from the test's own values.
    fn of_row(&self, i: usize, nominal: &PlantParams) -> Conditions {
        let plant = match &self.plant_true {
            Some(p) => PlantParams::from_array(std::array::from_fn(|j| p[6 * i + j])),
            None => *nominal,
        };
        let load = match &self.disturbance {
            Some(d) => [d[3 * i], d[3 * i + 1], d[3 * i + 2]],
            None => [0.0; 3],
        };
        Conditions {
            plant: plant.constants().unwrap(),
            u_max: self.u_max.as_ref().map_or(f64::INFINITY, |u| u[i]),
            limited: self.u_max.as_ref().is_some_and(|u| u[i] != f64::INFINITY),
            load,
            loaded: load[0] != 0.0 || load[1] != 0.0,
        }
    }
}

/// Runs `rows` under per-row `conditions` as one batch and checks every row against the scalar
/// integrator run alone.
pub(crate) fn assert_rows_match_under(
    spec: &BatchSpec,
    rows: &[([f64; 3], [f64; 3], [f64; 3])],
    conditions: &RowConditions,
) -> BatchOutput {
    let theta: Vec<f64> = rows.iter().flat_map(|r| r.0).collect();
    let x0: Vec<f64> = rows.iter().flat_map(|r| r.1).collect();
    let th0: Vec<f64> = rows.iter().flat_map(|r| r.2).collect();
    let inputs = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
        u_max: conditions.u_max.as_deref(),
        plant_true: conditions.plant_true.as_deref(),
        disturbance: conditions.disturbance.as_deref(),
    };
    let method = spec.method;
    let name = format!(
        "{:?} {:?} above {}",
        spec.controller, spec.plant, spec.diverge_above
    );
    let batch = run_batch(spec, &inputs, None).unwrap();
    let budget = spec.max_steps.unwrap_or(method.default_max_steps());
    let n_t = spec.t_eval.len();
    for (i, row) in rows.iter().enumerate() {
        let cond = Some(conditions.of_row(i, &spec.plant));
        let (row_out, s, u) = match method {
            MethodSpec::Dopri5 {
                rtol,
                atol,
                min_step,
            } => scalar_row(
                &Dopri5 {
                    rtol,
                    atol,
                    min_step,
                    h0: None,
                },
                spec,
                budget,
                row,
                cond,
            ),
            MethodSpec::Rk4 { dt } => scalar_row(&Rk4 { dt }, spec, budget, row, cond),
            MethodSpec::Rodas5p {
                rtol,
                atol,
                min_step,
            } => scalar_row(
                &Rodas5p {
                    rtol,
                    atol,
                    min_step,
                    h0: None,
                },
                spec,
                budget,
                row,
                cond,
            ),
            MethodSpec::Auto {
                rtol,
                atol,
                min_step,
            } => scalar_row(
                &Auto {
                    rtol,
                    atol,
                    min_step,
                    h0: None,
                },
                spec,
                budget,
                row,
                cond,
            ),
        };
        let ctx = format!("{name} {method:?} t_eval {n_t} row {i}");
        let (r, dim) = (&row_out.summary, batch.state_dim);
        assert_eq!(row_out.state_final.len(), dim, "{ctx}");
        assert_eq!(batch.status[i], r.status.code(), "{ctx}");
        assert_eq!(batch.n_steps[i] as u64, r.n_steps, "{ctx}");
        assert_eq!(batch.n_rejected[i] as u64, r.n_rejected, "{ctx}");
        assert_eq!(batch.n_rhs[i] as u64, r.n_rhs, "{ctx}");
        assert_eq!(batch.n_jac[i] as u64, r.n_jac, "{ctx}");
        assert_eq!(batch.n_lu[i] as u64, r.n_lu, "{ctx}");
        assert_eq!(batch.n_switch[i] as u64, row_out.n_switch, "{ctx}");
        assert!(same(batch.t_reached[i], r.t_reached), "{ctx}");
        for j in 0..dim {
            assert!(
                same(batch.state_final[dim * i + j], row_out.state_final[j]),
                "{ctx} state {j}"
            );
        }
        for (got, want) in [
            (batch.settling_time[i], r.settling_time),
            (batch.overshoot[i], r.overshoot),
            (batch.iae[i], r.iae),
            (batch.ise[i], r.ise),
            (batch.u_energy[i], r.u_energy),
            (batch.u_peak[i], r.u_peak),
            (batch.est_error[i], r.est_error),
        ] {
            assert!(same(got, want), "{ctx}: {got} vs {want}");
        }
        for j in 0..dim * n_t {
            assert!(
                same(batch.states[dim * n_t * i + j], s[j]),
                "{ctx} sample {j}"
            );
        }
        for j in 0..n_t {
            assert!(same(batch.u[n_t * i + j], u[j]), "{ctx} u sample {j}");
        }
    }
    batch
}

/// Conditions that vary by row and are neutral in some rows: voltage limits (none, loose,
/// biting), true plants (the nominal one, others), load torques (none, constant, sinusoidal,
/// a zero torque at a nonzero frequency).
pub(crate) fn mixed_conditions(n: usize, nominal: &PlantParams) -> RowConditions {
    let u_max = [f64::INFINITY, 12.0, 1.5, 4.0, f64::INFINITY, 0.7];
    let factors = [1.0, 1.08, 0.93, 1.0, 1.1, 0.9];
    let load = [
        [0.0, 0.0, 0.0],
        [0.5, 0.0, 0.0],
        [0.3, 0.8, 2.0],
        [0.0, 0.0, 7.0],
        [-0.4, 1.2, 0.5],
        [0.0, 0.6, 11.0],
    ];
    RowConditions {
        u_max: Some((0..n).map(|i| u_max[i % 6]).collect()),
        plant_true: Some(
            (0..n)
                .flat_map(|i| {
                    let f = factors[(i + 1) % 6];
                    let g = factors[(i + 3) % 6];
                    [
                        nominal.d * f,
                        nominal.m * g,
                        nominal.b * f,
                        nominal.km * g,
                        nominal.h * f,
                        nominal.n * g,
                    ]
                })
                .collect(),
        ),
        disturbance: Some((0..n).flat_map(|i| load[(i + 2) % 6]).collect()),
    }
}

/// Rows `rows` of `a` and `b` agree bit for bit: status, counters, metrics, final state and
/// samples.
pub(crate) fn assert_same_rows(a: &BatchOutput, b: &BatchOutput, rows: Vec<usize>, ctx: &str) {
    let dim = a.state_dim;
    let n_t = a.u.len() / a.status.len();
    for i in rows {
        assert_eq!(a.status[i], b.status[i], "{ctx} row {i}");
        assert_eq!(a.n_steps[i], b.n_steps[i], "{ctx} row {i}");
        assert_eq!(a.n_rhs[i], b.n_rhs[i], "{ctx} row {i}");
        assert_eq!(a.n_rejected[i], b.n_rejected[i], "{ctx} row {i}");
        assert_eq!(a.n_jac[i], b.n_jac[i], "{ctx} row {i}");
        assert_eq!(a.n_lu[i], b.n_lu[i], "{ctx} row {i}");
        let scalars = |o: &BatchOutput| {
            vec![
                o.t_reached[i],
                o.settling_time[i],
                o.overshoot[i],
                o.iae[i],
                o.ise[i],
                o.u_energy[i],
                o.u_peak[i],
                o.est_error[i],
            ]
        };
        let mut va = scalars(a);
        let mut vb = scalars(b);
        va.extend_from_slice(&a.state_final[dim * i..dim * (i + 1)]);
        vb.extend_from_slice(&b.state_final[dim * i..dim * (i + 1)]);
        va.extend_from_slice(&a.states[dim * n_t * i..dim * n_t * (i + 1)]);
        vb.extend_from_slice(&b.states[dim * n_t * i..dim * n_t * (i + 1)]);
        va.extend_from_slice(&a.u[n_t * i..n_t * (i + 1)]);
        vb.extend_from_slice(&b.u[n_t * i..n_t * (i + 1)]);
        for (j, (x, y)) in va.iter().zip(&vb).enumerate() {
            assert!(same(*x, *y), "{ctx} row {i} value {j}: {x} vs {y}");
        }
    }
}

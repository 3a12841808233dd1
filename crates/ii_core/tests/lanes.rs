//! The lane paths give every row exactly (bit for bit) what the scalar integrators give it
//! alone, for every controller, both methods, the paper's and other plants and gains, ordinary
//! and failing rows, with and without outputs.

#![allow(clippy::needless_range_loop)]

use ii_core::batch::{run_batch, BatchInputs, BatchOutput, BatchSpec, MethodSpec};
use ii_core::closed_loop::ClosedLoop;
use ii_core::controller::{BsGains, IiExtGains, IiGains, CONTROLLERS};
use ii_core::integrate::{Dopri5, Integrator, Rk4};
use ii_core::observe::{RowSummary, TrajectoryObserver};
use std::sync::Mutex;

use ii_core::controller::Controller;
use ii_core::{set_lane_path, with_controller, ControllerSpec, LanePath, PlantParams};
use ii_core::{Status, Vec3};

/// Rows chosen to exercise every ending: regulation, escape (θ̂3 = 0), a singular input gain
/// (θ̂3 < 0), a tiny step budget is set per spec, plus odd starts.
fn rows() -> Vec<([f64; 3], [f64; 3], [f64; 3])> {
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
                settling_time: r.settling_time,
                overshoot: r.overshoot,
                iae: r.iae,
                ise: r.ise,
                u_energy: r.u_energy,
                u_peak: r.u_peak,
                est_error: r.est_error,
            },
            state_final: r.state_final.to_vec(),
        }
    }
}

fn scalar_row<I: Integrator>(
    integ: &I,
    spec: &BatchSpec,
    max_steps: u64,
    row: &([f64; 3], [f64; 3], [f64; 3]),
) -> (Row, Vec<f64>, Vec<f64>) {
    let k = spec.plant.constants().unwrap();
    with_controller!(spec.controller, |c| {
        let sys = ClosedLoop::new(k, Vec3::from(row.0), c);
        let n_t = spec.t_eval.len();
        let y0 = c.initial_state(&k, &row.1, &row.2);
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
            let out = integ.integrate(&sys, 0.0, y0, spec.t_final, max_steps, &mut obs);
            Row::of(obs.finish(&out))
        };
        (summary, s, u)
    })
}

/// Every controller with its default gains, then with gains none of which is the default.
fn controllers() -> Vec<ControllerSpec> {
    let mut v: Vec<ControllerSpec> = CONTROLLERS
        .iter()
        .map(|c| ControllerSpec::by_name(c.name).unwrap())
        .collect();
    let ii = IiGains {
        delta: 1.7,
        k1: 0.6,
        k2: 1.4,
    };
    v.push(ControllerSpec::Ii(ii));
    v.push(ControllerSpec::IiPaper(ii));
    v.push(ControllerSpec::Bs(BsGains {
        c: [1.3, 0.8, 2.1],
        gamma: [0.7, 1.6, 0.4],
        theta3_min: 0.05,
    }));
    v.push(ControllerSpec::IiExt(IiExtGains {
        delta: 1.7,
        k1: 0.6,
        k2: 1.4,
        gamma3: 0.05,
        kappa: 0.03,
        c4: 2.5,
    }));
    v
}

/// A plant none of whose parameters is the paper's (so D0, B0, N0, M0, Km0, H0 all differ).
fn other_plant() -> PlantParams {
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
static PATHS: Mutex<()> = Mutex::new(());

#[test]
fn lanes_match_the_scalar_integrators_bit_for_bit() {
    // The widest lanes this CPU has (chosen at run time), then AVX2, then the portable ones.
    let _turn = PATHS.lock().unwrap_or_else(|e| e.into_inner());
    for path in [LanePath::Widest, LanePath::Avx2, LanePath::Portable] {
        set_lane_path(path);
        check_lanes();
    }
    set_lane_path(LanePath::Widest);
}

fn check_lanes() {
    let rows = rows();
    let methods = [
        MethodSpec::Dopri5 {
            rtol: 1e-7,
            atol: 1e-10,
            min_step: 0.0,
        },
        MethodSpec::Rk4 { dt: 2e-3 },
    ];
    for controller in controllers() {
        for (plant, diverge_above) in [(PlantParams::default(), 1e4), (other_plant(), 40.0)] {
            for method in methods {
                for (t_eval, max_steps) in [(vec![], None), (vec![0.0, 0.3, 1.7, 3.0], Some(400))] {
                    let spec = BatchSpec {
                        t_final: 3.0,
                        t_eval: t_eval.clone(),
                        max_steps,
                        num_threads: Some(2),
                        plant,
                        diverge_above,
                        ..BatchSpec::new(controller, method)
                    };
                    let batch = assert_rows_match(&spec, &rows);
                    // The endings this set of rows is meant to exercise.
                    if max_steps.is_none() {
                        assert!(batch.status.contains(&0), "{controller:?} {method:?}");
                        // θ̂3(0) = 0 escapes under the paper's I&I laws on its plant.
                        let escapes = matches!(
                            controller,
                            ControllerSpec::Ii(_) | ControllerSpec::IiPaper(_)
                        );
                        if escapes && plant == PlantParams::default() {
                            assert!(
                                batch.status.contains(&1),
                                "{controller:?} {method:?}: no DIVERGED row"
                            );
                        }
                    }
                }
            }
        }
    }
}

/// The lanes' step control where the scalar one fails a row: a floor on the step that the
/// controller runs into (STEP_TOO_SMALL) and values that overflow when nothing counts as
/// divergence (NONFINITE).
#[test]
fn lanes_match_the_scalar_integrators_where_steps_fail() {
    let mut rows = rows();
    rows.push(([0.1, 0.2, 0.3], [1e120, 0.0, 0.0], [0.0, 0.0, 0.3]));
    rows.push(([0.1, 0.2, 0.3], [0.3, 1e110, 0.0], [0.0, 0.0, 0.3]));
    let _turn = PATHS.lock().unwrap_or_else(|e| e.into_inner());
    for path in [LanePath::Widest, LanePath::Avx2, LanePath::Portable] {
        set_lane_path(path);
        let floor = BatchSpec {
            t_final: 3.0,
            num_threads: Some(2),
            ..BatchSpec::new(
                ControllerSpec::by_name("ii").unwrap(),
                MethodSpec::Dopri5 {
                    rtol: 1e-7,
                    atol: 1e-10,
                    min_step: 0.02,
                },
            )
        };
        for controller in controllers() {
            let floor = BatchSpec {
                controller,
                ..floor.clone()
            };
            let batch = assert_rows_match(&floor, &rows);
            assert!(
                batch.status.contains(&Status::StepTooSmall.code()),
                "{controller:?}"
            );
            for method in [floor.method, MethodSpec::Rk4 { dt: 2e-3 }] {
                let unbounded = BatchSpec {
                    diverge_above: f64::INFINITY,
                    method,
                    ..floor.clone()
                };
                let batch = assert_rows_match(&unbounded, &rows);
                assert!(
                    batch.status.contains(&Status::NonFinite.code()),
                    "{controller:?} {method:?}"
                );
            }
        }
    }
    set_lane_path(LanePath::Widest);
}

/// Runs `rows` as one batch and checks every row against the scalar integrator run alone.
fn assert_rows_match(spec: &BatchSpec, rows: &[([f64; 3], [f64; 3], [f64; 3])]) -> BatchOutput {
    let theta: Vec<f64> = rows.iter().flat_map(|r| r.0).collect();
    let x0: Vec<f64> = rows.iter().flat_map(|r| r.1).collect();
    let th0: Vec<f64> = rows.iter().flat_map(|r| r.2).collect();
    let inputs = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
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
            ),
            MethodSpec::Rk4 { dt } => scalar_row(&Rk4 { dt }, spec, budget, row),
        };
        let ctx = format!("{name} {method:?} t_eval {n_t} row {i}");
        let (r, dim) = (&row_out.summary, batch.state_dim);
        assert_eq!(row_out.state_final.len(), dim, "{ctx}");
        assert_eq!(batch.status[i], r.status.code(), "{ctx}");
        assert_eq!(batch.n_steps[i] as u64, r.n_steps, "{ctx}");
        assert_eq!(batch.n_rejected[i] as u64, r.n_rejected, "{ctx}");
        assert_eq!(batch.n_rhs[i] as u64, r.n_rhs, "{ctx}");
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

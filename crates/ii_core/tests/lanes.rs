//! The lane paths give every row exactly (bit for bit) what the scalar integrators give it
//! alone, for every controller, both explicit methods, the paper's and other plants and gains,
//! ordinary and failing rows, with and without outputs, and under per-row conditions (voltage
//! limits, true plants, load torques) as without them. Rodas5P and "auto" on the lanes are in
//! `lanes_stiff`; the rows, controllers and the row-by-row check in `row_match`.

#![allow(clippy::needless_range_loop)]

use ii_core::batch::{run_batch, BatchInputs, BatchSpec, MethodSpec};
use ii_core::{set_lane_path, ControllerSpec, LanePath, PlantParams, Status};

use crate::row_match::{
    assert_rows_match, assert_rows_match_under, assert_same_rows, controllers, mixed_conditions,
    other_plant, rows, PATHS,
};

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

#[test]
fn lanes_match_the_scalar_integrators_under_the_plant_s_conditions() {
    let rows = rows();
    let _turn = PATHS.lock().unwrap_or_else(|e| e.into_inner());
    for path in [LanePath::Widest, LanePath::Avx2, LanePath::Portable] {
        set_lane_path(path);
        for controller in controllers() {
            for method in [
                MethodSpec::Dopri5 {
                    rtol: 1e-7,
                    atol: 1e-10,
                    min_step: 0.0,
                },
                MethodSpec::Rk4 { dt: 2e-3 },
            ] {
                for plant in [PlantParams::default(), other_plant()] {
                    let spec = BatchSpec {
                        t_final: 3.0,
                        t_eval: vec![0.0, 0.3, 1.7, 3.0],
                        num_threads: Some(2),
                        plant,
                        diverge_above: 40.0,
                        ..BatchSpec::new(controller, method)
                    };
                    let conditions = mixed_conditions(rows.len(), &plant);
                    let batch = assert_rows_match_under(&spec, &rows, &conditions);
                    // The limits bite: some row's recorded input sits on its limit.
                    let u_max = conditions.u_max.as_ref().unwrap();
                    let n_t = spec.t_eval.len();
                    let clipped = (0..rows.len())
                        .any(|i| (0..n_t).any(|j| batch.u[n_t * i + j].abs() == u_max[i]));
                    assert!(clipped, "{controller:?} {method:?}: no row saturated");
                    for i in 0..rows.len() {
                        assert!(batch.u_peak[i].is_nan() || batch.u_peak[i] <= u_max[i]);
                    }
                }
            }
        }
    }
    set_lane_path(LanePath::Widest);
}

/// Neutral conditions (no limit, the nominal plant as the true one, a zero torque) give every
/// output bit for bit as leaving the conditions out; rows under other conditions in the same
/// batch change nothing for the rows without.
#[test]
fn neutral_conditions_change_no_bit() {
    let rows = rows();
    let n = rows.len();
    let plant = other_plant();
    let theta: Vec<f64> = rows.iter().flat_map(|r| r.0).collect();
    let x0: Vec<f64> = rows.iter().flat_map(|r| r.1).collect();
    let th0: Vec<f64> = rows.iter().flat_map(|r| r.2).collect();
    let bare = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    let u_inf = vec![f64::INFINITY; n];
    let nominal: Vec<f64> = (0..n)
        .flat_map(|_| [plant.d, plant.m, plant.b, plant.km, plant.h, plant.n])
        .collect();
    let zero: Vec<f64> = (0..n).flat_map(|i| [0.0, 0.0, i as f64]).collect();
    let neutral = BatchInputs {
        u_max: Some(&u_inf),
        plant_true: Some(&nominal),
        disturbance: Some(&zero),
        ..bare
    };
    // Every other row stressed: a limit, a heavier arm and a load.
    let mut u_mix = u_inf.clone();
    let mut p_mix = nominal.clone();
    let mut d_mix = zero.clone();
    for i in (1..n).step_by(2) {
        u_mix[i] = 2.0;
        p_mix[6 * i] *= 1.1;
        d_mix[3 * i] = 0.4;
        d_mix[3 * i + 1] = 0.7;
    }
    let mixed = BatchInputs {
        u_max: Some(&u_mix),
        plant_true: Some(&p_mix),
        disturbance: Some(&d_mix),
        ..bare
    };
    for controller in controllers() {
        for method in [
            MethodSpec::Dopri5 {
                rtol: 1e-7,
                atol: 1e-10,
                min_step: 0.0,
            },
            MethodSpec::Rk4 { dt: 2e-3 },
        ] {
            let spec = BatchSpec {
                t_final: 3.0,
                t_eval: vec![0.0, 0.3, 1.7, 3.0],
                num_threads: Some(2),
                plant,
                diverge_above: 40.0,
                ..BatchSpec::new(controller, method)
            };
            let a = run_batch(&spec, &bare, None).unwrap();
            let b = run_batch(&spec, &neutral, None).unwrap();
            let c = run_batch(&spec, &mixed, None).unwrap();
            let ctx = format!("{controller:?} {method:?}");
            assert_same_rows(&a, &b, (0..n).collect(), &ctx);
            assert_same_rows(&a, &c, (0..n).step_by(2).collect(), &ctx);
        }
    }
}

//! The stiff methods in a batch: Rodas5P's rows, which run on the scalar path in every batch,
//! and "auto" on every lane path, which hands a row that turns stiff over to the scalar
//! "auto". Every row is what the integrator gives it alone, whatever the threads and chunks.

#![allow(clippy::needless_range_loop)]

use ii_core::batch::{run_batch, BatchInputs, BatchOutput, BatchSpec, MethodSpec};
use ii_core::{set_lane_path, LanePath};

use crate::problems::{default_box_row, stiff_ii_ext};
use crate::row_match::{
    assert_rows_match, assert_rows_match_under, assert_same_rows, controllers, mixed_conditions,
    rows, PATHS,
};

/// Rodas5P's rows, mixed stiff ("ii_ext" at γ3 = 0.7, κ = 0.5, c4 = 2) and not, with and
/// without conditions: each row is what the integrator gives it alone, and the same bits on
/// one thread and on two with other chunks.
#[test]
fn rodas5p_rows_match_the_integrator_alone_whatever_the_threads() {
    let rows = rows();
    let mut specs = controllers();
    specs.push(stiff_ii_ext());
    let method = MethodSpec::Rodas5p {
        rtol: 1e-7,
        atol: 1e-10,
        min_step: 0.0,
    };
    for controller in specs {
        let spec = BatchSpec {
            t_final: 3.0,
            t_eval: vec![0.0, 0.3, 1.7, 3.0],
            num_threads: Some(1),
            diverge_above: 40.0,
            ..BatchSpec::new(controller, method)
        };
        let one = assert_rows_match(&spec, &rows);
        let conditions = mixed_conditions(rows.len(), &spec.plant);
        assert_rows_match_under(&spec, &rows, &conditions);
        let two = run_batch(
            &BatchSpec {
                num_threads: Some(2),
                ..spec.clone()
            },
            &BatchInputs {
                theta: &rows.iter().flat_map(|r| r.0).collect::<Vec<_>>(),
                x0: &rows.iter().flat_map(|r| r.1).collect::<Vec<_>>(),
                theta_hat0: &rows.iter().flat_map(|r| r.2).collect::<Vec<_>>(),
                ..Default::default()
            },
            None,
        )
        .unwrap();
        let ctx = format!("{controller:?} rodas5p");
        assert_same_rows(&one, &two, (0..rows.len()).collect(), &ctx);
        // A Jacobian at the start and at every accepted point (and at a rejected one whose
        // linearization failed), one LU per attempt; none for a row that ends at its initial
        // state, as the singular start does.
        for i in 0..rows.len() {
            let attempts = one.n_steps[i] + one.n_rejected[i];
            if one.n_jac[i] == 0 {
                assert!(attempts == 0 && one.n_rhs[i] == 0, "{ctx} row {i}");
                assert_eq!(one.t_reached[i], 0.0, "{ctx} row {i}");
            } else {
                assert!(one.n_steps[i] < one.n_jac[i], "{ctx} row {i}");
                assert!(one.n_jac[i] <= attempts + 1, "{ctx} row {i}");
            }
            assert_eq!(one.n_lu[i], attempts, "{ctx} row {i}");
        }
        assert!(one.n_jac.iter().any(|&j| j > 1), "{ctx}");
    }
}

/// "auto" on every lane path, with rows that turn stiff ("ii_ext" at γ3 = 0.7, κ = 0.5,
/// c4 = 2) beside rows that do not, with and without conditions: the lanes run Dormand–Prince
/// with the stiffness test and hand a row over to the scalar "auto" where the test fires, so
/// every row is what `Auto::integrate` gives it alone, switches and samples included.
#[test]
fn auto_rows_match_the_scalar_auto_on_every_lane_path() {
    // The test's rows, then rows of the default box with θ̂(0) = 0, some of which turn stiff
    // under the stiff gains near t = 0.4 s.
    let mut rows = rows();
    for i in 1..=8 {
        let (theta, x0) = default_box_row(i);
        rows.push((theta, x0, [0.0; 3]));
    }
    let mut specs = controllers();
    specs.push(stiff_ii_ext());
    let method = MethodSpec::Auto {
        rtol: 1e-7,
        atol: 1e-10,
        min_step: 0.0,
    };
    let _turn = PATHS.lock().unwrap_or_else(|e| e.into_inner());
    let mut switched = 0;
    for path in [LanePath::Widest, LanePath::Avx2, LanePath::Portable] {
        set_lane_path(path);
        for &controller in &specs {
            let spec = BatchSpec {
                t_final: 3.0,
                t_eval: vec![0.0, 0.3, 0.45, 1.7, 3.0],
                num_threads: Some(2),
                diverge_above: 40.0,
                ..BatchSpec::new(controller, method)
            };
            let batch = assert_rows_match(&spec, &rows);
            let conditions = mixed_conditions(rows.len(), &spec.plant);
            let under = assert_rows_match_under(&spec, &rows, &conditions);
            if controller == *specs.last().unwrap() {
                let n = |b: &BatchOutput| b.n_switch.iter().filter(|&&s| s > 0).count();
                // Some rows switch and some do not.
                let b = &batch;
                assert!(n(b) > 0 && n(b) < rows.len(), "{path:?}: {:?}", b.n_switch);
                eprintln!(
                    "{path:?}: switched {} of {} (conditions: {})",
                    n(b),
                    rows.len(),
                    n(&under)
                );
                switched += n(b) + n(&under);
            }
        }
    }
    set_lane_path(LanePath::Widest);
    assert!(switched > 0);
}

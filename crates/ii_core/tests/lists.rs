//! The lists the bindings export, and the pointwise estimate against the batch's metric.

use ii_core::batch::{run_batch, BatchInputs, BatchSpec, MethodSpec, OUTPUT_FIELDS};
use ii_core::controller::CONTROLLERS;
use ii_core::observe::METRICS;
use ii_core::{pointwise, ControllerSpec, PlantParams};

#[test]
fn metrics_are_the_output_fields_after_the_counters_in_order() {
    let start = OUTPUT_FIELDS
        .iter()
        .position(|f| *f == METRICS[0])
        .expect("the first metric is an output");
    assert_eq!(&OUTPUT_FIELDS[start..start + METRICS.len()], &METRICS[..]);
    assert_eq!(
        OUTPUT_FIELDS[start - 4..start],
        ["n_rhs", "n_jac", "n_lu", "n_switch"]
    );
}

#[test]
fn the_estimate_is_what_est_error_measures_for_every_controller() {
    let theta = [0.1, 0.2, 0.3];
    let (x0, th0) = ([0.5, 0.0, 0.0], [0.0, 0.0, 0.3]);
    for info in CONTROLLERS {
        let controller = ControllerSpec::by_name(info.name).unwrap();
        let spec = BatchSpec {
            t_final: 1.0,
            ..BatchSpec::new(
                controller,
                MethodSpec::Dopri5 {
                    rtol: 1e-8,
                    atol: 1e-10,
                    min_step: 0.0,
                },
            )
        };
        let inputs = BatchInputs {
            theta: &theta,
            x0: &x0,
            theta_hat0: &th0,
            u_max: None,
            plant_true: None,
            disturbance: None,
        };
        let out = run_batch(&spec, &inputs, None).unwrap();
        let est =
            pointwise::estimate(&controller, &PlantParams::default(), &out.state_final).unwrap();
        assert_eq!(est.len(), 3, "{}", info.name);
        let norm = est
            .iter()
            .zip(theta)
            .map(|(e, t)| (e - t) * (e - t))
            .sum::<f64>()
            .sqrt();
        let err = out.est_error[0];
        assert!(
            (norm - err).abs() <= 1e-12 * err.max(1.0),
            "{}: {norm} against {err}",
            info.name
        );
    }
}

#[test]
fn the_estimate_refuses_a_state_of_another_length_or_a_non_finite_value() {
    let ii = ControllerSpec::by_name("ii").unwrap();
    let plant = PlantParams::default();
    let e = pointwise::estimate(&ii, &plant, &[0.0; 7]).unwrap_err();
    assert!(e.to_string().starts_with("states: "), "{e}");
    let mut two = [0.0; 12];
    two[8] = f64::NAN;
    let e = pointwise::estimate(&ii, &plant, &two).unwrap_err();
    assert!(e.to_string().contains("states[1, 2] = NaN"), "{e}");
    assert!(pointwise::estimate(&ii, &plant, &[]).unwrap().is_empty());
}

//! The core never panics: arbitrary parameters, states, tolerances and steps either give an
//! error naming an argument or a status within the step budget.

use ii_core::batch::{run_batch, BatchInputs, BatchSpec, MethodSpec};
use ii_core::{BsGains, ControllerSpec, CoreError, IiGains, PlantParams, Status};
use proptest::prelude::*;

/// Mostly ordinary magnitudes, sometimes hostile values (NaN, ±inf, subnormal, huge, zero).
fn num() -> BoxedStrategy<f64> {
    prop_oneof![
        6 => -2.0f64..2.0,
        2 => -1e6f64..1e6,
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e308),
        1 => Just(-1e308),
        1 => Just(f64::MIN_POSITIVE / 8.0),
        1 => any::<f64>(),
    ]
    .boxed()
}

fn positive() -> BoxedStrategy<f64> {
    prop_oneof![
        6 => 1e-3f64..5.0,
        1 => 1e-12f64..1e-3,
        1 => num(),
    ]
    .boxed()
}

fn ii() -> BoxedStrategy<IiGains> {
    (
        positive(),
        positive(),
        positive(),
        prop_oneof![Just(0.0), positive()],
    )
        .prop_map(|(delta, k1, k2, k_load)| IiGains {
            delta,
            k1,
            k2,
            k_load,
        })
        .boxed()
}

fn controller() -> BoxedStrategy<ControllerSpec> {
    let bs = (
        prop::array::uniform3(positive()),
        prop::array::uniform3(positive()),
        num(),
        prop_oneof![Just(0.0), positive()],
    )
        .prop_map(|(c, gamma, theta3_min, gamma_load)| BsGains {
            c,
            gamma,
            theta3_min,
            gamma_load,
        });
    prop_oneof![
        ii().prop_map(ControllerSpec::Ii),
        ii().prop_map(ControllerSpec::IiPaper),
        bs.prop_map(ControllerSpec::Bs),
    ]
    .boxed()
}

fn method() -> BoxedStrategy<MethodSpec> {
    prop_oneof![
        positive().prop_map(|dt| MethodSpec::Rk4 { dt }),
        (positive(), positive(), prop_oneof![Just(0.0), positive()]).prop_map(
            |(rtol, atol, min_step)| MethodSpec::Dopri5 {
                rtol,
                atol,
                min_step
            }
        ),
    ]
    .boxed()
}

fn plant() -> BoxedStrategy<PlantParams> {
    prop_oneof![
        3 => Just(PlantParams::default()),
        1 => (positive(), positive(), num(), num(), num(), num())
            .prop_map(|(d, m, b, km, h, n)| PlantParams { d, m, b, km, h, n }),
    ]
    .boxed()
}

/// Plausible values only, so that the integrators really run (most hostile cases stop at
/// validation).
fn plausible() -> BoxedStrategy<f64> {
    prop_oneof![8 => -1.0f64..1.0, 1 => -20.0f64..20.0, 1 => Just(0.0)].boxed()
}

fn plausible_positive() -> BoxedStrategy<f64> {
    prop_oneof![8 => 1e-2f64..3.0, 1 => 1e-9f64..1e-2, 1 => 3.0f64..1e3].boxed()
}

fn check(
    spec: &BatchSpec,
    theta: &[f64; 3],
    x0: &[f64; 3],
    th0: &[f64; 3],
) -> Result<bool, TestCaseError> {
    let inputs = BatchInputs {
        theta,
        x0,
        theta_hat0: th0,
        ..Default::default()
    };
    let max_steps = spec.max_steps.unwrap();
    match run_batch(spec, &inputs, None) {
        Ok(out) => {
            prop_assert_eq!(out.status.len(), 1);
            let status = out.status[0];
            prop_assert!((0..=5).contains(&status), "status {}", status);
            let work = (out.n_steps[0] + out.n_rejected[0]) as u64;
            prop_assert!(
                work <= max_steps,
                "{} steps over a budget of {}",
                work,
                max_steps
            );
            if status == Status::Ok.code() {
                prop_assert_eq!(out.t_reached[0], spec.t_final);
                prop_assert!(out.state_final.iter().all(|v| v.is_finite()));
            }
            prop_assert!(out.t_reached[0] <= spec.t_final);
            Ok(true)
        }
        Err(CoreError::InvalidArgument { .. }) | Err(CoreError::InvalidRow { .. }) => Ok(false),
        Err(e) => {
            prop_assert!(false, "unexpected error {e}");
            Ok(false)
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn plausible_inputs_always_integrate_within_budget(
        ctrl in prop_oneof![
            Just(ControllerSpec::by_name("ii").unwrap()),
            Just(ControllerSpec::by_name("ii_paper").unwrap()),
            Just(ControllerSpec::by_name("bs").unwrap()),
        ],
        rk4 in any::<bool>(),
        tol in plausible_positive(),
        t_final in plausible_positive(),
        max_steps in 1u64..3000,
        theta in prop::array::uniform3(plausible()),
        x0 in prop::array::uniform3(plausible()),
        th0 in prop::array::uniform3(plausible()),
    ) {
        let method = if rk4 {
            MethodSpec::Rk4 { dt: tol }
        } else {
            MethodSpec::Dopri5 { rtol: tol, atol: tol * 1e-3, min_step: 0.0 }
        };
        let spec = BatchSpec {
            t_final,
            max_steps: Some(max_steps),
            t_eval: vec![0.0, 0.5 * t_final, t_final],
            num_threads: Some(1),
            ..BatchSpec::new(ctrl, method)
        };
        prop_assert!(check(&spec, &theta, &x0, &th0)?, "plausible inputs were refused");
    }

    #[test]
    fn any_input_gives_an_error_or_a_status_within_budget(
        ctrl in controller(),
        m in method(),
        p in plant(),
        t_final in positive(),
        max_steps in 1u64..3000,
        diverge_above in prop_oneof![Just(1e4), positive(), Just(f64::INFINITY)],
        t_eval in prop::collection::vec(num(), 0..6),
        theta in prop::array::uniform3(num()),
        x0 in prop::array::uniform3(num()),
        th0 in prop::array::uniform3(num()),
    ) {
        let spec = BatchSpec {
            controller: ctrl,
            plant: p,
            method: m,
            t_final,
            max_steps: Some(max_steps),
            t_eval,
            diverge_above,
            num_threads: Some(1),
        };
        check(&spec, &theta, &x0, &th0)?;
    }
}

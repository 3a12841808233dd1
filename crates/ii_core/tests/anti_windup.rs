//! "ii_ext" with anti-windup under a voltage limit: the estimation-error identity at states on
//! the limit (where the projection holds x4), and |x4| ≤ u_max along trajectories, where the
//! input the plant receives is the controller's x4.

use ii_core::batch::{run_batch, BatchInputs, BatchSpec, MethodSpec};
use ii_core::closed_loop::ClosedLoop;
use ii_core::conditions::Conditions;
use ii_core::controller::{Controller, IiExtController, IiExtGains};
use ii_core::plant::Trig;
use ii_core::{ControllerSpec, PlantParams, State, Status, Vec3};
use proptest::prelude::*;

fn limited(k: &ii_core::plant::Constants, u_max: f64) -> Conditions {
    Conditions {
        u_max,
        limited: true,
        ..Conditions::ideal(k)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// z3' = −γ3·φ3²·z3 with φ3 = M0·x3²·x4 at states inside and on the limit, z3 = ϑ3 − θ3
    /// differentiated along the closed loop's own derivative (the chain rule through
    /// β3 = γ3·M0·x3³·x4/3); on the limit with v outward, x4' = 0.
    #[test]
    fn z3_identity_holds_on_the_limit(
        x in (-1.0f64..1.0, -1.0f64..1.0, -0.6f64..0.6),
        th in (-0.3f64..0.3, -0.3f64..0.3, 0.0f64..0.5),
        theta in (0.0f64..0.3, 0.0f64..0.3, 0.0f64..0.3),
        u_max in 1.0f64..12.0,
        side in 0usize..3,
        frac in -1.0f64..1.0,
        gamma3 in 0.01f64..0.5,
    ) {
        let k = PlantParams::default().constants().unwrap();
        let gains = IiExtGains { gamma3, ..IiExtGains::default() };
        let c = IiExtController::new(gains);
        let x4 = match side {
            0 => u_max,
            1 => -u_max,
            _ => frac * u_max,
        };
        let s = State::<7>::from([x.0, x.1, x.2, th.0, th.1, th.2, x4]);
        let theta = Vec3::new(theta.0, theta.1, theta.2);
        let sys = ClosedLoop::with_conditions(k, theta, c, limited(&k, u_max));
        let Ok(e) = sys.eval(0.0, &s) else { return Ok(()) };
        let ds = e.ds;
        // The plant receives the controller's x4.
        prop_assert_eq!(e.u, x4);
        let free = ClosedLoop::new(k, theta, c).eval(0.0, &s).unwrap().ds;
        let v = free[6];
        let held = (x4 >= u_max && v > 0.0) || (x4 <= -u_max && v < 0.0);
        if held {
            prop_assert_eq!(ds[6], 0.0);
        } else {
            prop_assert_eq!(ds[6].to_bits(), v.to_bits());
        }
        let (x3, m0) = (s[2], k.m0);
        let est3 = c.estimate(&k, &s)[2];
        let z3 = est3 - theta[2];
        let phi3 = m0 * x3 * x3 * x4;
        let d_x3 = gamma3 * m0 * x3 * x3 * x4;
        let d_x4 = gamma3 * m0 * x3 * x3 * x3 / 3.0;
        let z3_dot = ds[5] + d_x3 * ds[2] + d_x4 * ds[6];
        let want = -gamma3 * phi3 * phi3 * z3;
        let scale = ds[5].abs() + (d_x3 * ds[2]).abs() + (d_x4 * ds[6]).abs() + want.abs();
        prop_assert!(
            (z3_dot - want).abs() <= 1e-12 * scale.max(1e-300),
            "z3' = {} against {} (scale {})", z3_dot, want, scale
        );
    }
}

/// x4(0) is clipped to the limit, and with the limit infinite it is today's start.
#[test]
fn the_start_is_within_the_limit() {
    let k = PlantParams::default().constants().unwrap();
    let c = IiExtController::new(IiExtGains::default());
    let off = IiExtController::new(IiExtGains {
        anti_windup: false,
        ..IiExtGains::default()
    });
    let x0 = [0.0, 1.0, 0.0];
    let free = c.initial_state(&k, &x0, &[0.0; 3], f64::INFINITY)[6];
    assert!(free.abs() > 5.0, "the start needs more than 5 V: {free}");
    let s = c.initial_state(&k, &x0, &[0.0; 3], 5.0);
    assert_eq!(s[6], 5.0 * free.signum());
    assert_eq!(off.initial_state(&k, &x0, &[0.0; 3], 5.0)[6], free);
    let trig = Trig::new(s[0], true);
    assert!(c.act(&k, &s, &trig, 5.0).is_ok());
}

/// |x4| ≤ u_max at every sample of trajectories that ride the limit, the received input u is
/// x4 there, and without anti-windup x4 leaves the limit.
#[test]
fn x4_stays_within_the_limit_along_trajectories() {
    let n = 24;
    let mut theta = Vec::new();
    let mut x0 = Vec::new();
    for i in 0..n {
        let a = i as f64 / n as f64;
        theta.extend([0.3 * a, 0.3 * (1.0 - a), 0.15]);
        x0.extend([2.0 * a - 1.0, 0.0, 0.0]);
    }
    let th0 = vec![0.0; 3 * n];
    let t_eval: Vec<f64> = (0..=400).map(|j| j as f64 * 0.05).collect();
    for u_max in [12.0, 5.0] {
        let u = vec![u_max; n];
        let inputs = BatchInputs {
            theta: &theta,
            x0: &x0,
            theta_hat0: &th0,
            u_max: Some(&u),
            ..Default::default()
        };
        for anti_windup in [true, false] {
            let gains = IiExtGains {
                anti_windup,
                ..IiExtGains::default()
            };
            let spec = BatchSpec {
                t_final: 20.0,
                t_eval: t_eval.clone(),
                num_threads: Some(2),
                ..BatchSpec::new(
                    ControllerSpec::IiExt(gains),
                    MethodSpec::Dopri5 {
                        rtol: 1e-6,
                        atol: 1e-9,
                        min_step: 0.0,
                    },
                )
            };
            let out = run_batch(&spec, &inputs, None).unwrap();
            let nt = t_eval.len();
            let mut beyond = 0;
            let mut excess = 0.0f64;
            let mut rode = 0;
            for i in 0..n {
                for j in 0..nt {
                    let x4 = out.states[(i * nt + j) * 7 + 6];
                    if x4.is_nan() {
                        continue;
                    }
                    if x4.abs() > u_max {
                        beyond += 1;
                        excess = excess.max(x4.abs() - u_max);
                    } else if anti_windup {
                        assert_eq!(out.u[i * nt + j], x4, "row {i} sample {j}");
                    }
                    if x4.abs() == u_max {
                        rode += 1;
                    }
                }
            }
            if anti_windup {
                assert_eq!(
                    beyond, 0,
                    "u_max {u_max}: samples with |x4| > u_max, by up to {excess:e} V"
                );
                assert!(rode > 0, "u_max {u_max}: no sample on the limit");
                let ok = out
                    .status
                    .iter()
                    .filter(|&&s| s == Status::Ok.code())
                    .count();
                assert!(ok * 10 >= n * 9, "u_max {u_max}: {ok}/{n} survive");
            } else {
                assert!(beyond > 0, "u_max {u_max}: the unaware law never winds up");
            }
        }
    }
}

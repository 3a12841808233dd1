//! "ii_ext" with anti-windup under a voltage limit: the estimation-error identity at states in
//! the projection's layer and on the limit, x4' never pointing out of the limit there, and
//! |x4| ≤ u_max along trajectories, where the input the plant receives is the controller's x4.

use ii_core::batch::{run_batch, BatchInputs, BatchSpec, MethodSpec};
use ii_core::closed_loop::ClosedLoop;
use ii_core::conditions::Conditions;
use ii_core::controller::{Controller, IiExtController, IiExtGains, AW_LAYER};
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

    /// z3' = −γ3·φ3²·z3 with φ3 = M0·x3²·x4 at states inside the limit, in its layer and on it,
    /// z3 = ϑ3 − θ3 differentiated along the closed loop's own derivative (the chain rule
    /// through β3 = γ3·M0·x3³·x4/3); x4' is v scaled by the room left within the layer, 0 on
    /// the limit with v outward, and never outward there.
    #[test]
    fn z3_identity_holds_on_the_limit(
        x in (-1.0f64..1.0, -1.0f64..1.0, -0.6f64..0.6),
        th in (-0.3f64..0.3, -0.3f64..0.3, 0.0f64..0.5),
        theta in (0.0f64..0.3, 0.0f64..0.3, 0.0f64..0.3),
        u_max in 1.0f64..12.0,
        side in 0usize..5,
        frac in -1.0f64..1.0,
        gamma3 in 0.01f64..0.5,
    ) {
        let k = PlantParams::default().constants().unwrap();
        let gains = IiExtGains { gamma3, ..IiExtGains::default() };
        let c = IiExtController::<7>::new(gains);
        let layer = AW_LAYER * u_max;
        let x4 = match side {
            0 => u_max,
            1 => -u_max,
            2 => u_max - 0.5 * (1.0 + frac) * layer,
            3 => -u_max + 0.5 * (1.0 + frac) * layer,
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
        let room = if v > 0.0 { u_max - x4 } else { u_max + x4 };
        if room < layer {
            prop_assert_eq!(ds[6].to_bits(), (v * (room / layer)).to_bits());
        } else {
            prop_assert_eq!(ds[6].to_bits(), v.to_bits());
        }
        // on the limit x4' never points outward
        if x4 == u_max {
            prop_assert!(ds[6] <= 0.0, "x4' = {} at the upper limit", ds[6]);
        }
        if x4 == -u_max {
            prop_assert!(ds[6] >= 0.0, "x4' = {} at the lower limit", ds[6]);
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
    let c = IiExtController::<7>::new(IiExtGains::default());
    let off = IiExtController::<7>::new(IiExtGains {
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
/// x4 there, and without anti-windup x4 leaves the limit. On the limit x4' is 0 or inward
/// (the property test above), so the exact flow never leaves it; the numerical solution
/// keeps it to its integration error: Dormand–Prince's weights are not all positive
/// (b5 = −2187/6784), nor are its dense output's, so a step or a sample on the limit can land
/// beyond it, and the projection then pulls x4 back. Allowed: 100·rtol·u_max (measured here:
/// at most 6.6e-7 V at 5 V, none at 12 V; over 10³ rows of the default box at most
/// 2.5e-5·u_max; a hard projection, x4' = 0 on the limit, left x4 up to 2.6e-3 V beyond).
#[test]
fn x4_stays_within_the_limit_along_trajectories() {
    let n = 24;
    let rtol = 1e-6;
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
                        rtol,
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
                    }
                    if anti_windup {
                        // the plant receives x4, clipped only where an integration error
                        // carried it past the limit
                        let want = x4.clamp(-u_max, u_max);
                        assert_eq!(out.u[i * nt + j], want, "row {i} sample {j}");
                    }
                    if x4.abs() >= u_max * (1.0 - AW_LAYER) {
                        rode += 1;
                    }
                }
            }
            if anti_windup {
                assert!(
                    excess <= 100.0 * rtol * u_max,
                    "u_max {u_max}: {beyond} samples with |x4| > u_max, by up to {excess:e} V"
                );
                assert!(rode > 0, "u_max {u_max}: no sample in the limit's layer");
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

//! Batch runner guarantees: rows are independent of threads, grouping and each other.

use ii_core::batch::{run_batch, BatchInputs, BatchOutput, BatchSpec, MethodSpec};
use std::sync::atomic::{AtomicU32, Ordering};

use ii_core::{Cancel, ControllerSpec, CoreError, Status};

fn inputs(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    // A deterministic spread of parameters and initial angles (no RNG crate needed).
    let mut theta = Vec::new();
    let mut x0 = Vec::new();
    let mut th0 = Vec::new();
    for i in 0..n {
        let a = (i as f64 * 0.618_033_988_75).fract();
        let b = (i as f64 * 0.414_213_562_37).fract();
        theta.extend([0.5 * a, 0.5 * b, 0.3]);
        x0.extend([a - 0.5, b - 0.5, 0.0]);
        th0.extend([0.0, 0.0, 0.3]);
    }
    (theta, x0, th0)
}

/// Every output as bits, so NaN == NaN and -0.0 != 0.0: "identical" means bit for bit.
fn bits(o: &BatchOutput) -> Vec<u64> {
    let mut v: Vec<u64> = o.status.iter().map(|&s| s as u64).collect();
    for ints in [&o.n_steps, &o.n_rejected, &o.n_rhs] {
        v.extend(ints.iter().map(|&i| i as u64));
    }
    for f in [
        &o.t_reached,
        &o.state_final,
        &o.settling_time,
        &o.overshoot,
        &o.iae,
        &o.ise,
        &o.u_energy,
        &o.u_peak,
        &o.est_error,
        &o.load_estimate,
        &o.states,
        &o.u,
    ] {
        v.extend(f.iter().map(|x| x.to_bits()));
    }
    v
}

fn spec(controller: &str, threads: Option<usize>) -> BatchSpec {
    BatchSpec {
        t_final: 5.0,
        t_eval: vec![0.0, 1.0, 2.5, 5.0],
        num_threads: threads,
        ..BatchSpec::new(
            ControllerSpec::by_name(controller).unwrap(),
            MethodSpec::Dopri5 {
                rtol: 1e-8,
                atol: 1e-10,
                min_step: 0.0,
            },
        )
    }
}

#[test]
fn results_do_not_depend_on_threads_or_on_the_other_rows() {
    let (theta, x0, th0) = inputs(37);
    for ctrl in ["ii", "ii_paper", "bs"] {
        let all = BatchInputs {
            theta: &theta,
            x0: &x0,
            theta_hat0: &th0,
            ..Default::default()
        };
        let one = run_batch(&spec(ctrl, Some(1)), &all, None).unwrap();
        let two = run_batch(&spec(ctrl, Some(2)), &all, None).unwrap();
        assert!(bits(&one) == bits(&two), "{ctrl}: 1 vs 2 threads differ");
        // Rows 10..20 on their own.
        let sub = BatchInputs {
            theta: &theta[30..60],
            x0: &x0[30..60],
            theta_hat0: &th0[30..60],
            ..Default::default()
        };
        let part = run_batch(&spec(ctrl, None), &sub, None).unwrap();
        for j in 0..10 {
            let i = 10 + j;
            let same =
                |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
            assert_eq!(part.status[j], one.status[i]);
            assert!(same(
                &part.state_final[6 * j..6 * j + 6],
                &one.state_final[6 * i..6 * i + 6]
            ));
            assert!(same(
                &part.states[24 * j..24 * j + 24],
                &one.states[24 * i..24 * i + 24]
            ));
            assert!(same(&part.u[4 * j..4 * j + 4], &one.u[4 * i..4 * i + 4]));
            assert!(same(
                &[part.iae[j], part.settling_time[j], part.u_peak[j]],
                &[one.iae[i], one.settling_time[i], one.u_peak[i]]
            ));
        }
    }
}

#[test]
fn a_diverging_row_is_reported_and_leaves_the_others_alone() {
    let (mut theta, mut x0, mut th0) = inputs(5);
    // Row 2: theta3 unknown (theta_hat3 = 0): the I&I state escapes in under a second.
    theta[6..9].copy_from_slice(&[0.1, 0.2, 0.3]);
    x0[6..9].copy_from_slice(&[0.5, 0.0, 0.0]);
    th0[6..9].copy_from_slice(&[0.0, 0.0, 0.0]);
    let s = spec("ii", None);
    let full = run_batch(
        &s,
        &BatchInputs {
            theta: &theta,
            x0: &x0,
            theta_hat0: &th0,
            ..Default::default()
        },
        None,
    )
    .unwrap();
    assert_eq!(full.status[2], Status::Diverged.code());
    assert!(full.t_reached[2] < 1.0);
    assert!(full.states[2 * 24 + 6..3 * 24].iter().all(|v| v.is_nan()));
    for i in [0, 1, 3, 4] {
        let alone = run_batch(
            &s,
            &BatchInputs {
                theta: &theta[3 * i..3 * i + 3],
                x0: &x0[3 * i..3 * i + 3],
                theta_hat0: &th0[3 * i..3 * i + 3],
                ..Default::default()
            },
            None,
        )
        .unwrap();
        assert_eq!(alone.status[0], Status::Ok.code());
        assert_eq!(alone.state_final[..], full.state_final[6 * i..6 * i + 6]);
        assert_eq!(alone.u[..], full.u[4 * i..4 * i + 4]);
    }
}

#[test]
fn bad_rows_and_settings_are_errors_naming_the_argument() {
    let (theta, x0, mut th0) = inputs(3);
    th0[4] = f64::NAN;
    let err = run_batch(
        &spec("ii", None),
        &BatchInputs {
            theta: &theta,
            x0: &x0,
            theta_hat0: &th0,
            ..Default::default()
        },
        None,
    )
    .unwrap_err();
    assert_eq!(
        err,
        CoreError::InvalidRow {
            arg: "theta_hat0",
            row: 1,
            msg: "column 1 is NaN; inputs must be finite".into()
        }
    );
    let mut s = spec("ii", None);
    s.t_eval = vec![0.0, 2.0, 1.0];
    let ok = inputs(1);
    let one = BatchInputs {
        theta: &ok.0,
        x0: &ok.1,
        theta_hat0: &ok.2,
        ..Default::default()
    };
    assert!(matches!(
        run_batch(&s, &one, None),
        Err(CoreError::InvalidArgument { arg: "t_eval", .. })
    ));
    s.t_eval = vec![6.0];
    assert!(matches!(
        run_batch(&s, &one, None),
        Err(CoreError::InvalidArgument { arg: "t_eval", .. })
    ));
    let mut s = spec("ii", None);
    s.t_final = 0.0;
    assert!(matches!(
        run_batch(&s, &one, None),
        Err(CoreError::InvalidArgument { arg: "t_final", .. })
    ));
}

#[test]
fn a_raised_cancel_flag_stops_the_batch() {
    for (n, ctrl) in [(4, "ii"), (1, "ii"), (3, "bs")] {
        let (theta, x0, th0) = inputs(n);
        let cancel = Cancel::new();
        cancel.cancel();
        let r = run_batch(
            &spec(ctrl, None),
            &BatchInputs {
                theta: &theta,
                x0: &x0,
                theta_hat0: &th0,
                ..Default::default()
            },
            Some(&cancel),
        );
        assert_eq!(r, Err(CoreError::Cancelled), "{n} rows of {ctrl}");
    }
}

#[test]
fn a_cancel_raised_while_lanes_run_stops_every_row() {
    // 16 rows of "ii" go through the lane path; each would take 10^6 RK4 steps.
    let (theta, x0, th0) = inputs(16);
    let rows = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    let spec = BatchSpec {
        num_threads: Some(2),
        ..long_row_spec("ii")
    };
    let cancel = Cancel::new();
    let r = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(std::time::Duration::from_millis(50));
            cancel.cancel();
        });
        run_batch(&spec, &rows, Some(&cancel))
    });
    assert_eq!(r, Err(CoreError::Cancelled));
}

/// A long one-row RK4 run: 10^6 steps.
fn long_row_spec(ctrl: &str) -> BatchSpec {
    BatchSpec {
        t_final: 10.0,
        num_threads: Some(1),
        ..BatchSpec::new(
            ControllerSpec::by_name(ctrl).unwrap(),
            MethodSpec::Rk4 { dt: 1e-5 },
        )
    }
}

#[test]
fn a_poll_answering_yes_stops_a_running_row() {
    let (theta, x0, th0) = inputs(1);
    let one = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    for ctrl in ["ii", "bs"] {
        let calls = AtomicU32::new(0);
        let poll = || calls.fetch_add(1, Ordering::Relaxed) + 1 >= 5;
        let cancel = Cancel::with_poll(&poll);
        let r = run_batch(&long_row_spec(ctrl), &one, Some(&cancel));
        assert_eq!(r, Err(CoreError::Cancelled), "{ctrl}");
        assert_eq!(calls.load(Ordering::Relaxed), 5, "{ctrl}");
    }
}

#[test]
fn a_poll_answering_no_changes_nothing() {
    let (theta, x0, th0) = inputs(1);
    let one = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    let calls = AtomicU32::new(0);
    let poll = || {
        calls.fetch_add(1, Ordering::Relaxed);
        false
    };
    let cancel = Cancel::with_poll(&poll);
    let s = long_row_spec("ii");
    let polled = run_batch(&s, &one, Some(&cancel)).unwrap();
    let plain = run_batch(&s, &one, None).unwrap();
    assert_eq!(bits(&polled), bits(&plain));
    // Once per POLL_EVERY steps of the row.
    let steps = polled.n_steps[0] as u32;
    assert_eq!(
        calls.load(Ordering::Relaxed),
        steps / ii_core::cancel::POLL_EVERY
    );
}

#[test]
fn bad_conditions_are_errors_naming_the_argument_and_the_row() {
    let (theta, x0, th0) = inputs(3);
    let base = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    let s = spec("ii", None);
    let err = |inputs: &BatchInputs<'_>| run_batch(&s, inputs, None).unwrap_err();
    for (u, row) in [
        ([1.0, 0.0, 2.0], 1),
        ([1.0, 2.0, f64::NAN], 2),
        ([-1.0, 1.0, 1.0], 0),
    ] {
        let e = err(&BatchInputs {
            u_max: Some(&u),
            ..base
        });
        assert!(
            matches!(e, CoreError::InvalidRow { arg: "u_max", row: r, .. } if r == row),
            "{e}"
        );
    }
    assert!(matches!(
        err(&BatchInputs {
            u_max: Some(&[1.0, 2.0]),
            ..base
        }),
        CoreError::InvalidArgument { arg: "u_max", .. }
    ));
    let good = [1.0, 0.05, 1.0, 10.0, 0.5, 10.0];
    for (col, value, name) in [
        (0, 0.0, "D"),
        (1, -0.05, "M"),
        (3, f64::INFINITY, "Km"),
        (0, 1e-320, "derived"),
    ] {
        let mut p: Vec<f64> = [good, good, good].concat();
        p[12 + col] = value;
        let e = err(&BatchInputs {
            plant_true: Some(&p),
            ..base
        });
        let text = e.to_string();
        assert!(
            matches!(
                e,
                CoreError::InvalidRow {
                    arg: "plant_true",
                    row: 2,
                    ..
                }
            ),
            "{text}"
        );
        assert!(text.contains(name), "{text}");
    }
    let mut d = vec![0.0; 9];
    d[4] = f64::NEG_INFINITY;
    let e = err(&BatchInputs {
        disturbance: Some(&d),
        ..base
    });
    assert_eq!(
        e.to_string(),
        "disturbance: row 1: d1 is -inf; it must be finite"
    );
}

#[test]
fn rk4_refuses_a_step_count_beyond_its_default_budget_before_any_work() {
    let (theta, x0, th0) = inputs(2);
    let rows = BatchInputs {
        theta: &theta,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    let mut s = spec("ii", None);
    s.method = MethodSpec::Rk4 { dt: 1e-12 };
    s.t_eval.clear();
    let e = run_batch(&s, &rows, None).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, CoreError::InvalidArgument { arg: "dt", .. }),
        "{text}"
    );
    assert!(
        text.contains("max_steps") && text.contains("1e-12"),
        "{text}"
    );
    // Asked for explicitly, a budget is the caller's: the rows run into it.
    s.max_steps = Some(50);
    let out = run_batch(&s, &rows, None).unwrap();
    assert!(out.status.iter().all(|&c| c == Status::MaxSteps.code()));
    assert!(out.n_steps.iter().all(|&n| n == 50));
    // Within the default budget nothing changes.
    s.max_steps = None;
    s.method = MethodSpec::Rk4 { dt: 1e-3 };
    assert!(run_batch(&s, &rows, None).is_ok());
}

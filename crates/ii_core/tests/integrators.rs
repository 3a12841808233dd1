//! Integrator correctness: the Butcher tableau, convergence orders by fitted log-log slope, and
//! termination (step rejection, step budget, minimum step, an undefined right-hand side).

use ii_core::controller::Singular;
use ii_core::integrate::dopri5::tableau::{A, B, BHAT, C, E};
use ii_core::integrate::{Dense, Dopri5, Integrator, NoObserver, OdeSystem, Quad, Rk4, StepView};
use ii_core::Status;
use nalgebra::SVector;

type V2 = SVector<f64, 2>;

/// y' = [[a, b], [-b, a]]·y: a decaying rotation with a closed-form solution.
struct Rotation {
    a: f64,
    b: f64,
}

impl Rotation {
    fn exact(&self, y0: V2, t: f64) -> V2 {
        let (s, c) = (self.b * t).sin_cos();
        let e = (self.a * t).exp();
        V2::new(c * y0[0] + s * y0[1], -s * y0[0] + c * y0[1]) * e
    }
}

impl OdeSystem<2> for Rotation {
    fn rhs(&self, _t: f64, y: &V2) -> Result<V2, Singular> {
        Ok(V2::new(
            self.a * y[0] + self.b * y[1],
            -self.b * y[0] + self.a * y[1],
        ))
    }
}

const SYS: Rotation = Rotation { a: -0.5, b: 2.0 };
const Y0: [f64; 2] = [1.0, 0.5];
const T: f64 = 5.0;

/// Least-squares slope of log(err) against log(h).
fn slope(h: &[f64], err: &[f64]) -> f64 {
    let x: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let y: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

#[test]
fn tableau_rows_sum_to_nodes_and_weights_to_one() {
    for i in 0..7 {
        let row: f64 = A[i].iter().sum();
        assert!((row - C[i]).abs() < 1e-15, "row {i}: {row} != {}", C[i]);
    }
    assert!((B.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    assert!((BHAT.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    for i in 0..7 {
        assert!((B[i] - BHAT[i] - E[i]).abs() < 1e-16, "E[{i}]");
    }
    // First-same-as-last: the 5th-order weights are the last row of A.
    for j in 0..6 {
        assert_eq!(A[6][j], B[j]);
    }
}

/// The order conditions (rooted trees up to order 5) for weights `b`.
fn order_conditions(b: &[f64; 7]) -> Vec<(f64, f64, &'static str)> {
    let a = |i: usize, j: usize| if j < 6 { A[i][j] } else { 0.0 };
    let mv = |v: &[f64; 7]| -> [f64; 7] {
        let mut out = [0.0; 7];
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..7).map(|j| a(i, j) * v[j]).sum();
        }
        out
    };
    let dot = |u: &[f64; 7], v: &[f64; 7]| (0..7).map(|i| u[i] * v[i]).sum::<f64>();
    let pow = |k: i32| {
        let mut v = [0.0; 7];
        for i in 0..7 {
            v[i] = C[i].powi(k);
        }
        v
    };
    let mul = |u: &[f64; 7], v: &[f64; 7]| {
        let mut w = [0.0; 7];
        for i in 0..7 {
            w[i] = u[i] * v[i];
        }
        w
    };
    let one = [1.0; 7];
    let (c1, c2, c3, c4) = (pow(1), pow(2), pow(3), pow(4));
    let ac = mv(&c1);
    let ac2 = mv(&c2);
    let aac = mv(&ac);
    vec![
        (dot(b, &one), 1.0, "b"),
        (dot(b, &c1), 1.0 / 2.0, "bc"),
        (dot(b, &c2), 1.0 / 3.0, "bc2"),
        (dot(b, &ac), 1.0 / 6.0, "bAc"),
        (dot(b, &c3), 1.0 / 4.0, "bc3"),
        (dot(b, &mul(&c1, &ac)), 1.0 / 8.0, "bcAc"),
        (dot(b, &ac2), 1.0 / 12.0, "bAc2"),
        (dot(b, &aac), 1.0 / 24.0, "bAAc"),
        (dot(b, &c4), 1.0 / 5.0, "bc4"),
        (dot(b, &mul(&c2, &ac)), 1.0 / 10.0, "bc2Ac"),
        (dot(b, &mul(&ac, &ac)), 1.0 / 20.0, "b(Ac)2"),
        (dot(b, &mul(&c1, &ac2)), 1.0 / 15.0, "bcAc2"),
        (dot(b, &mv(&c3)), 1.0 / 20.0, "bAc3"),
        (dot(b, &mul(&c1, &aac)), 1.0 / 30.0, "bcAAc"),
        (dot(b, &mv(&mul(&c1, &ac))), 1.0 / 40.0, "bA(cAc)"),
        (dot(b, &mv(&ac2)), 1.0 / 60.0, "bAAc2"),
        (dot(b, &mv(&aac)), 1.0 / 120.0, "bAAAc"),
    ]
}

#[test]
fn fifth_order_weights_satisfy_all_order_conditions() {
    for (got, want, name) in order_conditions(&B) {
        assert!((got - want).abs() < 1e-14, "{name}: {got} != {want}");
    }
}

#[test]
fn embedded_weights_are_fourth_order_but_not_fifth() {
    let conds = order_conditions(&BHAT);
    for (got, want, name) in &conds[..8] {
        assert!((got - want).abs() < 1e-14, "{name}: {got} != {want}");
    }
    let worst = conds[8..]
        .iter()
        .map(|(g, w, _)| (g - w).abs())
        .fold(0.0, f64::max);
    assert!(worst > 1e-6, "the embedded method should not be 5th order");
}

#[test]
fn rk4_has_order_four() {
    let y0 = V2::from(Y0);
    let exact = SYS.exact(y0, T);
    let hs = [0.1, 0.05, 0.025, 0.0125];
    let errs: Vec<f64> = hs
        .iter()
        .map(|&dt| {
            let out = Rk4 { dt }.integrate(&SYS, 0.0, y0, T, u64::MAX, &mut NoObserver);
            assert_eq!(out.status, Status::Ok);
            assert_eq!(out.t, T);
            (out.y - exact).norm()
        })
        .collect();
    let p = slope(&hs, &errs);
    assert!(
        (p - 4.0).abs() < 0.15,
        "RK4 observed order {p}, errors {errs:?}"
    );
}

/// Fixed-step Dormand–Prince: the global error of the solution and of the dense output at
/// mid-steps, and the size of the embedded error estimate.
fn dopri5_fixed(n: usize) -> (f64, f64, f64) {
    let integ = Dopri5::new(1.0, 1.0);
    let h = T / n as f64;
    let mut y = V2::from(Y0);
    let mut k = [SYS.rhs(0.0, &y).unwrap(); 7];
    let mut g = [Quad::zeros(); 7];
    let (mut dense_err, mut est) = (0.0f64, 0.0f64);
    for i in 0..n {
        let (t0, t1) = (i as f64 * h, (i + 1) as f64 * h);
        let (y1, err, _) = integ.attempt(&SYS, t0, &y, &mut k, &mut g, h, t1).unwrap();
        let view = StepView {
            t0,
            t1,
            y0: &y,
            y1: &y1,
            f0: &k[0],
            f1: &k[6],
            g0: &g[0],
            g1: &g[6],
            q1: &g[0],
            dense: Dense::Dopri5(&k),
        };
        let tm = t0 + 0.5 * h;
        dense_err = dense_err.max((view.eval(tm) - SYS.exact(V2::from(Y0), tm)).norm());
        est = est.max(err);
        y = y1;
        k[0] = k[6];
    }
    ((y - SYS.exact(V2::from(Y0), T)).norm(), dense_err, est)
}

#[test]
fn dopri5_has_order_five() {
    let ns = [20, 40, 80, 160];
    let hs: Vec<f64> = ns.iter().map(|&n| T / n as f64).collect();
    let runs: Vec<(f64, f64, f64)> = ns.iter().map(|&n| dopri5_fixed(n)).collect();
    let err: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let p = slope(&hs, &err);
    assert!(
        (p - 5.0).abs() < 0.2,
        "DOPRI5 observed order {p}, errors {err:?}"
    );
    // The embedded estimate is the local error of the 4th-order solution: O(h^5).
    let est: Vec<f64> = runs.iter().map(|r| r.2).collect();
    let q = slope(&hs, &est);
    assert!((q - 5.0).abs() < 0.3, "error estimate slope {q}");
    // The continuous extension is 4th order: local interpolation error O(h^5).
    let dense: Vec<f64> = runs.iter().map(|r| r.1).collect();
    let d = slope(&hs, &dense);
    assert!(d > 3.8, "dense output slope {d}, errors {dense:?}");
}

#[test]
fn dense_output_matches_the_end_points() {
    let integ = Dopri5::new(1.0, 1.0);
    let y = V2::from(Y0);
    let mut k = [SYS.rhs(0.0, &y).unwrap(); 7];
    let mut g = [Quad::zeros(); 7];
    let h = 0.3;
    let (y1, _, _) = integ.attempt(&SYS, 0.0, &y, &mut k, &mut g, h, h).unwrap();
    let view = StepView {
        t0: 0.0,
        t1: h,
        y0: &y,
        y1: &y1,
        f0: &k[0],
        f1: &k[6],
        g0: &g[0],
        g1: &g[6],
        q1: &g[0],
        dense: Dense::Dopri5(&k),
    };
    assert!((view.eval(0.0) - y).norm() < 1e-15);
    assert!((view.eval(h * (1.0 - 1e-15)) - y1).norm() < 1e-13);
}

#[test]
fn adaptive_dopri5_meets_its_tolerance() {
    let y0 = V2::from(Y0);
    let exact = SYS.exact(y0, T);
    let mut last = f64::INFINITY;
    for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let out = Dopri5::new(tol, tol).integrate(&SYS, 0.0, y0, T, 100_000, &mut NoObserver);
        assert_eq!(out.status, Status::Ok);
        assert_eq!(out.t, T);
        let e = (out.y - exact).norm();
        assert!(e < 50.0 * tol, "tol {tol}: error {e}");
        assert!(e < last);
        last = e;
    }
}

/// y' = −λ·(y − cos t), y(0) = 0: a fast transient that a large first step cannot resolve.
struct Relax {
    lambda: f64,
}

impl OdeSystem<1> for Relax {
    fn rhs(&self, t: f64, y: &SVector<f64, 1>) -> Result<SVector<f64, 1>, Singular> {
        Ok(SVector::<f64, 1>::new(-self.lambda * (y[0] - t.cos())))
    }
}

#[test]
fn too_large_a_step_is_rejected_and_the_result_stays_accurate() {
    let l = 50.0f64;
    let sys = Relax { lambda: l };
    let integ = Dopri5 {
        h0: Some(1.0),
        ..Dopri5::new(1e-8, 1e-8)
    };
    let tf = 2.0f64;
    let out = integ.integrate(
        &sys,
        0.0,
        SVector::<f64, 1>::new(0.0),
        tf,
        100_000,
        &mut NoObserver,
    );
    assert_eq!(out.status, Status::Ok);
    assert!(out.n_rejected >= 1, "a unit first step must be rejected");
    let d = l * l + 1.0;
    let exact = (l * l * tf.cos() + l * tf.sin()) / d - l * l / d * (-l * tf).exp();
    assert!((out.y[0] - exact).abs() < 1e-6, "{} vs {exact}", out.y[0]);
}

#[test]
fn the_step_budget_ends_the_run() {
    let out = Dopri5::new(1e-10, 1e-10).integrate(&SYS, 0.0, V2::from(Y0), T, 10, &mut NoObserver);
    assert_eq!(out.status, Status::MaxSteps);
    assert_eq!(out.n_steps + out.n_rejected, 10);
    assert!(out.t < T);
    let out = Rk4 { dt: 0.01 }.integrate(&SYS, 0.0, V2::from(Y0), T, 7, &mut NoObserver);
    assert_eq!(out.status, Status::MaxSteps);
    assert_eq!(out.n_steps, 7);
}

/// y' = y², y(0) = 1: escapes to infinity at t = 1.
struct Blowup;

impl OdeSystem<1> for Blowup {
    fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> Result<SVector<f64, 1>, Singular> {
        Ok(SVector::<f64, 1>::new(y[0] * y[0]))
    }
}

#[test]
fn finite_time_escape_ends_at_the_minimum_step_with_bounded_work() {
    let out = Dopri5::new(1e-6, 1e-9).integrate(
        &Blowup,
        0.0,
        SVector::<f64, 1>::new(1.0),
        2.0,
        u64::MAX,
        &mut NoObserver,
    );
    assert_eq!(out.status, Status::StepTooSmall);
    assert!((out.t - 1.0).abs() < 1e-6, "stopped at t = {}", out.t);
    assert!(out.n_steps + out.n_rejected < 20_000);
    // A user floor on the step ends it earlier.
    let integ = Dopri5 {
        min_step: 1e-6,
        ..Dopri5::new(1e-6, 1e-9)
    };
    let out = integ.integrate(
        &Blowup,
        0.0,
        SVector::<f64, 1>::new(1.0),
        2.0,
        u64::MAX,
        &mut NoObserver,
    );
    assert_eq!(out.status, Status::StepTooSmall);
    assert!(out.t < 1.0 && out.t > 0.99);
}

/// y' = 1, undefined beyond y = 2.
struct Wall;

impl OdeSystem<1> for Wall {
    fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> Result<SVector<f64, 1>, Singular> {
        if y[0] > 2.0 {
            Err(Singular)
        } else {
            Ok(SVector::<f64, 1>::new(1.0))
        }
    }
}

#[test]
fn an_undefined_right_hand_side_ends_the_run_where_it_starts() {
    let y0 = SVector::<f64, 1>::new(0.0);
    let out = Dopri5::new(1e-6, 1e-9).integrate(&Wall, 0.0, y0, 5.0, 100_000, &mut NoObserver);
    assert_eq!(out.status, Status::SingularInput);
    assert!((out.t - 2.0).abs() < 1e-9, "t = {}", out.t);
    let out = Rk4 { dt: 0.1 }.integrate(&Wall, 0.0, y0, 5.0, u64::MAX, &mut NoObserver);
    assert_eq!(out.status, Status::SingularInput);
    assert!(
        out.t >= 1.9 - 1e-12 && out.t <= 2.0 + 1e-12,
        "t = {}",
        out.t
    );
}

#[test]
fn rk4_lands_on_t_final_with_the_expected_number_of_steps() {
    let y0 = V2::from(Y0);
    for (dt, tf, n) in [(1e-3, 20.0, 20_000u64), (0.3, 1.0, 4), (0.25, 1.0, 4)] {
        let out = Rk4 { dt }.integrate(&SYS, 0.0, y0, tf, u64::MAX, &mut NoObserver);
        assert_eq!(out.n_steps, n, "dt {dt}, t_final {tf}");
        assert_eq!(out.n_rhs, 4 * n + 1);
        assert_eq!(out.t, tf);
    }
}

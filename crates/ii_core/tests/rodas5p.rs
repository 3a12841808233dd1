//! Rodas5P: its tableau against the Rosenbrock order conditions, its convergence order and
//! its continuous extension's, a classic stiff problem against an independent reference,
//! interpolated samples on a stiff problem, and its endings (statuses, step budget,
//! counters).

use ii_core::controller::Singular;
use ii_core::integrate::rodas5p::dense;
use ii_core::integrate::rodas5p::tableau::{A, C, D, GAMMA, M, M_HAT, NODES, S};
use ii_core::integrate::{
    hermite, linearize, Field, Flow, NoObserver, Observer, Rodas5p, StepView,
};
use ii_core::real::Real;
use ii_core::Status;
use nalgebra::{SMatrix, SVector};

use crate::problems::{ode_from_field, VanDerPol, VDP_REF};

type Mat = SMatrix<f64, S, S>;
type Vs = SVector<f64, S>;

/// The method's `α` and `Γ` (Hairer & Wanner's form with Jacobian products) recovered from
/// the transformed coefficients: `Γ = (I/γ − C)⁻¹`, `α = a·Γ`, weights `m·Γ`.
fn untransformed() -> (Mat, Mat, Vs, Vs) {
    let a = Mat::from_fn(|i, j| A[i][j]);
    let c = Mat::from_fn(|i, j| C[i][j]);
    let gamma = (Mat::identity() / GAMMA - c).try_inverse().unwrap();
    let alpha = a * gamma;
    let b = (Vs::from(M).transpose() * gamma).transpose();
    let b_hat = (Vs::from(M_HAT).transpose() * gamma).transpose();
    (alpha, gamma, b, b_hat)
}

/// Rooted trees up to `order`, each as the sorted list of its subtrees' indices into the list.
fn trees(order: usize) -> Vec<(usize, Vec<usize>)> {
    // (order, children); built order by order as multisets of smaller trees.
    let mut all: Vec<(usize, Vec<usize>)> = vec![(1, vec![])];
    for n in 2..=order {
        // Children multisets with orders summing to n − 1, as non-decreasing index lists.
        fn extend(
            all: &[(usize, Vec<usize>)],
            rem: usize,
            min: usize,
            cur: &mut Vec<usize>,
            out: &mut Vec<Vec<usize>>,
        ) {
            if rem == 0 {
                out.push(cur.clone());
                return;
            }
            for i in min..all.len() {
                if all[i].0 <= rem {
                    cur.push(i);
                    extend(all, rem - all[i].0, i, cur, out);
                    cur.pop();
                }
            }
        }
        let mut found = Vec::new();
        let existing = all.clone();
        extend(&existing, n - 1, 0, &mut Vec::new(), &mut found);
        all.extend(found.into_iter().map(|ch| (n, ch)));
    }
    all
}

/// For every tree up to order 6: its order, `Σ b_i Φ_i(t)` for the weights `b`, and `1/t!`.
/// `Φ_i(τ) = 1`; `Φ_i([t1…tm]) = Π_l (α·Φ(t_l))_i`, plus `(Γ·Φ(t1))_i` when `m = 1` (the
/// Jacobian term of a Rosenbrock stage).
fn conditions(b: &Vs) -> Vec<(usize, f64, f64)> {
    let (alpha, gamma, _, _) = untransformed();
    let ts = trees(6);
    let mut phi: Vec<Vs> = Vec::new();
    let mut fact: Vec<f64> = Vec::new();
    for (n, ch) in &ts {
        let mut p = Vs::repeat(1.0);
        let mut f = *n as f64;
        for &c in ch {
            p = p.component_mul(&(alpha * phi[c]));
            f *= fact[c];
        }
        if ch.len() == 1 {
            p += gamma * phi[ch[0]];
        }
        phi.push(p);
        fact.push(f);
    }
    ts.iter()
        .enumerate()
        .map(|(k, (n, _))| (*n, b.dot(&phi[k]), 1.0 / fact[k]))
        .collect()
}

#[test]
fn there_are_as_many_trees_as_expected() {
    let ts = trees(6);
    let count = |n: usize| ts.iter().filter(|t| t.0 == n).count();
    assert_eq!((1..=6).map(count).collect::<Vec<_>>(), [1, 1, 2, 4, 9, 20]);
}

#[test]
fn the_solution_has_order_five_and_the_embedded_one_order_four() {
    let (_, _, b, b_hat) = untransformed();
    for (n, got, want) in conditions(&b) {
        if n <= 5 {
            assert!((got - want).abs() < 1e-12, "order {n}: {got} != {want}");
        }
    }
    let worst6 = conditions(&b)
        .iter()
        .filter(|c| c.0 == 6)
        .map(|c| (c.1 - c.2).abs())
        .fold(0.0, f64::max);
    assert!(worst6 > 1e-4, "not of order 6");
    for (n, got, want) in conditions(&b_hat) {
        if n <= 4 {
            assert!(
                (got - want).abs() < 1e-12,
                "embedded, order {n}: {got} != {want}"
            );
        }
    }
    let worst5 = conditions(&b_hat)
        .iter()
        .filter(|c| c.0 == 5)
        .map(|c| (c.1 - c.2).abs())
        .fold(0.0, f64::max);
    assert!(
        worst5 > 1e-4,
        "the embedded solution should not be of order 5"
    );
}

#[test]
fn nodes_and_time_weights_are_the_row_sums_and_the_method_is_stiffly_accurate() {
    let (alpha, gamma, _, _) = untransformed();
    for i in 0..S {
        assert!((alpha.row(i).sum() - NODES[i]).abs() < 1e-13, "c[{i}]");
        assert!((gamma.row(i).sum() - D[i]).abs() < 1e-13, "d[{i}]");
        assert!((gamma[(i, i)] - GAMMA).abs() < 1e-15);
    }
    // The solution is the last stage's point plus its increment, the embedded one the point.
    for j in 0..S - 1 {
        assert_eq!(M[j], A[S - 1][j]);
        assert_eq!(M_HAT[j], A[S - 1][j]);
    }
    assert_eq!((M[S - 1], M_HAT[S - 1]), (1.0, 0.0));
    assert_eq!((NODES[S - 2], NODES[S - 1]), (1.0, 1.0));
}

type V2 = SVector<f64, 2>;

/// y1' = −y2 + y1·(1 − r²)/2 + sin t, y2' = y1, over any Real: smooth, nonlinear and
/// time-dependent, so both the Jacobian and f_t enter.
struct Smooth;

impl Field<2> for Smooth {
    fn time_dependent(&self) -> bool {
        true
    }
    fn field<T: Real<Cond = bool>>(&self, t: T, y: &[T; 2]) -> Result<([T; 2], [T; 3]), Singular> {
        let r2 = y[0] * y[0] + y[1] * y[1];
        let f0 = -y[1] + y[0] * (T::splat(1.0) - r2) * T::splat(0.5) + t.sin();
        Ok(([f0, y[0]], [y[0] * y[0], T::splat(0.0), T::splat(0.0)]))
    }
}

ode_from_field!(Smooth, 2);

/// `Smooth` from `(t0, y0)` over `span` in `n` fixed steps: the final state and the
/// quadrature `∫y1²`.
fn fixed_from(t0: f64, y0: V2, span: f64, n: usize) -> (V2, f64) {
    let integ = Rodas5p::new(1.0, 1.0);
    let h = span / n as f64;
    let (mut y, mut q) = (y0, 0.0);
    for i in 0..n {
        let t = t0 + i as f64 * h;
        let lin = linearize(&Smooth, t, &y).unwrap();
        let a = integ.attempt(&Smooth, t, &y, &lin, h).unwrap();
        assert_eq!(a.n_rhs, 7);
        y = a.y1;
        q += a.dq[0];
    }
    (y, q)
}

/// Fixed steps of length `T/n` from (1, 0) at t = 0.
fn fixed(n: usize, t_end: f64) -> (V2, f64) {
    fixed_from(0.0, V2::new(1.0, 0.0), t_end, n)
}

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
fn fixed_steps_converge_with_order_five_in_the_state_and_the_quadrature() {
    let t_end = 4.0;
    // The reference: the same method with 16 times smaller steps than the finest run.
    let (y_ref, q_ref) = fixed(2560, t_end);
    let ns = [20, 40, 80, 160];
    let hs: Vec<f64> = ns.iter().map(|&n| t_end / n as f64).collect();
    let runs: Vec<(V2, f64)> = ns.iter().map(|&n| fixed(n, t_end)).collect();
    let ey: Vec<f64> = runs.iter().map(|r| (r.0 - y_ref).norm()).collect();
    let eq: Vec<f64> = runs.iter().map(|r| (r.1 - q_ref).abs()).collect();
    let p = slope(&hs, &ey);
    assert!((p - 5.0).abs() < 0.3, "observed order {p}, errors {ey:?}");
    let pq = slope(&hs, &eq);
    assert!(
        (pq - 5.0).abs() < 0.3,
        "quadrature order {pq}, errors {eq:?}"
    );
}

#[test]
fn the_continuous_extension_is_of_order_four() {
    // One step of length h from (t0, y0), sampled at s = 0.2, 0.5, 0.8 against the solution
    // there (the method with 400 steps over s·h): the local error of an order-4 interpolant
    // falls like h⁵; a cubic Hermite's (order 3) like h⁴.
    let (t0, y0) = (0.3, V2::new(0.8, -0.4));
    let hs = [0.2, 0.1, 0.05, 0.025];
    let integ = Rodas5p::new(1.0, 1.0);
    let mut err = Vec::new();
    for &h in &hs {
        let lin = linearize(&Smooth, t0, &y0).unwrap();
        let a = integ.attempt(&Smooth, t0, &y0, &lin, h).unwrap();
        let worst = [0.2, 0.5, 0.8]
            .iter()
            .map(|&s| (dense(&y0, &a.y1, &a.k, s) - fixed_from(t0, y0, s * h, 400).0).norm())
            .fold(0.0, f64::max);
        err.push(worst);
    }
    let p = slope(&hs, &err);
    assert!((p - 5.0).abs() < 0.4, "local order {p}, errors {err:?}");
    // Its ends are the step's ends.
    let lin = linearize(&Smooth, t0, &y0).unwrap();
    let a = integ.attempt(&Smooth, t0, &y0, &lin, 0.1).unwrap();
    assert_eq!(dense(&y0, &a.y1, &a.k, 0.0), y0);
    assert!((dense(&y0, &a.y1, &a.k, 1.0) - a.y1).norm() < 1e-15);
}

/// A rotation y0' = −ω·y1, y1' = ω·y0 with a third component slaved to y0 by a stiff
/// coupling, y2' = λ·(y2 − y0) − ω·y1 (λ = −10⁹): from (1, 0, 1) the solution is
/// (cos ωt, sin ωt, cos ωt). The steps are set by the rotation's accuracy; along y2 any
/// departure from y0 is damped at 10⁹ per second.
struct Slaved;

const SLAVED_OMEGA: f64 = 10.0;
const SLAVED_LAMBDA: f64 = -1e9;

impl Field<3> for Slaved {
    fn time_dependent(&self) -> bool {
        false
    }
    fn field<T: Real<Cond = bool>>(&self, _t: T, y: &[T; 3]) -> Result<([T; 3], [T; 3]), Singular> {
        let w = T::splat(SLAVED_OMEGA);
        let f2 = T::splat(SLAVED_LAMBDA) * (y[2] - y[0]) - w * y[1];
        Ok(([-(w * y[1]), w * y[0], f2], [T::splat(0.0); 3]))
    }
}

ode_from_field!(Slaved, 3);

fn slaved_exact(t: f64) -> SVector<f64, 3> {
    let (s, c) = (SLAVED_OMEGA * t).sin_cos();
    SVector::from([c, s, c])
}

/// The largest error of the samples at s = 0.1, 0.2, …, 0.9 of every step against the exact
/// solution: as the integrator interpolates them, and by a cubic Hermite on the steps' ends
/// and slopes.
#[derive(Default)]
struct SampleErrors {
    steps: usize,
    own: f64,
    hermite: f64,
}

impl Observer<3> for SampleErrors {
    fn start(&mut self, _t0: f64, _y0: &SVector<f64, 3>) -> Flow {
        Flow::Continue
    }
    fn step(&mut self, v: &StepView<'_, 3>) -> Flow {
        self.steps += 1;
        let h = v.t1 - v.t0;
        for i in 1..10 {
            let s = i as f64 / 10.0;
            let want = slaved_exact(v.t0 + s * h);
            let cubic = hermite(v.y0, v.y1, &(v.f0 * h), &(v.f1 * h), s);
            self.own = self.own.max((v.eval(v.t0 + s * h) - want).amax());
            self.hermite = self.hermite.max((cubic - want).amax());
        }
        Flow::Continue
    }
}

#[test]
fn samples_between_steps_are_accurate_where_the_problem_is_stiff() {
    let (rtol, atol) = (1e-6, 1e-9);
    let mut obs = SampleErrors::default();
    let t_end = 2.0;
    let out = Rodas5p::new(rtol, atol).integrate(
        &Slaved,
        0.0,
        slaved_exact(0.0),
        t_end,
        100_000,
        &mut obs,
    );
    assert_eq!(out.status, Status::Ok);
    let tol = atol + rtol; // every component within [−1, 1]
    println!(
        "slaved rotation, λ = {SLAVED_LAMBDA:e}: {} steps; samples off by at most {:.2e} \
         (Rodas5P's extension), {:.2e} (cubic Hermite); end off by {:.2e}; tolerance {tol:.1e}",
        obs.steps,
        obs.own,
        obs.hermite,
        (out.y - slaved_exact(t_end)).amax()
    );
    // Measured: end 1.8e-7, samples 3.4e-7 (extension) and 3.5e-5 (Hermite) for 1e-6.
    assert!(
        (out.y - slaved_exact(t_end)).amax() < 2.0 * tol,
        "{:?}",
        out.y
    );
    assert!(obs.own < 2.0 * tol, "samples off by {}", obs.own);
    // The test can tell: the slopes at the steps' ends carry λ times the steps' error.
    assert!(
        obs.hermite > 10.0 * tol,
        "Hermite samples off by only {}",
        obs.hermite
    );
}

#[test]
fn van_der_pol_at_mu_1000_agrees_with_radau() {
    for (t_end, want) in VDP_REF {
        let mut last = f64::INFINITY;
        for tol in [1e-6, 1e-8, 1e-10] {
            let out = Rodas5p::new(tol, tol * 1e-2).integrate(
                &VanDerPol,
                0.0,
                V2::new(2.0, 0.0),
                t_end,
                1_000_000,
                &mut NoObserver,
            );
            assert_eq!(out.status, Status::Ok, "tol {tol}");
            let e = ((out.y[0] - want[0]) / want[0]).abs();
            eprintln!(
                "t {t_end} tol {tol}: rel. error {e:e}, {} steps, {} rejected, {} rhs, {} jac",
                out.n_steps, out.n_rejected, out.n_rhs, out.n_jac
            );
            assert!(
                e < 1e3 * tol,
                "t = {t_end}, tol {tol}: relative error {e:e}"
            );
            assert!(e < last, "no convergence at tol {tol}");
            last = e;
            // A stiff solver's cost: hundreds of steps, where an explicit one needs ~μ·t.
            assert!(out.n_steps < 20_000, "{} steps", out.n_steps);
        }
    }
}

//! Rodas5P: its tableau against the Rosenbrock order conditions, its convergence order, a
//! classic stiff problem against an independent reference, and its endings (statuses,
//! step budget, counters).

use ii_core::controller::Singular;
use ii_core::integrate::rodas5p::tableau::{A, C, D, GAMMA, M, M_HAT, NODES, S};
use ii_core::integrate::{linearize, Field, NoObserver, OdeSystem, Rodas5p};
use ii_core::real::Real;
use ii_core::Status;
use nalgebra::{SMatrix, SVector};

use crate::problems::{VanDerPol, VDP_REF};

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

impl OdeSystem<2> for Smooth {
    fn rhs(&self, t: f64, y: &V2) -> Result<V2, Singular> {
        Ok(V2::from(self.field(t, &[y[0], y[1]])?.0))
    }
    fn rhs_quad(&self, t: f64, y: &V2) -> Result<(V2, ii_core::integrate::Quad), Singular> {
        let (f, g) = self.field(t, &[y[0], y[1]])?;
        Ok((V2::from(f), g.into()))
    }
}

/// Fixed steps of length `T/n`: the final state and the quadrature `∫y1²`.
fn fixed(n: usize, t_end: f64) -> (V2, f64) {
    let integ = Rodas5p::new(1.0, 1.0);
    let h = t_end / n as f64;
    let (mut y, mut q) = (V2::new(1.0, 0.0), 0.0);
    for i in 0..n {
        let t = i as f64 * h;
        let lin = linearize(&Smooth, t, &y).unwrap();
        let a = integ.attempt(&Smooth, t, &y, &lin, h).unwrap();
        assert_eq!(a.n_rhs, 7);
        y = a.y1;
        q += a.dq[0];
    }
    (y, q)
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

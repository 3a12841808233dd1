//! LU factorisation with partial pivoting of a small dense matrix, over any [`Real`].
//!
//! The Rosenbrock stages solve with `W = I/(hγ) − J`. For small steps `W` is diagonally
//! dominant, but a stiff step has `h·|λ| ≫ 1` and `W ≈ −J`, which need not be: pivoting is
//! kept. A row exchange is data-dependent, so it is written as selections: at column `k`
//! each row below is compared with the pivot row in turn and the two are exchanged (every
//! column, by [`Real::select`]) where the lower one is strictly larger in magnitude. The pivot
//! row ends up holding the column's largest entry (the first of equals), which is partial
//! pivoting; over lane vectors every lane makes its own exchanges with the same operations,
//! so one lane's result is the scalar factorisation's, bit for bit.

// Matrices are indexed by row and column.
#![allow(clippy::needless_range_loop)]

use crate::real::Real;

/// `P·A = L·U` in place: `L` (unit diagonal) below the diagonal, `U` on and above it, and
/// the exchanges made, in order (`swap[k][i]` for rows `k` and `i > k` at column `k`).
#[derive(Clone, Copy, Debug)]
pub struct Lu<T: Real, const N: usize> {
    lu: [[T; N]; N],
    swap: [[T::Cond; N]; N],
}

impl<T: Real, const N: usize> Lu<T, N> {
    /// Factorises `a`. A zero pivot is not detected: it makes the solution non-finite,
    /// which the integrator rejects like any other non-finite step.
    #[inline(always)]
    pub fn new(mut a: [[T; N]; N]) -> Self {
        let no = T::splat(0.0).lt(T::splat(0.0));
        let mut swap = [[no; N]; N];
        for k in 0..N {
            for i in k + 1..N {
                let take = a[k][k].abs().lt(a[i][k].abs());
                swap[k][i] = take;
                for j in 0..N {
                    let (x, y) = (a[k][j], a[i][j]);
                    a[k][j] = T::select(take, y, x);
                    a[i][j] = T::select(take, x, y);
                }
            }
            let p = a[k][k];
            for i in k + 1..N {
                let l = a[i][k] / p;
                a[i][k] = l;
                for j in k + 1..N {
                    a[i][j] = a[i][j] - l * a[k][j];
                }
            }
        }
        Lu { lu: a, swap }
    }

    /// The solution `x` of `A·x = b`.
    #[inline(always)]
    pub fn solve(&self, b: &[T; N]) -> [T; N] {
        let mut x = *b;
        for k in 0..N {
            for i in k + 1..N {
                let take = self.swap[k][i];
                let (p, q) = (x[k], x[i]);
                x[k] = T::select(take, q, p);
                x[i] = T::select(take, p, q);
            }
        }
        for i in 1..N {
            let mut acc = x[i];
            for j in 0..i {
                acc = acc - self.lu[i][j] * x[j];
            }
            x[i] = acc;
        }
        for i in (0..N).rev() {
            let mut acc = x[i];
            for j in i + 1..N {
                acc = acc - self.lu[i][j] * x[j];
            }
            x[i] = acc / self.lu[i][i];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_systems_that_need_pivoting() {
        // A zero leading entry: without exchanges the first pivot would be 0.
        let a = [
            [0.0, 2.0, 1.0, -1.0],
            [1.0, 1.0, 0.0, 3.0],
            [4.0, -1.0, 2.0, 0.5],
            [-2.0, 0.0, 5.0, 1.0],
        ];
        let x = [1.0, -2.0, 0.5, 3.0];
        let b: [f64; 4] = std::array::from_fn(|i| (0..4).map(|j| a[i][j] * x[j]).sum());
        let got = Lu::new(a).solve(&b);
        for i in 0..4 {
            assert!((got[i] - x[i]).abs() < 1e-14, "{got:?}");
        }
        // Pivoting keeps the growth small where no pivoting fails: [[ε, 1], [1, 1]].
        let e = 1e-20;
        let got = Lu::new([[e, 1.0], [1.0, 1.0]]).solve(&[1.0, 2.0]);
        assert!((got[0] - 1.0).abs() < 1e-15 && (got[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn random_systems_have_small_residuals() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..200 {
            let a: [[f64; 7]; 7] = std::array::from_fn(|_| std::array::from_fn(|_| rnd()));
            let b: [f64; 7] = std::array::from_fn(|_| rnd());
            let x = Lu::new(a).solve(&b);
            for i in 0..7 {
                let r: f64 = (0..7).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i];
                let scale: f64 = (0..7).map(|j| (a[i][j] * x[j]).abs()).sum::<f64>() + 1.0;
                assert!(r.abs() < 1e-12 * scale, "residual {r}");
            }
        }
    }
}

//! Forward-mode dual numbers with a fixed number of partial derivatives.
//!
//! The backstepping law needs the partial derivatives of its stabilising functions; computing
//! them with duals keeps the law as written in the specification (one expression per step)
//! instead of a hand-expanded formula of a thousand operations, while staying exact to rounding.

use std::ops::{Add, Div, Mul, Neg, Sub};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    /// Value.
    pub v: f64,
    /// Partial derivatives with respect to the N seeded variables.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant (all partials zero).
    #[inline(always)]
    pub fn constant(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }

    /// The `i`-th independent variable with value `v`.
    #[inline(always)]
    pub fn variable(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Dual { v, d }
    }

    #[inline(always)]
    fn map(self, v: f64, slope: f64) -> Self {
        let mut d = self.d;
        for di in d.iter_mut() {
            *di *= slope;
        }
        Dual { v, d }
    }

    #[inline(always)]
    pub fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.map(s, c)
    }

    #[inline(always)]
    pub fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.map(c, -s)
    }

    #[inline(always)]
    pub fn scale(self, k: f64) -> Self {
        self.map(self.v * k, k)
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a += b;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a -= b;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for (i, di) in d.iter_mut().enumerate() {
            *di = self.d[i] * o.v + self.v * o.d[i];
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, k: f64) -> Self {
        self.scale(k)
    }
}

impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, k: f64) -> Self {
        self.scale(1.0 / k)
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.scale(-1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn product_and_chain_rule() {
        // f(x, y) = sin(x·y) + x²  at (0.3, -1.2)
        let (x0, y0) = (0.3, -1.2);
        let x = Dual::<2>::variable(x0, 0);
        let y = Dual::<2>::variable(y0, 1);
        let f = (x * y).sin() + x * x;
        assert!((f.v - ((x0 * y0).sin() + x0 * x0)).abs() < 1e-15);
        assert!((f.d[0] - (y0 * (x0 * y0).cos() + 2.0 * x0)).abs() < 1e-15);
        assert!((f.d[1] - x0 * (x0 * y0).cos()).abs() < 1e-15);
        let g = (x.cos() - y / 2.0) * 3.0;
        assert!((g.d[0] + 3.0 * x0.sin()).abs() < 1e-15);
        assert!((g.d[1] + 1.5).abs() < 1e-15);
    }
}

//! Forward-mode dual numbers with a fixed number of partial derivatives, over any [`Real`].
//!
//! The backstepping law needs the partial derivatives of its stabilising functions; computing
//! them with duals keeps the law as written in the specification (one expression per step)
//! instead of a hand-expanded formula of a thousand operations, while staying exact to rounding.
//! Over lane vectors they differentiate every lane's state at once.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::real::Real;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<T, const N: usize> {
    /// Value.
    pub v: T,
    /// Partial derivatives with respect to the N seeded variables.
    pub d: [T; N],
}

impl<T: Real, const N: usize> Dual<T, N> {
    /// A constant (all partials zero).
    #[inline(always)]
    pub fn constant(v: T) -> Self {
        Dual {
            v,
            d: [T::splat(0.0); N],
        }
    }

    /// The `i`-th independent variable with value `v`.
    #[inline(always)]
    pub fn variable(v: T, i: usize) -> Self {
        let mut d = [T::splat(0.0); N];
        d[i] = T::splat(1.0);
        Dual { v, d }
    }

    #[inline(always)]
    fn map(self, v: T, slope: T) -> Self {
        let mut d = self.d;
        for di in d.iter_mut() {
            *di = *di * slope;
        }
        Dual { v, d }
    }

    /// sin of this dual, given `sin` and `cos` of its value (computed once, elsewhere).
    #[inline(always)]
    pub fn sin_from(self, sin: T, cos: T) -> Self {
        self.map(sin, cos)
    }

    /// cos of this dual, given `sin` and `cos` of its value.
    #[inline(always)]
    pub fn cos_from(self, sin: T, cos: T) -> Self {
        self.map(cos, -sin)
    }

    #[inline(always)]
    pub fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.sin_from(s, c)
    }

    #[inline(always)]
    pub fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.cos_from(s, c)
    }

    #[inline(always)]
    pub fn scale(self, k: f64) -> Self {
        let k = T::splat(k);
        self.map(self.v * k, k)
    }
}

impl<T: Real, const N: usize> Add for Dual<T, N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a = *a + b;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl<T: Real, const N: usize> Sub for Dual<T, N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a = *a - b;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl<T: Real, const N: usize> Mul for Dual<T, N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = self.d;
        for (i, di) in d.iter_mut().enumerate() {
            *di = self.d[i] * o.v + self.v * o.d[i];
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<T: Real, const N: usize> Mul<f64> for Dual<T, N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, k: f64) -> Self {
        self.scale(k)
    }
}

impl<T: Real, const N: usize> Div<f64> for Dual<T, N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, k: f64) -> Self {
        self.scale(1.0 / k)
    }
}

impl<T: Real, const N: usize> Div for Dual<T, N> {
    type Output = Self;
    /// The quotient rule: (a/b)' = (a' − (a/b)·b')/b.
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        let mut d = self.d;
        for (i, di) in d.iter_mut().enumerate() {
            *di = (self.d[i] - q * o.d[i]) / o.v;
        }
        Dual { v: q, d }
    }
}

impl<T: Real, const N: usize> Neg for Dual<T, N> {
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
        let x = Dual::<f64, 2>::variable(x0, 0);
        let y = Dual::<f64, 2>::variable(y0, 1);
        let f = (x * y).sin() + x * x;
        assert!((f.v - ((x0 * y0).sin() + x0 * x0)).abs() < 1e-15);
        assert!((f.d[0] - (y0 * (x0 * y0).cos() + 2.0 * x0)).abs() < 1e-15);
        assert!((f.d[1] - x0 * (x0 * y0).cos()).abs() < 1e-15);
        let g = (x.cos() - y / 2.0) * 3.0;
        let (s, c) = crate::real::sin_cos(x0);
        assert_eq!(x.sin_from(s, c), x.sin());
        assert_eq!(x.cos_from(s, c), x.cos());
        assert!((g.d[0] + 3.0 * x0.sin()).abs() < 1e-15);
        assert!((g.d[1] + 1.5).abs() < 1e-15);
        // h(x, y) = x / (1 + x·y²)
        let h = x / (Dual::constant(1.0) + x * y * y);
        let den = 1.0 + x0 * y0 * y0;
        assert!((h.v - x0 / den).abs() < 1e-15);
        assert!((h.d[0] - 1.0 / (den * den)).abs() < 1e-15);
        assert!((h.d[1] + 2.0 * x0 * x0 * y0 / (den * den)).abs() < 1e-15);
    }
}

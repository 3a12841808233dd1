//! Forward-mode dual numbers with a fixed number of partial derivatives, over any [`Real`].
//!
//! The backstepping law needs the partial derivatives of its stabilising functions; computing
//! them with duals keeps the law as written in the specification (one expression per step)
//! instead of a hand-expanded formula of a thousand operations, while staying exact to rounding.
//! Over lane vectors they differentiate every lane's state at once.
//!
//! A dual is itself a [`Real`], so any code written over [`Real`] (the plant, the laws, the
//! conditions) can be differentiated by running it on duals; a law that uses duals inside
//! then runs on nested duals, `Dual<Dual<T, M>, K>`, whose inner partials are those of the
//! outer seeding. Comparisons and selections act on the values: a kink (the saturation, an
//! absolute value, a projection) differentiates as the branch its value is on.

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

/// The derivatives of `a` where `c` holds, else of `b`.
#[inline(always)]
fn select_d<T: Real, const N: usize>(c: T::Cond, a: &[T; N], b: &[T; N]) -> [T; N] {
    std::array::from_fn(|i| T::select(c, a[i], b[i]))
}

impl<T: Real, const N: usize> Real for Dual<T, N> {
    type Cond = T::Cond;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        Dual::constant(T::splat(v))
    }
    /// `|x|`, with the slope of `−x` below zero and of `x` from zero up.
    #[inline(always)]
    fn abs(self) -> Self {
        let neg = self.v.lt(T::splat(0.0));
        let slope = T::select(neg, T::splat(-1.0), T::splat(1.0));
        self.map(self.v.abs(), slope)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        Dual::sin(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.sin_from(s, c), self.cos_from(s, c))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> T::Cond {
        self.v.lt(o.v)
    }
    #[inline(always)]
    fn le(self, o: Self) -> T::Cond {
        self.v.le(o.v)
    }
    #[inline(always)]
    fn select(c: T::Cond, a: Self, b: Self) -> Self {
        Dual {
            v: T::select(c, a.v, b.v),
            d: select_d(c, &a.d, &b.d),
        }
    }
    /// The value is `T::max` of the values; the partials are those of the larger operand
    /// (of `self` on a tie).
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Dual {
            v: self.v.max(o.v),
            d: select_d(self.v.lt(o.v), &o.d, &self.d),
        }
    }
    /// As [`Real::max`], with the smaller operand.
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Dual {
            v: self.v.min(o.v),
            d: select_d(o.v.lt(self.v), &o.d, &self.d),
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.map(r, T::splat(0.5) / r)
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

    #[test]
    fn a_dual_is_a_real_and_nests() {
        // f(x) = sin(x)·|x| + max(x², 0.5) + sqrt(x) over Real, at x = 0.8, by nested duals:
        // the inner dual holds f', the outer's partial of the inner's partial holds f''.
        fn f<T: Real>(x: T) -> T {
            x.sin() * x.abs() + (x * x).max(T::splat(0.5)) + x.sqrt()
        }
        let x0 = 0.8f64;
        let inner = |v: f64| Dual::<f64, 1>::variable(v, 0);
        let x = Dual::<Dual<f64, 1>, 1> {
            v: inner(x0),
            d: [Dual::constant(1.0)],
        };
        let y = f(x);
        let (s, c) = (x0.sin(), x0.cos());
        let d1 = c * x0 + s + 2.0 * x0 + 0.5 / x0.sqrt();
        let d2 = -s * x0 + 2.0 * c + 2.0 - 0.25 / (x0 * x0.sqrt());
        assert!((y.v.v - f(x0)).abs() < 1e-15);
        assert!((y.v.d[0] - d1).abs() < 1e-14, "{} {d1}", y.v.d[0]);
        assert!((y.d[0].v - d1).abs() < 1e-14);
        assert!((y.d[0].d[0] - d2).abs() < 1e-13, "{} {d2}", y.d[0].d[0]);
        // Kinks take the branch their value is on.
        let z = Dual::<f64, 1>::variable(-0.3, 0);
        assert_eq!(z.abs().d[0], -1.0);
        assert_eq!(z.max(Dual::constant(0.1)).d[0], 0.0);
        assert_eq!(z.min(Dual::constant(0.1)).d[0], 1.0);
        let pick = Dual::select(z.lt(Dual::constant(0.0)), z * 2.0, z);
        assert_eq!(pick.d[0], 2.0);
    }
}

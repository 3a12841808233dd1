//! Exact Jacobians by forward-mode dual numbers.
//!
//! A system written once over [`Real`] ([`Field`]) is evaluated on duals seeded on its state:
//! the values are the right-hand side, the partials its Jacobian, exact to rounding. The
//! partials with respect to `t` come from a second evaluation with `t` alone seeded, made
//! only for a system that says it depends on `t` ([`Field::time_dependent`]): its cost is
//! one more right-hand side in one-partial duals, where the state's needs `N` partials.

use super::Quad;
use crate::controller::Singular;
use crate::dual::Dual;
use crate::real::Real;
use nalgebra::SVector;

/// An ODE system with quadratures written over any [`Real`] whose comparisons are plain
/// booleans (`f64` and its duals, nested or not).
pub trait Field<const N: usize>: Sync {
    /// Whether `f` or the quadratures' integrands depend on `t` explicitly.
    fn time_dependent(&self) -> bool;

    /// `f(t, y)` and the quadratures' integrands `g(t, y)`, or [`Singular`] where undefined.
    fn field<T: Real<Cond = bool>>(&self, t: T, y: &[T; N]) -> Result<([T; N], [T; 3]), Singular>;
}

/// The right-hand side and the quadratures' integrands at one point, with their partial
/// derivatives: `fy[i][j] = ∂f_i/∂y_j`, `ft[i] = ∂f_i/∂t`, and the same for `g`.
#[derive(Clone, Copy, Debug)]
pub struct Linearization<const N: usize> {
    pub f: SVector<f64, N>,
    pub g: Quad,
    pub fy: [[f64; N]; N],
    pub ft: [f64; N],
    pub gy: [[f64; N]; 3],
    pub gt: [f64; 3],
}

/// The linearization of `sys` at `(t, y)`.
#[inline(always)]
pub fn linearize<const N: usize, F: Field<N>>(
    sys: &F,
    t: f64,
    y: &SVector<f64, N>,
) -> Result<Linearization<N>, Singular> {
    let seeded: [Dual<f64, N>; N] = std::array::from_fn(|i| Dual::variable(y[i], i));
    let (f, g) = sys.field(Dual::constant(t), &seeded)?;
    let (mut ft, mut gt) = ([0.0; N], [0.0; 3]);
    if sys.time_dependent() {
        let fixed: [Dual<f64, 1>; N] = std::array::from_fn(|i| Dual::constant(y[i]));
        let (f1, g1) = sys.field(Dual::variable(t, 0), &fixed)?;
        ft = f1.map(|v| v.d[0]);
        gt = g1.map(|v| v.d[0]);
    }
    Ok(Linearization {
        f: SVector::from(f.map(|v| v.v)),
        g: Quad::from(g.map(|v| v.v)),
        fy: f.map(|v| v.d),
        ft,
        gy: g.map(|v| v.d),
        gt,
    })
}

//! The test problems that several files share: the stiff "ii_ext" gains, the rows of the
//! default box, Van der Pol's equation with its independent reference, and the
//! [`OdeSystem`] of a problem written as a [`Field`].

use ii_core::controller::Singular;
use ii_core::integrate::Field;
use ii_core::real::Real;
use ii_core::ControllerSpec;

/// `OdeSystem<N>` for a test problem written once as a [`Field`]: its right-hand side and
/// quadrature integrands, evaluated on `f64`.
macro_rules! ode_from_field {
    ($problem:ty, $n:literal) => {
        impl ii_core::integrate::OdeSystem<$n> for $problem {
            fn rhs(
                &self,
                t: f64,
                y: &nalgebra::SVector<f64, $n>,
            ) -> Result<nalgebra::SVector<f64, $n>, ii_core::controller::Singular> {
                let y: [f64; $n] = (*y).into();
                Ok(ii_core::integrate::Field::field(self, t, &y)?.0.into())
            }
            fn rhs_quad(
                &self,
                t: f64,
                y: &nalgebra::SVector<f64, $n>,
            ) -> Result<
                (nalgebra::SVector<f64, $n>, ii_core::integrate::Quad),
                ii_core::controller::Singular,
            > {
                let y: [f64; $n] = (*y).into();
                let (f, g) = ii_core::integrate::Field::field(self, t, &y)?;
                Ok((f.into(), g.into()))
            }
        }
    };
}
pub(crate) use ode_from_field;

/// "ii_ext" with γ3 = 0.7, κ = 0.5, c4 = 2 (δ = k1 = k2 = 1, anti-windup on, no load
/// estimate): rows of the default box turn stiff under it (near t = 0.4 s for θ̂(0) = 0).
pub fn stiff_ii_ext() -> ControllerSpec {
    ControllerSpec::from_values("ii_ext", Some(&[1.0, 1.0, 1.0, 0.7, 0.5, 2.0, 1.0, 0.0])).unwrap()
}

/// Row `i` (from 1) of the default box on a low-discrepancy sequence: θ in [0, 0.3]³ and
/// x(0) = (x1, 0, 0) with x1 in [−1, 1].
pub fn default_box_row(i: usize) -> ([f64; 3], [f64; 3]) {
    let f = |a: f64| (i as f64 * a).fract();
    let theta = [
        0.3 * f(0.618_033_988_75),
        0.3 * f(0.414_213_562_37),
        0.3 * f(0.732_050_807_57),
    ];
    (theta, [2.0 * f(0.236_067_977_5) - 1.0, 0.0, 0.0])
}

/// Van der Pol, y1' = y2, y2' = μ·(1 − y1²)·y2 − y1, with μ = 1000: stiff on its slow
/// branches, with fast jumps between them; one quadrature, ∫y1².
pub struct VanDerPol;
const MU: f64 = 1000.0;

impl Field<2> for VanDerPol {
    fn time_dependent(&self) -> bool {
        false
    }
    fn field<T: Real<Cond = bool>>(&self, _t: T, y: &[T; 2]) -> Result<([T; 2], [T; 3]), Singular> {
        let c = T::splat;
        let f = [y[1], c(MU) * (c(1.0) - y[0] * y[0]) * y[1] - y[0]];
        Ok((f, [y[0] * y[0], c(0.0), c(0.0)]))
    }
}

ode_from_field!(VanDerPol, 2);

/// y(t) of Van der Pol from y(0) = (2, 0), computed with scipy 1.x's
/// `solve_ivp(method="Radau", rtol=1e-12, atol=1e-14)` and the exact Jacobian (Radau IIA of
/// order 5, an independent implicit method); at rtol 1e-11 it agrees to 2e-14 (t = 1000) and
/// 2e-13 (t = 2500).
pub const VDP_REF: [(f64, [f64; 2]); 2] = [
    (1000.0, [-1.8636462548081238, 0.0007535430865435507]),
    (2500.0, [-1.9465395177970262, 0.0006979303891622711]),
];

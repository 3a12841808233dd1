//! Simulation core of ii_manip.
//!
//! A one-link manipulator with DC-motor dynamics (the plant), four adaptive controllers
//! ("ii", "ii_paper", "bs" and "ii_ext"), three integrators (classic RK4, Dormand–Prince
//! 5(4) and the stiff Rosenbrock method Rodas5P on exact Jacobians from dual numbers), the
//! per-trajectory observer that detects failures and computes metrics, and a
//! parallel batch runner. Pure Rust: no Python types appear here.
//!
//! The closed-loop state is `s = (x1, x2, x3, θ̂1, θ̂2, θ̂3)`, followed by the controller's own
//! states ("ii_ext": the input x4 = u); three quadratures
//! `(∫x1, ∫x1², ∫u²)` are integrated with it so that the integral metrics share the
//! integrator's accuracy.

pub mod batch;
pub mod cancel;
pub mod closed_loop;
pub mod conditions;
pub mod controller;
pub mod dual;
pub mod error;
pub mod integrate;
#[doc(hidden)]
pub use batch::lanes::{set_lane_path, LanePath};
pub mod observe;
pub mod plant;
pub mod pointwise;
pub mod real;
pub mod status;
mod vector;
mod workers;

pub use batch::{run_batch, BatchInputs, BatchOutput, BatchSpec, MethodSpec};
pub use cancel::Cancel;
pub use controller::{BsGains, ControllerSpec, IiExtGains, IiGains};
pub use error::CoreError;
pub use plant::PlantParams;
pub use status::Status;

/// Closed-loop state `(x1, x2, x3, θ̂1, θ̂2, θ̂3)`, then the controller's own states, if any
/// (`N` of them in all; six for the controllers of the paper).
pub type State<const N: usize = 6> = nalgebra::SVector<f64, N>;
/// A 3-vector of parameters (θ, θ̂ or a gradient).
pub type Vec3 = nalgebra::Vector3<f64>;

/// The input gain `1 + θ̂3·x3²` at or below this value is treated as singular.
pub const SINGULAR_EPS: f64 = 1e-8;

//! Controllers: a control law `u(s)` and an estimator `θ̂'(s)` over the closed-loop state,
//! written once over any [`Real`], so that the same code serves the scalar integrators (`f64`)
//! and the lanes of the batch path (SIMD vectors).
//!
//! A controller is an immutable set of gains; all its memory (the estimates θ̂, and states of
//! its own after them, such as "ii_ext"'s input x4 = u) lives in the state vector, whose length
//! is part of the controller's type ([`Controller`]'s `N`).
//!
//! A new controller needs, in this crate:
//!
//! 1. its own file (or folder) in this directory, declared with `mod` and its types
//!    re-exported with `pub use` below, holding
//!    - its gains type: `Clone + Copy + Debug + PartialEq + Default`, with
//!      `fn validate(&self) -> Result<(), CoreError>` (naming the gain it refuses) and
//!      `pub(super) fn from_values(g: &[f64]) -> Result<Self, CoreError>` (the gains in the
//!      order of its names; an error names a value that fits no gain, such as a flag's);
//!    - its entry, a `pub(super) const` [`ControllerInfo`] (name, gain names, defaults equal
//!      to `Default`, state length);
//!    - its controller type, implementing [`Controller`];
//! 2. one entry in the table, [`crate::__controller_table!`]: the variant of
//!    [`ControllerSpec`], the gains type, the entry and how to build the controller from the
//!    gains.
//!
//! Everything else ([`CONTROLLERS`], [`ControllerSpec`], its `by_name`, `info`, `validate`,
//! `from_values`, `state_dim`, [`crate::with_controller!`], so the batch runners, the lanes and
//! the pointwise functions) is generated from the table; the table's tests below and the lanes'
//! tests (`tests/lanes.rs`) run over every entry of [`CONTROLLERS`].
//!
//! Load estimation: "ii" (`k_load`), "ii_ext" (`k_load`) and "bs" (`gamma_load`) estimate a
//! constant load torque d0 when that gain is above 0. The estimator's state is one more last
//! column of the closed-loop state, so such a controller is another type (its `N` one larger):
//! the table gives it as the entry's `load if <condition> => <controller>`, and
//! [`ControllerSpec::state_dim`] is the length for the gains at hand (the entry's `state_dim`
//! is the length without a load estimate). Rows of a load-estimating controller run on the
//! scalar path only ([`crate::with_lane_controller!`] does not instantiate the lane runners
//! for them, which keeps the build time of the lane runners as it was); a row's result is
//! then trivially the same whatever the threads and chunks.

mod bs;
mod ii;
mod ii_ext;
mod table;

pub use bs::{BsController, BsGains};
pub use ii::{IiController, IiGains, IiLaw};
pub use ii_ext::{IiExtController, IiExtGains, AW_LAYER};

use crate::error::CoreError;
use crate::plant::{Constants, Trig};
use crate::real::Real;
use crate::{State, Vec3, SINGULAR_EPS};

/// The input gain `1 + θ̂3·x3²` is at or below [`crate::SINGULAR_EPS`]: no finite `u` exists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Singular;

/// What a controller computes at one state (or at one state per lane) of its `N`-state
/// closed loop.
#[derive(Clone, Copy, Debug)]
pub struct Law<T, const N: usize> {
    /// Motor voltage the plant receives.
    pub u: T,
    /// Time derivatives of the controller's states: θ̂ at indices 3..6, then its own states;
    /// indices 0..3 (the plant's) are left at zero, the closed loop fills them.
    pub ds: [T; N],
    /// The input gain that `u` divides by ([`Controller::input_gain`]); at or below
    /// [`SINGULAR_EPS`] the state is singular and `u` means nothing (a NaN gain is not
    /// singular: it makes `u` NaN, which the integrators report as NONFINITE).
    pub gain: T,
}

/// What a controller computes at one state, once its gain is known not to be singular.
#[derive(Clone, Copy, Debug)]
pub struct Action<const N: usize> {
    /// Motor voltage.
    pub u: f64,
    /// [`Law::ds`]: the controller's state derivatives, zero at the plant's indices.
    pub ds: State<N>,
}

/// A controller of a closed loop with `N` states: (x1, x2, x3, θ̂1, θ̂2, θ̂3), then the
/// controller's own states, if any (`N > 6`). `N` is part of the controller's type, so every
/// integrator, observer and lane register is sized for it at compile time.
pub trait Controller<const N: usize>: Copy + Sync + Send {
    /// Whether [`Controller::law`] reads the cosines of [`Trig`] (they cost a second kernel).
    const COSINES: bool;

    /// Whether the lane path calls the law out of line rather than inlining it into every
    /// stage: for a law of a thousand operations inlining buys nothing measurable and
    /// multiplies the build time of the lane runners.
    const OUTLINE: bool = false;

    /// The input gain the law divides by, `1 + θ̂3·x3²` unless a controller says otherwise:
    /// at or below [`SINGULAR_EPS`] a state is singular (the observer's and the lanes' test;
    /// [`Law::gain`] is the same value).
    #[inline(always)]
    fn input_gain<T: Real>(&self, _k: &Constants, s: &[T; N]) -> T {
        T::splat(1.0) + s[5] * s[2] * s[2]
    }

    /// The law and the estimator at `s`, over any [`Real`]: the scalar path and the lanes
    /// run this same code, so a row's result does not depend on which computed it. `u_max` is
    /// the row's voltage limit (∞ for none), for a controller that knows it (most ignore it;
    /// the plant clips the input in any case).
    fn law<T: Real>(&self, k: &Constants, s: &[T; N], trig: &Trig<T>, u_max: T) -> Law<T, N>;

    /// The controller's Lyapunov function at `s` for true parameters `theta` and the true
    /// constant load torque `d0` (N·m), which enters only where the controller estimates it.
    fn lyapunov(&self, k: &Constants, s: &State<N>, theta: &Vec3, d0: f64) -> f64;

    /// The controller's estimate of θ at `s` (θ̂ + β(x) for I&I, θ̂ for backstepping).
    fn estimate(&self, k: &Constants, s: &State<N>) -> Vec3;

    /// The controller's estimate of the constant load torque d0 (N·m) at `s`; NaN for a
    /// controller that does not estimate one.
    fn load_estimate(&self, _k: &Constants, _s: &State<N>) -> f64 {
        f64::NAN
    }

    /// The closed loop's initial state for the plant's `x0` and the estimates `theta_hat0`
    /// under the row's voltage limit `u_max` (∞ for none): those six, then the controller's
    /// own states (none unless a controller says otherwise).
    fn initial_state(
        &self,
        _k: &Constants,
        x0: &[f64; 3],
        theta_hat0: &[f64; 3],
        _u_max: f64,
    ) -> State<N> {
        let mut s = State::<N>::zeros();
        s[0] = x0[0];
        s[1] = x0[1];
        s[2] = x0[2];
        s[3] = theta_hat0[0];
        s[4] = theta_hat0[1];
        s[5] = theta_hat0[2];
        s
    }

    /// [`Controller::law`] at one state under the voltage limit `u_max`, or [`Singular`].
    #[inline(always)]
    fn act(
        &self,
        k: &Constants,
        s: &State<N>,
        trig: &Trig,
        u_max: f64,
    ) -> Result<Action<N>, Singular> {
        let a = self.law(k, &(*s).into(), trig, u_max);
        if a.gain <= SINGULAR_EPS {
            return Err(Singular);
        }
        Ok(Action {
            u: a.u,
            ds: State::from(a.ds),
        })
    }
}

/// One entry of the controller table: what the bindings and the docs need to know of a
/// controller without running it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerInfo {
    /// The name users select it by.
    pub name: &'static str,
    /// Its gains' names, in the order [`ControllerSpec::from_values`] takes them.
    pub gains: &'static [&'static str],
    /// Their defaults, in the same order.
    pub defaults: &'static [f64],
    /// The length of its closed-loop state: (x1, x2, x3, θ̂1, θ̂2, θ̂3), then its own states;
    /// without a load estimate, which adds one last column
    /// ([`ControllerSpec::state_dim`]).
    pub state_dim: usize,
}

/// `Ok(())` when `x` is finite and ≥ 0, else an error naming `arg`.
pub(crate) fn nonnegative(arg: &'static str, x: f64) -> Result<(), CoreError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(CoreError::arg(
            arg,
            format!("must be finite and >= 0, got {x}"),
        ))
    }
}

crate::__controller_table!(__define_controllers! {});

fn unknown_controller(name: &str) -> CoreError {
    let names: Vec<String> = CONTROLLERS
        .iter()
        .map(|c| format!("{:?}", c.name))
        .collect();
    CoreError::arg(
        "controller",
        format!(
            "unknown controller {name:?}; expected one of {}",
            names.join(", ")
        ),
    )
}

/// The length `N` of a controller's closed-loop state.
fn state_len<const N: usize, C: Controller<N>>(_c: &C) -> usize {
    N
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_names_every_controller_with_its_default_gains() {
        for info in CONTROLLERS {
            let spec = ControllerSpec::by_name(info.name).unwrap();
            assert_eq!(info.gains.len(), info.defaults.len(), "{}", info.name);
            assert_eq!(
                ControllerSpec::from_values(info.name, Some(info.defaults)).unwrap(),
                spec,
                "{}: the table's defaults are not the gains' defaults",
                info.name
            );
            let short = &info.defaults[..info.defaults.len() - 1];
            assert!(ControllerSpec::from_values(info.name, Some(short)).is_err());
        }
        assert!(ControllerSpec::by_name("nope").is_err());
    }

    fn dim_of<const N: usize, C: Controller<N>>(_c: &C) -> usize {
        N
    }

    #[test]
    fn the_table_gives_each_controller_its_state_length() {
        for info in CONTROLLERS {
            let spec = ControllerSpec::by_name(info.name).unwrap();
            assert_eq!(spec.info(), info);
            let n = crate::with_controller!(spec, |c| dim_of(&c));
            assert_eq!(n, info.state_dim, "{}", info.name);
        }
    }
}

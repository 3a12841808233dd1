//! The controller table and the macros generated from it: [`super::CONTROLLERS`] and
//! [`super::ControllerSpec`] (expanded in the parent module), [`crate::with_controller!`] and
//! [`crate::with_lane_controller!`]. The macros are exported at the crate root.

/// The controller table, declared once: every controller's variant of [`ControllerSpec`], its
/// gains type, its entry in [`CONTROLLERS`] and how its [`Controller`] is built from the gains.
/// [`CONTROLLERS`], [`ControllerSpec`] with `by_name`, `info`, `validate` and `from_values`,
/// and [`crate::with_controller!`] are all generated from these lines, in this order.
///
/// `__controller_table!(m! { args })` expands to `$crate::m! { { args } entries }`; a macro of
/// the crate root that takes the entries is how a new use of the table is written.
///
/// An entry is `Variant(Gains) = INFO => |g| controller`, optionally with `, check f` between
/// the entry and `=>` (one more test of the gains, `f(&g)`, after `g.validate()`) and
/// `, load if cond => controller` at its end: the controller, with a load estimate, that the
/// gains `g` build where `cond` holds.
#[doc(hidden)]
#[macro_export]
macro_rules! __controller_table {
    ($then:ident ! $args:tt) => {
        $crate::$then! { $args
            /// Re-derived I&I law ("ii").
            Ii($crate::controller::IiGains) = $crate::controller::ii::INFO_II
                => |g| $crate::controller::IiController::<6>::new(g, $crate::controller::IiLaw::Corrected)
                , load if g.k_load > 0.0
                => $crate::controller::IiController::<7>::new(g, $crate::controller::IiLaw::Corrected);
            /// The I&I law as printed in the paper ("ii_paper").
            IiPaper($crate::controller::IiGains) = $crate::controller::ii::INFO_II_PAPER,
                check $crate::controller::IiGains::validate_printed
                => |g| $crate::controller::IiController::<6>::new(g, $crate::controller::IiLaw::Paper);
            /// Adaptive backstepping with tuning functions ("bs").
            Bs($crate::controller::BsGains) = $crate::controller::bs::INFO
                => |g| $crate::controller::BsController::<6>::new(g)
                , load if g.gamma_load > 0.0 => $crate::controller::BsController::<7>::new(g);
            /// I&I that also adapts θ3, with the input as a state ("ii_ext").
            IiExt($crate::controller::IiExtGains) = $crate::controller::ii_ext::INFO
                => |g| $crate::controller::IiExtController::<7>::new(g)
                , load if g.k_load > 0.0 => $crate::controller::IiExtController::<8>::new(g);
        }
    };
}

/// [`CONTROLLERS`] and [`ControllerSpec`] from the table's entries.
#[doc(hidden)]
#[macro_export]
macro_rules! __define_controllers {
    ({} $( $(#[$doc:meta])* $v:ident($g:ty) = $info:path $(, check $check:path)?
       => |$x:ident| $new:expr $(, load if $cond:expr => $load:expr)?; )*) => {
        /// Every controller, in the order the bindings list them.
        pub const CONTROLLERS: &[ControllerInfo] = &[$($info),*];

        /// Which controller to run, with its gains: the user's choice, matched once per batch.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub enum ControllerSpec {
            $( $(#[$doc])* $v($g), )*
        }

        impl ControllerSpec {
            /// The controller named `name` (a name of [`CONTROLLERS`]) with default gains.
            pub fn by_name(name: &str) -> Result<Self, CoreError> {
                $( if name == ($info).name {
                    return Ok(ControllerSpec::$v(<$g>::default()));
                } )*
                Err(unknown_controller(name))
            }

            /// The controller's entry in [`CONTROLLERS`].
            pub fn info(&self) -> &'static ControllerInfo {
                match self {
                    $( ControllerSpec::$v(_) => &$info, )*
                }
            }

            /// Whether the gains are admissible (each names the gain it refuses).
            pub fn validate(&self) -> Result<(), CoreError> {
                match self {
                    $( ControllerSpec::$v(g) => {
                        g.validate()?;
                        $( $check(g)?; )?
                        Ok(())
                    } )*
                }
            }

            /// The length of the closed-loop state under these gains: the entry's
            /// `state_dim`, and one more column where the gains estimate a load torque.
            pub fn state_dim(&self) -> usize {
                $crate::with_controller!(*self, |c| state_len(&c))
            }

            /// Whether these gains estimate a load torque (the rows then run on the scalar
            /// path, see the module's doc).
            pub fn estimates_load(&self) -> bool {
                self.state_dim() > self.info().state_dim
            }

            /// The controller `name` with gains given as plain numbers in the order of its
            /// entry's `gains` in [`CONTROLLERS`]; `None` for the defaults.
            pub fn from_values(name: &str, gains: Option<&[f64]>) -> Result<Self, CoreError> {
                let spec = Self::by_name(name)?;
                let Some(g) = gains else { return Ok(spec) };
                let n = spec.info().gains.len();
                if g.len() != n {
                    return Err(CoreError::arg(
                        "gains",
                        format!("controller {name:?} takes {n} gain values, got {}", g.len()),
                    ));
                }
                let spec = match spec {
                    $( ControllerSpec::$v(_) => ControllerSpec::$v(<$g>::from_values(g)?), )*
                };
                spec.validate()?;
                Ok(spec)
            }
        }
    };
}

/// The dispatch of [`crate::with_controller!`] from the table's entries.
#[doc(hidden)]
#[macro_export]
macro_rules! __dispatch_controller {
    ({ ($spec:expr) $c:ident ($body:expr) }
     $( $(#[$doc:meta])* $v:ident($g:ty) = $info:path $(, check $check:path)?
       => |$x:ident| $new:expr $(, load if $cond:expr => $load:expr)?; )*) => {
        match $spec {
            $( $crate::ControllerSpec::$v($x) => {
                $( if $cond {
                    let $c = $load;
                    $body
                } else )? {
                    let $c = $new;
                    $body
                }
            } )*
        }
    };
}

/// The dispatch of [`crate::with_lane_controller!`]: the controllers without a load estimate
/// run `$body`, those with one `$other`.
#[doc(hidden)]
#[macro_export]
macro_rules! __dispatch_lane_controller {
    ({ ($spec:expr) $c:ident ($body:expr) ($other:expr) }
     $( $(#[$doc:meta])* $v:ident($g:ty) = $info:path $(, check $check:path)?
       => |$x:ident| $new:expr $(, load if $cond:expr => $load:expr)?; )*) => {
        match $spec {
            $( $crate::ControllerSpec::$v($x) => {
                $( if $cond {
                    $other
                } else )? {
                    let $c = $new;
                    $body
                }
            } )*
        }
    };
}

/// Calls `f` with the concrete controller of `spec`, so that code generic over
/// [`Controller`] is monomorphised once per controller and the step loop has no dynamic dispatch.
///
/// [`Controller`]: crate::controller::Controller
#[macro_export]
macro_rules! with_controller {
    ($spec:expr, |$c:ident| $body:expr) => {
        $crate::__controller_table!(__dispatch_controller! { ($spec) $c ($body) })
    };
}

/// [`crate::with_controller!`] for the controllers without a load estimate, `$other` for those
/// with one: `$body` (the lane runners) is monomorphised for the former only.
#[macro_export]
macro_rules! with_lane_controller {
    ($spec:expr, |$c:ident| $body:expr, else $other:expr) => {
        $crate::__controller_table!(__dispatch_lane_controller! { ($spec) $c ($body) ($other) })
    };
}

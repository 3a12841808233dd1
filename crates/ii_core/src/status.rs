//! Per-trajectory outcome codes. They are data, not errors: one failing row never affects another.

/// How a trajectory ended. The numeric values are part of the Python API.
#[repr(i8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// Reached `t_final`.
    Ok = 0,
    /// A state left `[-diverge_above, diverge_above]`.
    Diverged = 1,
    /// A state became NaN or infinite (or the integrator could only produce such steps).
    NonFinite = 2,
    /// The step budget ran out before `t_final`.
    MaxSteps = 3,
    /// The adaptive step fell below the minimum step.
    StepTooSmall = 4,
    /// The input gain `1 + θ̂3·x3²` reached [`crate::SINGULAR_EPS`].
    SingularInput = 5,
}

impl Status {
    /// Every status, in the order of its code.
    pub const ALL: [Status; 6] = [
        Status::Ok,
        Status::Diverged,
        Status::NonFinite,
        Status::MaxSteps,
        Status::StepTooSmall,
        Status::SingularInput,
    ];

    /// The name the Python API gives it (`Status.OK`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "OK",
            Status::Diverged => "DIVERGED",
            Status::NonFinite => "NONFINITE",
            Status::MaxSteps => "MAX_STEPS",
            Status::StepTooSmall => "STEP_TOO_SMALL",
            Status::SingularInput => "SINGULAR_INPUT",
        }
    }

    pub fn code(self) -> i8 {
        self as i8
    }
    pub fn is_ok(self) -> bool {
        self == Status::Ok
    }
}

#[cfg(test)]
mod tests {
    use super::Status;

    #[test]
    fn all_lists_every_status_in_code_order() {
        for (i, s) in Status::ALL.iter().enumerate() {
            assert_eq!(s.code() as usize, i, "{}", s.name());
        }
    }
}

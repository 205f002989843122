//! The crate's error type: bad options or states name the field and the rule they break.

use thiserror::Error;

/// Everything `Cmaes` can refuse. Nothing in this crate panics on bad input.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CmaesError {
    /// An option, or a field of a resumed `State`, breaks a rule.
    #[error("invalid {field}: {rule}")]
    Invalid {
        /// The field, e.g. `x0[2]`, `bounds[1]`, `state.sigma`.
        field: String,
        /// The rule it breaks, e.g. `must be finite`.
        rule: &'static str,
    },
    /// `tell` got a different number of values from the candidates `ask` gave.
    #[error("tell got {got} fitness values for {expected} candidates")]
    WrongFitnessCount {
        /// The population size.
        expected: usize,
        /// How many values `tell` got.
        got: usize,
    },
    /// `tell` was called with no generation asked for.
    #[error("tell called before ask")]
    TellWithoutAsk,
}

/// `Result` with a `CmaesError`.
pub type CmaesResult<T> = Result<T, CmaesError>;

pub(crate) fn invalid<T>(field: impl Into<String>, rule: &'static str) -> CmaesResult<T> {
    Err(CmaesError::Invalid { field: field.into(), rule })
}

use thiserror::Error;

/// Errors of the comparisons; each says what to fix.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum CompareError {
    /// A cloud has no points.
    #[error("the {which} cloud has no points")]
    Empty {
        /// which cloud
        which: &'static str,
    },
    /// A parameter is out of range.
    #[error("{name} = {value}: {expected}")]
    Parameter {
        /// parameter
        name: &'static str,
        /// value
        value: f64,
        /// what is expected
        expected: &'static str,
    },
}

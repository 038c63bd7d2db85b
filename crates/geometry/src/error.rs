use thiserror::Error;

/// Errors of the geometric algorithms. Degenerate input is an error value,
/// never a panic.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum GeometryError {
    /// Fewer points than the algorithm needs.
    #[error("too few points: {n} given, at least {min} needed")]
    TooFewPoints {
        /// points given
        n: usize,
        /// points needed
        min: usize,
    },
    /// The points do not determine the shape (collinear, coincident, ...).
    #[error("degenerate point set: {reason}")]
    Degenerate {
        /// what is degenerate
        reason: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// index of the offending point
        index: usize,
    },
    /// An iterative fit did not converge.
    #[error("fit did not converge after {iterations} iterations ({reason})")]
    NoConvergence {
        /// iterations done
        iterations: usize,
        /// why it stopped
        reason: String,
    },
    /// A parameter is outside its valid range.
    #[error("invalid parameter {name} = {value}: {expected}")]
    InvalidParameter {
        /// parameter name
        name: &'static str,
        /// value given
        value: f64,
        /// what is expected
        expected: &'static str,
    },
    /// A vertex of a polyline makes the curve invalid (repeated, folding back,
    /// self-crossing).
    #[error("vertex {index}: {reason}")]
    BadVertex {
        /// index of the offending vertex in the list given
        index: usize,
        /// what is wrong, naming the other vertex or segment involved
        reason: String,
    },
    /// A section of a lofted lining is unusable (out of chainage order, or
    /// too unlike its neighbour to interpolate).
    #[error("section {index}: {reason}")]
    BadSection {
        /// index of the offending section in the list given
        index: usize,
        /// what is wrong
        reason: String,
    },
    /// A design template element is invalid or does not meet its
    /// neighbour; `element` counts from 1 in the order of the template (as
    /// the `[[profile.design.element]]` tables appear in survey.toml).
    #[error("design template: element {element} ({kind}) {problem}")]
    DesignElement {
        /// the element, counted from 1
        element: usize,
        /// `line` or `arc`
        kind: &'static str,
        /// what is wrong, with the numbers (e.g. "does not meet element 2 (line): gap 12.4 mm")
        problem: String,
    },
    /// A design template as a whole is invalid (no elements, clockwise, the
    /// design axis outside it, ...).
    #[error("design template: {problem}")]
    DesignTemplate {
        /// what is wrong and how to fix it
        problem: String,
    },
}

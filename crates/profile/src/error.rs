use thiserror::Error;
use tunnelrecon_cloud::CloudError;
use tunnelrecon_geometry::GeometryError;

/// Errors of the profile stage; each names what failed and where.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ProfileError {
    /// Reading the cloud failed.
    #[error(transparent)]
    Cloud(#[from] CloudError),
    /// A slice holds too few points to fit.
    #[error("block {block}, section {section} (chainage {chainage_m:.3} m): the slice holds {n_points} points, at least {min} are needed; check that the cloud covers this chainage, or widen slice_width_m")]
    EmptySlice {
        /// block index
        block: usize,
        /// section index within the block
        section: usize,
        /// section chainage (m)
        chainage_m: f64,
        /// points found
        n_points: usize,
        /// points needed
        min: usize,
    },
    /// A section fit failed (degenerate slice, no convergence).
    #[error("block {block}, section {section} (chainage {chainage_m:.3} m), {n_points} points: the ellipse fit failed: {source}")]
    Fit {
        /// block index
        block: usize,
        /// section index within the block
        section: usize,
        /// section chainage (m)
        chainage_m: f64,
        /// points in the slice
        n_points: usize,
        /// the geometric error
        source: GeometryError,
    },
    /// The cloud does not define a tunnel axis.
    #[error("cannot find the tunnel axis: {reason}")]
    Axis {
        /// why
        reason: String,
    },
    /// A parameter is out of range.
    #[error("invalid profile parameter {name} = {value}: {expected}")]
    Parameter {
        /// the parameter
        name: &'static str,
        /// its value
        value: f64,
        /// what is expected
        expected: &'static str,
    },
}

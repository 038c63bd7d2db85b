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
    /// A cloud file stores its coordinates too coarsely to fit a lining
    /// (single precision at map magnitudes; see the `precision` module).
    #[error("{file}: the {axis} coordinates step by {step_mm:.1} mm (values up to {magnitude_m:.0} m): they are stored in single precision, too coarse to fit a lining (steps above 10 mm are refused); re-export in double precision or with a local offset")]
    Precision {
        /// the file
        file: String,
        /// the axis (`'x'`, `'y'` or `'z'`)
        axis: char,
        /// the smallest step between its values (mm)
        step_mm: f64,
        /// the largest magnitude of its values (m)
        magnitude_m: f64,
    },
    /// No section of the blocks fitted could be fitted.
    #[error("no usable section in {blocks} ({n_sections} sections tried); the first failure: {first}")]
    NoUsableSection {
        /// the blocks (`block 0`, `blocks 0..=3`)
        blocks: String,
        /// sections tried
        n_sections: usize,
        /// the first section's failure
        first: Box<ProfileError>,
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

//! Section fitters: a profile model fitted to the points of one
//! cross-section, and the projection of a section cut at any angle onto its
//! plane.
//!
//! Why a trait: the paper fits an ellipse to every slice
//! ([`ellipse`]); the measured lining and the design template are other
//! models fitted to the same slices. The profile pipeline and the
//! `fit-ellipse` command ask a [`SectionFitter`] for a fit of section
//! coordinates and read the model and its statistics from what it returns.

pub mod ellipse;
mod plane;

pub use ellipse::{EllipseFit, EllipsePoints, RobustEllipse, ROBUST_MIN_POINTS};
pub use plane::{project_section, PlaneError, ProjectedSection};

use tunnelrecon_geometry::P2;

/// A profile model fitted to the points of one cross-section.
pub trait SectionFitter: Sync {
    /// The fitted model with its statistics.
    type Fit;
    /// Why a section cannot be fitted (its message goes to profile.json
    /// `failed_sections[].reason`).
    type Error: std::error::Error;
    /// The model's name, as profile.json's `model` (`"ellipse"`).
    fn model(&self) -> &'static str;
    /// Fit section coordinates (x right, y up, m).
    ///
    /// # Errors
    /// Too few points, a degenerate point set, no convergence.
    fn fit(&self, xy_m: &[P2]) -> Result<Self::Fit, Self::Error>;
}

//! Geometry of tunnel cross-sections: block frames, the ellipse and its
//! orthogonal-distance fit, the [`Profile`] trait that every profile model
//! implements, and the small numerical kernels they need.
//!
//! Nothing here reads files or prints; the algorithms take slices of points
//! and `Params` structs with documented defaults.
//!
//! # Modules
//! - [`ellipse`]: the ellipse, its conic form, the SPEC.md `a`/`phi` convention.
//! - [`distance`]: Eberly's robust point-to-ellipse distance.
//! - [`halir_flusser`]: the numerically stable direct (algebraic) ellipse fit.
//! - [`odf`]: orthogonal-distance least squares (Ahn et al. 2001) by
//!   Levenberg-Marquardt.
//! - [`robust`]: RANSAC start plus iteratively reweighted orthogonal fit, so
//!   that road, kerbs, cable trays, lamps and outliers do not bias a section.
//! - [`lsq`]: the damped Levenberg-Marquardt step rule the fits share.
//! - [`nelder_mead`]: the paper's `fminsearch` baseline, for benchmarks.
//! - [`frame`]: block frames, world <-> block <-> sensor coordinates.
//! - [`alignment`]: the [`Alignment`] trait (world <-> station), the straight one.
//! - [`lining`]: the [`LiningSurface`] trait over (arc, chainage), [`Prismatic`].
//! - [`polyline`]: [`LiningPolyline`], the measured lining curve of one section
//!   (open, closed by its invert chord) as a [`Profile`], with a grid index.
//! - [`lofted`]: [`Lofted`], measured sections along a straight axis,
//!   interpolated along the chainage: a [`LiningSurface`].
//! - [`line_fit`]: least-squares 3D line (the tunnel axis through section centres).
//! - [`profile`]: the [`Profile`] contract (ray cast, distance, one arc
//!   convention, bounds, the floor range) and [`ProfileModel`], what records store.
//! - [`design`]: design templates of lines and arcs (horseshoe, 3-/5-centre
//!   polycentric), their placement on a section and the deviation of a
//!   measured lining from them (over-/under-break).
//! - [`stats`]: medians, percentiles, a Gaussian fit.
//! - [`rng`]: a small seeded generator so results are reproducible byte for byte.

pub mod alignment;
pub mod curved;
pub mod design;
pub mod distance;
pub mod ellipse;
mod error;
pub mod fan;
pub mod frame;
pub mod halir_flusser;
pub mod linalg;
pub mod line_fit;
pub mod lining;
pub mod lofted;
pub mod lsq;
pub mod nelder_mead;
pub mod odf;
pub mod polyline;
pub mod profile;
pub mod rng;
pub mod robust;
pub mod serde_f64;
pub mod stats;

pub use alignment::{Alignment, StraightAlignment};
pub use ellipse::Ellipse;
pub use error::GeometryError;
pub use fan::{FanAt, FanStretch, RayFan};
pub use frame::{BlockFrame, SensorFrame};
pub use lining::{LiningSurface, Prismatic};
pub use lofted::Lofted;
pub use nalgebra;
pub use polyline::LiningPolyline;
pub use profile::{Profile, ProfileModel, RayHit};

/// A 2D point or vector in section coordinates (metres).
pub type P2 = [f64; 2];
/// A 3D point or vector (metres).
pub type P3 = [f64; 3];

/// 3D vector helpers on `[f64; 3]`.
pub mod v3 {
    use super::P3;
    /// a + b
    pub fn add(a: P3, b: P3) -> P3 {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }
    /// a - b
    pub fn sub(a: P3, b: P3) -> P3 {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    /// s * a
    pub fn scale(a: P3, s: f64) -> P3 {
        [a[0] * s, a[1] * s, a[2] * s]
    }
    /// a . b
    pub fn dot(a: P3, b: P3) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
    /// a x b
    pub fn cross(a: P3, b: P3) -> P3 {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    }
    /// |a|
    pub fn norm(a: P3) -> f64 {
        dot(a, a).sqrt()
    }
    /// a / |a|, or `None` for a (near) zero vector.
    pub fn normalize(a: P3) -> Option<P3> {
        let n = norm(a);
        (n > 1e-300 && n.is_finite()).then(|| scale(a, 1.0 / n))
    }
}

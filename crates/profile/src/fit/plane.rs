//! A cross-section cut at any angle, projected onto its plane.
//!
//! 2D points (or 3D points all at one z) are section coordinates as they
//! are. 3D points off one plane are projected onto their best-fit plane
//! (PCA: the normal is the smallest axis, turned to point toward +x, then
//! +y), in the frame whose x is horizontal and y up ([`BlockFrame`] with
//! the normal as its axis), so that a fitted centre can be given back in
//! world coordinates.

use thiserror::Error;
use tunnelrecon_geometry::line_fit::pca;
use tunnelrecon_geometry::{BlockFrame, GeometryError, P2, P3};

/// Why a point set has no section plane.
#[derive(Debug, Error)]
pub enum PlaneError {
    /// Too few points, or none distinct.
    #[error(transparent)]
    Degenerate(#[from] GeometryError),
    /// The best-fit plane is horizontal: not a cross-section.
    #[error("the points lie in a horizontal plane, not a cross-section")]
    Horizontal,
}

/// Points of one section in its plane.
#[derive(Debug, Clone)]
pub struct ProjectedSection {
    /// section coordinates (x horizontal, y up, m)
    pub xy_m: Vec<P2>,
    /// the section plane's frame (section x, normal, section y) for 3D
    /// input off one plane; `None` for 2D input
    pub world_from_section: Option<BlockFrame>,
}

/// Project points onto their section plane (see the module docs).
///
/// # Errors
/// [`PlaneError::Degenerate`] without a plane (no points),
/// [`PlaneError::Horizontal`] for a horizontal plane.
pub fn project_section(points: &[P3]) -> Result<ProjectedSection, PlaneError> {
    let z0 = points.first().map_or(0.0, |p| p[2]);
    if points.iter().all(|p| (p[2] - z0).abs() < 1e-9) {
        return Ok(ProjectedSection { xy_m: points.iter().map(|p| [p[0], p[1]]).collect(), world_from_section: None });
    }
    let p = pca(points.iter().copied()).ok_or(GeometryError::TooFewPoints { n: 0, min: 5 })?;
    let (c, normal) = (p.centroid, p.normal());
    let normal = if normal[0] < 0.0 || (normal[0] == 0.0 && normal[1] < 0.0) { normal.map(|v| -v) } else { normal };
    let f = BlockFrame::new(c, normal, 0.0).map_err(|_| PlaneError::Horizontal)?;
    let xy_m = points
        .iter()
        .map(|p| {
            let l = f.block_from_world(*p);
            [l[0], l[2]]
        })
        .collect();
    Ok(ProjectedSection { xy_m, world_from_section: Some(f) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tilted_section_is_projected_isometrically_and_flat_points_pass_as_they_are() {
        // a circle of radius 5 m about (100, 200, 50) in the vertical plane
        // with normal (0.6, 0.8, 0): projected, every point is 5 m from the
        // centroid's projection, and the frame maps it back to the world
        let (c, right) = ([100.0, 200.0, 50.0], [0.8, -0.6, 0.0]);
        let pts: Vec<P3> = (0..200)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 200.0;
                let (x, y) = (5.0 * t.cos(), 5.0 * t.sin());
                [c[0] + right[0] * x, c[1] + right[1] * x, c[2] + y]
            })
            .collect();
        let s = project_section(&pts).unwrap();
        let f = s.world_from_section.unwrap();
        assert!((f.axis[0] - 0.6).abs() < 1e-9 && (f.axis[1] - 0.8).abs() < 1e-9, "normal toward +x: {:?}", f.axis);
        for (q, p) in s.xy_m.iter().zip(&pts) {
            assert!((q[0].hypot(q[1]) - 5.0).abs() < 1e-9);
            let w = f.world_from_block([q[0], 0.0, q[1]]);
            assert!((0..3).all(|k| (w[k] - p[k]).abs() < 1e-9));
        }
        let flat = project_section(&[[0.0, 5.0, 1.0], [5.0, 0.0, 1.0], [1.0, 2.0, 1.0]]).unwrap();
        assert!(flat.world_from_section.is_none() && flat.xy_m[1] == [5.0, 0.0]);
        // points in a horizontal plane but not at one z exactly
        let tilted: Vec<P3> = (0..50).map(|k| [k as f64, (k * k % 7) as f64, 1.0 + 1e-6 * k as f64]).collect();
        assert!(matches!(project_section(&tilted), Err(PlaneError::Horizontal)));
    }
}

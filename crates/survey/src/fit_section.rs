//! One cross-section fitted from a points file (the `fit-ellipse` command):
//! the file read, then the profile crate's algorithm. 3D points off one
//! plane are projected onto their section plane
//! ([`tunnelrecon_profile::fit::project_section`]) and the fitted centre is
//! given back in world coordinates; the fitter is
//! [`tunnelrecon_profile::fit::EllipsePoints`] (the robust fit from
//! [`ROBUST_MIN_POINTS`] points on, else the orthogonal-distance fit).

use crate::SurveyError;
use serde::Serialize;
use std::path::Path;
use tunnelrecon_cloud::read_all;
use tunnelrecon_geometry::{BlockFrame, GeometryError, P2, P3};
use tunnelrecon_profile::fit::{project_section, EllipseFit, EllipsePoints, PlaneError, SectionFitter};

/// The fewest points for which [`fit_section_file`] uses the robust fit.
pub use tunnelrecon_profile::fit::ROBUST_MIN_POINTS;

/// How [`fit_section_file`] fits.
pub type FitSectionParams = EllipsePoints;

/// Standard deviations of the five ellipse parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EllipseStd {
    /// centre x (m)
    pub x0_m: f64,
    /// centre y (m)
    pub y0_m: f64,
    /// semi-axis a (m)
    pub a_m: f64,
    /// semi-axis b (m)
    pub b_m: f64,
    /// rotation (rad)
    pub phi_rad: f64,
}

/// The fitted section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SectionFitReport {
    /// semi-axis a (m)
    pub a_m: f64,
    /// semi-axis b (m)
    pub b_m: f64,
    /// rotation of a from the section's x (rad)
    pub phi_rad: f64,
    /// centre x (m, section coordinates)
    pub x0_m: f64,
    /// centre y (m, section coordinates)
    pub y0_m: f64,
    /// rms orthogonal distance of the inliers (m)
    pub rms_m: f64,
    /// mean squared orthogonal distance (m^2)
    pub mse_m2: f64,
    /// mean radial error (%)
    pub radial_error_pct: f64,
    /// points fitted
    pub n_points: usize,
    /// inliers among them
    pub n_inliers: usize,
    /// "robust" or "orthogonal"
    pub method: &'static str,
    /// standard deviations of the parameters
    pub std: EllipseStd,
    /// the centre in world coordinates, for 3D input
    pub center_world: Option<P3>,
}

fn std_of(s: [f64; 5]) -> EllipseStd {
    EllipseStd { x0_m: s[0], y0_m: s[1], a_m: s[2], b_m: s[3], phi_rad: s[4] }
}

/// Fit one cross-section from the points of `path` (CSV/XYZ of x,y or
/// x,y,z; PLY), as the module doc says.
///
/// # Errors
/// An unreadable file, no points, 3D points in a horizontal plane, a fit
/// that fails (collinear points, too few points, no convergence).
pub fn fit_section_file(path: &Path, params: &FitSectionParams) -> Result<SectionFitReport, SurveyError> {
    let fit_err = |source| SurveyError::Fit { path: path.to_path_buf(), source };
    let cloud = read_all(path)?;
    let section = project_section(&cloud.to_rows()).map_err(|e| match e {
        PlaneError::Horizontal => SurveyError::HorizontalSection { path: path.to_path_buf() },
        PlaneError::Degenerate(source) => fit_err(source),
    })?;
    let f = params.fit(&section.xy_m).map_err(fit_err)?;
    Ok(report(f, section.world_from_section))
}

/// Fit one cross-section from its points in the section plane (x, y in m):
/// what [`fit_section_file`] fits after reading a 2-D file, for callers that
/// hold the points (the Python package's `fit_ellipse`).
///
/// # Errors
/// A fit that fails (collinear points, too few points, no convergence).
pub fn fit_section_points(xy_m: &[P2], params: &FitSectionParams) -> Result<SectionFitReport, GeometryError> {
    Ok(report(params.fit(xy_m)?, None))
}

fn report(f: EllipseFit, world_from_section: Option<BlockFrame>) -> SectionFitReport {
    let e = f.ellipse;
    SectionFitReport {
        a_m: e.a_m,
        b_m: e.b_m,
        phi_rad: e.phi_rad,
        x0_m: e.x0_m,
        y0_m: e.y0_m,
        rms_m: f.rms_m,
        mse_m2: f.mse_m2,
        radial_error_pct: f.radial_error_pct,
        n_points: f.n_points,
        n_inliers: f.n_inliers,
        method: f.method,
        std: std_of(f.std),
        center_world: world_from_section.map(|fr| fr.world_from_block([e.x0_m, 0.0, e.y0_m])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tilted_3d_section_is_fitted_in_its_plane_with_its_centre_in_world() {
        // a circle of radius 5 m about (100, 200, 50), in the vertical plane
        // whose normal points along (0.6, 0.8, 0): the oracle is the circle
        let dir = std::env::temp_dir().join(format!("tr-fit-section-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("section.xyz");
        let (c, right) = ([100.0, 200.0, 50.0], [0.8, -0.6, 0.0]);
        let mut s = String::new();
        for k in 0..200 {
            let t = k as f64 * std::f64::consts::TAU / 200.0;
            let (x, y) = (5.0 * t.cos(), 5.0 * t.sin());
            s.push_str(&format!("{} {} {}\n", c[0] + right[0] * x, c[1] + right[1] * x, c[2] + y));
        }
        std::fs::write(&f, s).unwrap();
        let r = fit_section_file(&f, &FitSectionParams::default()).unwrap();
        assert_eq!((r.method, r.n_points), ("robust", 200));
        assert!((r.a_m - 5.0).abs() < 1e-6 && (r.b_m - 5.0).abs() < 1e-6, "{r:?}");
        let w = r.center_world.unwrap();
        assert!((0..3).all(|k| (w[k] - c[k]).abs() < 1e-6), "{w:?}");
        // the plain fit of the same points: the same circle
        let p = fit_section_file(&f, &FitSectionParams { plain: true, ..Default::default() }).unwrap();
        assert_eq!(p.method, "orthogonal");
        assert!((p.a_m - 5.0).abs() < 1e-6 && p.rms_m < 1e-6, "{p:?}");
        // the same circle lying flat at one height is 2D input: no world centre
        std::fs::write(&f, "0 5 1\n5 0 1\n0 -5 1\n-5 0 1\n3 4 1\n-3 -4 1\n").unwrap();
        let flat = fit_section_file(&f, &FitSectionParams::default()).unwrap();
        assert_eq!((flat.method, flat.center_world), ("orthogonal", None));
        assert!((flat.a_m - 5.0).abs() < 1e-6 && flat.x0_m.abs() < 1e-6, "{flat:?}");
        std::fs::remove_dir_all(&dir).ok();
    }
}

//! The ellipse as a section fitter (the paper's model).
//!
//! [`RobustEllipse`] is the profile pipeline's fitter: RANSAC then
//! M-estimation of the orthogonal distances ([`robust::fit`]), which
//! rejects the clutter of a tunnel slice. [`EllipsePoints`] is the
//! `fit-ellipse` command's choice for a section given as points: the robust
//! fit from [`ROBUST_MIN_POINTS`] points on; fewer points, or `plain`, get
//! the orthogonal-distance fit of all points (Ahn 2001,
//! doi:10.1016/S0031-3203(01)00043-0; [`odf::fit`]) started from
//! Halir-Flusser (1998).

use super::SectionFitter;
use tunnelrecon_geometry::odf::{self, OdfParams};
use tunnelrecon_geometry::robust::{self, RobustFit, RobustParams};
use tunnelrecon_geometry::{halir_flusser, Ellipse, GeometryError, P2};

/// The robust ellipse fit with its parameters.
#[derive(Debug, Clone, Copy)]
pub struct RobustEllipse<'a>(pub &'a RobustParams);

impl SectionFitter for RobustEllipse<'_> {
    type Fit = RobustFit;
    type Error = GeometryError;
    fn model(&self) -> &'static str {
        "ellipse"
    }
    fn fit(&self, xy_m: &[P2]) -> Result<RobustFit, GeometryError> {
        robust::fit(xy_m, self.0)
    }
}

/// The fewest points for which [`EllipsePoints`] uses the robust fit.
pub const ROBUST_MIN_POINTS: usize = 50;

/// How [`EllipsePoints`] fits.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EllipsePoints {
    /// only points within this angular sector about the centre (degrees,
    /// ccw from +x, FROM and TO), robust fit only; default all
    pub sector_deg: Option<[f64; 2]>,
    /// always the plain orthogonal-distance fit of all points; default off
    pub plain: bool,
}

/// An ellipse fitted by [`EllipsePoints`].
#[derive(Debug, Clone, PartialEq)]
pub struct EllipseFit {
    /// the ellipse (section coordinates)
    pub ellipse: Ellipse,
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
    /// `"robust"` or `"orthogonal"`
    pub method: &'static str,
    /// standard deviations of `[x0, y0, a, b, phi]`
    pub std: [f64; 5],
}

impl SectionFitter for EllipsePoints {
    type Fit = EllipseFit;
    type Error = GeometryError;
    fn model(&self) -> &'static str {
        "ellipse"
    }
    fn fit(&self, xy_m: &[P2]) -> Result<EllipseFit, GeometryError> {
        if xy_m.len() >= ROBUST_MIN_POINTS && !self.plain {
            let rp = RobustParams { sector_deg: self.sector_deg, ..Default::default() };
            let f = robust::fit(xy_m, &rp)?;
            return Ok(EllipseFit {
                ellipse: f.ellipse,
                rms_m: f.rms_m,
                mse_m2: f.mse_m2,
                radial_error_pct: f.radial_error_pct,
                n_points: f.n_points,
                n_inliers: f.n_inliers,
                method: "robust",
                std: f.std,
            });
        }
        let start = halir_flusser::fit(xy_m)?;
        let f = odf::fit(xy_m, None, start, &OdfParams::default())?;
        let e = f.ellipse;
        let rad = xy_m.iter().map(|p| e.radial_error_pct(*p)).sum::<f64>() / xy_m.len() as f64;
        Ok(EllipseFit {
            ellipse: e,
            rms_m: f.mse_m2.sqrt(),
            mse_m2: f.mse_m2,
            radial_error_pct: rad,
            n_points: xy_m.len(),
            n_inliers: xy_m.len(),
            method: "orthogonal",
            std: f.std,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gander, Golub and Strebel (1994), the classic orthogonal-distance
    /// example: centre (2.6996, 3.8160), a 6.5187, b 3.0319, phi 0.3596.
    #[test]
    fn few_points_get_the_orthogonal_fit_of_gander_golub_strebel() {
        let xy = [[1.0, 7.0], [2.0, 6.0], [5.0, 8.0], [7.0, 7.0], [9.0, 5.0], [3.0, 7.0], [6.0, 2.0], [8.0, 4.0]];
        let f = EllipsePoints::default().fit(&xy).unwrap();
        let e = f.ellipse;
        assert_eq!((f.method, f.n_points, f.n_inliers), ("orthogonal", 8, 8));
        assert!((e.x0_m - 2.6996).abs() < 1e-3 && (e.y0_m - 3.8160).abs() < 1e-3, "{e:?}");
        assert!((e.a_m - 6.5187).abs() < 1e-3 && (e.b_m - 3.0319).abs() < 1e-3 && (e.phi_rad - 0.3596).abs() < 1e-3);
    }

    #[test]
    fn many_points_get_the_robust_fit_that_rejects_clutter() {
        // a circle of radius 5 m (200 points) and 20 clutter points 1 m inside
        let mut xy: Vec<P2> = (0..200)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 200.0;
                [5.0 * t.cos(), 5.0 * t.sin()]
            })
            .collect();
        xy.extend((0..20).map(|k| [-2.0 + 0.2 * k as f64, 4.0]));
        let f = EllipsePoints::default().fit(&xy).unwrap();
        assert_eq!((f.method, f.n_points), ("robust", 220));
        assert!(f.n_inliers <= 200 && f.n_inliers >= 195, "{}", f.n_inliers);
        assert!((f.ellipse.a_m - 5.0).abs() < 1e-6 && (f.ellipse.b_m - 5.0).abs() < 1e-6, "{f:?}");
        // through the trait, the pipeline's fitter gives the same ellipse
        let r = RobustEllipse(&RobustParams::default()).fit(&xy).unwrap();
        assert_eq!(r.ellipse, f.ellipse);
        // plain: the orthogonal fit of every point, pulled by the clutter
        let p = EllipsePoints { plain: true, ..Default::default() }.fit(&xy).unwrap();
        assert_eq!((p.method, p.n_inliers), ("orthogonal", 220));
        assert!(p.rms_m > 0.05, "{}", p.rms_m);
    }
}

//! One section: its slice's points fitted by the section fitter, and the
//! record of the fit (the paper's Table 1 row) or of its failure.

use crate::fit::{RobustEllipse, SectionFitter};
use crate::pipeline::ProfileParams;
use crate::slices::{
    band_points, place_on_data, promised_points, search_radius_m, slice_points, Band, Slice, SPARSE_FRACTION,
};
use crate::ProfileError;
use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::{BlockFrame, Ellipse, GeometryError, P2, P3};

/// A section that could not be fitted (profile.json `failed_sections[]`):
/// reported and left out of the block summaries and the axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailedSection {
    /// block index
    pub block: usize,
    /// section index within the block
    pub section: usize,
    /// the section's chainage (m)
    pub chainage_m: f64,
    /// the error's message
    pub reason: String,
}

/// A block none of whose sections could be fitted (profile.json
/// `failed_blocks[]`). It has no frame and no profile, so it is absent from
/// `blocks[]`; a later stage that needs it (an image in it) fails, naming
/// the block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailedBlock {
    /// block index
    pub block: usize,
    /// first chainage (m)
    pub chainage_start_m: f64,
    /// last chainage (m)
    pub chainage_end_m: f64,
    /// why: the block's first failed section's message
    pub reason: String,
}

/// Points of a section kept for figures.
#[derive(Debug, Clone, Default)]
pub struct SectionPoints {
    /// section coordinates of a subsample of the slice
    pub xy: Vec<P2>,
    /// whether each kept point is lining (an inlier)
    pub inlier: Vec<bool>,
    /// signed residuals of all inliers (m), for histograms
    pub inlier_residuals_m: Vec<f64>,
}

/// One fitted cross-section (the paper's Table 1 row, and more).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SectionFit {
    /// block index
    pub block: usize,
    /// section index within the block
    pub section: usize,
    /// chainage (m): the nominal one (0, 3.8, ... m), or where the data
    /// are when the nominal slice was empty (see `nominal_chainage_m`)
    pub chainage_m: f64,
    /// the nominal chainage of a section moved to the nearest data (a
    /// profile-scanner cloud between two profiles); absent when not moved
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal_chainage_m: Option<f64>,
    /// slice start (m)
    pub slice_from_m: f64,
    /// slice end (m)
    pub slice_to_m: f64,
    /// semi-axis within 45 degrees of horizontal (m)
    pub a_m: f64,
    /// the other semi-axis (m)
    pub b_m: f64,
    /// rotation, (-pi/4, pi/4] (rad)
    pub phi_rad: f64,
    /// centre x in the block frame (m)
    pub x0_m: f64,
    /// centre y in the block frame (m)
    pub y0_m: f64,
    /// rms orthogonal distance of the inliers (m)
    pub rms_m: f64,
    /// mean squared orthogonal distance of the inliers (m^2)
    pub mse_m2: f64,
    /// the paper's radial error (percent)
    pub radial_error_pct: f64,
    /// points in the slice
    pub n_points: usize,
    /// lining points (inliers)
    pub n_inliers: usize,
    /// centre in world coordinates
    pub center_world: P3,
    /// standard deviations of a, b, phi, x0, y0
    pub std: SectionStd,
    /// robust residual scale (m)
    pub scale_m: f64,
    /// points for figures
    #[serde(skip)]
    pub points: SectionPoints,
}

/// Standard deviations of a section's parameters.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct SectionStd {
    /// of a (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub a_m: f64,
    /// of b (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub b_m: f64,
    /// of phi (rad)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub phi_rad: f64,
    /// of x0 (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub x0_m: f64,
    /// of y0 (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub y0_m: f64,
}

impl SectionFit {
    /// The fitted ellipse.
    pub fn ellipse(&self) -> Ellipse {
        Ellipse { x0_m: self.x0_m, y0_m: self.y0_m, a_m: self.a_m, b_m: self.b_m, phi_rad: self.phi_rad }
    }
}

/// Fit one slice (moved to the data first when it is sparse, see
/// [`crate::slices`]) with the pipeline's section fitter.
pub(crate) fn fit_slice(
    s: &Slice,
    band: &Band,
    frame: &BlockFrame,
    params: &ProfileParams,
) -> Result<SectionFit, ProfileError> {
    let mut xy = slice_points(band, frame, s.from_m, s.to_m);
    let min = params.robust.min_inliers.max(6);
    let promised = SPARSE_FRACTION * promised_points(s, band);
    let mut s = *s;
    if xy.len() < min || (xy.len() as f64) < promised {
        let need = min.max(promised.ceil() as usize);
        let points = band_points(band, frame);
        if let Some(moved) = place_on_data(&s, &points, need, search_radius_m(params)) {
            s = moved;
            xy = slice_points(band, frame, s.from_m, s.to_m);
        }
    }
    if xy.len() < min {
        return Err(ProfileError::EmptySlice {
            block: s.block,
            section: s.section,
            chainage_m: s.chainage_m,
            n_points: xy.len(),
            min,
        });
    }
    let fit = RobustEllipse(&params.robust).fit(&xy).map_err(|source| match source {
        GeometryError::TooFewPoints { n, min } => {
            ProfileError::EmptySlice { block: s.block, section: s.section, chainage_m: s.chainage_m, n_points: n, min }
        }
        source => ProfileError::Fit {
            block: s.block,
            section: s.section,
            chainage_m: s.chainage_m,
            n_points: xy.len(),
            source,
        },
    })?;
    let e = fit.ellipse;
    let c_mid = 0.5 * (s.from_m + s.to_m);
    let stride = (xy.len() / params.plot_points.max(1)).max(1);
    let points = SectionPoints {
        xy: xy.iter().step_by(stride).copied().collect(),
        inlier: fit.inlier.iter().step_by(stride).copied().collect(),
        inlier_residuals_m: fit.residuals_m.iter().zip(&fit.inlier).filter(|(_, &k)| k).map(|(r, _)| *r).collect(),
    };
    Ok(SectionFit {
        block: s.block,
        section: s.section,
        chainage_m: s.chainage_m,
        nominal_chainage_m: s.nominal_chainage_m,
        slice_from_m: s.from_m,
        slice_to_m: s.to_m,
        a_m: e.a_m,
        b_m: e.b_m,
        phi_rad: e.phi_rad,
        x0_m: e.x0_m,
        y0_m: e.y0_m,
        rms_m: fit.rms_m,
        mse_m2: fit.mse_m2,
        radial_error_pct: fit.radial_error_pct,
        n_points: fit.n_points,
        n_inliers: fit.n_inliers,
        center_world: frame.world_from_block([e.x0_m, c_mid, e.y0_m]),
        std: SectionStd { x0_m: fit.std[0], y0_m: fit.std[1], a_m: fit.std[2], b_m: fit.std[3], phi_rad: fit.std[4] },
        scale_m: fit.scale_m,
        points,
    })
}

//! Targetless calibration (issue 16, part 1 and 3; docs/ties.md): the MLS
//! intensity developed on the lining ([`raster`]), image-to-cloud tie
//! points matched against it ([`matching`]), and one adjustment of an
//! image's mounting from ties and targets with a verdict when the texture
//! is too weak ([`adjust`]); `ties.csv` ([`write_ties_csv`]). Part 2:
//! image-to-image ties in the overlap of neighbouring images ([`pairs`],
//! `ties-pairs.csv`) and one adjustment of several images' mountings from
//! both kinds of ties ([`joint`]).
//!
//! The lining is whatever [`Surface`] the caller has (the survey's block
//! profiles; the twin's truth in the tests): this crate develops and casts
//! on it, nothing more.

pub mod adjust;
pub mod correction;
pub mod joint;
pub mod matching;
pub mod pairs;
pub mod raster;

pub use adjust::{calibrate_with_ties, Source, TieCalibration, TieCalibrationParams, TieError, TypeResiduals};
pub use correction::{adjust_with_correction, CorrectedCalibration, CorrectionParams, TrajectoryCorrection};
pub use joint::{adjust_jointly, JointCalibration, JointImage, JointParams, PairSet};
pub use matching::{match_image, LineImage, Tie, TieParams, TieStatus, View};
pub use pairs::{match_pair, overlap_lines, write_pair_ties_csv, PairParams, PairTie, Side};
pub use raster::{IntensityRaster, RasterSet, Surface};

use std::fmt::Write as _;

/// `ties.csv`: one row per tie of every image, in the given order:
/// `image,pixel,line,x,y,z,sigma_m,chainage_m,shift_arc_mm,shift_along_mm,ncc,second,status,residual_across_mm,residual_along_mm`
/// (residuals empty for a tie the adjustment did not use).
pub fn write_ties_csv(ties: &[(String, Vec<Tie>)]) -> String {
    let mut s = String::from(
        "image,pixel,line,x,y,z,sigma_m,chainage_m,shift_arc_mm,shift_along_mm,ncc,second,status,residual_across_mm,residual_along_mm\n",
    );
    for (id, v) in ties {
        for t in v {
            let _ = writeln!(s, "{id},{:.3},{:.3},{}", t.pixel, t.line, tie_fields(t));
        }
    }
    s
}

/// A tie's fields after its pixel and line in `ties.csv` and
/// `ties-pairs.csv`: `x,y,z,sigma_m,chainage_m,shift_arc_mm,shift_along_mm,ncc,second,status,residual_across_mm,residual_along_mm`.
pub(crate) fn tie_fields(t: &Tie) -> String {
    let res = t.residual_m.map_or(",".to_string(), |r| format!("{:.2},{:.2}", r[0] * 1e3, r[1] * 1e3));
    format!(
        "{:.4},{:.4},{:.4},{:.4},{:.4},{:.1},{:.1},{:.3},{:.3},{},{res}",
        t.world[0],
        t.world[1],
        t.world[2],
        t.sigma_m,
        t.chainage_m,
        t.shift_m[0] * 1e3,
        t.shift_m[1] * 1e3,
        t.ncc,
        t.second,
        t.status.name()
    )
}

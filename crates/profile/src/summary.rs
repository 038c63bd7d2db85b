use crate::pipeline::{Outcome, ProfileParams};
use crate::section::{FailedBlock, FailedSection, SectionFit};
use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::stats::{percentile_sorted, Gaussian, Quartiles};
use tunnelrecon_geometry::{BlockFrame, Ellipse};

/// The mean ellipse of a block (the paper's "mean value" row of Table 1).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct MeanEllipse {
    /// mean a (m)
    pub a_m: f64,
    /// mean b (m)
    pub b_m: f64,
    /// mean phi (rad)
    pub phi_rad: f64,
    /// mean x0 (m)
    pub x0_m: f64,
    /// mean y0 (m)
    pub y0_m: f64,
}

/// A block: its frame, its mean ellipse and its representative section.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BlockSummary {
    /// block index
    pub block: usize,
    /// first chainage (m)
    pub chainage_start_m: f64,
    /// last chainage (m)
    pub chainage_end_m: f64,
    /// the block frame
    pub frame: FrameJson,
    /// mean of the block's sections
    pub mean: MeanEllipse,
    /// index (within the block) of the section closest to the mean
    pub representative_section: usize,
    /// sections fitted
    pub n_sections: usize,
    /// the lining's lowest height (block frame y, m): the 1st percentile of
    /// the block's lining points (the sections' inliers kept for figures);
    /// below it the road, kerbs and drains, which no image should be mapped
    /// onto. Absent when fewer than 20 points are kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lining_floor_y_m: Option<f64>,
}

/// A block frame as SPEC.md writes it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct FrameJson {
    /// axis point at the block's start chainage
    pub origin_world: [f64; 3],
    /// unit axis
    pub axis: [f64; 3],
    /// unit right
    pub right: [f64; 3],
    /// unit up
    pub up: [f64; 3],
    /// chainage of `origin_world` (m)
    pub chainage_at_origin_m: f64,
}

impl From<&BlockFrame> for FrameJson {
    fn from(f: &BlockFrame) -> Self {
        FrameJson {
            origin_world: f.origin_world,
            axis: f.axis,
            right: f.right,
            up: f.up,
            chainage_at_origin_m: f.chainage_at_origin_m,
        }
    }
}

impl From<&FrameJson> for BlockFrame {
    fn from(f: &FrameJson) -> Self {
        BlockFrame {
            origin_world: f.origin_world,
            axis: f.axis,
            right: f.right,
            up: f.up,
            chainage_at_origin_m: f.chainage_at_origin_m,
        }
    }
}

/// A Gaussian fitted to a distribution (the paper's Fig. 13 curves).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct DistributionFit {
    /// mean (m)
    pub mean_m: f64,
    /// standard deviation (m)
    pub sigma_m: f64,
    /// values
    pub n: usize,
}

/// The continuity of the profile along the tunnel (the paper's Fig. 13).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Continuity {
    /// |delta a| of block means across consecutive block boundaries; null with one block
    pub delta_a_m: Option<Quartiles>,
    /// |delta b| likewise
    pub delta_b_m: Option<Quartiles>,
    /// the |delta a| values, boundary by boundary
    pub delta_a_values_m: Vec<f64>,
    /// the |delta b| values
    pub delta_b_values_m: Vec<f64>,
    /// Gaussian fit of all sections' a
    pub sections_a: Option<DistributionFit>,
    /// Gaussian fit of all sections' b
    pub sections_b: Option<DistributionFit>,
}

/// Timings of the profile stage.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Timings {
    /// reading/decoding and slicing (s)
    pub decode_s: f64,
    /// fitting (s)
    pub fit_s: f64,
    /// total (s)
    pub total_s: f64,
}

/// Everything the profile stage found.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProfileResult {
    /// the whole tunnel's axis (line through all section centres), chainage 0 at its origin
    pub axis: FrameJson,
    /// fitted sections, by block then section
    pub sections: Vec<SectionFit>,
    /// sections that could not be fitted, with the reason (left out of the
    /// blocks and the axis)
    #[serde(default)]
    pub failed_sections: Vec<FailedSection>,
    /// blocks without a usable section (absent from `blocks`)
    #[serde(default)]
    pub failed_blocks: Vec<FailedBlock>,
    /// warnings about the data (a coarse coordinate resolution), each naming its file
    #[serde(default)]
    pub warnings: Vec<String>,
    /// blocks
    pub blocks: Vec<BlockSummary>,
    /// continuity statistics
    pub continuity: Continuity,
    /// cloud length along the axis (m)
    pub length_m: f64,
    /// points in the cloud
    pub n_points: u64,
    /// axis iterations
    pub iterations: usize,
    /// passes over the cloud
    pub passes: usize,
    /// timings
    pub timings: Timings,
    /// the curved centre line (`[axis] model = "curve"` or `file`); absent for the straight model
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre_line: Option<CentreLine>,
    /// parameters used
    pub params: ParamsJson,
}

/// The curved centre line of the sections, for profile.json `axis`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CentreLine {
    /// `"curve"` (fitted through the section centres) or `"file"` (the given alignment)
    pub model: String,
    /// `[chainage_m, x, y, z]` along it, at most 1 m apart, over the cloud's chainage
    pub polyline_world: Vec<[f64; 4]>,
}

/// The parameters, as written to profile.json.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ParamsJson {
    /// block length (m)
    pub block_length_m: f64,
    /// slice width (m)
    pub slice_width_m: f64,
    /// sections per block
    pub sections_per_block: usize,
    /// RANSAC threshold (m)
    pub ransac_threshold_m: f64,
    /// inlier cut in scale units
    pub inlier_sigmas: f64,
    /// sector, if any (deg)
    pub sector_deg: Option<[f64; 2]>,
    /// seed
    pub seed: u64,
}

impl ProfileResult {
    /// The block's representative ellipse (its representative section's fit).
    pub fn representative(&self, block: usize) -> Option<Ellipse> {
        let b = self.blocks.get(block)?;
        self.sections.iter().find(|s| s.block == block && s.section == b.representative_section).map(|s| s.ellipse())
    }
}

/// The lining's floor of a block (block frame y, m): the 1st percentile of
/// its sections' lining points (the inliers kept for figures), `None` with
/// fewer than 20 of them.
pub fn lining_floor_y_m(sections: &[&SectionFit]) -> Option<f64> {
    let mut ys: Vec<f64> = sections
        .iter()
        .flat_map(|s| s.points.xy.iter().zip(&s.points.inlier).filter(|(_, &i)| i).map(|(p, _)| p[1]))
        .collect();
    ys.sort_by(f64::total_cmp);
    (ys.len() >= 20).then(|| percentile_sorted(&ys, 1.0))
}

pub(crate) fn summarize(
    failed_blocks: Vec<FailedBlock>,
    warnings: Vec<String>,
    o: Outcome,
    params: &ProfileParams,
) -> ProfileResult {
    let Outcome {
        fits: sections,
        failed: failed_sections,
        block_frames: frames,
        global,
        n_blocks,
        length_m,
        chainage0_m,
        centre_line,
        n_points,
        iterations,
        passes,
        timings,
    } = o;
    let mut blocks = Vec::new();
    for k in 0..n_blocks {
        let own: Vec<&SectionFit> = sections.iter().filter(|s| s.block == k).collect();
        if own.is_empty() {
            continue;
        }
        let n = own.len() as f64;
        let mean = MeanEllipse {
            a_m: own.iter().map(|s| s.a_m).sum::<f64>() / n,
            b_m: own.iter().map(|s| s.b_m).sum::<f64>() / n,
            phi_rad: own.iter().map(|s| s.phi_rad).sum::<f64>() / n,
            x0_m: own.iter().map(|s| s.x0_m).sum::<f64>() / n,
            y0_m: own.iter().map(|s| s.y0_m).sum::<f64>() / n,
        };
        let mid = chainage0_m + k as f64 * params.block_length_m + 0.5 * params.block_length_m;
        let rep = own
            .iter()
            .min_by(|x, y| {
                let dx = (x.a_m - mean.a_m).hypot(x.b_m - mean.b_m);
                let dy = (y.a_m - mean.a_m).hypot(y.b_m - mean.b_m);
                dx.total_cmp(&dy).then(((x.chainage_m - mid).abs()).total_cmp(&(y.chainage_m - mid).abs()))
            })
            .map(|s| s.section)
            .unwrap_or(0);
        blocks.push(BlockSummary {
            block: k,
            chainage_start_m: chainage0_m + k as f64 * params.block_length_m,
            chainage_end_m: chainage0_m + ((k + 1) as f64 * params.block_length_m).min(length_m),
            frame: FrameJson::from(&frames[k]),
            mean,
            representative_section: rep,
            n_sections: own.len(),
            lining_floor_y_m: lining_floor_y_m(&own),
        });
    }
    let da: Vec<f64> = blocks.windows(2).map(|w| (w[1].mean.a_m - w[0].mean.a_m).abs()).collect();
    let db: Vec<f64> = blocks.windows(2).map(|w| (w[1].mean.b_m - w[0].mean.b_m).abs()).collect();
    let fit = |v: Vec<f64>| Gaussian::fit(&v).map(|g| DistributionFit { mean_m: g.mean, sigma_m: g.sigma, n: g.n });
    let continuity = Continuity {
        delta_a_m: Quartiles::of(&da),
        delta_b_m: Quartiles::of(&db),
        delta_a_values_m: da,
        delta_b_values_m: db,
        sections_a: fit(sections.iter().map(|s| s.a_m).collect()),
        sections_b: fit(sections.iter().map(|s| s.b_m).collect()),
    };
    ProfileResult {
        axis: FrameJson::from(&global),
        sections,
        failed_sections,
        failed_blocks,
        warnings,
        blocks,
        continuity,
        length_m,
        n_points,
        iterations,
        passes,
        timings,
        centre_line,
        params: ParamsJson {
            block_length_m: params.block_length_m,
            slice_width_m: params.slice_width_m,
            sections_per_block: params.sections_per_block,
            ransac_threshold_m: params.robust.ransac_threshold_m,
            inlier_sigmas: params.robust.inlier_sigmas,
            sector_deg: params.robust.sector_deg,
            seed: params.robust.seed,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::section::{SectionPoints, SectionStd};

    fn section(ys: &[f64], inlier: &[bool]) -> SectionFit {
        let std = SectionStd { a_m: 0.0, b_m: 0.0, phi_rad: 0.0, x0_m: 0.0, y0_m: 0.0 };
        SectionFit {
            block: 0,
            section: 0,
            chainage_m: 0.0,
            nominal_chainage_m: None,
            slice_from_m: 0.0,
            slice_to_m: 0.1,
            a_m: 5.0,
            b_m: 5.0,
            phi_rad: 0.0,
            x0_m: 0.0,
            y0_m: 0.0,
            rms_m: 0.0,
            mse_m2: 0.0,
            radial_error_pct: 0.0,
            n_points: ys.len(),
            n_inliers: ys.len(),
            center_world: [0.0; 3],
            std,
            scale_m: 0.0,
            points: SectionPoints {
                xy: ys.iter().map(|&y| [0.0, y]).collect(),
                inlier: inlier.to_vec(),
                inlier_residuals_m: vec![],
            },
        }
    }

    #[test]
    fn the_lining_floor_is_the_first_percentile_of_the_inliers() {
        // inliers at y = -2.0, -1.9, ..., +7.9 over two sections (100
        // values, in two shuffled halves); outliers far below are ignored
        let ys: Vec<f64> = (0..100).map(|k| -2.0 + 0.1 * k as f64).collect();
        let (odd, even): (Vec<f64>, Vec<f64>) = (
            ys.iter().skip(1).step_by(2).copied().chain([-50.0]).collect(),
            ys.iter().step_by(2).rev().copied().chain([-40.0]).collect(),
        );
        let mask = |v: &[f64]| v.iter().map(|y| *y > -10.0).collect::<Vec<bool>>();
        let (s1, s2) = (section(&odd, &mask(&odd)), section(&even, &mask(&even)));
        // numpy.percentile(ys, 1) = ys[0] + 0.99 * (ys[1] - ys[0]) = -1.901
        let floor = lining_floor_y_m(&[&s1, &s2]).unwrap();
        assert!((floor - -1.901).abs() < 1e-12, "{floor}");
        // fewer than 20 lining points: no floor
        let few = section(&ys[..19], &[true; 19]);
        assert_eq!(lining_floor_y_m(&[&few]), None);
        assert!(lining_floor_y_m(&[&section(&ys[..20], &[true; 20])]).is_some());
    }
}

//! The `compare` stage: each block's stitched reconstruction against the
//! MLS cloud cropped to it, C2C (the paper's Fig. 11) and M3C2 with normals
//! toward the block axis (Fig. 12), into `DIR/compare/block-<k>.json`.
//!
//! The reconstruction is sampled from the calibrated sensors
//! ([`crate::recon_stage::block_sample`], the block cloud's points at ~1 cm)
//! rather than decoded from the block cloud: the same points, without
//! reading ~10^9 of them. The M3C2 radii come from the `[compare]` table of
//! survey.toml ([`crate::config::Compare`]).

use crate::{Survey, SurveyError};
use std::path::{Path, PathBuf};
use tunnelrecon_cloud::read_all;
use tunnelrecon_compare::c2c::{c2c, C2cParams};
use tunnelrecon_compare::m3c2::{m3c2, subsample, M3c2Params, Orientation};
use tunnelrecon_compare::summary::summarize;
use tunnelrecon_rundir::{C2cRecord, C2cSettings, CompareRecord, M3c2Record, M3c2Settings, RunDir, SCHEMA_VERSION};

/// The spacing at which the reconstruction is sampled for C2C (m): finer
/// than the MLS cloud's ~2 cm.
const SAMPLE_SPACING_M: f64 = 0.01;

/// Run `compare` for every block with images; `progress(block)` as each
/// block starts. Returns the files written.
///
/// # Errors
/// Unreadable clouds, a missing profile or sensor file, a comparison that
/// fails (an empty cloud), writing.
pub fn run(survey: &Survey, out: &Path, progress: &(dyn Fn(usize) + Sync)) -> Result<Vec<PathBuf>, SurveyError> {
    run_blocks(survey, out, None, progress)
}

/// [`run`] for one block (`Some(k)`: a block without images or without a
/// fit writes nothing) or for every block (`None`): what a distributed run
/// gives each of its tasks; the file of a block is the same bytes either way.
///
/// # Errors
/// As [`run`].
pub fn run_blocks(
    survey: &Survey,
    out: &Path,
    only_block: Option<usize>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<PathBuf>, SurveyError> {
    let whole_run = if survey.has_whole_run_images() {
        crate::recon_stage::refuse_mixed_or_local(survey, "the compare stage")?;
        Some(crate::whole_run_stage::WholeRunBlocks::load(survey, out, None)?)
    } else {
        None
    };
    let blocks = crate::rundir::load_blocks(out)?;
    let settings = &survey.compare;
    let mut outputs = Vec::new();
    let mut with_images: Vec<usize> = match &whole_run {
        Some(w) => w.blocks(),
        None => survey.images.iter().filter_map(|i| i.block).collect(),
    };
    with_images.sort_unstable();
    with_images.dedup();
    with_images.retain(|k| only_block.is_none_or(|b| b == *k));
    // a block with nothing to compare reads no cloud (every block: as before)
    if only_block.is_some() && with_images.is_empty() {
        return Ok(Vec::new());
    }
    let mut mls = Vec::new();
    for f in &survey.cloud_files {
        mls.extend(read_all(f)?.to_rows());
    }
    for k in with_images {
        let Some(g) = blocks.iter().find(|b| b.block == k) else { continue };
        progress(k);
        let compared = match &whole_run {
            Some(w) => w.sample(k, SAMPLE_SPACING_M),
            None => crate::recon_stage::block_sample(survey, out, k, SAMPLE_SPACING_M)?,
        };
        // the reconstruction's chainage range, and the MLS cloud cropped to it
        let (c0, c1) = compared
            .iter()
            .map(|p| g.frame.chainage(*p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), c| (l.min(c), h.max(c)));
        let reference: Vec<[f64; 3]> =
            mls.iter().copied().filter(|p| (c0..=c1).contains(&g.frame.chainage(*p))).collect();
        let failed = |source| SurveyError::Compare {
            reference: survey.cloud_files.first().cloned().unwrap_or_else(|| survey.path.clone()),
            compared: RunDir::new(out).block_cloud(k, survey.output.format.ext()),
            source,
        };
        let d = c2c(&reference, &compared, &C2cParams::default()).map_err(failed)?;
        // core points on the reconstructed lining (the MLS cloud also holds
        // road and clutter, where the images see nothing)
        let core = subsample(&compared, settings.core_spacing_m);
        let p = M3c2Params {
            orientation: Orientation::TowardAxis { point: g.frame.origin_world, direction: g.frame.axis },
            ..settings.m3c2.clone()
        };
        let m = m3c2(&reference, &compared, &core, &p).map_err(failed)?;
        let md: Vec<f64> = m.iter().map(|x| x.distance_m).collect();
        let normal_radius_m = p.normal_radii_m.first().copied().unwrap_or(f64::NAN);
        let record = CompareRecord {
            schema_version: SCHEMA_VERSION,
            block: k,
            reference_points: reference.len(),
            compared_points: compared.len(),
            compared_sampling:
                "the stitched reconstruction from the calibrated sensors, every n-th pixel and scan line (~1 cm)".into(),
            chainage_from_m: c0,
            chainage_to_m: c1,
            c2c: C2cRecord {
                params: C2cSettings { local_model: "nearest point".into(), compared_subsample_m: SAMPLE_SPACING_M },
                summary: summarize(&d, 60),
            },
            m3c2: M3c2Record {
                params: M3c2Settings {
                    normal_radius_m,
                    cylinder_radius_m: p.cylinder_radius_m,
                    max_depth_m: p.max_depth_m,
                    core_points: format!("the reconstruction subsampled every {} m", settings.core_spacing_m),
                    core_spacing_m: settings.core_spacing_m,
                    orientation: "toward the block axis".into(),
                },
                significant: m.iter().filter(|x| x.significant).count(),
                summary: summarize(&md, 60),
            },
        };
        let f = RunDir::new(out).save_compare(&record)?;
        outputs.push(f);
    }
    Ok(outputs)
}

//! The `ortho` stage of whole-run images (docs/trajectory.md, "The
//! developed ortho of whole-run images"): per block, the ortho developed on
//! the run's lining swept along its centre line (columns chainage along the
//! centre line, rows the profile's arc there, as the ellipse's block
//! orthos), each pixel inverse-mapped into the image that owns its arc in
//! the block's stitching (the images' arcs at their middle lines in the
//! block, as the block cloud's rows: [`WholeRunBlocks::stitching`]).

use crate::calibrate_stage::image_size;
use crate::output::ensure_dir;
use crate::recon_stage::OrthoOutput;
use crate::whole_run_stage::WholeRunBlocks;
use crate::{Survey, SurveyError};
use std::path::Path;
use tunnelrecon_raster::{read_tiff, write_png_gray8, BitDepth, Raster};
use tunnelrecon_recon::ortho::{OrthoGeometry, OrthoParams};
use tunnelrecon_recon::ortho_lofted::DevelopedExtent;
use tunnelrecon_recon::ortho_swept::{chainage_scale_range, render_swept, SweptInverse, SweptView};
use tunnelrecon_rundir::{OrthoLining, OrthoRecord, OrthoSeam, RunDir, SCHEMA_VERSION};

/// A first guess of the scan line that sees chainage `c`: the line whose
/// middle pixel's chainage is `c` (linear between lines), NaN more than a
/// metre beyond the image's ends.
fn line_guess(chainage: &[(f64, f64)], c: f64) -> f64 {
    let (Some(first), Some(last)) = (chainage.first(), chainage.last()) else { return f64::NAN };
    if c < first.0 - 1.0 || c > last.0 + 1.0 {
        return f64::NAN;
    }
    let j = chainage.partition_point(|x| x.0 < c).clamp(1, chainage.len().max(2) - 1);
    match (chainage.get(j - 1), chainage.get(j)) {
        (Some(a), Some(b)) if b.0 > a.0 => a.1 + (b.1 - a.1) * ((c - a.0) / (b.0 - a.0)).clamp(0.0, 1.0),
        (Some(a), _) => a.1,
        _ => f64::NAN,
    }
}

/// Run `ortho` on a survey of whole-run images, every block with lines in
/// it (or `--block`).
///
/// # Errors
/// Missing sensor files or images, unreadable TIFFs, writing.
pub fn ortho(
    survey: &Survey,
    out_dir: &Path,
    only_block: Option<usize>,
    progress: &(dyn Fn(usize, u32, u32) + Sync),
) -> Result<Vec<OrthoOutput>, SurveyError> {
    let runs = WholeRunBlocks::load(survey, out_dir, None)?;
    let res = survey.output.ortho_resolution_m;
    let bl = survey.profile.block_length_m;
    // every image in memory (a whole-run image of the vehicle twin: 11 800 x 512 samples)
    let rasters: Vec<Raster> = runs.images.iter().map(|im| read_tiff(&im.file)).collect::<Result<_, _>>()?;
    let mut bits = 8u8;
    let mut lines = Vec::with_capacity(runs.images.len());
    for im in &runs.images {
        let info = image_size(survey, im)?;
        lines.push(info.width);
        bits = bits.max(info.bits);
    }
    let bit_depth = if bits == 16 { BitDepth::U16 } else { BitDepth::U8 };
    // per image: (chainage, line) of the lines whose middle pixel lands, increasing
    let tables: Vec<Vec<(f64, f64)>> = runs
        .chainage
        .iter()
        .map(|c| {
            let mut t: Vec<(f64, f64)> =
                c.iter().enumerate().filter(|(_, c)| c.is_finite()).map(|(k, &c)| (c, k as f64)).collect();
            t.sort_by(|a, b| a.0.total_cmp(&b.0));
            t
        })
        .collect();
    let guesses: Vec<Box<dyn Fn(f64) -> f64 + Sync>> =
        tables.iter().map(|t| Box::new(move |c: f64| line_guess(t, c)) as Box<dyn Fn(f64) -> f64 + Sync>).collect();
    let views: Vec<SweptView> = runs
        .calibrated
        .iter()
        .enumerate()
        .map(|(m, img)| SweptView {
            camera: &img.camera,
            poses: &img.poses,
            lines: lines[m],
            line_guess: guesses[m].as_ref(),
            raster: &rasters[m],
        })
        .collect();
    let covered_c = tables
        .iter()
        .filter_map(|t| Some((t.first()?.0, t.last()?.0)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| (lo.min(a), hi.max(b)));
    let dir = out_dir.join("ortho");
    ensure_dir(&dir)?;
    let lining = runs.lining().clone();
    let mut out = Vec::new();
    for b in runs.blocks().into_iter().filter(|b| only_block.is_none_or(|k| k == *b)) {
        let Some(g) = runs.geometry(b) else { continue };
        let st = runs.stitching(b);
        let asg = &st.assignment;
        let (s_lo, s_hi) =
            asg.intervals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(x.0), h.max(x.1)));
        let (c_lo, c_hi) = ((b as f64 * bl).max(covered_c.0), ((b + 1) as f64 * bl).min(covered_c.1));
        let Some(params) = OrthoParams::of_extent(res, [c_lo, c_hi], [s_lo, s_hi], bit_depth) else { continue };
        if c_hi <= params.chainage_origin_m {
            continue;
        }
        let (c0, a0) = (params.chainage_origin_m, params.arc_origin_m);
        let tif = dir.join(format!("block-{b:02}.tif"));
        let t0 = std::time::Instant::now();
        let (r, rep) =
            render_swept(&tif, &views, lining.as_ref(), asg, &params, SweptInverse::DEFAULT, &|done, total| {
                progress(b, done, total)
            })?;
        tracing::info!(
            block = b,
            pixels = params.width as u64 * params.height as u64,
            seconds = t0.elapsed().as_secs_f64(),
            interpolation_max_m = rep.interpolation_max_m,
            cells_interpolated = rep.cells.interpolated,
            cells_exact = rep.cells.exact,
            cells_empty = rep.cells.empty,
            "ortho: whole-run block ortho written"
        );
        let png = dir.join(format!("block-{b:02}-preview.png"));
        write_png_gray8(&png, r.preview_width, r.preview_height, &r.preview)?;
        let c_end = c0 + params.width as f64 * res;
        let [k_lo, k_hi] = chainage_scale_range(lining.as_ref(), [s_lo, s_hi], [c0, c_end]);
        let ids: Vec<String> = runs.images.iter().map(|i| i.id.clone()).collect();
        let geom = OrthoGeometry {
            resolution_m: res,
            chainage_origin_m: c0,
            arc_origin_m: a0,
            profile: g.profile.clone(),
            frame: g.frame,
        };
        let axis = lining.axis();
        let side = OrthoRecord {
            schema_version: SCHEMA_VERSION,
            block: b,
            file: format!("block-{b:02}.tif"),
            preview: format!("block-{b:02}-preview.png"),
            width_px: params.width,
            height_px: params.height,
            bit_depth: u32::from(bits),
            geometry: geom.clone(),
            arc_direction: -1,
            pixel_to_arc_chainage: "at pixel centres: s = arc_origin_m - (row + 0.5) * resolution_m, c = chainage_origin_m + (col + 0.5) * resolution_m".into(),
            arc_convention: "arc length s (m) along the profile at chainage c of the run's lining swept along its centre line (profile.json's blocks' profiles blended between the blocks' middles), counter-clockwise from its bottom; c is chainage along the centre line (its 3-D arc length); row 0 is on the left wall, rows run over the crown to the right wall".into(),
            arc_chainage_to_world: "(x, y) = the point at arc s of the swept lining's profile at chainage c; world = the centre line's point at c + right(c) * x + up(c) * y (profile.json axis.polyline_world, right horizontal, up = right x tangent); `profile` and `frame` are the block's chord and representative profile, not the developed surface".into(),
            images: ids.clone(),
            seams: asg
                .seams
                .iter()
                .map(|s| OrthoSeam {
                    arc_m: s.arc_m,
                    row: (a0 - s.arc_m) / res - 0.5,
                    below: ids[s.below].clone(),
                    above: ids[s.above].clone(),
                })
                .collect(),
            feather_m: params.feather_m,
            covered_fraction: r.covered_fraction,
            lining: Some(OrthoLining {
                surface: tunnelrecon_rundir::swept::SURFACE.into(),
                source: "profile.json: the blocks' representative profiles blended between the blocks' middles, swept along the centre line (axis.polyline_world, or the blocks' straight axes end to end)".into(),
                arc_origin: "the profile's own arc, counter-clockwise from its bottom (as the ellipse's block orthos)".into(),
                scale: "along a column the rows are true arc lengths; along a row (fixed arc) the lining's length per metre of chainage is between chainage_scale_min and chainage_scale_max (1 + x / R on a curve of radius R at section abscissa x)".into(),
                curve_chainages_m: [axis.chainage_start_m(), axis.chainage_end_m()],
                curves: 0,
                extent: DevelopedExtent {
                    curve_length_min_m: s_hi - s_lo,
                    curve_length_max_m: s_hi - s_lo,
                    left_foot_arc_m: [s_hi, s_hi],
                    right_foot_arc_m: [s_lo, s_lo],
                    chainage_scale_max: k_hi,
                    columns_without_section: 0,
                    chainage_scale_min: Some(k_lo),
                },
            }),
            seams_along: Vec::new(),
        };
        RunDir::new(out_dir).save_ortho(&side)?;
        out.push(OrthoOutput { block: b, path: tif, geometry: geom, width: params.width, height: params.height });
    }
    Ok(out)
}

//! The `profile` stage: DIR/profile.json, sections.csv, blocks.csv and the
//! figures (one per section, the paper's Fig. 7; continuity, Fig. 13).

use crate::output::{ensure_dir, write_atomic};
use crate::{LiningModel, Survey, SurveyError};
use std::fmt::Write;
use std::path::Path;
use tunnelrecon_geometry::design::PlaceParams;
use tunnelrecon_profile::{
    design_deviations, deviation_map, fit_profiles, measured_lining, DesignParams, DeviationMap, FileSource, MapParams,
    MeasuredParams, ProfileResult,
};
use tunnelrecon_raster::{write_png_rgb8, BitDepth, TiledTiffWriter};
use tunnelrecon_rundir::{ProfileRecord, RunDir};

/// The profile stage's progress (reading passes, fitting iterations).
pub use tunnelrecon_profile::Progress;

/// Run the profile stage of a survey into `out_dir`.
///
/// # Errors
/// Unreadable clouds, slices that cannot be fitted, unwritable outputs.
pub fn run(
    survey: &Survey,
    out_dir: &Path,
    only_block: Option<usize>,
    progress: &dyn Fn(Progress),
) -> Result<ProfileResult, SurveyError> {
    let mut params = survey.profile.clone();
    params.only_block = only_block;
    let wrap = |source| SurveyError::Profile { survey: survey.path.clone(), source };
    let mut src = FileSource::new(survey.cloud_files.clone()).map_err(wrap)?;
    let result = fit_profiles(&mut src, &params, progress).map_err(wrap)?;
    let version = env!("CARGO_PKG_VERSION");
    let mut maps = Vec::new();
    let mut record = match &survey.lining {
        LiningModel::Ellipse => ProfileRecord::new(&result, &survey.name, version),
        LiningModel::Design { section_spacing_m, design, fit_rotation } => {
            let section_spacing_m = *section_spacing_m;
            let mp = MeasuredParams { section_spacing_m, slice_width_m: params.slice_width_m, ..Default::default() };
            let m = measured_lining(&mut src, &result.blocks, &mp).map_err(wrap)?;
            for f in &m.failed {
                tracing::warn!("block {}, lining curve at {:.2} m left out: {}", f.block, f.chainage_m, f.reason);
            }
            let dp = DesignParams {
                place: PlaceParams { rotation: *fit_rotation, ..Default::default() },
                ..Default::default()
            };
            let d = design_deviations(&m.lining, design, &dp);
            for f in &d.failed {
                tracing::warn!("block {}, design section at {:.2} m left out: {}", f.block, f.chainage_m, f.reason);
            }
            let map_params = MapParams::for_spacing(section_spacing_m);
            maps = m
                .blocks
                .iter()
                .filter_map(|b| deviation_map(&d.curves, b.block, b.chainage_start_m, b.chainage_end_m, &map_params))
                .collect();
            let mut r = ProfileRecord::measured(&result, &survey.name, version, section_spacing_m, m.lining, m.failed);
            r.blocks = m.blocks;
            ProfileRecord::design(r, design.template().clone(), d.sections, d.failed)
        }
        LiningModel::Measured { section_spacing_m } => {
            let section_spacing_m = *section_spacing_m;
            let mp = MeasuredParams { section_spacing_m, slice_width_m: params.slice_width_m, ..Default::default() };
            let m = measured_lining(&mut src, &result.blocks, &mp).map_err(wrap)?;
            for f in &m.failed {
                tracing::warn!("block {}, lining curve at {:.2} m left out: {}", f.block, f.chainage_m, f.reason);
            }
            let mut r = ProfileRecord::measured(&result, &survey.name, version, section_spacing_m, m.lining, m.failed);
            // the later stages map pixels in the frames of the measured lining
            r.blocks = m.blocks;
            r
        }
    };
    // where the cloud is, for the commands that read it again (`change`)
    record.cloud_files =
        survey.cloud_files.iter().map(|p| std::path::absolute(p).unwrap_or_else(|_| p.clone())).collect();
    write_record(&record, &result, out_dir)?;
    write_deviation_maps(&maps, out_dir)?;
    Ok(result)
}

/// No data in the deviation TIFF (int16 mm).
pub const DEVIATION_NODATA: i16 = i16::MIN;

/// DIR/deviation/block-KK.tif (int16 mm, over-break positive, no data
/// -32768; columns chainage, rows design arc; the grid in the
/// ImageDescription JSON), block-KK.png (colour preview with its scale
/// bar at the right) and figures/deviation-bKK.svg.
fn write_deviation_maps(maps: &[DeviationMap], out_dir: &Path) -> Result<(), SurveyError> {
    if maps.is_empty() {
        return Ok(());
    }
    let run = RunDir::new(out_dir);
    let dir = run.deviation_dir();
    ensure_dir(&dir)?;
    ensure_dir(&run.figures_dir())?;
    for m in maps {
        let (w, h) = (m.width as usize, m.height as usize);
        let mm: Vec<f64> = m.deviation_m.iter().map(|v| *v as f64 * 1e3).collect();
        let desc = serde_json::json!({
            "block": m.block,
            "unit": "mm",
            "meaning": "deviation of the measured lining from the placed design, over-break positive",
            "nodata": DEVIATION_NODATA,
            "columns": "chainage_m = chainage0_m + column * column_spacing_m",
            "rows": "design arc_m = arc0_m + row * arc_step_m",
            "chainage0_m": m.chainage0_m,
            "column_spacing_m": m.column_spacing_m,
            "arc0_m": m.arc0_m,
            "arc_step_m": m.arc_step_m,
        })
        .to_string();
        let tile = 64u32;
        let mut tw =
            TiledTiffWriter::create(&run.deviation_tif(m.block), m.width, m.height, tile, BitDepth::I16, &desc)?;
        tw.set_nodata(DEVIATION_NODATA as i64);
        let (nx, ny) = tw.tiles();
        let t = tile as usize;
        for ty in 0..ny as usize {
            for tx in 0..nx as usize {
                let mut s = vec![DEVIATION_NODATA; t * t];
                for r in 0..t {
                    for c in 0..t {
                        let (rr, cc) = (ty * t + r, tx * t + c);
                        if rr < h && cc < w && !mm[rr * w + cc].is_nan() {
                            s[r * t + c] = mm[rr * w + cc].round().clamp(-32767.0, 32767.0) as i16;
                        }
                    }
                }
                tw.write_tile_i16(tx as u32, ty as u32, &s)?;
            }
        }
        tw.finish()?;
        write_developed_png(&run.deviation_png(m.block), w, h, &mm, 4, 2)?;
        let fig = tunnelrecon_report::deviation_figure(&tunnelrecon_report::DeviationFigure {
            block: m.block,
            width: m.width,
            height: m.height,
            chainage0_m: m.chainage0_m,
            column_spacing_m: m.column_spacing_m,
            arc0_m: m.arc0_m,
            arc_step_m: m.arc_step_m,
            deviation_mm: &mm,
        });
        write_atomic(&run.figures_dir().join(format!("deviation-b{:02}.svg", m.block)), fig.as_bytes())?;
    }
    Ok(())
}

/// Write profile.json (the paper's ellipse record), sections.csv, blocks.csv and the figures.
///
/// # Errors
/// Unwritable outputs.
pub fn write_outputs(r: &ProfileResult, name: &str, out_dir: &Path) -> Result<(), SurveyError> {
    write_record(&ProfileRecord::new(r, name, env!("CARGO_PKG_VERSION")), r, out_dir)
}

fn write_record(record: &ProfileRecord, r: &ProfileResult, out_dir: &Path) -> Result<(), SurveyError> {
    ensure_dir(out_dir)?;
    // the lining floor of each block comes with the result (the profile crate's BlockSummary)
    let run = RunDir::new(out_dir);
    run.save_profile(record)?;
    write_atomic(&run.sections_csv(), sections_csv(r).as_bytes())?;
    write_atomic(&run.blocks_csv(), blocks_csv(r).as_bytes())?;
    let figs = run.figures_dir();
    for s in &r.sections {
        let f = figs.join(format!("section-b{:02}-s{:02}.svg", s.block, s.section));
        write_atomic(&f, tunnelrecon_report::section_figure(&section_figure_of(s)).as_bytes())?;
    }
    write_atomic(
        &figs.join("continuity.svg"),
        tunnelrecon_report::continuity_figure(&continuity_figure_of(r)).as_bytes(),
    )?;
    Ok(())
}

/// sections.csv: the SPEC.md columns, then mse and the world centre.
pub fn sections_csv(r: &ProfileResult) -> String {
    let mut s = String::from("block,section,chainage_m,a_m,b_m,phi_rad,x0_m,y0_m,rms_m,radial_error_pct,n_points,n_inliers,mse_m2,center_x,center_y,center_z\n");
    for f in &r.sections {
        let _ = writeln!(
            s,
            "{},{},{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{},{},{:.9},{:.4},{:.4},{:.4}",
            f.block,
            f.section,
            f.chainage_m,
            f.a_m,
            f.b_m,
            f.phi_rad,
            f.x0_m,
            f.y0_m,
            f.rms_m,
            f.radial_error_pct,
            f.n_points,
            f.n_inliers,
            f.mse_m2,
            f.center_world[0],
            f.center_world[1],
            f.center_world[2]
        );
    }
    s
}

/// blocks.csv: one row per block with its mean ellipse and frame.
pub fn blocks_csv(r: &ProfileResult) -> String {
    let mut s = String::from("block,chainage_start_m,chainage_end_m,a_m,b_m,phi_rad,x0_m,y0_m,representative_section,n_sections,origin_x,origin_y,origin_z,axis_x,axis_y,axis_z\n");
    for b in &r.blocks {
        let o = b.frame.origin_world;
        let a = b.frame.axis;
        let _ = writeln!(
            s,
            "{},{:.4},{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{:.4},{:.4},{:.4},{:.9},{:.9},{:.9}",
            b.block,
            b.chainage_start_m,
            b.chainage_end_m,
            b.mean.a_m,
            b.mean.b_m,
            b.mean.phi_rad,
            b.mean.x0_m,
            b.mean.y0_m,
            b.representative_section,
            b.n_sections,
            o[0],
            o[1],
            o[2],
            a[0],
            a[1],
            a[2]
        );
    }
    s
}

/// What the report's section figure draws of a fitted section.
fn section_figure_of(s: &tunnelrecon_profile::SectionFit) -> tunnelrecon_report::SectionFigure<'_> {
    tunnelrecon_report::SectionFigure {
        block: s.block,
        section: s.section,
        chainage_m: s.chainage_m,
        ellipse: s.ellipse(),
        xy: &s.points.xy,
        inlier: &s.points.inlier,
        inlier_residuals_m: &s.points.inlier_residuals_m,
        n_points: s.n_points,
        n_inliers: s.n_inliers,
        rms_m: s.rms_m,
        radial_error_pct: s.radial_error_pct,
    }
}

/// What the report's continuity figure draws of a profile result.
fn continuity_figure_of(r: &ProfileResult) -> tunnelrecon_report::ContinuityFigure {
    use tunnelrecon_report::{BlockAxes, ContinuityFigure, NormalFit, SectionAxes};
    let c = &r.continuity;
    let normal = |d: &Option<tunnelrecon_profile::DistributionFit>| {
        d.as_ref().map(|g| NormalFit { mean_m: g.mean_m, sigma_m: g.sigma_m, n: g.n })
    };
    ContinuityFigure {
        sections: r.sections.iter().map(|s| SectionAxes { chainage_m: s.chainage_m, a_m: s.a_m, b_m: s.b_m }).collect(),
        blocks: r
            .blocks
            .iter()
            .map(|b| BlockAxes {
                chainage_start_m: b.chainage_start_m,
                chainage_end_m: b.chainage_end_m,
                a_m: b.mean.a_m,
                b_m: b.mean.b_m,
            })
            .collect(),
        median_delta_m: match (&c.delta_a_m, &c.delta_b_m) {
            (Some(a), Some(b)) => Some((a.median, b.median)),
            _ => None,
        },
        sections_a: normal(&c.sections_a),
        sections_b: normal(&c.sections_b),
    }
}

/// The colour preview of a developed map in mm (`w` columns along the
/// chainage, `h` rows along the arc; NaN: no data): rows flipped so that the
/// arc grows upward, each column `col_px` wide, every `row_step`-th row, and
/// the diverging colour scale at the right (top +scale, bottom -scale).
/// Returns the scale (mm).
///
/// # Errors
/// The file cannot be written.
pub(crate) fn write_developed_png(
    path: &Path,
    w: usize,
    h: usize,
    mm: &[f64],
    col_px: usize,
    row_step: usize,
) -> Result<f64, SurveyError> {
    let scale = tunnelrecon_report::deviation_scale_mm(mm);
    let (cw, step) = (col_px.max(1), row_step.min(h).max(1));
    let ph = h.div_ceil(step);
    let pw = w * cw + 6 + 12;
    let mut rgb = vec![255u8; pw * ph * 3];
    for pr in 0..ph {
        let row = h - 1 - (pr * step).min(h - 1);
        for col in 0..w {
            let c = tunnelrecon_report::deviation_rgb(mm[row * w + col], scale);
            for k in 0..cw {
                rgb[(pr * pw + col * cw + k) * 3..][..3].copy_from_slice(&c);
            }
        }
        let v = scale * (1.0 - 2.0 * pr as f64 / (ph.max(2) - 1) as f64);
        let c = tunnelrecon_report::deviation_rgb(v, scale);
        for k in w * cw + 6..pw {
            rgb[(pr * pw + k) * 3..][..3].copy_from_slice(&c);
        }
    }
    write_png_rgb8(path, pw as u32, ph as u32, &rgb)?;
    Ok(scale)
}

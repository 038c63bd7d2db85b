//! `tunnelrecon change RUN_A RUN_B --out DIR`: two epochs of a tunnel
//! compared (glue: the algorithms are `tunnelrecon_change`'s and
//! `tunnelrecon_compare`'s).
//!
//! Reads both run folders' profile.json (the model, the blocks, the cloud
//! files the profile read), registers B's cloud to A's, and writes into a
//! temporary folder renamed to DIR at the end: `change.json`,
//! `convergence.csv`, and per block of A `m3c2-block-<k>.laz`,
//! `change-block-<k>.tif` (float32 mm, rows arc, columns chainage) and
//! `change-block-<k>.png`; where both epochs have a block's orthophoto,
//! B's registered to A's and their difference (`ortho-diff-block-<k>.tif`
//! and `.png`, `ortho-tiles-block-<k>.csv`), and the cracks of both
//! matched on A's ortho (`cracks-change.csv`, `crack-change-NNN.png`);
//! `change.html`, the page of it all.

use crate::cracks_stage::{find_cracks, render_close_up, CracksParams};
use crate::rundir::{load_blocks, BlockGeometry};
use crate::SurveyError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tunnelrecon_change::convergence::{section_change, ConvergenceParams};
use tunnelrecon_change::cracks::{match_cracks, CrackMatchParams, CrackMatching, EpochCrack};
use tunnelrecon_change::grid::{points_near_block, BlockPoint, DevelopedGrid};
use tunnelrecon_change::icp::{register, IcpParams};
use tunnelrecon_change::ortho::{
    axial_shift_m, difference_band, difference_tile_i16, register_orthos, DifferencePreview, OrthoRegParams, SeamBands,
    SeamRows, ORTHO_DIFF_NODATA,
};
use tunnelrecon_change::regions::{regions, RegionParams};
use tunnelrecon_cloud::{create, read_all, PointChunk, WriteOptions};
use tunnelrecon_compare::m3c2::{m3c2, output_columns, output_dims, M3c2Params, Orientation};
use tunnelrecon_cracks::figure::{close_up_window, side_by_side};
use tunnelrecon_geometry::profile::Profile;
use tunnelrecon_geometry::P3;
use tunnelrecon_raster::{BitDepth, TiffWindows, TiledTiffWriter};
use tunnelrecon_rundir::{
    BlockChange, ChangeRecord, CracksChange, CracksRecord, OrthoChange, ProfileRecord, RunDir, SectionChangeRow,
};

/// Sizes of the change analysis.
#[derive(Debug, Clone)]
pub struct ChangeParams {
    /// the registration
    pub icp: IcpParams,
    /// the convergence
    pub convergence: ConvergenceParams,
    /// the map scales: each its own M3C2 sizes, cells and files
    pub scales: Vec<MapScale>,
    /// regions
    pub regions: RegionParams,
    /// a registration whose patch rms exceeds this warns (m), default 0.002
    pub warn_patch_rms_m: f64,
    /// the orthos' registration to each other
    pub ortho: OrthoRegParams,
    /// the crack detector, where a run has no cracks stage
    pub cracks: CracksParams,
    /// the cracks' matching
    pub crack_match: CrackMatchParams,
}

impl Default for ChangeParams {
    fn default() -> Self {
        ChangeParams {
            icp: IcpParams::default(),
            convergence: ConvergenceParams::default(),
            scales: vec![
                MapScale {
                    name: "local".into(),
                    suffix: String::new(),
                    cell_m: 0.05,
                    m3c2: M3c2Params {
                        normal_radii_m: vec![0.2],
                        cylinder_radius_m: 0.1,
                        max_depth_m: 0.1,
                        ..M3c2Params::default()
                    },
                },
                MapScale {
                    name: "broad".into(),
                    suffix: "-broad".into(),
                    cell_m: 0.1,
                    m3c2: M3c2Params {
                        normal_radii_m: vec![0.5],
                        cylinder_radius_m: 0.5,
                        max_depth_m: 0.1,
                        ..M3c2Params::default()
                    },
                },
            ],
            regions: RegionParams::default(),
            warn_patch_rms_m: 0.002,
            ortho: OrthoRegParams::default(),
            cracks: CracksParams::default(),
            crack_match: CrackMatchParams::default(),
        }
    }
}

/// One scale of the change maps. Local changes (a spall 0.3 m across)
/// need a small projection cylinder; broad ones of a few millimetres (an
/// ovalisation) need many points per cylinder to rise above the level of
/// detection: one scale cannot serve both on a cloud of ~550 points/m^2.
#[derive(Debug, Clone)]
pub struct MapScale {
    /// its name in change.json (`local`, `broad`)
    pub name: String,
    /// the files' suffix (`m3c2-block-KK<suffix>.laz`)
    pub suffix: String,
    /// developed cells and core-point spacing (m)
    pub cell_m: f64,
    /// M3C2 (the orientation is each block's axis; the registration error is the registration's)
    pub m3c2: M3c2Params,
}

fn epochs(path: &Path, problem: String) -> SurveyError {
    SurveyError::Epochs { path: path.to_path_buf(), problem }
}

fn read_cloud(run: &RunDir, record: &ProfileRecord) -> Result<Vec<P3>, SurveyError> {
    if record.cloud_files.is_empty() {
        return Err(epochs(
            &run.profile_json(),
            "names no cloud files (written before `change` existed): rerun `tunnelrecon profile` or `run` into it"
                .into(),
        ));
    }
    let mut all = Vec::new();
    for f in &record.cloud_files {
        if !f.is_file() {
            return Err(epochs(
                &run.profile_json(),
                format!("its cloud file {} is gone; restore it or rerun the profile", f.display()),
            ));
        }
        all.extend(read_all(f)?.to_rows());
    }
    Ok(all)
}

/// Compare epoch B with epoch A (see the module doc); returns the record written.
///
/// # Errors
/// A run folder without its profile stage, runs of different models or
/// frames, clouds that do not overlap, an `out` that is (or holds, or sits
/// in) a run folder or is a folder other than a change's, unwritable
/// output. Nothing is left at `out` on error; a previous change's folder
/// there is replaced only when the comparison succeeds.
pub fn change(run_a: &Path, run_b: &Path, out: &Path, p: &ChangeParams) -> Result<ChangeRecord, SurveyError> {
    // DIR is replaced at the end: never a run folder, nor a folder that is not a change's
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    for run in [run_a, run_b] {
        if abs(run).starts_with(abs(out)) || abs(out).starts_with(abs(run)) {
            return Err(epochs(
                out,
                format!("--out would replace or sit in the run folder {}: give another folder", run.display()),
            ));
        }
    }
    if out.exists() && !out.is_dir() {
        return Err(epochs(out, "exists and is not a folder: give a new folder".into()));
    }
    let not_empty = std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_some());
    if not_empty && !out.join("change.json").is_file() {
        return Err(epochs(out, "exists and is not the output of `change` (no change.json): give a new folder".into()));
    }
    let (ra, rb) = (RunDir::new(run_a), RunDir::new(run_b));
    let (pa, pb) = (ra.load_profile()?, rb.load_profile()?);
    if pa.model != pb.model {
        return Err(epochs(
            &rb.profile_json(),
            format!(
                "profile model {:?}, but the reference {} has {:?}: run both epochs with the same [profile] model",
                pb.model,
                ra.profile_json().display(),
                pa.model
            ),
        ));
    }
    for (r, pr) in [(&ra, &pa), (&rb, &pb)] {
        if pr.axis.is_curved() {
            return Err(epochs(
                &r.profile_json(),
                "its axis is curved ([axis] model = \"curve\" or file): `change` compares straight blocks only for now"
                    .to_string(),
            ));
        }
    }
    // the frames: both in the same coordinate system, along the same axis
    let dot: f64 = (0..3).map(|k| pa.axis.frame.axis[k] * pb.axis.frame.axis[k]).sum();
    if dot.abs() < (1.0f64).to_radians().cos() {
        return Err(epochs(
            &rb.profile_json(),
            format!(
                "its axis is {:.1} deg from the reference's ({}): not the same tunnel, or another coordinate frame",
                dot.abs().min(1.0).acos().to_degrees(),
                ra.profile_json().display()
            ),
        ));
    }
    let blocks = load_blocks(run_a)?;
    let cloud_a = read_cloud(&ra, &pa)?;
    let cloud_b = read_cloud(&rb, &pb)?;
    let mut reg = register(&cloud_a, &cloud_b, &p.icp)
        .map_err(|source| SurveyError::Change { path: run_b.to_path_buf(), source })?;
    let mut warnings = Vec::new();
    if reg.patch_rms_m > p.warn_patch_rms_m {
        warnings.push(format!(
            "poor registration: the stable patches' mean residuals are {:.2} mm rms (> {:.1} mm)",
            reg.patch_rms_m * 1e3,
            p.warn_patch_rms_m * 1e3
        ));
    }
    if !reg.converged {
        warnings.push(format!("the stable patches did not settle in {} rounds", reg.rounds));
    }
    // the axial translation a straight tunnel's clouds leave free, from the
    // orthophotos' texture when both epochs have them
    let axial = |u: &tunnelrecon_change::icp::Unconstrained| u.axial_share(pa.axis.frame.axis);
    let fixed = if reg.unconstrained.iter().any(|u| axial(u) > 0.9) {
        axial_from_orthos(&ra, &rb, &blocks, &reg, p)?
    } else {
        None
    };
    for u in &reg.unconstrained {
        let how = match fixed {
            Some((d, n)) if axial(u) > 0.9 => {
                format!("fixed from the orthophotos' texture ({:+.2} mm, the median of {n} blocks)", d * 1e3)
            }
            _ => "left as surveyed".to_string(),
        };
        warnings.push(format!(
            "a direction of the motion is not fixed by the clouds ({:.0} % translation along the axis, eigenvalue {:.1e} of the largest): {how}",
            100.0 * axial(u),
            u.ratio
        ));
    }
    if let Some((d, _)) = fixed {
        // B's texture lies `d` further along B's axis than the clouds put it
        reg.fix_axial(d, pb.axis.frame.axis);
    }
    let cloud_b: Vec<P3> = cloud_b.iter().map(|q| reg.apply(*q)).collect();
    // how far the registration moves B on A's axis (the blocks' ends)
    let move_m =
        reg.largest_move_m(blocks.iter().filter_map(|g| pa.block(g.block).map(|b| (g, b))).flat_map(|(g, b)| {
            [b.chainage_start_m, b.chainage_end_m].map(|c| g.frame.world_from_block([0.0, c, 0.0]))
        }));
    // the output: a temporary folder beside `out`, renamed at the end
    let tmp = tunnelrecon_core::temp_path_for(out);
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|source| SurveyError::Write { path: tmp.clone(), source })?;
    let result =
        write_all(&tmp, &pa, &blocks, &cloud_a, &cloud_b, &reg, p, &mut warnings).and_then(|(sections, bl)| {
            let (orthos, cracks) = ortho_changes(&tmp, &ra, &rb, &blocks, &reg, p, &mut warnings)?;
            let mut r = ChangeRecord::new(
                run_a.to_path_buf(),
                run_b.to_path_buf(),
                pa.model.clone(),
                reg.clone(),
                move_m,
                warnings,
                sections,
                bl,
            );
            r.orthos = orthos;
            r.cracks = cracks;
            Ok(r)
        });
    let finish = |record: &ChangeRecord| -> Result<(), SurveyError> {
        let text = serde_json::to_string_pretty(record)
            .map_err(|e| SurveyError::Write { path: out.join("change.json"), source: std::io::Error::other(e) })?;
        std::fs::write(tmp.join("change.json"), text)
            .map_err(|source| SurveyError::Write { path: out.join("change.json"), source })?;
        std::fs::write(tmp.join("convergence.csv"), convergence_csv(&record.sections))
            .map_err(|source| SurveyError::Write { path: out.join("convergence.csv"), source })?;
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs() as i64);
        std::fs::write(tmp.join("change.html"), tunnelrecon_report::change_page(record, now))
            .map_err(|source| SurveyError::Write { path: out.join("change.html"), source })?;
        // an old output is moved aside, not deleted, until the new one is in
        // place: an interruption leaves the old or the new folder, never none
        let old = out.with_file_name(format!(
            ".{}.{}.old",
            out.file_name().unwrap_or_default().to_string_lossy(),
            std::process::id()
        ));
        let had_old = out.exists();
        if had_old {
            std::fs::rename(out, &old).map_err(|source| SurveyError::Write { path: out.to_path_buf(), source })?;
        }
        if let Err(source) = std::fs::rename(&tmp, out) {
            if had_old {
                let _ = std::fs::rename(&old, out);
            }
            return Err(SurveyError::Write { path: out.to_path_buf(), source });
        }
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(())
    };
    match result.and_then(|r| finish(&r).map(|()| r)) {
        Ok(r) => Ok(r),
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e)
        }
    }
}

fn convergence_csv(rows: &[SectionChangeRow]) -> String {
    let mut s = String::from(
        "block,section,chainage_m,a_ref_m,b_ref_m,a_m,b_m,delta_a_mm,delta_b_mm,delta_a_held_mm,delta_b_held_mm,worst_arc_m,worst_change_mm\n",
    );
    for r in rows {
        let c = &r.change;
        let _ = writeln!(
            s,
            "{},{},{:.3},{:.5},{:.5},{:.5},{:.5},{:.2},{:.2},{:.2},{:.2},{:.3},{:.2}",
            r.block,
            r.section,
            r.chainage_m,
            c.a_ref_m,
            c.b_ref_m,
            c.a_m,
            c.b_m,
            c.delta_a_m * 1e3,
            c.delta_b_m * 1e3,
            c.delta_a_held_m * 1e3,
            c.delta_b_held_m * 1e3,
            c.worst_arc_m,
            c.worst_change_m * 1e3
        );
    }
    s
}

type Written = (Vec<SectionChangeRow>, Vec<BlockChange>);

#[allow(clippy::too_many_arguments)]
fn write_all(
    dir: &Path,
    pa: &ProfileRecord,
    blocks: &[BlockGeometry],
    cloud_a: &[P3],
    cloud_b: &[P3],
    reg: &tunnelrecon_change::icp::Registration,
    p: &ChangeParams,
    warnings: &mut Vec<String>,
) -> Result<Written, SurveyError> {
    let mut sections = Vec::new();
    let mut out_blocks = Vec::new();
    for g in blocks {
        let Some(summary) = pa.block(g.block) else { continue };
        let (c0, c1) = (summary.chainage_start_m, summary.chainage_end_m);
        let floor = g.lining_floor_y_m.unwrap_or(f64::NEG_INFINITY);
        let near = |cloud: &[P3]| points_near_block(&g.frame, cloud, [c0, c1], 0.5, floor);
        let (na, nb) = (near(cloud_a), near(cloud_b));
        // convergence at A's sections of the block
        for s in pa.sections.iter().filter(|s| s.block == g.block) {
            let pick = |v: &[BlockPoint]| -> Vec<[f64; 2]> {
                v.iter().filter(|x| (x.2 - s.chainage_m).abs() <= p.convergence.half_width_m).map(|x| x.1).collect()
            };
            // a section without a fit in either epoch (a gap in a cloud, a
            // portal) is left out with a warning; the others still count
            match section_change(&s.ellipse(), &pick(&na), &pick(&nb), &p.convergence) {
                Ok(change) => sections.push(SectionChangeRow {
                    block: s.block,
                    section: s.section,
                    chainage_m: s.chainage_m,
                    change,
                }),
                Err(e) => warnings.push(format!(
                    "block {} section {} (chainage {:.2} m): no convergence: {e}",
                    s.block, s.section, s.chainage_m
                )),
            }
        }
        // M3C2 on a developed grid of core points on A's block profile
        let Some((arc_lo, arc_hi)) = g.profile.arcs_above(floor.max(-1e9)) else { continue };
        let lining = |v: &[BlockPoint]| -> Vec<P3> {
            v.iter().filter(|x| g.profile.signed_distance_m(x.1).abs() < 0.2).map(|x| x.0).collect()
        };
        let (la, lb) = (lining(&na), lining(&nb));
        // a block that one epoch did not survey (a shorter run) has no map
        if let Some(which) = [(la.is_empty(), "A"), (lb.is_empty(), "B")].iter().find(|x| x.0).map(|x| x.1) {
            warnings.push(format!(
                "block {} (chainage {c0:.2}-{c1:.2} m): epoch {which} has no lining points in it: no change map",
                g.block
            ));
            continue;
        }
        for scale in &p.scales {
            let cell = scale.cell_m;
            let grid = DevelopedGrid::new([c0, c1], [arc_lo, arc_hi], cell);
            if grid.is_empty() {
                continue;
            }
            let (width, height) = (grid.width, grid.height);
            let core = grid.core_points(&g.profile, &g.frame);
            let params = M3c2Params {
                registration_error_m: reg.registration_error_m,
                orientation: Orientation::TowardAxis { point: g.frame.origin_world, direction: g.frame.axis },
                ..scale.m3c2.clone()
            };
            let res = m3c2(&la, &lb, &core, &params).map_err(|source| SurveyError::Compare {
                reference: PathBuf::from(format!("epoch A, block {}", g.block)),
                compared: PathBuf::from(format!("epoch B, block {}", g.block)),
                source,
            })?;
            // the map: rows arc, columns chainage (as the deviation maps)
            let mm: Vec<f64> = res.iter().map(|x| x.distance_m * 1e3).collect();
            let laz = format!("m3c2-block-{:02}{}.laz", g.block, scale.suffix);
            write_core_cloud(&dir.join(&laz), &core, &res)?;
            let tif = format!("change-block-{:02}{}.tif", g.block, scale.suffix);
            write_map_tif(&dir.join(&tif), width, height, &mm, grid.chainage0_m(), grid.arc0_m(), cell, g.block)?;
            let png = format!("change-block-{:02}{}.png", g.block, scale.suffix);
            let png_scale_mm = crate::profile_stage::write_developed_png(&dir.join(&png), width, height, &mm, 1, 1)?;
            // regions: the region code's map is rows chainage, columns arc
            let distance: Vec<f64> = res.iter().map(|x| x.distance_m).collect();
            let lod: Vec<f64> = res.iter().map(|x| x.lod95_m).collect();
            let found = regions(&grid.change_map(&distance, &lod), &p.regions);
            let with_data = res.iter().filter(|x| x.distance_m.is_finite()).count();
            let mut lods: Vec<f64> = res.iter().map(|x| x.lod95_m).filter(|v| v.is_finite()).collect();
            lods.sort_by(f64::total_cmp);
            out_blocks.push(BlockChange {
                block: g.block,
                scale: scale.name.clone(),
                m3c2: laz,
                map_tif: tif,
                map_png: png,
                png_scale_mm,
                chainage0_m: grid.chainage0_m(),
                arc0_m: grid.arc0_m(),
                cell_m: cell,
                width,
                height,
                cells_with_data: with_data,
                area_with_data_m2: with_data as f64 * cell * cell,
                median_lod95_m: lods.get(lods.len() / 2).copied().unwrap_or(f64::NAN),
                regions: found,
            });
        }
    }
    Ok((sections, out_blocks))
}

fn write_core_cloud(path: &Path, core: &[P3], res: &[tunnelrecon_compare::m3c2::M3c2Point]) -> Result<(), SurveyError> {
    let mut chunk = PointChunk::default();
    for q in core {
        chunk.push(*q, 0);
    }
    let mut w = create(path, WriteOptions { extras: output_dims(), ..Default::default() })?;
    let cols = output_columns(res);
    let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
    w.write(&chunk, &refs)?;
    w.finish()?;
    Ok(())
}

fn write_map_tif(
    path: &Path,
    width: usize,
    height: usize,
    mm: &[f64],
    chainage0_m: f64,
    arc0_m: f64,
    cell_m: f64,
    block: usize,
) -> Result<(), SurveyError> {
    let desc = format!(
        "{{\"block\":{block},\"unit\":\"mm\",\"meaning\":\"M3C2 change of epoch B from epoch A, + toward the axis; NaN: no data\",\"columns\":\"chainage_m = chainage0_m + column * cell_m\",\"rows\":\"arc_m = arc0_m + row * cell_m (A's block profile, ccw from the invert)\",\"chainage0_m\":{chainage0_m},\"arc0_m\":{arc0_m},\"cell_m\":{cell_m}}}"
    );
    let tile = 64u32;
    let mut tw = TiledTiffWriter::create(path, width as u32, height as u32, tile, BitDepth::F32, &desc)?;
    let (nx, ny) = tw.tiles();
    let t = tile as usize;
    for ty in 0..ny as usize {
        for tx in 0..nx as usize {
            let mut s = vec![f32::NAN; t * t];
            for r in 0..t {
                for c in 0..t {
                    let (rr, cc) = (ty * t + r, tx * t + c);
                    if rr < height && cc < width {
                        s[r * t + c] = mm[rr * width + cc] as f32;
                    }
                }
            }
            tw.write_tile_f32(tx as u32, ty as u32, &s)?;
        }
    }
    tw.finish()?;
    Ok(())
}

/// One block's orthophotos of both epochs, B's registered to A's with the
/// clouds' registration as the prior.
struct BlockOrthos {
    oa: tunnelrecon_rundir::OrthoRecord,
    ob: tunnelrecon_rundir::OrthoRecord,
    ga: tunnelrecon_recon::ortho_lofted::OrthoSurface,
    gb: tunnelrecon_recon::ortho_lofted::OrthoSurface,
    wa: TiffWindows,
    wb: TiffWindows,
    m: tunnelrecon_change::ortho::OrthoRegistration,
    registration_s: f64,
}

/// [`BlockOrthos`] of block `k`; `None` when an epoch has no ortho of it.
fn register_block_orthos(
    ra: &RunDir,
    rb: &RunDir,
    k: usize,
    reg: &tunnelrecon_change::icp::Registration,
    p: &OrthoRegParams,
) -> Result<Option<BlockOrthos>, SurveyError> {
    let (Ok(oa), Ok(ob)) = (ra.load_ortho(k), rb.load_ortho(k)) else { return Ok(None) };
    let (ga, gb) = (ra.ortho_surface(k)?, rb.ortho_surface(k)?);
    let (rows, cols) = (oa.height_px as usize, oa.width_px as usize);
    let mut wa = TiffWindows::open(&ra.ortho_tif(k))?;
    let mut wb = TiffWindows::open(&rb.ortho_tif(k))?;
    let prior = |r: f64, c: f64| -> [f64; 2] {
        ga.pixel_to_world(r, c)
            .and_then(|w| gb.world_to_pixel(reg.apply_inverse(w)))
            .map_or([f64::NAN; 2], |(br, bc)| [br - r, bc - c])
    };
    // the shift jumps at each epoch's seams (another image, another mapping error)
    let seams = SeamBands { a: SeamRows { knots: oa.seam_rows_along() }, b: SeamRows { knots: ob.seam_rows_along() } };
    let t0 = std::time::Instant::now();
    let m = register_orthos(
        &mut |r, c, h, w| wa.read_window(r, c, h, w),
        &mut |r, c, h, w| wb.read_window(r, c, h, w),
        [rows, cols],
        &prior,
        Some(&seams),
        p,
    )?;
    let registration_s = t0.elapsed().as_secs_f64();
    Ok(Some(BlockOrthos { oa, ob, ga, gb, wa, wb, m, registration_s }))
}

/// The shift along the chainage (m, along B's axis) of B's ortho texture
/// beyond where the clouds' registration puts it: the median over the
/// blocks whose orthos matched of each block's median tile shift from the
/// prior, and how many blocks; `None` without such a block.
fn axial_from_orthos(
    ra: &RunDir,
    rb: &RunDir,
    blocks: &[BlockGeometry],
    reg: &tunnelrecon_change::icp::Registration,
    params: &ChangeParams,
) -> Result<Option<(f64, usize)>, SurveyError> {
    let mut d = Vec::new();
    for g in blocks {
        let Some(b) = register_block_orthos(ra, rb, g.block, reg, &params.ortho)? else { continue };
        d.extend(axial_shift_m(&b.m, b.ob.geometry.resolution_m));
    }
    Ok(tunnelrecon_geometry::stats::select_median(&mut d).map(|m| (m, d.len())))
}

/// The difference's samples: 1e-4 of A's local mean brightness.
pub use tunnelrecon_change::ortho::ORTHO_DIFF_SCALE;

/// Every block both epochs have an orthophoto of: B's registered to A's
/// (the geometric registration as the prior) and their difference written
/// (`ortho-diff-block-KK.tif`, int16 in 1e-4 of A's local mean, -32768 no
/// data; its PNG preview; `ortho-tiles-block-KK.csv`, the matched tiles).
/// A block without an ortho in either epoch is left out (`run` without its
/// ortho stage: no warning, the clouds' change is complete without it).
pub(crate) fn ortho_changes(
    dir: &Path,
    ra: &RunDir,
    rb: &RunDir,
    blocks: &[BlockGeometry],
    reg: &tunnelrecon_change::icp::Registration,
    params: &ChangeParams,
    warnings: &mut Vec<String>,
) -> Result<(Vec<OrthoChange>, Option<CracksChange>), SurveyError> {
    let p = &params.ortho;
    let mut out = Vec::new();
    // the cracks of both epochs: found once, when a block has both orthos
    let mut run_cracks: Option<(RunCracks, RunCracks)> = None;
    let mut matched = CrackMatching::default();
    let mut crack_time = 0.0;
    let mut close_up_of: Vec<CloseUpOf> = Vec::new();
    for g in blocks {
        let k = g.block;
        let Some(BlockOrthos { oa, ob, ga, gb, mut wa, mut wb, m, registration_s }) =
            register_block_orthos(ra, rb, k, reg, p)?
        else {
            continue;
        };
        let (rows, cols) = (oa.height_px as usize, oa.width_px as usize);
        if m.used == 0 {
            warnings.push(format!(
                "block {k}: no tile of the two orthophotos matched ({} tiles): no ortho difference",
                m.tiles.len()
            ));
            continue;
        }
        // the difference, a row of tiles at a time
        let tif = format!("ortho-diff-block-{k:02}.tif");
        let desc = format!(
            "{{\"block\":{k},\"unit\":\"1e-4 of epoch A's local mean brightness\",\"meaning\":\"(g B(p + s(p)) - A(p)) / m(p): epoch B's ortho registered to A's, minus A's; -32768 no data\",\"size\":\"epoch A's ortho (block-{k:02}.tif)\"}}"
        );
        let tile = 256u32;
        let mut tw = TiledTiffWriter::create(&dir.join(&tif), cols as u32, rows as u32, tile, BitDepth::I16, &desc)?;
        tw.set_nodata(i64::from(ORTHO_DIFF_NODATA));
        let (nx, ny) = tw.tiles();
        let mut preview = DifferencePreview::new(rows, cols);
        for ty in 0..ny as usize {
            let r0 = ty * tile as usize;
            let band_rows = (tile as usize).min(rows - r0);
            let d = difference_band(
                &m,
                &mut |r, c, h, w| wa.read_window(r, c, h, w),
                &mut |r, c, h, w| wb.read_window(r, c, h, w),
                r0,
                band_rows,
                cols,
            )?;
            preview.add_band(r0, &d, cols);
            for tx in 0..nx as usize {
                tw.write_tile_i16(tx as u32, ty as u32, &difference_tile_i16(&d, band_rows, cols, tx, tile as usize))?;
            }
        }
        tw.finish()?;
        // the preview: f x f means, 128 = no change, +-0.5 of the local mean to the ends, 0 no data
        let png = format!("ortho-diff-block-{k:02}.png");
        tunnelrecon_raster::write_png_gray8(
            &dir.join(&png),
            preview.width as u32,
            preview.height as u32,
            &preview.grey(),
        )?;
        let csv_name = format!("ortho-tiles-block-{k:02}.csv");
        let csv = m.tiles_csv();
        std::fs::write(dir.join(&csv_name), csv)
            .map_err(|source| SurveyError::Write { path: dir.join(&csv_name), source })?;
        // the cracks of both epochs on this block, B's in A's frame
        let t1 = std::time::Instant::now();
        if run_cracks.is_none() {
            run_cracks = Some((RunCracks::of(ra, &params.cracks)?, RunCracks::of(rb, &params.cracks)?));
        }
        if let Some((ca, cb)) = &run_cracks {
            let (dims_a, dims_b) = ([rows as f64, cols as f64], [f64::from(ob.height_px), f64::from(ob.width_px)]);
            let inside = |q: [f64; 2], d: [f64; 2]| q[0] >= 0.0 && q[1] >= 0.0 && q[0] < d[0] && q[1] < d[1];
            let to_a = |q: [f64; 2]| -> Option<[f64; 2]> { m.a_of_b(q) };
            let id = |q: [f64; 2]| Some(q);
            let ea = ca.epoch(k, &ga, &ga, &id, &|q| {
                let s = m.shift_at(q[0], q[1]);
                inside([q[0] + s[0], q[1] + s[1]], dims_b)
            });
            let eb = cb.epoch(k, &gb, &ga, &to_a, &|q| inside(q, dims_a));
            let mm = match_cracks(&ea, &eb, &params.crack_match);
            for c in &mm.changes {
                let pick = |e: &[EpochCrack], ids: &[usize]| -> Vec<Vec<[f64; 2]>> {
                    e.iter().filter(|x| ids.contains(&x.id)).map(|x| x.pixels.clone()).collect()
                };
                let centre = [0.5 * (c.pixel_box[0] + c.pixel_box[2]), 0.5 * (c.pixel_box[1] + c.pixel_box[3])];
                close_up_of.push((
                    k,
                    c.pixel_box,
                    m.shift_at(centre[0], centre[1]),
                    pick(&ea, &c.cracks_a),
                    pick(&eb, &c.cracks_b),
                ));
            }
            matched.changes.extend(mm.changes);
            matched.short_unmatched += mm.short_unmatched;
            matched.not_covered += mm.not_covered;
        }
        crack_time += t1.elapsed().as_secs_f64();
        out.push(OrthoChange {
            block: k,
            diff_tif: tif,
            diff_png: png,
            png_factor: preview.factor,
            tiles_csv: csv_name,
            width_px: cols,
            height_px: rows,
            resolution_m: oa.geometry.resolution_m,
            tiles: m.tiles.len(),
            tiles_used: m.used,
            tiles_outliers: m.outliers,
            median_shift_px: m.median_shift_px,
            median_from_prior_px: m.median_from_prior_px,
            median_from_prior_mm: m.median_from_prior_px.map(|x| x * oa.geometry.resolution_m * 1e3),
            residual_px: m.residual_px,
            median_gain: m.median_gain,
            area_above_025_pct: preview.area_above_025_pct(),
            registration_s,
        });
    }
    let Some((ca, cb)) = run_cracks else { return Ok((out, None)) };
    for (i, c) in matched.changes.iter_mut().enumerate() {
        c.change = i;
    }
    // the widths' scatter over all blocks' cracks
    tunnelrecon_change::cracks::classify(&mut matched.changes, &params.crack_match);
    // the close-ups: A's ortho at the left, B's (the same place) at the right
    let mut close_ups = Vec::new();
    for (i, (k, bx, shift, la, lb)) in close_up_of.iter().enumerate() {
        if i >= CRACK_CLOSE_UPS {
            close_ups.push(None);
            continue;
        }
        let corners = [[bx[0], bx[1]], [bx[2], bx[3]]];
        let wa = close_up_window(&corners);
        let (dr, dc) = (shift[0].round() as i64, shift[1].round() as i64);
        let wb = (wa.0 + dr, wa.1 + dc, wa.2, wa.3);
        let lb_b: Vec<Vec<[f64; 2]>> =
            lb.iter().map(|l| l.iter().map(|q| [q[0] + dr as f64, q[1] + dc as f64]).collect()).collect();
        let image = |run: &RunDir, window, lines: &[Vec<[f64; 2]>]| -> Result<(usize, usize, Vec<u8>), SurveyError> {
            let tif = run.ortho_tif(*k);
            let refs: Vec<&[[f64; 2]]> = lines.iter().map(Vec::as_slice).collect();
            TiffWindows::open(&tif)
                .and_then(|mut w| render_close_up(&mut w, window, &refs))
                .map_err(|source| SurveyError::Image { path: tif.clone(), key: "ortho", source })
        };
        let (w, h, left) = image(ra, wa, la)?;
        let (_, _, right) = image(rb, wb, &lb_b)?;
        let gap = 6usize;
        let rgb = side_by_side(&left, &right, w, h, gap);
        let name = format!("crack-change-{i:03}.png");
        tunnelrecon_raster::write_png_rgb8(&dir.join(&name), (2 * w + gap) as u32, h as u32, &rgb)?;
        close_ups.push(Some(name));
    }
    let csv = "cracks-change.csv";
    std::fs::write(dir.join(csv), cracks_change_csv(&matched))
        .map_err(|source| SurveyError::Write { path: dir.join(csv), source })?;
    let compared = |rc: &RunCracks| rc.cracks.iter().filter(|c| out.iter().any(|o| o.block == c.block)).count();
    let record = CracksChange {
        csv: csv.into(),
        source_a: ca.source.clone(),
        source_b: cb.source.clone(),
        cracks_a: compared(&ca),
        cracks_b: compared(&cb),
        tolerance_px: params.crack_match.tolerance_px,
        min_length_m: params.crack_match.min_length_m,
        changes: matched.changes,
        close_ups,
        short_unmatched: matched.short_unmatched,
        not_covered: matched.not_covered,
        time_s: crack_time,
    };
    Ok((out, Some(record)))
}

/// A crack change's close-up to draw: block, A's pixel box, the shift
/// there, A's and B's centrelines (A's ortho pixels).
type CloseUpOf = (usize, [f64; 4], [f64; 2], Vec<Vec<[f64; 2]>>, Vec<Vec<[f64; 2]>>);

/// How many crack changes get a close-up (the first, in cracks-change.csv's order).
pub const CRACK_CLOSE_UPS: usize = 32;

/// One run's cracks on its own orthophotos: `(crack, block, [row, col] per
/// vertex, width per vertex mm)`, from its cracks stage or found here.
struct RunCracks {
    source: String,
    cracks: Vec<RunCrack>,
}

struct RunCrack {
    id: usize,
    block: usize,
    pixels: Vec<[f64; 2]>,
    widths_mm: Vec<f64>,
}

impl RunCracks {
    /// The run's cracks stage's cracks.geojson if it has one, else the
    /// cracks found on its orthos with the cracks stage's code (the same
    /// blocks and order as `cracks RUN` would write).
    fn of(rd: &RunDir, p: &CracksParams) -> Result<Self, SurveyError> {
        let geojson = rd.cracks_dir().join("cracks.geojson");
        if geojson.is_file() {
            let rec: CracksRecord = tunnelrecon_rundir::read_json(&geojson, "cracks.geojson")?;
            let mut cracks = Vec::new();
            let mut surfaces = std::collections::BTreeMap::new();
            for f in rec.features {
                let q = f.properties;
                let surface = match surfaces.entry(q.block) {
                    std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                    std::collections::btree_map::Entry::Vacant(e) => e.insert(rd.ortho_surface(q.block)?),
                };
                // the widths are those of the vertices on the lining
                let mut w = q.width_per_vertex_mm.iter();
                let widths_mm = q
                    .ortho_pixels
                    .iter()
                    .map(|v| {
                        if surface.pixel_to_world(v[0], v[1]).is_some() {
                            w.next().copied().flatten().unwrap_or(f64::NAN)
                        } else {
                            f64::NAN
                        }
                    })
                    .collect();
                cracks.push(RunCrack { id: q.crack, block: q.block, pixels: q.ortho_pixels, widths_mm });
            }
            return Ok(RunCracks { source: format!("{} (its cracks stage)", geojson.display()), cracks });
        }
        let profile = rd.load_profile()?;
        let mut surfaces = Vec::new();
        for b in profile.blocks.iter().filter(|b| rd.ortho_json(b.block).is_file()) {
            surfaces.push((b.block, rd.load_ortho(b.block)?, rd.ortho_surface(b.block)?));
        }
        let (found, _) = find_cracks(rd, &surfaces, p, &|_, _, _| {})?;
        let cracks = found
            .into_iter()
            .enumerate()
            .map(|(id, c)| RunCrack { id, block: c.block, pixels: c.line.points, widths_mm: c.line.widths_mm })
            .collect();
        Ok(RunCracks {
            source: format!("found by change on {} (the cracks stage's detector)", rd.ortho_dir().display()),
            cracks,
        })
    }

    /// Block `k`'s cracks for the matching: the vertices on the lining
    /// (`own`, this epoch's ortho surface) that `to_a` maps into A's ortho,
    /// their chainage and arc on A's (`ga`), `covered` by the other's ortho.
    fn epoch(
        &self,
        k: usize,
        own: &tunnelrecon_recon::ortho_lofted::OrthoSurface,
        ga: &tunnelrecon_recon::ortho_lofted::OrthoSurface,
        to_a: &dyn Fn([f64; 2]) -> Option<[f64; 2]>,
        covered: &dyn Fn([f64; 2]) -> bool,
    ) -> Vec<EpochCrack> {
        let own_world = |q: [f64; 2]| own.pixel_to_world(q[0], q[1]);
        let arc_chainage_a = |q: [f64; 2]| ga.arc_chainage(q[0], q[1]);
        self.cracks
            .iter()
            .filter(|c| c.block == k)
            .filter_map(|c| {
                EpochCrack::in_a(c.id, k, &c.pixels, &c.widths_mm, &own_world, to_a, &arc_chainage_a, covered)
            })
            .collect()
    }
}

fn cracks_change_csv(m: &CrackMatching) -> String {
    let f = |v: f64, d: usize| if v.is_finite() { format!("{v:.d$}") } else { String::new() };
    let ids = |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join(";");
    let mut s = String::from(
        "change,block,status,cracks_a,cracks_b,length_a_m,length_b_m,length_change_mm,new_length_mm,new_chainage0_m,new_chainage1_m,new_arc0_m,new_arc1_m,gone_length_mm,width_a_mm,width_b_mm,width_change_mm,width_change_sd_mm,width_change_uncertainty_mm,width_pairs,chainage_m,arc_m\n",
    );
    for c in &m.changes {
        let part = |p: &Option<tunnelrecon_change::cracks::CrackPart>| match p {
            Some(p) => [p.length_m * 1e3, p.chainage_m[0], p.chainage_m[1], p.arc_m[0], p.arc_m[1]],
            None => [f64::NAN; 5],
        };
        let (n, g) = (part(&c.new_part), part(&c.gone_part));
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            c.change,
            c.block,
            c.status.name(),
            ids(&c.cracks_a),
            ids(&c.cracks_b),
            f(c.length_a_m, 5),
            f(c.length_b_m, 5),
            f(c.length_change_m * 1e3, 2),
            f(n[0], 2),
            f(n[1], 4),
            f(n[2], 4),
            f(n[3], 4),
            f(n[4], 4),
            f(g[0], 2),
            f(c.width_a_mm, 3),
            f(c.width_b_mm, 3),
            f(c.width_change_mm, 3),
            f(c.width_change_sd_mm, 3),
            f(c.width_change_uncertainty_mm, 3),
            c.width_pairs,
            f(c.centre_m[0], 4),
            f(c.centre_m[1], 4)
        );
    }
    s
}

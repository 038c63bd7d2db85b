//! The `reconstruct` stage of whole-run images, and the compare stage's
//! sample of their block clouds (docs/trajectory.md, "Reconstructing
//! whole-run images"): every image mapped once (the keyed form on the
//! lining swept along the centre line, [`WholeRunImage::mapping`]), each
//! scan line given the chainage of its middle pixel's point on the centre
//! line, and each block's cloud made of the lines of each image whose
//! middle pixel falls in the block; the rows each image keeps in a block's
//! cloud are stitched on the pixels' arcs at its middle scan line in the
//! block (the arcs of the swept lining's profile, counter-clockwise from
//! the invert, as a block image's).

use crate::calibrate_stage::image_size;
use crate::output::ensure_dir;
use crate::recon_stage::{drop_misses, extras, seams_record, ReconSummary};
use crate::rundir::BlockGeometry;
use crate::whole_run::{SweptLining, WholeRunImage};
use crate::{Image, Survey, SurveyError};
use rayon::prelude::*;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_cloud::{create, PointChunk, WriteOptions};
use tunnelrecon_geometry::lining::LiningSurface;
use tunnelrecon_geometry::v3::{norm, sub};
use tunnelrecon_geometry::P3;
use tunnelrecon_raster::read_tiff;
use tunnelrecon_recon::intensity::Normaliser;
use tunnelrecon_recon::stitch::{assign_arcs, Assignment, PixelArcs};
use tunnelrecon_recon::ImageMapping;
use tunnelrecon_rundir::{RunDir, SeamsRecord, SCHEMA_VERSION};

/// Scan lines per band written at once (as the block images' reconstruct).
const BAND: u32 = 256;

/// A run's whole-run images, mapped, with every scan line's chainage.
pub struct WholeRunBlocks<'a> {
    /// the survey's whole-run images
    pub images: Vec<&'a Image>,
    /// their mappings
    pub maps: Vec<ImageMapping>,
    /// per image, the chainage of every scan line's middle pixel on the
    /// centre line (NaN where its ray misses)
    pub chainage: Vec<Vec<f64>>,
    /// the calibrated images (camera, per-line poses), as `images`
    pub calibrated: Vec<WholeRunImage>,
    lining: Arc<SweptLining>,
    geoms: Vec<BlockGeometry>,
    block_length_m: f64,
}

/// One block's stitching of the whole-run images.
pub struct BlockStitching {
    /// per image, the lines in the block
    pub lines: Vec<Range<u32>>,
    /// the assignment of arcs to images (clipped to the lining above its floor)
    pub assignment: Assignment,
    /// per image, the rows it keeps in the block cloud
    pub owned: Vec<Vec<bool>>,
}

impl<'a> WholeRunBlocks<'a> {
    /// Map every whole-run image of `survey` (or only `only_image`) with
    /// the run's outputs in `out_dir` (profile.json, the sensor files).
    ///
    /// # Errors
    /// A missing or uncalibrated sensor file, no lining, a first line whose
    /// rays miss the lining.
    pub fn load(survey: &'a Survey, out_dir: &Path, only_image: Option<&str>) -> Result<Self, SurveyError> {
        let lining = Arc::new(SweptLining::of_run(out_dir)?);
        let images: Vec<&Image> =
            survey.images.iter().filter(|i| i.whole_run.is_some() && only_image.is_none_or(|id| id == i.id)).collect();
        let mut maps = Vec::with_capacity(images.len());
        let mut chainage = Vec::with_capacity(images.len());
        let mut calibrated = Vec::with_capacity(images.len());
        for im in &images {
            let img = WholeRunImage::load(out_dir, &im.id, lining.clone())?;
            let map = img.mapping()?;
            let lines = image_size(survey, im)?.width;
            let mid = map.pixels / 2;
            let c: Vec<f64> = (0..lines)
                .into_par_iter()
                .map(|k| {
                    let p = map.world(mid, k);
                    if p[0].is_nan() {
                        return f64::NAN;
                    }
                    lining.surface_from_world(p).map_or(f64::NAN, |s| s.chainage_m)
                })
                .collect();
            maps.push(map);
            chainage.push(c);
            calibrated.push(img);
        }
        Ok(WholeRunBlocks {
            images,
            maps,
            chainage,
            calibrated,
            lining,
            geoms: crate::rundir::load_blocks(out_dir)?,
            block_length_m: survey.profile.block_length_m,
        })
    }

    /// The run's lining swept along its centre line.
    pub fn lining(&self) -> &Arc<SweptLining> {
        &self.lining
    }

    /// Block `b`'s geometry from profile.json, when profiled.
    pub fn geometry(&self, b: usize) -> Option<&BlockGeometry> {
        self.geoms.iter().find(|g| g.block == b)
    }

    /// The profiled blocks some image's lines fall in, increasing.
    pub fn blocks(&self) -> Vec<usize> {
        let mut b: Vec<usize> = self
            .geoms
            .iter()
            .map(|g| g.block)
            .filter(|&b| (0..self.images.len()).any(|m| !self.lines_in(m, b).is_empty()))
            .collect();
        b.sort_unstable();
        b
    }

    /// The lines of image `m` whose middle pixel falls in block `b` (the
    /// first to the last such line: the vehicle drives one way).
    pub fn lines_in(&self, m: usize, b: usize) -> Range<u32> {
        let (lo, hi) = (b as f64 * self.block_length_m, (b + 1) as f64 * self.block_length_m);
        let inside = |c: &f64| *c >= lo && *c < hi;
        let c = &self.chainage[m];
        match (c.iter().position(inside), c.iter().rposition(inside)) {
            (Some(a), Some(z)) => a as u32..z as u32 + 1,
            _ => 0..0,
        }
    }

    /// Every pixel's arc on the swept lining at scan line `k` of image `m`
    /// and its footprint along the arc (half the distance between its
    /// neighbours' points; NaN where a ray misses).
    fn arcs_at(&self, m: usize, k: u32) -> (Vec<f64>, Vec<f64>) {
        let map = &self.maps[m];
        let n = map.pixels;
        let pts: Vec<P3> = (0..n).map(|i| map.world(i, k)).collect();
        let arcs = pts
            .iter()
            .map(|p| {
                if p[0].is_nan() {
                    return f64::NAN;
                }
                self.lining.surface_from_world(*p).map_or(f64::NAN, |s| s.arc_m)
            })
            .collect();
        let last = pts.len().saturating_sub(1);
        let fp = (0..pts.len())
            .map(|i| {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(last));
                norm(sub(pts[b], pts[a])) / (b - a).max(1) as f64
            })
            .collect();
        (arcs, fp)
    }

    /// The arc range above the lining's floor of block `b`, when known.
    fn floor_range(&self, b: usize) -> Option<(f64, f64)> {
        self.geoms.iter().find(|g| g.block == b).and_then(BlockGeometry::lining_arc_m)
    }

    /// The stitching of block `b`: each image's arcs at its middle line in
    /// the block, assigned as a block's images are (`recon::stitch`).
    pub fn stitching(&self, b: usize) -> BlockStitching {
        let lines: Vec<Range<u32>> = (0..self.images.len()).map(|m| self.lines_in(m, b)).collect();
        let at: Vec<(Vec<f64>, Vec<f64>)> = lines
            .iter()
            .enumerate()
            .map(|(m, r)| {
                if r.is_empty() {
                    (vec![f64::NAN; self.maps[m].pixels as usize], vec![f64::NAN; self.maps[m].pixels as usize])
                } else {
                    self.arcs_at(m, (r.start + r.end) / 2)
                }
            })
            .collect();
        let arcs: Vec<PixelArcs> = at.iter().map(|(a, f)| PixelArcs { arc_m: a, footprint_m: f }).collect();
        let mut assignment = assign_arcs(&arcs, 0.001);
        if let Some((lo, hi)) = self.floor_range(b) {
            assignment.clip(lo, hi);
        }
        let owned = at
            .iter()
            .enumerate()
            .map(|(m, (a, _))| a.iter().map(|&s| s.is_finite() && assignment.owns(m, s)).collect())
            .collect();
        BlockStitching { lines, assignment, owned }
    }

    /// The rows of image `m` on the lining above its floor at scan line `k`.
    fn lining_rows(&self, m: usize, k: u32) -> Vec<bool> {
        let (arcs, _) = self.arcs_at(m, k);
        let c = self.chainage[m].get(k as usize).copied().unwrap_or(f64::NAN);
        let range =
            if c.is_finite() { self.floor_range((c / self.block_length_m).floor().max(0.0) as usize) } else { None };
        arcs.iter().map(|&s| s.is_finite() && range.is_none_or(|(lo, hi)| s >= lo && s <= hi)).collect()
    }

    /// Block `b`'s stitched reconstruction sampled every `spacing_m` or so
    /// (every n-th pixel of every n-th line, n = spacing / the lines' mean
    /// step): the block cloud's points, for the comparison.
    pub fn sample(&self, b: usize, spacing_m: f64) -> Vec<P3> {
        let st = self.stitching(b);
        let mut pts = Vec::new();
        let (mut chunk, mut rows, mut cols) = (PointChunk::default(), Vec::new(), Vec::new());
        for (m, r) in st.lines.iter().enumerate() {
            if r.len() < 2 {
                continue;
            }
            let c = &self.chainage[m];
            let step = ((c[r.end as usize - 1] - c[r.start as usize]) / (r.len() - 1) as f64).abs();
            let every = ((spacing_m / step.max(1e-6)).round() as u32).max(1);
            let owned = &st.owned[m];
            self.maps[m].fill(
                r.start,
                r.end,
                every,
                &|i| owned[i as usize],
                false,
                &|_, _| 0,
                &mut chunk,
                &mut rows,
                &mut cols,
            );
            pts.extend((0..chunk.len()).map(|i| chunk.point(i)).filter(|p| p[0].is_finite()));
        }
        pts
    }
}

/// `reconstruct` of a survey's whole-run images: each image's cloud (every
/// line, the rows on the lining above its floor) and, unless `only_image`,
/// each block's stitched cloud with its seams (`--block`: that block's).
///
/// # Errors
/// As [`crate::recon_stage::reconstruct`].
pub fn reconstruct(
    survey: &Survey,
    out_dir: &Path,
    only_image: Option<&str>,
    only_block: Option<usize>,
    progress: &(dyn Fn(&str, u64, u64) + Sync),
) -> Result<ReconSummary, SurveyError> {
    let clouds = out_dir.join("clouds");
    ensure_dir(&clouds)?;
    let ext = survey.output.format.ext();
    let every = survey.output.every;
    let wr = WholeRunBlocks::load(survey, out_dir, only_image)?;
    let mut summary = ReconSummary { images: Vec::new(), blocks: Vec::new() };
    let rasters = wr
        .images
        .iter()
        .map(|im| {
            let r = read_tiff(&im.file)?;
            let n = Normaliser::new(&r, survey.output.flatten_illumination);
            Ok((r, n))
        })
        .collect::<Result<Vec<_>, SurveyError>>()?;
    let (mut chunk, mut rows, mut cols) = (PointChunk::default(), Vec::new(), Vec::new());
    // each image's cloud, band by band, the rows on the lining at the band's middle line
    if only_block.is_none() {
        for (m, im) in wr.images.iter().enumerate() {
            let (raster, norm) = &rasters[m];
            let intensity = |i: u32, k: u32| norm.value(raster, i, k);
            let lines = raster.width;
            let path = clouds.join(format!("{}.{ext}", im.id));
            let mut w = create(&path, WriteOptions { extras: extras(wr.maps[m].pixels), ..Default::default() })?;
            let mut n = 0u64;
            let mut k0 = 0;
            while k0 < lines {
                let k1 = (k0 + BAND).min(lines);
                let keep = wr.lining_rows(m, (k0 + k1) / 2);
                let map = &wr.maps[m];
                map.fill(k0, k1, every, &|i| keep[i as usize], false, &intensity, &mut chunk, &mut rows, &mut cols);
                drop_misses(map, &mut chunk, &mut rows, &mut cols);
                n += chunk.len() as u64;
                w.write(&chunk, &[&rows, &cols])?;
                progress(&im.id, k1 as u64, lines as u64);
                k0 = k1;
            }
            w.finish()?;
            tracing::info!(image = %im.id, points = n, "reconstruct: whole-run image cloud written");
            summary.images.push((im.id.clone(), path, n));
        }
    }
    if only_image.is_some() {
        return Ok(summary);
    }
    let max_pixels = wr.maps.iter().map(|m| m.pixels).max().unwrap_or(0);
    for b in wr.blocks().into_iter().filter(|b| only_block.is_none_or(|k| k == *b)) {
        let st = wr.stitching(b);
        let path = clouds.join(format!("block-{b:02}.{ext}"));
        let mut w = create(&path, WriteOptions { extras: extras(max_pixels), ..Default::default() })?;
        let mut points = 0u64;
        for (m, r) in st.lines.iter().enumerate() {
            let (raster, norm) = &rasters[m];
            let intensity = |i: u32, k: u32| norm.value(raster, i, k);
            let owned = &st.owned[m];
            let map = &wr.maps[m];
            let mut k0 = r.start;
            while k0 < r.end {
                let k1 = (k0 + BAND).min(r.end);
                map.fill(k0, k1, every, &|i| owned[i as usize], false, &intensity, &mut chunk, &mut rows, &mut cols);
                drop_misses(map, &mut chunk, &mut rows, &mut cols);
                points += chunk.len() as u64;
                w.write(&chunk, &[&rows, &cols])?;
                k0 = k1;
            }
        }
        w.finish()?;
        progress(&format!("block {b}"), 1, 1);
        let images: Vec<&Image> = wr.images.clone();
        let (intervals, seams) = seams_record(&images, &st.assignment);
        RunDir::new(out_dir).save_seams(&SeamsRecord {
            schema_version: SCHEMA_VERSION,
            block: b,
            images: images.iter().map(|i| i.id.clone()).collect(),
            arc_convention: "arc length (m) along the lining swept along the centre line (the profile at each point's own chainage), counter-clockwise from its bottom; each whole-run image's rows owned by their arcs at its middle scan line in the block; the block's lines of each image: those whose middle pixel's chainage falls in the block".into(),
            intervals,
            seams,
            points,
            along_chainage: Vec::new(),
        })?;
        tracing::info!(block = b, points, "reconstruct: whole-run block cloud written");
        summary.blocks.push((b, path, points, st.assignment));
    }
    Ok(summary)
}

//! The `reconstruct` and `ortho` stages: per-image clouds, stitched block
//! clouds with their seams, developed orthophotos with their sidecars.

use crate::calibrate_stage::image_size;
use crate::mapping::{image_mapping, load_sensor};
use crate::output::ensure_dir;
use crate::{Image, Survey, SurveyError};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tunnelrecon_cloud::{create, ExtraDim, ExtraType, PointChunk, WriteOptions};
use tunnelrecon_geometry::Lofted;
use tunnelrecon_raster::{read_tiff, write_png_gray8, BitDepth};
use tunnelrecon_recon::intensity::Normaliser;
use tunnelrecon_recon::ortho::{render, OrthoGeometry, OrthoParams};
use tunnelrecon_recon::ortho_lofted::{
    assign_along, chainage_extent, render_lofted, DevelopedSection, SectionView, KNOT_STEP_M,
};
use tunnelrecon_recon::stitch::{assign, AlongAssignment, Assignment};
use tunnelrecon_recon::{ImageMapping, Sensor};
use tunnelrecon_rundir::{
    OrthoLining, OrthoRecord, OrthoSeam, OrthoSeamsAt, RunDir, SeamInterval, SeamRecord, SeamsAt, SeamsRecord,
    SCHEMA_VERSION,
};

/// What `reconstruct` wrote.
#[derive(Debug, Clone)]
pub struct ReconSummary {
    /// per-image clouds and their point counts
    pub images: Vec<(String, PathBuf, u64)>,
    /// block clouds, their point counts and seams
    pub blocks: Vec<(usize, PathBuf, u64, Assignment)>,
}

pub(crate) fn extras(pixels: u32) -> Vec<ExtraDim> {
    vec![
        ExtraDim::new("image_row", if pixels <= 65535 { ExtraType::U16 } else { ExtraType::U32 }, "sensor pixel i"),
        ExtraDim::new("image_col", ExtraType::U32, "scan line k"),
    ]
}

fn block_images<'a>(
    survey: &'a Survey,
    only_image: Option<&str>,
    only_block: Option<usize>,
) -> Result<Vec<(usize, Vec<&'a Image>)>, SurveyError> {
    if let Some(id) = only_image {
        if !survey.images.iter().any(|i| i.id == id) {
            return Err(SurveyError::NotInSurvey {
                path: survey.path.clone(),
                key: "--image".into(),
                what: "image",
                id: id.to_string(),
                known: survey.images.iter().map(|i| i.id.clone()).collect(),
            });
        }
    }
    // the images of one block (a survey with whole-run images is refused at the stage's start)
    let mut blocks: Vec<usize> = survey.images.iter().filter_map(|i| i.block).collect();
    blocks.sort();
    blocks.dedup();
    Ok(blocks
        .into_iter()
        .filter(|b| only_block.is_none_or(|k| k == *b))
        .map(|b| {
            (b, survey.images.iter().filter(|i| i.block == Some(b) && only_image.is_none_or(|id| id == i.id)).collect())
        })
        .filter(|(_, v): &(usize, Vec<&Image>)| !v.is_empty())
        .collect())
}

/// The stitching of a block's images, kept above the lining's floor (the
/// road, kerbs and drains below it are no lining to map pixels onto).
fn stitched(
    out_dir: &Path,
    block: usize,
    maps: &[ImageMapping],
) -> Result<(Assignment, Option<(f64, f64)>), SurveyError> {
    let mut asg = assign(&maps.iter().collect::<Vec<_>>(), 0.001);
    let range = crate::rundir::load_blocks(out_dir)?.iter().find(|b| b.block == block).and_then(|b| b.lining_arc_m());
    if let Some((lo, hi)) = range {
        asg.clip(lo, hi);
    }
    Ok((asg, range))
}

/// The stitching of a block on its lofted (measured) lining: assignments
/// at knots along the chainage of the images' scan lines within the block.
struct AlongStitching {
    along: AlongAssignment,
    lining: Arc<Lofted>,
}

/// The lofted lining of `block` and its stitching, `None` for the ellipse
/// model.
fn stitched_along(
    survey: &Survey,
    out_dir: &Path,
    block: usize,
    images: &[&Image],
    sensors: &[Sensor],
    geoms: &[crate::rundir::BlockGeometry],
) -> Result<Option<AlongStitching>, SurveyError> {
    let Some(g) = geoms.iter().find(|g| g.block == block) else { return Ok(None) };
    let Some(lining) = g.measured(&RunDir::new(out_dir).profile_json())? else { return Ok(None) };
    let views = section_views(survey, images, sensors)?;
    let bl = survey.profile.block_length_m;
    let range = chainage_extent(&views, [block as f64 * bl, (block + 1) as f64 * bl])?;
    let along = assign_along(&views, lining, range, g.lining_floor_y_m);
    Ok(Some(AlongStitching { along, lining: lining.clone() }))
}

fn section_views<'a>(
    survey: &Survey,
    images: &[&Image],
    sensors: &'a [Sensor],
) -> Result<Vec<SectionView<'a>>, SurveyError> {
    images
        .iter()
        .zip(sensors)
        .map(|(im, s)| Ok(SectionView { sensor: s, lines: image_size(survey, im)?.width }))
        .collect()
}

impl AlongStitching {
    /// The rows image `m` keeps in the block cloud for scan lines `k0..k1`:
    /// its own at the lines' middle chainage.
    fn owned(&self, m: usize, sensor: &Sensor, lines: u32, k0: u32, k1: u32) -> Vec<bool> {
        let c = sensor.chainage_of_line(0.5 * (k0 as f64 + k1 as f64 - 1.0));
        let n = sensor.camera.pixels as usize;
        let (Some(asg), Some(sec)) = (self.along.at(c), DevelopedSection::of(&self.lining, c)) else {
            return vec![false; n];
        };
        SectionView { sensor, lines }.developed_arcs(&sec).iter().map(|&u| u.is_finite() && asg.owns(m, u)).collect()
    }
    /// The knot nearest chainage `c_m`.
    fn nearest(&self, c_m: f64) -> Option<&(f64, Assignment)> {
        self.along.knots.iter().min_by(|a, b| (a.0 - c_m).abs().total_cmp(&(b.0 - c_m).abs()))
    }
}

pub(crate) fn seams_record(images: &[&Image], asg: &Assignment) -> (Vec<SeamInterval>, Vec<SeamRecord>) {
    (
        asg.intervals
            .iter()
            .map(|(lo, hi, m)| SeamInterval { arc_from_m: *lo, arc_to_m: *hi, image: images[*m].id.clone() })
            .collect(),
        asg.seams
            .iter()
            .map(|s| SeamRecord {
                arc_m: s.arc_m,
                below: images[s.below].id.clone(),
                above: images[s.above].id.clone(),
                footprint_below_m: s.footprint_below_m,
                footprint_above_m: s.footprint_above_m,
            })
            .collect(),
    )
}

/// Drop the points of pixels whose ray passes an open lining's feet on
/// their scan line (NaN: the feet move along a measured lining); the
/// ellipse's linear mapping has none.
pub(crate) fn drop_misses(map: &ImageMapping, chunk: &mut PointChunk, rows: &mut Vec<f64>, cols: &mut Vec<f64>) {
    if map.is_linear() || chunk.x.iter().all(|x| x.is_finite()) {
        return;
    }
    let keep: Vec<bool> = chunk.x.iter().map(|x| x.is_finite()).collect();
    chunk.retain_mask(&keep);
    for v in [rows, cols] {
        let mut k = keep.iter();
        v.retain(|_| k.next().copied().unwrap_or(false));
    }
}

/// Whole-run images are reconstructed (and compared) on their own: a
/// survey that also has images of one block, or asks for block-frame
/// coordinates (`output.local_frame`), is refused by name for `what`.
pub(crate) fn refuse_mixed_or_local(survey: &Survey, what: &str) -> Result<(), SurveyError> {
    if let Some(im) = survey.images.iter().find(|i| i.whole_run.is_none()) {
        return Err(SurveyError::WholeRunNotBuilt {
            file: survey.path.clone(),
            image: im.id.clone(),
            what: format!(
                "{what} of a survey mixing whole-run images and images of one block (here image {} of block {})",
                im.id,
                im.block.unwrap_or(0)
            ),
        });
    }
    if survey.output.local_frame {
        let im = survey.images.iter().find(|i| i.whole_run.is_some()).map_or(String::new(), |i| i.id.clone());
        return Err(SurveyError::WholeRunNotBuilt {
            file: survey.path.clone(),
            image: im,
            what: format!("{what} with `output.local_frame = true` (block coordinates of a whole-run image's points)"),
        });
    }
    Ok(())
}

/// Run `reconstruct`: every pixel of every image (or `--image`, `--block`)
/// that sees the lining above its floor to a cloud, and the stitched block
/// clouds (when all images of a block are done).
///
/// # Errors
/// Missing sensor files or images, unreadable TIFFs, rays that miss, writing.
pub fn reconstruct(
    survey: &Survey,
    out_dir: &Path,
    only_image: Option<&str>,
    only_block: Option<usize>,
    progress: &(dyn Fn(&str, u64, u64) + Sync),
) -> Result<ReconSummary, SurveyError> {
    if survey.output.format == crate::config::CloudFormat::None {
        return Err(SurveyError::StageNeeds {
            path: survey.path.clone(),
            stage: tunnelrecon_rundir::Stage::Reconstruct,
            key: "output.format".into(),
            found: "\"none\" (clouds are off for this survey)".into(),
            needs: "a cloud format: set laz, las, ply or xyz".into(),
        });
    }
    if survey.has_whole_run_images() {
        refuse_mixed_or_local(survey, "the reconstruct stage")?;
        return crate::whole_run_stage::reconstruct(survey, out_dir, only_image, only_block, progress);
    }
    let clouds = out_dir.join("clouds");
    ensure_dir(&clouds)?;
    let ext = survey.output.format.ext();
    let every = survey.output.every;
    let local = survey.output.local_frame;
    let mut summary = ReconSummary { images: Vec::new(), blocks: Vec::new() };
    let geoms = crate::rundir::load_blocks(out_dir)?;
    for (block, images) in block_images(survey, only_image, only_block)? {
        let sensors: Vec<Sensor> = images.iter().map(|im| load_sensor(out_dir, &im.id)).collect::<Result<_, _>>()?;
        let maps: Vec<ImageMapping> = sensors
            .iter()
            .zip(&images)
            .map(|(s, _)| image_mapping(out_dir, s, block, &geoms))
            .collect::<Result<_, _>>()?;
        // a block cloud only when every image of the block is here
        let whole_block =
            only_image.is_none() && images.len() == survey.images.iter().filter(|i| i.block == Some(block)).count();
        let (asg, lining) = stitched(out_dir, block, &maps)?;
        let along = stitched_along(survey, out_dir, block, &images, &sensors, &geoms)?;
        // a measured lining's arcs are its own (every hit on the open curve
        // is lining, foot to foot; a pixel past the feet is NaN), the
        // ellipse's are cut at the lining's floor
        let on_lining = |s: f64| {
            if along.is_some() {
                s.is_finite()
            } else {
                lining.is_none_or(|(lo, hi)| s >= lo && s <= hi)
            }
        };
        let block_path = clouds.join(format!("block-{block:02}.{ext}"));
        let max_pixels = images.iter().map(|im| survey.cameras[&im.camera].pixels).max().unwrap_or(0);
        let mut block_writer = if whole_block {
            Some(create(&block_path, WriteOptions { extras: extras(max_pixels), ..Default::default() })?)
        } else {
            None
        };
        let mut block_points = 0u64;
        for (m, im) in images.iter().enumerate() {
            let info = image_size(survey, im)?;
            let (pixels, lines) = (info.height, info.width);
            let raster = read_tiff(&im.file)?;
            let norm = Normaliser::new(&raster, survey.output.flatten_illumination);
            let path = clouds.join(format!("{}.{ext}", im.id));
            let mut w = create(&path, WriteOptions { extras: extras(pixels), ..Default::default() })?;
            let map = &maps[m];
            let (mut chunk, mut rows, mut cols) = (PointChunk::default(), Vec::new(), Vec::new());
            let (mut bchunk, mut brows, mut bcols) = (PointChunk::default(), Vec::new(), Vec::new());
            let intensity = |i: u32, k: u32| norm.value(&raster, i, k);
            let mut owned: Vec<bool> = (0..pixels).map(|i| asg.owns(m, map.arc_m[i as usize])).collect();
            let lining_rows: Vec<bool> = (0..pixels).map(|i| on_lining(map.arc_m[i as usize])).collect();
            let total = lines as u64;
            let mut n = 0u64;
            let band = 256u32;
            let mut k0 = 0;
            while k0 < lines {
                let k1 = (k0 + band).min(lines);
                map.fill(
                    k0,
                    k1,
                    every,
                    &|i| lining_rows[i as usize],
                    local,
                    &intensity,
                    &mut chunk,
                    &mut rows,
                    &mut cols,
                );
                drop_misses(map, &mut chunk, &mut rows, &mut cols);
                n += chunk.len() as u64;
                // the image cloud and the block cloud compress side by side:
                // each writer has serial parts (its header statistics) the
                // other's compression fills
                match block_writer.as_mut() {
                    Some(bw) => {
                        if let Some(a) = &along {
                            owned = a.owned(m, &sensors[m], lines, k0, k1);
                        }
                        map.fill(
                            k0,
                            k1,
                            every,
                            &|i| owned[i as usize],
                            local,
                            &intensity,
                            &mut bchunk,
                            &mut brows,
                            &mut bcols,
                        );
                        drop_misses(map, &mut bchunk, &mut brows, &mut bcols);
                        block_points += bchunk.len() as u64;
                        let (a, b) =
                            rayon::join(|| w.write(&chunk, &[&rows, &cols]), || bw.write(&bchunk, &[&brows, &bcols]));
                        a?;
                        b?;
                    }
                    None => w.write(&chunk, &[&rows, &cols])?,
                }
                progress(&im.id, k1 as u64, total);
                k0 = k1;
            }
            w.finish()?;
            tracing::info!(image = %im.id, points = n, "reconstruct: image cloud written");
            summary.images.push((im.id.clone(), path, n));
        }
        if let Some(bw) = block_writer {
            bw.finish()?;
            let (mid_asg, convention, along_chainage) = match &along {
                None => (
                    asg.clone(),
                    "arc length (m) along the block's representative ellipse, counter-clockwise from its bottom"
                        .to_string(),
                    Vec::new(),
                ),
                Some(a) => {
                    let bl = survey.profile.block_length_m;
                    let mid = a.nearest((block as f64 + 0.5) * bl).map_or_else(|| asg.clone(), |k| k.1.clone());
                    let knots = a
                        .along
                        .knots
                        .iter()
                        .map(|(c, k)| {
                            let (intervals, seams) = seams_record(&images, k);
                            SeamsAt { chainage_m: *c, intervals, seams }
                        })
                        .collect();
                    (mid, format!("developed arc (m) along each section's own curve of the lofted lining, counter-clockwise from its crown (where the curve crosses the vertical through the axis); the stitching at knots every {KNOT_STEP_M} m in along_chainage, intervals and seams here are the knot nearest the block's middle"), knots)
                }
            };
            let (intervals, seam_list) = seams_record(&images, &mid_asg);
            let seams = SeamsRecord {
                schema_version: SCHEMA_VERSION,
                block,
                images: images.iter().map(|i| i.id.clone()).collect(),
                arc_convention: convention,
                intervals,
                seams: seam_list,
                points: block_points,
                along_chainage,
            };
            RunDir::new(out_dir).save_seams(&seams)?;
            summary.blocks.push((block, block_path, block_points, asg));
        }
    }
    Ok(summary)
}

/// The stitched reconstruction of a block sampled every `spacing_m` or so
/// (every n-th sensor pixel of every n-th scan line, n = spacing / line
/// step): the same points the block cloud holds, from the calibrated sensors
/// alone (no image, no decoding of the written cloud), for the comparison.
///
/// # Errors
/// Missing sensor files; rays that miss.
pub fn block_sample(
    survey: &Survey,
    out_dir: &Path,
    block: usize,
    spacing_m: f64,
) -> Result<Vec<[f64; 3]>, SurveyError> {
    let images: Vec<&Image> = survey.images.iter().filter(|i| i.block == Some(block)).collect();
    let sensors: Vec<Sensor> = images.iter().map(|im| load_sensor(out_dir, &im.id)).collect::<Result<_, _>>()?;
    let geoms = crate::rundir::load_blocks(out_dir)?;
    let maps: Vec<ImageMapping> =
        sensors.iter().zip(&images).map(|(s, _)| image_mapping(out_dir, s, block, &geoms)).collect::<Result<_, _>>()?;
    let (asg, _) = stitched(out_dir, block, &maps)?;
    let along = stitched_along(survey, out_dir, block, &images, &sensors, &geoms)?;
    let mut pts = Vec::new();
    let (mut chunk, mut rows, mut cols) = (PointChunk::default(), Vec::new(), Vec::new());
    for (m, (im, s)) in images.iter().zip(&sensors).enumerate() {
        let every = ((spacing_m / s.line_step_m.abs()).round() as u32).max(1);
        let map = &maps[m];
        let lines = image_size(survey, im)?.width;
        match &along {
            None => {
                let owned: Vec<bool> = (0..map.pixels).map(|i| asg.owns(m, map.arc_m[i as usize])).collect();
                map.fill(0, lines, every, &|i| owned[i as usize], false, &|_, _| 0, &mut chunk, &mut rows, &mut cols);
                pts.extend((0..chunk.len()).map(|i| chunk.point(i)));
            }
            Some(a) => {
                // the bands of reconstruct, each with its own rows
                let band = 256u32;
                let mut k0 = 0;
                while k0 < lines {
                    let k1 = (k0 + band).min(lines);
                    let owned = a.owned(m, s, lines, k0, k1);
                    map.fill(k0, k1, every, &|i| owned[i as usize], false, &|_, _| 0, &mut chunk, &mut rows, &mut cols);
                    pts.extend((0..chunk.len()).map(|i| chunk.point(i)));
                    k0 = k1;
                }
            }
        }
    }
    Ok(pts)
}

/// One orthophoto written by [`ortho`].
#[derive(Debug, Clone)]
pub struct OrthoOutput {
    /// block index
    pub block: usize,
    /// the TIFF
    pub path: PathBuf,
    /// its geometry (pixel <-> arc, chainage <-> world)
    pub geometry: OrthoGeometry,
    /// columns
    pub width: u32,
    /// rows
    pub height: u32,
}

/// Run `ortho` for every block with images (or `--block`).
///
/// # Errors
/// Missing sensor files or images, unreadable TIFFs, writing.
pub fn ortho(
    survey: &Survey,
    out_dir: &Path,
    only_block: Option<usize>,
    progress: &(dyn Fn(usize, u32, u32) + Sync),
) -> Result<Vec<OrthoOutput>, SurveyError> {
    if survey.has_whole_run_images() {
        refuse_mixed_or_local(survey, "the ortho stage")?;
        return crate::whole_run_ortho::ortho(survey, out_dir, only_block, progress);
    }
    let dir = out_dir.join("ortho");
    ensure_dir(&dir)?;
    let res = survey.output.ortho_resolution_m;
    let mut out = Vec::new();
    let geoms = crate::rundir::load_blocks(out_dir)?;
    for (block, images) in block_images(survey, None, only_block)? {
        let sensors: Vec<Sensor> = images.iter().map(|im| load_sensor(out_dir, &im.id)).collect::<Result<_, _>>()?;
        let maps: Vec<ImageMapping> = sensors
            .iter()
            .zip(&images)
            .map(|(s, _)| image_mapping(out_dir, s, block, &geoms))
            .collect::<Result<_, _>>()?;
        let mut bits = 8;
        let mut lines = Vec::with_capacity(images.len());
        for im in &images {
            let info = image_size(survey, im)?;
            lines.push(info.width);
            bits = bits.max(info.bits);
        }
        let bl = survey.profile.block_length_m;
        let sref: Vec<&Sensor> = sensors.iter().collect();
        let bit_depth = if bits == 16 { BitDepth::U16 } else { BitDepth::U8 };
        if let Some(a) = stitched_along(survey, out_dir, block, &images, &sensors, &geoms)? {
            let o = ortho_lofted(survey, out_dir, block, &images, &sensors, &a, bits, bit_depth, progress)?;
            write_overview(&o.path)?;
            out.push(o);
            continue;
        }
        let (asg, _) = stitched(out_dir, block, &maps)?;
        let params =
            OrthoParams::covering(&sref, &maps, &lines, [block as f64 * bl, (block + 1) as f64 * bl], res, bit_depth)?;
        let (c0, a0, width, height) = (params.chainage_origin_m, params.arc_origin_m, params.width, params.height);
        let tif = dir.join(format!("block-{block:02}.tif"));
        let files: Vec<PathBuf> = images.iter().map(|i| i.file.clone()).collect();
        let load = |m: usize| read_tiff(&files[m]).map_err(tunnelrecon_recon::ReconError::from);
        let r = render(&tif, &sref, &asg, &params, &load, &|done, total| progress(block, done, total))?;
        let png = dir.join(format!("block-{block:02}-preview.png"));
        write_png_gray8(&png, r.preview_width, r.preview_height, &r.preview)?;
        let geom = OrthoGeometry {
            resolution_m: res,
            chainage_origin_m: c0,
            arc_origin_m: a0,
            profile: sensors[0].profile.clone(),
            frame: sensors[0].frame,
        };
        let side = OrthoRecord {
            schema_version: SCHEMA_VERSION,
            block,
            file: format!("block-{block:02}.tif"),
            preview: format!("block-{block:02}-preview.png"),
            width_px: width,
            height_px: height,
            bit_depth: u32::from(bits),
            geometry: geom.clone(),
            arc_direction: -1,
            pixel_to_arc_chainage: "at pixel centres: s = arc_origin_m - (row + 0.5) * resolution_m, c = chainage_origin_m + (col + 0.5) * resolution_m".into(),
            arc_convention: "arc length s (m) along the block's representative ellipse (profile), counter-clockwise from its bottom (parametric angle -pi/2); row 0 is the lowest covered point of the left wall, rows run over the crown to the right wall".into(),
            arc_chainage_to_world: "(x, y) = the profile point at arc s (block-frame section coordinates); world = frame.origin_world + frame.right * x + frame.up * y + frame.axis * (c - frame.chainage_at_origin_m)".into(),
            images: images.iter().map(|i| i.id.clone()).collect(),
            seams: asg
                .seams
                .iter()
                .map(|s| OrthoSeam {
                    arc_m: s.arc_m,
                    row: (a0 - s.arc_m) / res - 0.5,
                    below: images[s.below].id.clone(),
                    above: images[s.above].id.clone(),
                })
                .collect(),
            feather_m: params.feather_m,
            covered_fraction: r.covered_fraction,
            lining: None,
            seams_along: Vec::new(),
        };
        RunDir::new(out_dir).save_ortho(&side)?;
        write_overview(&tif)?;
        out.push(OrthoOutput { block, path: tif, geometry: geom, width, height });
    }
    Ok(out)
}

/// The viewer's coarse levels made ahead: ortho/overview/block-KK.tif,
/// level 4 (1/16 per side) of the display pyramid `tunnelrecon view`
/// builds, read back from the TIFF just written (in the page cache): the
/// 16-bit display stretch is a sample of the finished image, so the
/// overview cannot be made while the image is rendered (docs/formats.md).
fn write_overview(tif: &Path) -> Result<(), SurveyError> {
    let t = std::time::Instant::now();
    let (ov, _) = tunnelrecon_raster::write_overview(tif)?;
    tracing::info!("{}: {:.2} s", ov.display(), t.elapsed().as_secs_f64());
    Ok(())
}

/// The `ortho` of a block on its lofted (measured) lining.
#[allow(clippy::too_many_arguments)]
fn ortho_lofted(
    survey: &Survey,
    out_dir: &Path,
    block: usize,
    images: &[&Image],
    sensors: &[Sensor],
    a: &AlongStitching,
    bits: u8,
    bit_depth: BitDepth,
    progress: &(dyn Fn(usize, u32, u32) + Sync),
) -> Result<OrthoOutput, SurveyError> {
    let dir = out_dir.join("ortho");
    let res = survey.output.ortho_resolution_m;
    let bl = survey.profile.block_length_m;
    let views = section_views(survey, images, sensors)?;
    let limits = [block as f64 * bl, (block + 1) as f64 * bl];
    let params = OrthoParams::covering_lofted(&views, &a.along, limits, res, bit_depth)?;
    let (c0, a0, width, height) = (params.chainage_origin_m, params.arc_origin_m, params.width, params.height);
    let tif = dir.join(format!("block-{block:02}.tif"));
    let files: Vec<PathBuf> = images.iter().map(|i| i.file.clone()).collect();
    let load = |m: usize| read_tiff(&files[m]).map_err(tunnelrecon_recon::ReconError::from);
    let (r, extent) =
        render_lofted(&tif, &views, &a.lining, &a.along, &params, &load, &|done, total| progress(block, done, total))?;
    let png = dir.join(format!("block-{block:02}-preview.png"));
    write_png_gray8(&png, r.preview_width, r.preview_height, &r.preview)?;
    let geom = OrthoGeometry {
        resolution_m: res,
        chainage_origin_m: c0,
        arc_origin_m: a0,
        profile: sensors[0].profile.clone(),
        frame: sensors[0].frame,
    };
    let ortho_seams = |asg: &Assignment| -> Vec<OrthoSeam> {
        asg.seams
            .iter()
            .map(|s| OrthoSeam {
                arc_m: s.arc_m,
                row: (a0 - s.arc_m) / res - 0.5,
                below: images[s.below].id.clone(),
                above: images[s.above].id.clone(),
            })
            .collect()
    };
    let mid = c0 + 0.5 * width as f64 * res;
    let chainages = a.lining.chainages_m();
    let side = OrthoRecord {
        schema_version: SCHEMA_VERSION,
        block,
        file: format!("block-{block:02}.tif"),
        preview: format!("block-{block:02}-preview.png"),
        width_px: width,
        height_px: height,
        bit_depth: u32::from(bits),
        geometry: geom.clone(),
        arc_direction: -1,
        pixel_to_arc_chainage: "at pixel centres: u = arc_origin_m - (row + 0.5) * resolution_m, c = chainage_origin_m + (col + 0.5) * resolution_m".into(),
        arc_convention: "developed arc u (m): arc length along the section's own curve at chainage c (the lofted lining of profile.json's lining[] curves of the block, interpolated between them), counter-clockwise from its crown, where the curve crosses the vertical through the block axis (x = 0, the first hit straight up from the axis); u > 0 is the left wall, row 0 is on the left wall, rows run over the crown to the right wall; rows beyond a section's foot are no data (0)".into(),
        arc_chainage_to_world: "(x, y) = the point at arc crown_arc(c) + u of the section curve at chainage c (block-frame section coordinates; `profile` is only the block's middle section, not the developed surface); world = frame.origin_world + frame.right * x + frame.up * y + frame.axis * (c - frame.chainage_at_origin_m)".into(),
        images: images.iter().map(|i| i.id.clone()).collect(),
        seams: a.nearest(mid).map(|k| ortho_seams(&k.1)).unwrap_or_default(),
        feather_m: params.feather_m,
        covered_fraction: r.covered_fraction,
        lining: Some(OrthoLining {
            surface: "lofted".into(),
            source: "profile.json lining[] of the block: its curves at their chainages, block-frame section coordinates, the surface between them interpolated at equal arc fractions".into(),
            arc_origin: "the crown of each column's section: where its curve crosses the vertical through the block axis".into(),
            scale: "along a column the rows are true arc lengths on that section; along a row (fixed u) the distance on the lining is the chainage step times chainage_scale_max at most; the feet move in u where the curve length changes (left_foot_arc_m, right_foot_arc_m)".into(),
            curve_chainages_m: [chainages.first().copied().unwrap_or(f64::NAN), chainages.last().copied().unwrap_or(f64::NAN)],
            curves: chainages.len(),
            extent,
        }),
        seams_along: a
            .along
            .knots
            .iter()
            .map(|(c, k)| OrthoSeamsAt { chainage_m: *c, col: (c - c0) / res - 0.5, seams: ortho_seams(k) })
            .collect(),
    };
    RunDir::new(out_dir).save_ortho(&side)?;
    Ok(OrthoOutput { block, path: tif, geometry: geom, width, height })
}

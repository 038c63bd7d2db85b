//! The `reconstruct` and `ortho` stages: per-image clouds, stitched block
//! clouds with their seams, developed orthophotos with their sidecars.

use crate::calibrate_stage::image_size;
use crate::mapping::{image_mapping, load_sensor};
use crate::output::ensure_dir;
use crate::{Image, Survey, SurveyError};
use std::path::{Path, PathBuf};
use tunnelrecon_cloud::{create, ExtraDim, ExtraType, PointChunk, WriteOptions};
use tunnelrecon_raster::{read_tiff, write_png_gray8, BitDepth};
use tunnelrecon_recon::intensity::Normaliser;
use tunnelrecon_recon::ortho::{render, OrthoGeometry, OrthoParams};
use tunnelrecon_recon::stitch::{assign, Assignment};
use tunnelrecon_recon::{ImageMapping, Sensor};
use tunnelrecon_rundir::{OrthoRecord, OrthoSeam, RunDir, SeamInterval, SeamRecord, SeamsRecord, SCHEMA_VERSION};

/// What `reconstruct` wrote.
#[derive(Debug, Clone)]
pub struct ReconSummary {
    /// per-image clouds and their point counts
    pub images: Vec<(String, PathBuf, u64)>,
    /// block clouds, their point counts and seams
    pub blocks: Vec<(usize, PathBuf, u64, Assignment)>,
}

fn extras(pixels: u32) -> Vec<ExtraDim> {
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
    let mut blocks: Vec<usize> = survey.images.iter().map(|i| i.block).collect();
    blocks.sort();
    blocks.dedup();
    Ok(blocks
        .into_iter()
        .filter(|b| only_block.is_none_or(|k| k == *b))
        .map(|b| (b, survey.images.iter().filter(|i| i.block == b && only_image.is_none_or(|id| id == i.id)).collect()))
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
            .map(|(s, im)| image_mapping(out_dir, s, im.block, &geoms))
            .collect::<Result<_, _>>()?;
        // a block cloud only when every image of the block is here
        let whole_block =
            only_image.is_none() && images.len() == survey.images.iter().filter(|i| i.block == block).count();
        let (asg, lining) = stitched(out_dir, block, &maps)?;
        let on_lining = |s: f64| lining.is_none_or(|(lo, hi)| s >= lo && s <= hi);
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
            let owned: Vec<bool> = (0..pixels).map(|i| asg.owns(m, map.arc_m[i as usize])).collect();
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
                n += chunk.len() as u64;
                // the image cloud and the block cloud compress side by side:
                // each writer has serial parts (its header statistics) the
                // other's compression fills
                match block_writer.as_mut() {
                    Some(bw) => {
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
            let seams = SeamsRecord {
                schema_version: SCHEMA_VERSION,
                block,
                images: images.iter().map(|i| i.id.clone()).collect(),
                arc_convention:
                    "arc length (m) along the block's representative ellipse, counter-clockwise from its bottom".into(),
                intervals: asg
                    .intervals
                    .iter()
                    .map(|(lo, hi, m)| SeamInterval { arc_from_m: *lo, arc_to_m: *hi, image: images[*m].id.clone() })
                    .collect(),
                seams: asg
                    .seams
                    .iter()
                    .map(|s| SeamRecord {
                        arc_m: s.arc_m,
                        below: images[s.below].id.clone(),
                        above: images[s.above].id.clone(),
                        footprint_below_m: s.footprint_below_m,
                        footprint_above_m: s.footprint_above_m,
                    })
                    .collect(),
                points: block_points,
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
    let images: Vec<&Image> = survey.images.iter().filter(|i| i.block == block).collect();
    let sensors: Vec<Sensor> = images.iter().map(|im| load_sensor(out_dir, &im.id)).collect::<Result<_, _>>()?;
    let geoms = crate::rundir::load_blocks(out_dir)?;
    let maps: Vec<ImageMapping> = sensors
        .iter()
        .zip(&images)
        .map(|(s, im)| image_mapping(out_dir, s, im.block, &geoms))
        .collect::<Result<_, _>>()?;
    let (asg, _) = stitched(out_dir, block, &maps)?;
    let mut pts = Vec::new();
    let (mut chunk, mut rows, mut cols) = (PointChunk::default(), Vec::new(), Vec::new());
    for (m, (im, s)) in images.iter().zip(&sensors).enumerate() {
        let every = ((spacing_m / s.line_step_m.abs()).round() as u32).max(1);
        let map = &maps[m];
        let lines = image_size(survey, im)?.width;
        let owned: Vec<bool> = (0..map.pixels).map(|i| asg.owns(m, map.arc_m[i as usize])).collect();
        map.fill(0, lines, every, &|i| owned[i as usize], false, &|_, _| 0, &mut chunk, &mut rows, &mut cols);
        pts.extend((0..chunk.len()).map(|i| chunk.point(i)));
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
    let dir = out_dir.join("ortho");
    ensure_dir(&dir)?;
    let res = survey.output.ortho_resolution_m;
    let mut out = Vec::new();
    let geoms = crate::rundir::load_blocks(out_dir)?;
    if geoms.iter().any(|g| g.lining.is_some()) {
        return Err(SurveyError::StageNeeds {
            path: survey.path.clone(),
            stage: tunnelrecon_rundir::Stage::Ortho,
            key: "profile.model".into(),
            found: "\"measured\" (the developed orthophoto of a measured lining is not built yet: its arc coordinates change along the chainage; the clouds and the comparison are)".into(),
            needs: "model = \"ellipse\"".into(),
        });
    }
    for (block, images) in block_images(survey, None, only_block)? {
        let sensors: Vec<Sensor> = images.iter().map(|im| load_sensor(out_dir, &im.id)).collect::<Result<_, _>>()?;
        let maps: Vec<ImageMapping> = sensors
            .iter()
            .zip(&images)
            .map(|(s, im)| image_mapping(out_dir, s, im.block, &geoms))
            .collect::<Result<_, _>>()?;
        let (asg, _) = stitched(out_dir, block, &maps)?;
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
        };
        RunDir::new(out_dir).save_ortho(&side)?;
        out.push(OrthoOutput { block, path: tif, geometry: geom, width, height });
    }
    Ok(out)
}

use crate::progress::bar;
use anyhow::Result;
use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};
use tunnelrecon_survey::{recon_stage, Survey};

/// The developed orthophoto of each block: columns chainage, rows arc length (paper Fig. 14)
///
/// Needs DIR/sensors (run `calibrate` first). Writes DIR/ortho/block-<k>.tif
/// (tiled, the images' bit depth, [output] ortho_resolution_m per pixel),
/// block-<k>.json (ortho pixel <-> arc, chainage <-> world) and
/// block-<k>-preview.png (at most 4096 px). With [profile] model = "measured"
/// or "design" the rows are the arc along each section's own curve of the
/// lofted lining, from its crown, and the seams follow the footprints along
/// the chainage (docs/reconstruction.md). A survey of whole-run images (a
/// vehicle's `lines` and `[trajectory]`): each block's ortho developed on
/// the lining swept along the centre line (columns chainage along it, rows
/// the profile's arc), each pixel inverted into the image that owns its arc
/// (docs/trajectory.md).
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon ortho survey.toml --out run/\n  tunnelrecon ortho survey.toml --out run/ --block 0"
)]
pub struct Args {
    /// the survey.toml
    survey: PathBuf,
    /// output folder (the one `calibrate` wrote)
    #[arg(long)]
    out: PathBuf,
    /// only this block
    #[arg(long)]
    block: Option<usize>,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let survey = Survey::load(&a.survey)?;
    let pb = Mutex::new(bar(quiet, None, "ortho"));
    let t = std::time::Instant::now();
    let r = recon_stage::ortho(&survey, &a.out, a.block, &|b, done, total| {
        let pb = pb.lock().unwrap_or_else(PoisonError::into_inner);
        pb.set_length(total as u64);
        pb.set_position(done as u64);
        pb.set_message(format!("block {b}: rows"));
    })?;
    pb.lock().unwrap_or_else(PoisonError::into_inner).finish_and_clear();
    if !quiet {
        for o in &r {
            println!(
                "block {}: {} x {} px at {} mm/px, chainage from {:.3} m -> {}",
                o.block,
                o.width,
                o.height,
                o.geometry.resolution_m * 1e3,
                o.geometry.chainage_origin_m,
                o.path.display()
            );
        }
        println!("{:.1} s", t.elapsed().as_secs_f64());
    }
    Ok(())
}

use crate::progress::bar;
use anyhow::Result;
use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};
use tunnelrecon_survey::{recon_stage, Survey};

/// Every pixel of every image to 3D, and the stitched block clouds (paper 2.3, 4.3)
///
/// Needs DIR/sensors (run `calibrate` first). Writes DIR/clouds/<image>.<format>
/// (world xyz or local (x, c, y), intensity, extra bytes image_row and
/// image_col) and, for every block whose images are all there,
/// DIR/clouds/block-<k>.<format> (each part of the lining from the image that
/// sees it finest, no duplicated surface) and block-<k>-seams.json.
/// Format, subsampling and frame come from [output] in survey.toml.
///
/// Whole-run images (a vehicle's run: `lines` and `[trajectory]`): each
/// image's cloud over the whole run, and each block's cloud from the lines
/// of each image whose middle pixel falls in the block (docs/trajectory.md);
/// not with images of one block in the same survey, nor `local_frame`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon reconstruct survey.toml --out run/\n  tunnelrecon reconstruct survey.toml --out run/ --image lw-cam01-b00\n  tunnelrecon reconstruct vehicle/survey.toml --out run/ --block 1     # whole-run images: block 1's cloud"
)]
pub struct Args {
    /// the survey.toml
    survey: PathBuf,
    /// output folder (the one `calibrate` wrote)
    #[arg(long)]
    out: PathBuf,
    /// only this image (no block cloud then)
    #[arg(long)]
    image: Option<String>,
    /// only this block
    #[arg(long)]
    block: Option<usize>,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let survey = Survey::load(&a.survey)?;
    let pb = Mutex::new(bar(quiet, None, "reconstruct"));
    let t = std::time::Instant::now();
    let s = recon_stage::reconstruct(&survey, &a.out, a.image.as_deref(), a.block, &|id, done, total| {
        let pb = pb.lock().unwrap_or_else(PoisonError::into_inner);
        pb.set_length(total);
        pb.set_position(done);
        pb.set_message(format!("{id}: scan lines"));
    })?;
    pb.lock().unwrap_or_else(PoisonError::into_inner).finish_and_clear();
    if !quiet {
        for (id, path, n) in &s.images {
            println!("{id}: {n} points -> {}", path.display());
        }
        for (b, path, n, asg) in &s.blocks {
            println!("block {b}: {n} points, {} seams -> {}", asg.seams.len(), path.display());
        }
        println!("{:.1} s", t.elapsed().as_secs_f64());
    }
    Ok(())
}

use crate::progress::bar;
use anyhow::Result;
use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};
use tunnelrecon_survey::cracks::windows::WindowParams;
use tunnelrecon_survey::cracks::Params;
use tunnelrecon_survey::cracks_stage::{self, CracksParams};

/// Find the cracks on a run's developed orthophotos: 3D polylines, lengths
/// and widths in mm, joints apart
///
/// Reads each block's ortho (DIR/ortho/block-KK.tif, run the ortho stage
/// first) a window at a time (2048 px cores with 192 px margins: bounded
/// memory for an ortho of any size), finds cracks with the detector of
/// `detect-cracks` (docs/cracks.md), joins the pieces the windows' edges
/// cut, and puts each crack on the lining through the ortho's geometry.
/// Writes OUT/cracks.csv (crack,block,length_m,width_mean_mm,width_max_mm,
/// confidence), OUT/cracks.geojson (3D LineStrings in world coordinates,
/// with the width at each vertex), OUT/joints.csv and
/// OUT/overlay-block-KK.png (the ortho's preview, cracks red, joints blue),
/// each file atomically.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon cracks run/ --out run/cracks\n  tunnelrecon cracks run/ --block 3 --out cracks-b3/ --high 0.12"
)]
pub struct Args {
    /// the run folder (with its orthos)
    run: PathBuf,
    /// output folder (created; its files replaced)
    #[arg(long)]
    out: PathBuf,
    /// only this block
    #[arg(long)]
    block: Option<usize>,
    /// hysteresis seed threshold on the ridge response
    #[arg(long, default_value_t = Params::default().high)]
    high: f64,
    /// hysteresis growth threshold
    #[arg(long, default_value_t = Params::default().low)]
    low: f64,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    crate::commands::detect_cracks::check_thresholds(a.low, a.high)?;
    let p = CracksParams {
        detector: Params { high: a.high, low: a.low, ..Params::default() },
        windows: WindowParams::default(),
    };
    let pb = Mutex::new(bar(quiet, None, "cracks"));
    let t = std::time::Instant::now();
    let s = cracks_stage::run(&a.run, a.block, &a.out, &p, &|b, done, total| {
        let pb = pb.lock().unwrap_or_else(PoisonError::into_inner);
        pb.set_length(total as u64);
        pb.set_position(done as u64);
        pb.set_message(format!("block {b}: windows"));
    })?;
    pb.lock().unwrap_or_else(PoisonError::into_inner).finish_and_clear();
    if !quiet {
        for (k, n, jl) in &s.joints {
            let c: Vec<_> = s.cracks.iter().filter(|c| c.block == *k).collect();
            let len: f64 = c.iter().map(|c| c.length_m).sum();
            println!("block {k}: {} cracks ({len:.3} m), {n} joint pieces ({jl:.3} m)", c.len());
        }
        for f in &s.files {
            println!("wrote {}", f.display());
        }
        println!("{:.1} s", t.elapsed().as_secs_f64());
    }
    Ok(())
}

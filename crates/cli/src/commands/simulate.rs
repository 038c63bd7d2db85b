use crate::progress::simulate_with_bar;
use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_sim::{Lining, Preset, Scenario};

/// Simulate a complete survey with its ground truth (the digital twin)
///
/// Writes DIR/survey.toml, DIR/cloud/*.laz (MLS cloud with noise, road,
/// kerbs, a cable tray, lamps, a sign and outliers), DIR/images/*.tif
/// (line-scan images ray-cast from the true geometry: concrete texture,
/// joints, cracks of known width, a 20 cm square, a thickness gauge,
/// circular targets), DIR/targets/*.csv (picked with noise) and
/// DIR/truth/truth.json.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon simulate --preset small --out sim/\n  tunnelrecon simulate --preset paper --seed 7 --out paper/ --lining horseshoe"
)]
pub struct Args {
    /// small: seconds, for tests (2 blocks, 4 images of 2048 x 3000); paper: the paper's rig (8 images of 6144 x 20000)
    #[arg(long, value_enum, default_value = "small")]
    preset: PresetArg,
    /// random seed (the same seed writes the same bytes)
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// output folder
    #[arg(long)]
    out: PathBuf,
    /// true lining shape
    #[arg(long, value_enum, default_value = "ellipse")]
    lining: LiningArg,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum PresetArg {
    Small,
    Paper,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum LiningArg {
    Ellipse,
    Horseshoe,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let preset = match a.preset {
        PresetArg::Small => Preset::Small,
        PresetArg::Paper => Preset::Paper,
    };
    let lining = match a.lining {
        LiningArg::Ellipse => Lining::Ellipse,
        LiningArg::Horseshoe => Lining::Horseshoe,
    };
    let scenario = Scenario::preset(preset, lining, a.seed);
    let t = std::time::Instant::now();
    let summary = simulate_with_bar(quiet, &scenario, &a.out)?;
    if !quiet {
        println!(
            "simulated the {} preset (seed {}) in {:.1} s: {} cloud points, {} images, {} targets; survey: {}",
            scenario.name,
            a.seed,
            t.elapsed().as_secs_f64(),
            summary.cloud_points,
            summary.images.len(),
            summary.targets,
            summary.survey.display()
        );
    }
    Ok(())
}

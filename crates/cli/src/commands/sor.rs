use crate::exit::BadInput;
use crate::progress::bar;
use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::sor_file::{sor_file, SorParams, SorStep};

/// Statistical Outlier Removal, as CloudCompare's SOR filter
///
/// Keeps a point when the mean distance to its k nearest neighbours is at
/// most mean + sigma * std of that distance over the cloud.
#[derive(clap::Args)]
#[command(after_help = "Example:\n  tunnelrecon sor mls.laz mls-sor.laz --k 6 --sigma 1.0")]
pub struct Args {
    /// input cloud (.las .laz .e57 .ply .xyz)
    input: PathBuf,
    /// output cloud (.las .laz .ply .xyz)
    output: PathBuf,
    /// neighbours per point (CloudCompare: "Number of points to use for mean distance estimation")
    #[arg(long, default_value_t = 6)]
    k: usize,
    /// standard-deviation multiplier (CloudCompare: "Standard deviation multiplier threshold (nSigma)")
    #[arg(long, default_value_t = 1.0)]
    sigma: f64,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    if a.k == 0 {
        return Err(BadInput("--k must be at least 1".into()).into());
    }
    if !(a.sigma.is_finite() && a.sigma >= 0.0) {
        return Err(BadInput(format!("--sigma {} must be a non-negative number", a.sigma)).into());
    }
    let pb = bar(quiet, None, "sor");
    let r = sor_file(&a.input, &a.output, &SorParams { k: a.k, n_sigma: a.sigma }, &|step| match step {
        SorStep::Reading => pb.set_message("reading"),
        SorStep::Neighbours(n) => pb.set_message(format!("{n} points: neighbours")),
        SorStep::Writing => pb.set_message("writing"),
    })?;
    pb.finish_and_clear();
    if !quiet {
        println!(
            "kept {} of {} points (removed {}; threshold {:.4} m); wrote {}",
            r.n_kept,
            r.n_in,
            r.n_in - r.n_kept,
            r.threshold_m,
            a.output.display()
        );
    }
    Ok(())
}

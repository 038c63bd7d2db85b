use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::{report_stage, Survey};

/// Write DIR/report.html again from what the run folder holds (e.g. after `measure`)
///
/// Self-contained (inline SVG and PNG): sections (Table 1, Fig. 7, 13),
/// calibration (Table 2, residuals), C2C/M3C2 histograms with their mixture
/// (Fig. 12b), orthophoto previews, the measurements in DIR/measure/*, and
/// the inputs and settings of the run. `run` writes it at its end.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  tunnelrecon report survey.toml --out run/")]
pub struct Args {
    /// the survey.toml
    survey: PathBuf,
    /// the run folder
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let survey = Survey::load(&a.survey)?;
    let p = report_stage::write(&survey, &a.out)?;
    if !quiet {
        println!("wrote {}", p.display());
    }
    Ok(())
}

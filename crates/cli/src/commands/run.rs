use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::{run_stage, Survey};

/// The whole survey: profile -> calibrate -> reconstruct (+ stitch) -> ortho -> compare
///
/// Resumable: a stage whose outputs are newer than its inputs and whose
/// settings (survey.toml) are unchanged is skipped; --force redoes all.
/// (The HTML report and measurements come with a later version.)
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon run survey.toml --out run/\n  tunnelrecon run survey.toml --out run/ --force"
)]
pub struct Args {
    /// the survey.toml
    survey: PathBuf,
    /// output folder
    #[arg(long)]
    out: PathBuf,
    /// redo every stage
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let survey = Survey::load(&a.survey)?;
    let t = std::time::Instant::now();
    let reports = run_stage::run(&survey, &a.out, a.force, &|stage| {
        if !quiet {
            eprintln!("running {stage} ...");
        }
    })?;
    if !quiet {
        for r in &reports {
            if r.skipped {
                println!("{:<12} up to date, skipped", r.stage);
            } else {
                println!("{:<12} {:>8.1} s", r.stage, r.seconds);
            }
        }
        println!("{:<12} {:>8.1} s -> {}", "total", t.elapsed().as_secs_f64(), a.out.display());
    }
    Ok(())
}

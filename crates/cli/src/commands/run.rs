use anyhow::Result;
use std::path::PathBuf;
use std::sync::PoisonError;
use tunnelrecon_survey::{run_stage, Survey};

/// The whole survey: profile -> calibrate -> reconstruct (+ stitch) -> ortho -> compare -> report
///
/// Resumable: a stage whose outputs are newer than its inputs and whose
/// settings (the survey.toml values it reads; comments do not count) are
/// unchanged is skipped; --force redoes all. An
/// interrupted run leaves no half-written file under a final name: rerun it.
/// Ends with DIR/report.html (self-contained; open it in a browser).
///
/// A survey with whole-run images (`lines` and `[trajectory]`, a vehicle's
/// run): profile, calibrate (the mounting), reconstruct (each image's cloud
/// and each block's from the lines in it), ortho (each block's developed on
/// the lining swept along the centre line), compare, cracks and report; a
/// survey mixing whole-run
/// images with images of one block, or with `output.local_frame`, is
/// refused before anything is written (docs/trajectory.md).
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
    let pb = std::sync::Mutex::new(crate::progress::bar(quiet, Some(0), "run"));
    let reports = run_stage::run(&survey, &a.out, a.force, &|p| {
        let pb = pb.lock().unwrap_or_else(PoisonError::into_inner);
        let k = run_stage::STAGES.iter().position(|s| *s == p.stage).unwrap_or(0) + 1;
        pb.set_prefix(format!("{k}/{} {}", run_stage::STAGES.len(), p.stage));
        pb.set_length(p.total);
        pb.set_position(p.done);
        pb.set_message(p.item.to_string());
    })?;
    pb.lock().unwrap_or_else(PoisonError::into_inner).finish_and_clear();
    if !quiet {
        for r in &reports {
            if r.skipped
                && r.stage == "reconstruct"
                && survey.output.format == tunnelrecon_survey::config::CloudFormat::None
            {
                println!("{:<12} clouds off ([output] format = \"none\")", r.stage);
            } else if r.skipped && r.stage == "cracks" && !survey.cracks.enabled {
                println!("{:<12} not asked for ([cracks] enabled = true finds them)", r.stage);
            } else if r.skipped {
                println!("{:<12} up to date, skipped", r.stage);
            } else {
                println!("{:<12} {:>8.1} s", r.stage, r.seconds);
            }
        }
        println!("{:<12} {:>8.1} s -> {}", "total", t.elapsed().as_secs_f64(), a.out.display());
        println!("report: {}", a.out.join("report.html").display());
    }
    Ok(())
}

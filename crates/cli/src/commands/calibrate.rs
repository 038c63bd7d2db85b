use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::{calibrate_stage, Survey};

/// Calibrate each line-scan camera from its targets (paper 2.2, 4.2, Table 2)
///
/// Needs DIR/profile.json (run `profile` first). Writes
/// DIR/sensors/<image>.json, DIR/calibration.csv and
/// DIR/figures/calibration-<image>.svg. Read check_rmse_m, not the control
/// RMSE: with three controls for three unknowns the fit is exact by
/// construction.
///
/// A whole-run image (`lines` and `[trajectory]` in survey.toml, no
/// `block`) has its mounting on the vehicle calibrated instead (lever arm,
/// boresight, their standard deviations: `mount` in its sensor file, the
/// mounting's columns in calibration.csv; no figure; docs/trajectory.md).
///
/// Without targets (`[calibration] mode = "ties"`, or an image with no
/// targets CSV) a whole-run image is calibrated by tie points: the MLS
/// cloud's intensity developed on the lining, the image matched against
/// it from its a-priori mounting (`mount_lever_arm_m`,
/// `mount_boresight_deg`), one adjustment; `mode = "targets+ties"` adds the
/// targets and falls back to them, with a warning, where the texture is too
/// weak. Writes DIR/ties.csv and `ties` in the sensor file (docs/ties.md).
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon calibrate survey.toml --out run/\n  tunnelrecon calibrate survey.toml --out run/ --image lw-cam01-b00\n  tunnelrecon simulate --preset curve-small --vehicle --out sim/ && tunnelrecon profile sim/survey.toml --out run/ && tunnelrecon calibrate sim/survey.toml --out run/   # whole-run images\n  tunnelrecon simulate --preset curve-small --vehicle --laser-texture --out sim/   # then [calibration] mode = \"ties\", mount_* and no targets in sim/survey.toml: ties alone"
)]
pub struct Args {
    /// the survey.toml
    survey: PathBuf,
    /// output folder (the one `profile` wrote)
    #[arg(long)]
    out: PathBuf,
    /// calibrate only this image
    #[arg(long)]
    image: Option<String>,
    /// also run the paper's genetic algorithm (population 800, 200
    /// generations) on the same targets and fitness, and report it ("ga" in
    /// the sensor files)
    #[arg(long)]
    compare_ga: bool,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let survey = Survey::load(&a.survey)?;
    let res = calibrate_stage::run(&survey, &a.out, a.image.as_deref(), a.compare_ga, &|id| {
        tracing::info!("calibrating {id}")
    })?;
    if !quiet {
        println!(
            "{:<16} {:>9} {:>9} {:>10} {:>10} {:>10} {:>9} {:>8}",
            "image", "x_s_m", "y_s_m", "beta0_deg", "rmse_mm", "check_mm", "sigma_mm", "time_ms"
        );
        for (id, r) in &res {
            println!(
                "{:<16} {:>9.4} {:>9.4} {:>10.2} {:>10.2} {:>10} {:>9.1} {:>8.2}",
                id,
                r.pose.x_s_m,
                r.pose.y_s_m,
                r.camera.beta(&r.pose, 0.0).to_degrees(),
                r.rmse_m * 1e3,
                r.check_rmse_m.map_or("-".into(), |c| format!("{:.2}", c * 1e3)),
                r.std.x_s_m.hypot(r.std.y_s_m) * 1e3,
                r.time_ms
            );
            for w in &r.warnings {
                println!("  warning: {w}");
            }
        }
        if a.compare_ga {
            let run = tunnelrecon_survey::records::RunDir::new(&a.out);
            for (id, r) in &res {
                let Some(g) = run.load_sensor(id)?.ga else { continue };
                println!(
                    "{id}: the paper's GA {:.0} ms, fitness {:.2} mm ({} evaluations); tunnelrecon {:.2} ms, fitness {:.2} mm",
                    g.time_ms,
                    g.rmse_m * 1e3,
                    g.evaluations,
                    r.time_ms,
                    r.rmse_m * 1e3
                );
            }
        }
        println!("wrote {} and {}", a.out.join("sensors").display(), a.out.join("calibration.csv").display());
    }
    Ok(())
}

use crate::progress::{bar, simulate_with_bar};
use anyhow::Result;
use std::path::PathBuf;
use std::sync::Mutex;
use tunnelrecon_profile::Progress;
use tunnelrecon_sim::{Lining, Preset, Scenario};
use tunnelrecon_survey::accuracy::{calibration_accuracy, ortho_square, profile_accuracy};
use tunnelrecon_survey::{calibrate_stage, profile_stage, recon_stage, Survey};

/// Simulate the small preset, run every stage that exists, print the accuracy against the truth
///
/// Writes DIR/sim (the simulated survey with truth/truth.json) and DIR/run
/// (the outputs of the stages).
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  tunnelrecon demo\n  tunnelrecon demo --out /tmp/demo --seed 3 --lining horseshoe")]
pub struct Args {
    /// output folder
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    /// random seed of the simulation
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// true lining shape (horseshoe shows the ellipse model's own error)
    #[arg(long, value_enum, default_value = "ellipse")]
    lining: LiningArg,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum LiningArg {
    Ellipse,
    Horseshoe,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let lining = match a.lining {
        LiningArg::Ellipse => Lining::Ellipse,
        LiningArg::Horseshoe => Lining::Horseshoe,
    };
    let sim_dir = a.out.join("sim");
    let run_dir = a.out.join("run");
    let t0 = std::time::Instant::now();
    let scenario = Scenario::preset(Preset::Small, lining, a.seed);
    simulate_with_bar(quiet, &scenario, &sim_dir)?;
    let t_sim = t0.elapsed().as_secs_f64();
    let survey = Survey::load(&sim_dir.join("survey.toml"))?;
    let pb = bar(quiet, None, "profile");
    let r = profile_stage::run(&survey, &run_dir, None, &|p| {
        if let Progress::Reading { points, total, .. } = p {
            if let Some(t) = total {
                pb.set_length(t);
            }
            pb.set_position(points);
        }
    })?;
    pb.finish_and_clear();
    let acc = profile_accuracy(&run_dir, &sim_dir.join("truth/truth.json"))?;
    let t_cal = std::time::Instant::now();
    calibrate_stage::run(&survey, &run_dir, None, false, &|_| {})?;
    let t_cal = t_cal.elapsed().as_secs_f64();
    let cal = calibration_accuracy(&run_dir, &sim_dir.join("truth/truth.json"))?;
    let pb = Mutex::new(bar(quiet, None, "reconstruct"));
    let t_rec = std::time::Instant::now();
    let rec = recon_stage::reconstruct(&survey, &run_dir, None, None, &|id, done, total| {
        let pb = pb.lock().expect("progress lock");
        pb.set_length(total);
        pb.set_position(done);
        pb.set_message(id.to_string());
    })?;
    let t_rec = t_rec.elapsed().as_secs_f64();
    pb.lock().expect("progress lock").set_message("ortho");
    let t_ortho = std::time::Instant::now();
    let orthos = recon_stage::ortho(&survey, &run_dir, None, &|_, done, total| {
        let pb = pb.lock().expect("progress lock");
        pb.set_length(total as u64);
        pb.set_position(done as u64);
    })?;
    let t_ortho = t_ortho.elapsed().as_secs_f64();
    pb.lock().expect("progress lock").finish_and_clear();
    let square = ortho_square(&run_dir, &sim_dir.join("truth/truth.json"), 0)?;
    let mm = |m: f64| format!("{:.2} mm", m * 1e3);
    println!(
        "tunnelrecon demo: the small preset, seed {}, {} lining ({:.1} s simulating, {:.1} s profile)",
        a.seed, acc.lining, t_sim, r.timings.total_s
    );
    println!("  survey: {}   outputs: {}", sim_dir.join("survey.toml").display(), run_dir.display());
    println!();
    println!("{:<12} {:<40} {:>14} {:>20}", "stage", "accuracy against the truth", "result", "error / its std dev");
    let ell = acc.lining == "ellipse";
    let sig = |z: f64| if ell { format!("{z:.1} sigma, <= 3") } else { "ellipse model error".into() };
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "profile",
        format!("sections fitted ({} blocks)", r.blocks.len()),
        acc.sections,
        ""
    );
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "profile",
        "max |a - a_true|",
        mm(acc.max_abs_da_m),
        sig(acc.max_da_sigmas)
    );
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "profile",
        "max |b - b_true|",
        mm(acc.max_abs_db_m),
        sig(acc.max_db_sigmas)
    );
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "profile",
        "max centre distance from the true axis",
        mm(acc.max_centre_error_m),
        sig(acc.max_centre_sigmas)
    );
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "profile",
        "lining rms of the fit (noise 4 mm)",
        mm(r.sections.iter().map(|s| s.rms_m).sum::<f64>() / r.sections.len().max(1) as f64),
        "~4 mm"
    );
    for c in &cal {
        println!(
            "{:<12} {:<40} {:>14} {:>20}",
            "calibrate",
            format!("{}: check pixels vs truth, median/p95", c.image),
            format!("{:.1}/{:.1} mm", c.map_median_m * 1e3, c.map_p95_m * 1e3),
            "paper: 37/111 mm"
        );
        println!(
            "{:<12} {:<40} {:>14} {:>20}",
            "",
            "  sensor position error (its 1 sigma)",
            mm(c.sensor_error_m),
            format!("{:.1} sigma", c.sensor_error_m / c.sensor_std_m)
        );
    }
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "calibrate",
        format!("time for {} images", cal.len()),
        format!("{:.0} ms", t_cal * 1e3),
        ""
    );
    let pts: u64 = rec.images.iter().map(|x| x.2).sum();
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "reconstruct",
        format!("{} image clouds ({:.1} s)", rec.images.len(), t_rec),
        format!("{:.1} M points", pts as f64 / 1e6),
        ""
    );
    for (b, _, n, asg) in &rec.blocks {
        println!(
            "{:<12} {:<40} {:>14} {:>20}",
            "stitch",
            format!("block {b}: seams, no duplicated surface"),
            asg.seams.len(),
            format!("{:.1} M points", *n as f64 / 1e6)
        );
    }
    for o in &orthos {
        println!(
            "{:<12} {:<40} {:>14} {:>20}",
            "ortho",
            format!("block {} at {} mm/px ({:.1} s)", o.block, o.geometry.resolution_m * 1e3, t_ortho),
            format!("{} x {} px", o.width, o.height),
            ""
        );
    }
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "ortho",
        "20 cm square: side along the tunnel",
        mm(square.0),
        "200 +/- 2 mm"
    );
    println!(
        "{:<12} {:<40} {:>14} {:>20}",
        "ortho",
        "20 cm square: side along the lining",
        mm(square.1),
        "200 +/- 2 mm"
    );
    for stage in ["compare", "measure"] {
        println!("{:<12} {:<40} {:>14} {:>20}", stage, "not built yet (see the open issues)", "-", "");
    }
    Ok(())
}

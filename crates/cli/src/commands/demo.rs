use crate::progress::{bar, simulate_with_bar};
use anyhow::Result;
use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};
use tunnelrecon_sim::survey::Scanner;
use tunnelrecon_sim::{Lining, Preset, Scenario};
use tunnelrecon_survey::measure_stage::{self, Request, Target};
use tunnelrecon_survey::records::{read_json, MeasureRecord, RunDir};
use tunnelrecon_survey::{report_stage, run_stage, LiningModel, Survey, DEFAULT_SECTION_SPACING_M};
use tunnelrecon_twin_check::{
    calibration_accuracy, lining_accuracy, load_truth, measure_accuracy, ortho_square_sides, profile_accuracy,
    seam_offsets, truth_pixels,
};

/// Simulate the small preset, run every stage, measure its cracks, print the accuracy against the truth
///
/// Writes DIR/sim (the simulated survey with truth/truth.json), DIR/run (the
/// outputs of `run`, with DIR/run/report.html) and DIR/run/measure/<image>
/// (`measure` at the simulated features' true pixels).
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon demo\n  tunnelrecon demo --out /tmp/demo --seed 3 --lining horseshoe\n  tunnelrecon demo --lining masonry --model measured   the LiDAR lining carries the pixels\n  tunnelrecon demo --lining masonry                    the paper's ellipse on the same survey"
)]
pub struct Args {
    /// output folder
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    /// random seed of the simulation
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// true lining shape (the others show the ellipse model's own error)
    #[arg(long, value_enum, default_value = "ellipse")]
    lining: LiningArg,
    /// the lining model that carries the pixels (survey.toml `[profile] model`)
    #[arg(long, value_enum, default_value = "ellipse")]
    model: ModelArg,
    /// the cloud: a dense mobile laser scan, or a profile scanner's planar
    /// profiles every 0.5 m in whole millimetres
    #[arg(long, value_enum, default_value = "mls")]
    scanner: ScannerArg,
}

#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum ScannerArg {
    Mls,
    Profile,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum LiningArg {
    Ellipse,
    Horseshoe,
    Polycentric3,
    Polycentric5,
    Masonry,
    Design,
}

#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum ModelArg {
    /// the paper's: one ellipse per block
    Ellipse,
    /// the LiDAR lining itself, a curve every 0.5 m
    Measured,
}

fn row(stage: &str, what: &str, result: impl std::fmt::Display, note: impl std::fmt::Display) {
    println!("{stage:<12} {what:<44} {result:>16} {note:>22}");
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let lining = match a.lining {
        LiningArg::Ellipse => Lining::Ellipse,
        LiningArg::Horseshoe => Lining::Horseshoe,
        LiningArg::Polycentric3 => Lining::Polycentric3,
        LiningArg::Polycentric5 => Lining::Polycentric5,
        LiningArg::Masonry => Lining::Masonry,
        LiningArg::Design => Lining::Design,
    };
    let sim_dir = a.out.join("sim");
    let run_dir = a.out.join("run");
    let truth = sim_dir.join("truth/truth.json");
    let t0 = std::time::Instant::now();
    let mut scenario = Scenario::preset(Preset::Small, lining, a.seed);
    if a.scanner == ScannerArg::Profile {
        scenario = scenario.with_scanner(Scanner::Profile { spacing_m: 0.5, tilt_rad: 0.0 });
    }
    simulate_with_bar(quiet, &scenario, &sim_dir)?;
    let t_sim = t0.elapsed().as_secs_f64();
    let mut survey = Survey::load(&sim_dir.join("survey.toml"))?;
    let measured_model = a.model == ModelArg::Measured;
    if measured_model {
        survey.lining = LiningModel::Measured { section_spacing_m: DEFAULT_SECTION_SPACING_M };
    }
    // the whole run, as `tunnelrecon run` does it (forced: the simulation is new)
    let pb = Mutex::new(bar(quiet, Some(0), "run"));
    let stages = run_stage::run(&survey, &run_dir, true, &|p| {
        let pb = pb.lock().unwrap_or_else(PoisonError::into_inner);
        pb.set_prefix(p.stage.to_string());
        pb.set_length(p.total);
        pb.set_position(p.done);
        pb.set_message(p.item.to_string());
    })?;
    pb.lock().unwrap_or_else(PoisonError::into_inner).finish_and_clear();
    let secs = |name: &str| stages.iter().find(|r| r.stage == name).map_or(0.0, |r| r.seconds);
    // measurements at the simulated features' true pixels, then the report again with them
    let images: Vec<String> = survey.images.iter().map(|i| i.id.clone()).collect();
    let t_meas = std::time::Instant::now();
    let mut measured = Vec::new();
    for t in truth_pixels(&sim_dir, &images)? {
        let out = run_dir.join("measure").join(&t.image);
        let req = Request {
            run_dir: run_dir.clone(),
            target: Target::Image(t.image.clone()),
            pixels: t.pixels,
            out: out.clone(),
            squares: t.squares,
            contrast: None,
        };
        measure_stage::run(&req)?;
        let rec: MeasureRecord = read_json(&out.join("polylines.geojson"), "polylines.geojson")?;
        measured.push((t.image, rec));
    }
    let meas = measure_accuracy(&load_truth(&truth)?, &measured);
    let t_meas = t_meas.elapsed().as_secs_f64();
    let report = report_stage::write(&survey, &run_dir)?;
    let acc = profile_accuracy(&run_dir, &truth)?;
    let cal = calibration_accuracy(&run_dir, &truth)?;
    let square = ortho_square_sides(&run_dir, &truth, 0)?;
    let seams_mm: Vec<f64> = if measured_model {
        seam_offsets(&run_dir, &truth, 0)?.iter().map(|s| s.offset_m * 1e3).collect()
    } else {
        Vec::new()
    };
    let mm = |m: f64| format!("{:.2} mm", m * 1e3);
    println!(
        "tunnelrecon demo: the small preset, seed {}, {} lining, {} model ({:.1} s simulating, {:.1} s running every stage)",
        a.seed,
        acc.lining,
        if measured_model { "measured" } else { "ellipse" },
        t_sim,
        stages.iter().map(|r| r.seconds).sum::<f64>()
    );
    println!(
        "  survey: {}   outputs: {}   report: {}",
        sim_dir.join("survey.toml").display(),
        run_dir.display(),
        report.display()
    );
    println!();
    row("stage", "accuracy against the truth", "result", "error / its std dev");
    let ell = acc.lining == "ellipse";
    let sig = |z: f64| if ell { format!("{z:.1} sigma, <= 3") } else { "ellipse model error".into() };
    let run = RunDir::new(&run_dir);
    let rms: Vec<f64> = run.load_profile()?.sections.iter().map(|s| s.rms_m).collect();
    row("profile", &format!("sections fitted ({:.1} s)", secs("profile")), acc.sections, "");
    row("profile", "max |a - a_true|", mm(acc.max_abs_da_m), sig(acc.max_da_sigmas));
    row("profile", "max |b - b_true|", mm(acc.max_abs_db_m), sig(acc.max_db_sigmas));
    row("profile", "max centre distance from the true axis", mm(acc.max_centre_error_m), sig(acc.max_centre_sigmas));
    row(
        "profile",
        "lining rms of the fit (noise 4 mm)",
        mm(rms.iter().sum::<f64>() / rms.len().max(1) as f64),
        "~4 mm",
    );
    if let Some(l) = lining_accuracy(&run_dir, &truth)? {
        row(
            "profile",
            &format!("{} measured curves vs the true lining, median/p95", l.curves),
            format!("{:.1}/{:.1} mm", l.median_m * 1e3, l.p95_m * 1e3),
            format!("max {:.1} mm", l.max_m * 1e3),
        );
    }
    for c in &cal {
        row(
            "calibrate",
            &format!("{}: check pixels vs truth, median/p95", c.image),
            format!("{:.1}/{:.1} mm", c.map_median_m * 1e3, c.map_p95_m * 1e3),
            "paper: 37/111 mm",
        );
        row(
            "",
            "  sensor position error (its 1 sigma)",
            mm(c.sensor_error_m),
            format!("{:.1} sigma", c.sensor_error_m / c.sensor_std_m),
        );
    }
    row("calibrate", &format!("time for {} images", cal.len()), format!("{:.0} ms", secs("calibrate") * 1e3), "");
    let seams = run.load_seams(0)?;
    row(
        "reconstruct",
        &format!("{} image clouds + block clouds ({:.1} s)", images.len(), secs("reconstruct")),
        format!("{:.1} M px/image", survey.images.first().map_or(0.0, |_| 2048.0 * 3000.0 / 1e6)),
        "",
    );
    row(
        "stitch",
        "block 0: seams, no duplicated surface",
        seams.intervals.len().saturating_sub(1),
        format!("{:.1} M points", seams.points as f64 / 1e6),
    );
    let o = run.load_ortho(0)?;
    row(
        "ortho",
        &format!(
            "block 0 at {} mm/px ({:.1} s){}",
            o.geometry.resolution_m * 1e3,
            secs("ortho"),
            if o.lining.is_some() { ", lofted lining" } else { "" }
        ),
        format!("{} x {} px", o.width_px, o.height_px),
        "",
    );
    row("ortho", "20 cm square: side along the tunnel", mm(square.developed_m[0]), "200 +/- 2 mm");
    row("ortho", "20 cm square: side along the lining", mm(square.developed_m[1]), "200 +/- 2 mm");
    // (the ellipse model's table stays the paper mode's, line for line)
    if measured_model {
        row(
            "ortho",
            "20 cm square: the same sides in 3D",
            format!("{:.2}/{:.2} mm", square.world_m[0] * 1e3, square.world_m[1] * 1e3),
            "200 +/- 2 mm",
        );
        let mut sorted = seams_mm.clone();
        sorted.sort_by(f64::total_cmp);
        let at = |q: f64| sorted.get(((sorted.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
        let (med, p95) = (at(0.5), at(0.95));
        row(
            "ortho",
            &format!("{} seam samples: offset of the two images, median/p95", seams_mm.len()),
            format!("{med:.1}/{p95:.1} mm"),
            "true points",
        );
    }
    let c = run.load_compare(0)?;
    for (s, name) in [(&c.c2c.summary, "C2C"), (&c.m3c2.summary, "M3C2")] {
        row(
            "compare",
            &format!("block 0 vs MLS, {name}: median / p95 |d| ({:.1} s)", secs("compare")),
            format!("{:.1}/{:.1} mm", s.median_m * 1e3, s.p95_abs_m * 1e3),
            format!("{} mixture comp.", s.mixture.as_ref().map_or(0, |m| m.components.len())),
        );
    }
    // cracks whose width the 2 mm footprint resolves (1.5 footprints and more)
    let resolved: Vec<_> = meas.cracks.iter().filter(|c| c.true_width_mm >= 1.5 * c.footprint_mm).collect();
    let worst = resolved.iter().map(|c| (c.width_mm - c.true_width_mm).abs()).fold(0.0, f64::max);
    row(
        "measure",
        &format!("{} cracks >= 1.5 footprints: max |w - w_true| ({:.1} s)", resolved.len(), t_meas),
        format!("{worst:.2} mm"),
        "<= 0.3 mm",
    );
    let below = meas.cracks.iter().filter(|c| c.true_width_mm < 1.5 * c.footprint_mm).count();
    let fp = meas.cracks.iter().map(|c| c.footprint_mm).sum::<f64>() / meas.cracks.len().max(1) as f64;
    row(
        "measure",
        &format!("{below} narrower cracks: bounded by the footprint"),
        format!("{fp:.1} mm"),
        "(the resolution)",
    );
    let len = meas.cracks.iter().map(|c| (c.length_m / c.true_length_m - 1.0).abs() * 100.0).fold(0.0, f64::max);
    row(
        "measure",
        &format!("{} crack lengths: max relative error", meas.cracks.len()),
        format!("{len:.2} %"),
        "<= 1 %",
    );
    let sq = meas.squares.iter().flat_map(|q| q.sides_m.iter().map(|v| (v - 0.2).abs())).fold(0.0, f64::max);
    row("measure", &format!("{} squares from 4 corner pixels: max side error", meas.squares.len()), mm(sq), "<= 2 mm");
    let gauge_measured = meas.gauge.iter().filter(|g| g.width_mm.is_finite()).count();
    if gauge_measured > 0 && meas.smallest_reliable_bar_mm(0.3).is_some() {
        row(
            "measure",
            "gauge: smallest bar, all wider within 0.3 mm",
            meas.smallest_reliable_bar_mm(0.3).map_or("none".to_string(), |w| format!("{w} mm")),
            format!(
                "footprint {:.1} mm",
                meas.gauge.iter().map(|g| g.footprint_mm).filter(|v| v.is_finite()).sum::<f64>()
                    / gauge_measured as f64
            ),
        );
    } else {
        // the small preset's gauge sits on its 8-bit camera, whose white card clips
        row(
            "measure",
            &format!("gauge: {} bars, no width (white card clipped)", meas.gauge.len()),
            "-",
            "8-bit sensor",
        );
    }
    row("report", "self-contained HTML (inline SVG)", format!("{} kB", std::fs::metadata(&report)?.len() / 1024), "");
    Ok(())
}

use crate::progress::bar;
use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::profile_stage::{self, Progress};
use tunnelrecon_survey::Survey;

/// Fit the tunnel's cross-sections: axis, slices, robust ellipses (paper 2.1, 4.1)
///
/// Writes DIR/profile.json, DIR/sections.csv, DIR/blocks.csv and
/// DIR/figures/ (one SVG per section and continuity.svg).
///
/// The axis is straight per block unless survey.toml says `[axis] model =
/// "curve"` (a smooth 3-D centre line through the section centres, sections
/// normal to it, chainage its 3-D arc length) or `[axis] file =
/// "alignment.csv"` (the design alignment, chainage_m,x,y,z); profile.json's
/// `axis.polyline_world` then holds the centre line (docs/profile.md).
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon profile survey.toml --out run/\n  tunnelrecon profile survey.toml --out run/ --block 3\n  tunnelrecon simulate --preset curve-small --out curve/ && tunnelrecon profile curve/survey.toml --out curve-run/"
)]
pub struct Args {
    /// the survey.toml
    survey: PathBuf,
    /// output folder
    #[arg(long)]
    out: PathBuf,
    /// fit only this block (0-based)
    #[arg(long)]
    block: Option<usize>,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let survey = Survey::load(&a.survey)?;
    let pb = bar(quiet, None, "profile");
    let cb = |p: Progress| match p {
        Progress::Reading { pass, points, total } => {
            if let Some(t) = total {
                pb.set_length(t);
            }
            pb.set_position(points);
            pb.set_message(format!("pass {pass}: reading points"));
        }
        Progress::Fitted { iteration, axis_moved_m } => {
            pb.set_message(format!("iteration {iteration}: axis moved {:.3} mm", axis_moved_m * 1000.0));
        }
    };
    let r = profile_stage::run(&survey, &a.out, a.block, &cb)?;
    pb.finish_and_clear();
    if !quiet {
        println!(
            "{} sections in {} blocks from {} points ({:.1} s: {:.1} s reading, {:.2} s fitting); wrote {}",
            r.sections.len(),
            r.blocks.len(),
            r.n_points,
            r.timings.total_s,
            r.timings.decode_s,
            r.timings.fit_s,
            a.out.join("profile.json").display()
        );
        println!("block  section  chainage_m      a_m      b_m   phi_rad   rms_mm  radial_%  inliers/points");
        for s in &r.sections {
            println!(
                "{:>5}  {:>7}  {:>10.2}  {:>7.4}  {:>7.4}  {:>8.4}  {:>7.2}  {:>8.3}  {}/{}",
                s.block,
                s.section,
                s.chainage_m,
                s.a_m,
                s.b_m,
                s.phi_rad,
                s.rms_m * 1000.0,
                s.radial_error_pct,
                s.n_inliers,
                s.n_points
            );
        }
    }
    Ok(())
}

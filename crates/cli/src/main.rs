//! `tunnelrecon`: metric, georeferenced 3D of tunnel linings from a mobile
//! survey. The binary parses arguments and glues the library crates; it
//! computes nothing itself.

mod commands;
mod exit;
mod progress;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

const EXAMPLES: &str = "\
Examples:
  tunnelrecon demo                                     simulate a survey, run it, print the accuracy
  tunnelrecon run survey.toml --out run/              every stage, resumable, then run/report.html
  tunnelrecon profile survey.toml --out run/          fit the tunnel's cross-sections
  tunnelrecon calibrate survey.toml --out run/        calibrate every camera from its targets
  tunnelrecon reconstruct survey.toml --out run/      every pixel to 3D, stitched block clouds
  tunnelrecon ortho survey.toml --out run/            developed orthophotos at 1 mm/px
  tunnelrecon compare mls.laz run/clouds/block-00.laz --method c2c --out c2c.laz --report c2c.json
  tunnelrecon measure --run run/ --image lw-cam01-b00 --pixels cracks.csv --out meas/
                                                       pixels to 3D, crack widths in mm
  tunnelrecon detect-cracks crop.tif --pixel-mm 0.2 --out cracks/
                                                       find cracks on an image: mask, lengths, widths
  tunnelrecon fit-ellipse section.csv                  fit one section (x,y CSV), print JSON
  tunnelrecon sor mls.laz mls-clean.laz --k 6 --sigma 1.0
  tunnelrecon simulate --preset small --out sim/        a survey with its ground truth
  tunnelrecon view run/                                the inspection workstation: http://127.0.0.1:8686/

Exit codes: 0 success, 2 bad input (the message names the file and key or line),
1 internal error (please report it).";

#[derive(Parser)]
#[command(name = "tunnelrecon", version, about = "Metric, georeferenced 3D reconstruction of tunnel linings from MLS clouds and line-scan images", after_help = EXAMPLES)]
struct Cli {
    /// more log output (-v info, -vv debug); RUST_LOG overrides
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// only errors
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Profile(commands::profile::Args),
    Calibrate(commands::calibrate::Args),
    Reconstruct(commands::reconstruct::Args),
    Ortho(commands::ortho::Args),
    Compare(commands::compare::Args),
    Change(commands::change::Args),
    Measure(commands::measure::Args),
    Cracks(commands::cracks::Args),
    DetectCracks(commands::detect_cracks::Args),
    Report(commands::report::Args),
    Run(commands::run::Args),
    FitEllipse(commands::fit_ellipse::Args),
    Sor(commands::sor::Args),
    Simulate(commands::simulate::Args),
    Demo(commands::demo::Args),
    View(commands::view::Args),
}

fn main() -> ExitCode {
    exit::install_panic_hook();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let level = if cli.quiet {
        "error"
    } else {
        match cli.verbose {
            0 => "warn",
            1 => "info",
            _ => "debug",
        }
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false).init();
    let quiet = cli.quiet;
    let result = match cli.command {
        Command::Profile(a) => commands::profile::run(a, quiet),
        Command::Calibrate(a) => commands::calibrate::run(a, quiet),
        Command::Reconstruct(a) => commands::reconstruct::run(a, quiet),
        Command::Ortho(a) => commands::ortho::run(a, quiet),
        Command::Compare(a) => commands::compare::run(a, quiet),
        Command::Change(a) => commands::change::run(a, quiet),
        Command::Measure(a) => commands::measure::run(a, quiet),
        Command::Cracks(a) => commands::cracks::run(a, quiet),
        Command::DetectCracks(a) => commands::detect_cracks::run(a, quiet),
        Command::Report(a) => commands::report::run(a, quiet),
        Command::Run(a) => commands::run::run(a, quiet),
        Command::FitEllipse(a) => commands::fit_ellipse::run(a),
        Command::Sor(a) => commands::sor::run(a, quiet),
        Command::Simulate(a) => commands::simulate::run(a, quiet),
        Command::Demo(a) => commands::demo::run(a, quiet),
        Command::View(a) => commands::view::run(a, quiet),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => exit::report(&e),
    }
}

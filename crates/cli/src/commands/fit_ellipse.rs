use crate::exit::BadInput;
use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::fit_section::{fit_section_file, FitSectionParams};

/// Fit one cross-section with an ellipse and print the fit as JSON
///
/// Input: a CSV/XYZ of x,y (a header naming the columns is optional) or a
/// PLY/XYZ polyline. 3D points are projected onto their best-fit plane
/// (x horizontal, y up). With 50 points or more the robust fit rejects
/// clutter; fewer points get a plain orthogonal-distance fit.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon fit-ellipse section.csv\n  tunnelrecon fit-ellipse slice.ply --sector=-30,210"
)]
pub struct Args {
    /// points file
    file: PathBuf,
    /// only points within this angular sector about the centre (degrees, ccw from +x): FROM,TO
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    sector: Option<Vec<f64>>,
    /// always use the plain orthogonal-distance fit of all points
    #[arg(long)]
    plain: bool,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(s) = &a.sector {
        if s.len() != 2 || s.iter().any(|x| !x.is_finite()) {
            return Err(BadInput(format!("--sector needs FROM,TO in degrees (two numbers), got {s:?}")).into());
        }
    }
    let params = FitSectionParams { sector_deg: a.sector.map(|s| [s[0], s[1]]), plain: a.plain };
    let fit = fit_section_file(&a.file, &params)?;
    // through a JSON value: its keys sorted, as this command has always printed them
    println!("{}", serde_json::to_string_pretty(&serde_json::to_value(&fit)?)?);
    Ok(())
}

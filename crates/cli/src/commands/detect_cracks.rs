use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::cracks::{check_pixel_mm, detect, read_image, write_outputs, Params};

/// Find cracks on one image (8/16-bit TIFF or PNG, 8-bit JPEG): centrelines, lengths,
/// widths in mm; long straight joints apart
///
/// The classical detector (docs/cracks.md): a multi-scale ridge filter for
/// dark lines, centrelines by non-maximum suppression and hysteresis,
/// traced into polylines; long straight lines are joints (DIR/joints.csv),
/// regular rings are dropped; widths by the intensity (area) model,
/// sub-pixel. Writes DIR/mask.png (255 crack, 0 not, the image's size),
/// DIR/cracks.csv (crack,block,length_m,width_mean_mm,width_max_mm,confidence;
/// block is empty for an image) and DIR/joints.csv
/// (joint,length_m,angle_deg,row0,col0,row1,col1). Each file is written
/// atomically, and nothing is written when the input is bad.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon detect-cracks ortho-crop.tif --pixel-mm 0.2 --nodata 0 --out cracks/\n  tunnelrecon detect-cracks photo.png --pixel-mm 0.1 --high 0.12 --out cracks/\n  tunnelrecon detect-cracks wall.jpg --pixel-mm 0.15 --out cracks/\n\nThe thresholds are on the ridge response in log-contrast units: a crack\nwhose floor is 45 % darker than the lining (-ln 0.55 = 0.6) and at least\n2 px wide responds about 0.48 x 0.6 = 0.29."
)]
pub struct Args {
    /// the image (8- or 16-bit grayscale TIFF, or PNG; colour PNG as the mean of its channels)
    image: PathBuf,
    /// the pixel size on the lining (mm)
    #[arg(long)]
    pixel_mm: f64,
    /// output folder (created; its three files replaced)
    #[arg(long)]
    out: PathBuf,
    /// hysteresis seed threshold on the ridge response
    #[arg(long, default_value_t = Params::default().high)]
    high: f64,
    /// hysteresis growth threshold
    #[arg(long, default_value_t = Params::default().low)]
    low: f64,
    /// the value of pixels without data (a crop of a tunnelrecon ortho: 0):
    /// filled before the filter and kept out of its response, so that the
    /// edge of the coverage is not found as a crack or a joint
    #[arg(long)]
    nodata: Option<f32>,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    check_pixel_mm(a.pixel_mm)?;
    check_thresholds(a.low, a.high)?;
    let img = read_image(&a.image)?;
    let params = Params { high: a.high, low: a.low, nodata: a.nodata, ..Params::default() };
    let d = detect(&img, a.pixel_mm, &params)?;
    let files = write_outputs(&a.out, &d)?;
    if !quiet {
        let len: f64 = d.cracks.iter().map(|c| c.length_px).sum::<f64>() * a.pixel_mm * 1e-3;
        let jl: f64 = d.joints.iter().map(|c| c.length_px).sum::<f64>() * a.pixel_mm * 1e-3;
        println!(
            "{} x {} px at {} mm/px: {} cracks ({len:.3} m), {} joint pieces ({jl:.3} m), {} rings and {} gauge bars dropped",
            d.width,
            d.height,
            a.pixel_mm,
            d.cracks.len(),
            d.joints.len(),
            d.rings_dropped,
            d.gauge_bars_dropped
        );
        for f in files {
            println!("wrote {}", f.display());
        }
    }
    Ok(())
}

/// The hysteresis thresholds: `0 < low <= high`, finite.
pub fn check_thresholds(low: f64, high: f64) -> Result<()> {
    if !(low > 0.0 && high >= low && high.is_finite()) {
        return Err(crate::exit::BadInput(format!("--low {low} / --high {high}: need 0 < low <= high, finite")).into());
    }
    Ok(())
}

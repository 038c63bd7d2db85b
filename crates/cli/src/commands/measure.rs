use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::measure_stage::{run as measure, Request, Target};

/// Measure on a calibrated image or an orthophoto: pixels to world points,
/// polyline lengths, crack widths (mm), square-target checks (paper 5)
///
/// The pixel file is CSV: `id,image_row,image_col[,polyline]`; pixels with
/// the same polyline value form a polyline in file order. Writes
/// OUTDIR/points.csv (id,image_row,image_col,polyline,x,y,z),
/// polylines.csv (polyline,n_vertices,length_m,width_mean_mm,width_std_mm,
/// footprint_mm,contrast,kind), widths.csv (per vertex), squares.csv (with
/// --square), polylines.geojson (3D LineStrings) and polylines.ply.
///
/// Crack width: at each vertex the intensity across the crack, sampled along
/// its normal on the lining (so the image's metric scale in that direction
/// counts); width = the integrated darkness / the crack floor's darkness.
/// The footprint column is the pixel's size across the crack: widths below
/// about two footprints are bounded by the resolution.
///
/// A whole-run image (a vehicle survey's, docs/trajectory.md): its pixels
/// are cast through the trajectory and calibrated mounting onto the lining
/// swept along the centre line, and found back through the image's inverse
/// (the scan line whose plane holds a lining point).
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon measure --run run/ --image lw-cam01-b00 --pixels cracks.csv --out meas/\n  tunnelrecon measure --run run/ --ortho 0 --pixels square.csv --square S1 --out meas-ortho/\n\nPixel file:\n  id,image_row,image_col,polyline\n  p1,1520.5,880,crack-1\n  p2,1523,910,crack-1"
)]
pub struct Args {
    /// the run folder (written by `run`, or by `calibrate`/`ortho`)
    #[arg(long)]
    run: PathBuf,
    /// the image id (pixels are image rows = sensor pixels, columns = scan lines)
    #[arg(long, conflicts_with = "ortho", required_unless_present = "ortho")]
    image: Option<String>,
    /// measure on the orthophoto of this block instead (pixels are ortho rows/columns)
    #[arg(long)]
    ortho: Option<usize>,
    /// the pixel CSV
    #[arg(long)]
    pixels: PathBuf,
    /// output folder
    #[arg(long)]
    out: PathBuf,
    /// polylines that are square targets (four corners in order): sides and diagonals
    #[arg(long)]
    square: Vec<String>,
    /// the crack floor's relative darkness (1 - I/background), when known; else estimated per crack
    #[arg(long)]
    crack_contrast: Option<f64>,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let target = match (a.image, a.ortho) {
        (Some(id), _) => Target::Image(id),
        (None, Some(k)) => Target::Ortho(k),
        (None, None) => unreachable!("clap requires --image or --ortho"),
    };
    let req =
        Request { run_dir: a.run, target, pixels: a.pixels, out: a.out, squares: a.square, contrast: a.crack_contrast };
    let (m, files) = measure(&req)?;
    if !quiet {
        println!("{} pixels, {} polylines", m.points.len(), m.polylines.len());
        for p in &m.polylines {
            let mut line = format!("  {}: {} vertices, length {:.4} m", p.name, p.world.len(), p.length_m);
            if let Some(w) = &p.widths {
                if w.mean_m.is_finite() {
                    line += &format!(
                        ", width {:.2} +- {:.2} mm (footprint {:.2} mm)",
                        w.mean_m * 1e3,
                        if w.std_m.is_finite() { w.std_m * 1e3 } else { 0.0 },
                        w.footprint_m * 1e3
                    );
                } else {
                    let why = w.vertices.iter().find_map(|v| v.note).unwrap_or("no vertex measured");
                    line += &format!(", no width ({why})");
                }
            }
            if let Some((s, d)) = &p.square {
                line += &format!(
                    ", sides {:.1} {:.1} {:.1} {:.1} mm, diagonals {:.1} {:.1} mm",
                    s[0] * 1e3,
                    s[1] * 1e3,
                    s[2] * 1e3,
                    s[3] * 1e3,
                    d[0] * 1e3,
                    d[1] * 1e3
                );
            }
            println!("{line}");
        }
        for f in files {
            println!("wrote {}", f.display());
        }
    }
    Ok(())
}

use crate::exit::BadInput;
use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_cloud::read_all;
use tunnelrecon_geometry::line_fit::pca;
use tunnelrecon_geometry::odf::{self, OdfParams};
use tunnelrecon_geometry::robust::{self, RobustParams};
use tunnelrecon_geometry::{halir_flusser, BlockFrame, P2};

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
    let cloud = read_all(&a.file)?;
    let flat = cloud.z.iter().all(|z| (*z - cloud.z[0]).abs() < 1e-9);
    let (xy, frame): (Vec<P2>, Option<BlockFrame>) = if flat {
        ((0..cloud.len()).map(|i| [cloud.x[i], cloud.y[i]]).collect(), None)
    } else {
        let rows = cloud.to_rows();
        let p = pca(rows.iter().copied()).ok_or_else(|| BadInput(format!("{}: no points", a.file.display())))?;
        let (c, normal) = (p.centroid, p.normal());
        let normal = if normal[0] < 0.0 || (normal[0] == 0.0 && normal[1] < 0.0) { normal.map(|v| -v) } else { normal };
        let f = BlockFrame::new(c, normal, 0.0).map_err(|_| {
            BadInput(format!("{}: the points lie in a horizontal plane; give x,y columns instead", a.file.display()))
        })?;
        (
            rows.iter()
                .map(|p| {
                    let l = f.block_from_world(*p);
                    [l[0], l[2]]
                })
                .collect(),
            Some(f),
        )
    };
    let json = if xy.len() >= 50 && !a.plain {
        let params = RobustParams { sector_deg: a.sector.map(|s| [s[0], s[1]]), ..Default::default() };
        let f = robust::fit(&xy, &params).map_err(|e| BadInput(format!("{}: {e}", a.file.display())))?;
        let e = f.ellipse;
        serde_json::json!({
            "a_m": e.a_m, "b_m": e.b_m, "phi_rad": e.phi_rad, "x0_m": e.x0_m, "y0_m": e.y0_m,
            "rms_m": f.rms_m, "mse_m2": f.mse_m2, "radial_error_pct": f.radial_error_pct,
            "n_points": f.n_points, "n_inliers": f.n_inliers, "method": "robust",
            "std": {"x0_m": f.std[0], "y0_m": f.std[1], "a_m": f.std[2], "b_m": f.std[3], "phi_rad": f.std[4]},
            "center_world": frame.map(|fr| fr.world_from_block([e.x0_m, 0.0, e.y0_m])),
        })
    } else {
        let start = halir_flusser::fit(&xy).map_err(|e| BadInput(format!("{}: {e}", a.file.display())))?;
        let f = odf::fit(&xy, None, start, &OdfParams::default())
            .map_err(|e| BadInput(format!("{}: {e}", a.file.display())))?;
        let e = f.ellipse;
        let rad = xy.iter().map(|p| e.radial_error_pct(*p)).sum::<f64>() / xy.len() as f64;
        serde_json::json!({
            "a_m": e.a_m, "b_m": e.b_m, "phi_rad": e.phi_rad, "x0_m": e.x0_m, "y0_m": e.y0_m,
            "rms_m": f.mse_m2.sqrt(), "mse_m2": f.mse_m2, "radial_error_pct": rad,
            "n_points": xy.len(), "n_inliers": xy.len(), "method": "orthogonal",
            "std": {"x0_m": f.std[0], "y0_m": f.std[1], "a_m": f.std[2], "b_m": f.std[3], "phi_rad": f.std[4]},
            "center_world": frame.map(|fr| fr.world_from_block([e.x0_m, 0.0, e.y0_m])),
        })
    };
    println!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}

use crate::exit::BadInput;
use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::compare_files::{
    compare_files, Aggregate, C2cParams, CompareFiles, CorePoints, LocalModel, M3c2Params, Method as FileMethod,
    NormalsToward, DEFAULT_CORE_SPACING_M,
};

/// Distances between two clouds: C2C (CloudCompare's) or M3C2 (Lague et al. 2013)
///
/// C2C writes the compared cloud, in its order, with the extra dimension
/// c2c_distance. M3C2 writes the core points with m3c2_distance, lod95, n1,
/// n2, nx, ny, nz and significant; normals point toward the tunnel axis (of
/// --profile DIR/profile.json, else the reference cloud's principal line,
/// or --orient-toward). All sizes are radii: CloudCompare's M3C2 dialog asks
/// for diameters (its "normal scale" = 2 x --normal-radius, its "projection
/// scale" = 2 x --cylinder-radius); py4dgeo's names: normal_radii,
/// cylinder_radius, max_distance (= --max-depth), registration_error.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon compare mls.laz run/clouds/block-00.laz --method c2c --out c2c.laz --report c2c.json\n  tunnelrecon compare mls.laz run/clouds/block-00.laz --method m3c2 --profile run/profile.json --normal-radius 0.1 --cylinder-radius 0.05 --max-depth 0.3 --out m3c2.laz --report m3c2.json"
)]
pub struct Args {
    /// the reference cloud (e.g. the MLS cloud)
    reference: PathBuf,
    /// the compared cloud
    compared: PathBuf,
    /// c2c or m3c2
    #[arg(long, value_enum)]
    method: Method,
    /// output cloud (.las .laz .ply .xyz)
    #[arg(long)]
    out: PathBuf,
    /// statistics (mean, std, median, p95, max, histogram, 1-3 component Gaussian mixture) as JSON; an SVG beside it
    #[arg(long)]
    report: Option<PathBuf>,
    /// C2C: distances above this are reported as this (m)
    #[arg(long)]
    max_distance: Option<f64>,
    /// C2C: least-squares plane of the k nearest reference points instead of the nearest point
    #[arg(long)]
    plane_k: Option<usize>,
    /// M3C2: core points (default: the reference subsampled every --core-spacing)
    #[arg(long)]
    core_points: Option<PathBuf>,
    /// M3C2: spacing of the default core points (m)
    #[arg(long, default_value_t = DEFAULT_CORE_SPACING_M)]
    core_spacing: f64,
    /// M3C2: radius of the normal estimation (m); several, comma-separated,
    /// for multi-scale normals (per core point the most planar radius)
    #[arg(long, value_delimiter = ',', default_values_t = M3c2Params::default().normal_radii_m)]
    normal_radius: Vec<f64>,
    /// M3C2: radius of the projection cylinder (m)
    #[arg(long, default_value_t = M3c2Params::default().cylinder_radius_m)]
    cylinder_radius: f64,
    /// M3C2: half-length of the cylinder along the normal (m)
    #[arg(long, default_value_t = M3c2Params::default().max_depth_m)]
    max_depth: f64,
    /// M3C2: registration error added to the level of detection (m)
    #[arg(long, default_value_t = M3c2Params::default().registration_error_m)]
    registration_error: f64,
    /// M3C2: orient normals toward the axis of this profile.json
    #[arg(long)]
    profile: Option<PathBuf>,
    /// M3C2: orient normals toward this point: X,Y,Z
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    orient_toward: Option<Vec<f64>>,
    /// M3C2: mean/std (default) or median/IQR
    #[arg(long, value_enum, default_value = "mean")]
    aggregate: AggregateArg,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Method {
    C2c,
    M3c2,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum AggregateArg {
    Mean,
    Median,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let method = match a.method {
        Method::C2c => FileMethod::C2c(C2cParams {
            model: match a.plane_k {
                Some(k) => LocalModel::Plane { k },
                None => LocalModel::None,
            },
            max_distance_m: a.max_distance,
        }),
        Method::M3c2 => {
            let core = match a.core_points {
                Some(p) => CorePoints::File(p),
                None => {
                    if !(a.core_spacing > 0.0) {
                        return Err(BadInput(format!(
                            "--core-spacing {} must be a positive distance in metres",
                            a.core_spacing
                        ))
                        .into());
                    }
                    CorePoints::Spacing(a.core_spacing)
                }
            };
            let toward = if let Some(v) = &a.orient_toward {
                if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                    return Err(BadInput(format!("--orient-toward needs X,Y,Z (three numbers), got {v:?}")).into());
                }
                NormalsToward::Point([v[0], v[1], v[2]])
            } else if let Some(p) = a.profile {
                NormalsToward::ProfileAxis(p)
            } else {
                NormalsToward::ReferenceLine
            };
            let params = M3c2Params {
                normal_radii_m: a.normal_radius,
                cylinder_radius_m: a.cylinder_radius,
                max_depth_m: a.max_depth,
                registration_error_m: a.registration_error,
                aggregate: match a.aggregate {
                    AggregateArg::Mean => Aggregate::MeanStd,
                    AggregateArg::Median => Aggregate::MedianIqr,
                },
                ..M3c2Params::default()
            };
            FileMethod::M3c2 { params, core, toward }
        }
    };
    let job = CompareFiles { reference: a.reference, compared: a.compared, out: a.out, report: a.report, method };
    let r = compare_files(&job)?;
    let s = &r.summary;
    if !quiet {
        println!(
            "{} values ({} without data): mean {:.2} mm, std {:.2} mm, median {:.2} mm, p95 |d| {:.2} mm, max |d| {:.2} mm; {:.2} s reading, {:.2} s computing",
            s.n,
            s.n_no_data,
            s.mean_m * 1e3,
            s.std_m * 1e3,
            s.median_m * 1e3,
            s.p95_abs_m * 1e3,
            s.max_abs_m * 1e3,
            r.timing.read,
            r.timing.compute
        );
        if let Some(m) = &s.mixture {
            for (k, c) in m.components.iter().enumerate() {
                println!(
                    "  D{}: weight {:.3}, mean {:.2} mm, sigma {:.2} mm",
                    k + 1,
                    c.weight,
                    c.mean * 1e3,
                    c.sigma * 1e3
                );
            }
        }
    }
    Ok(())
}

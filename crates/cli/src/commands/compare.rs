use crate::exit::BadInput;
use anyhow::Result;
use std::path::PathBuf;
use std::time::Instant;
use tunnelrecon_cloud::{create, read_all, ExtraDim, ExtraType, PointChunk, WriteOptions};
use tunnelrecon_compare::c2c::{c2c, C2cParams, LocalModel};
use tunnelrecon_compare::m3c2::{m3c2, subsample, Aggregate, M3c2Params, Orientation};
use tunnelrecon_compare::summary::summarize;
use tunnelrecon_geometry::line_fit::fit_line;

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
    #[arg(long, default_value_t = 0.1)]
    core_spacing: f64,
    /// M3C2: radius of the normal estimation (m); several, comma-separated,
    /// for multi-scale normals (per core point the most planar radius)
    #[arg(long, value_delimiter = ',', default_value = "0.1")]
    normal_radius: Vec<f64>,
    /// M3C2: radius of the projection cylinder (m)
    #[arg(long, default_value_t = 0.05)]
    cylinder_radius: f64,
    /// M3C2: half-length of the cylinder along the normal (m)
    #[arg(long, default_value_t = 0.3)]
    max_depth: f64,
    /// M3C2: registration error added to the level of detection (m)
    #[arg(long, default_value_t = 0.0)]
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
    let t0 = Instant::now();
    let reference = read_all(&a.reference)?.to_rows();
    let compared_chunk = read_all(&a.compared)?;
    let compared = compared_chunk.to_rows();
    let t_read = t0.elapsed().as_secs_f64();
    let t = Instant::now();
    let t_compute;
    let (values, params) = match a.method {
        Method::C2c => {
            let model = match a.plane_k {
                Some(k) => LocalModel::Plane { k },
                None => LocalModel::None,
            };
            let d = c2c(&reference, &compared, &C2cParams { model, max_distance_m: a.max_distance })
                .map_err(|e| BadInput(e.to_string()))?;
            t_compute = t.elapsed().as_secs_f64();
            let t_w = Instant::now();
            let mut w = create(
                &a.out,
                WriteOptions {
                    extras: vec![ExtraDim::new("c2c_distance", ExtraType::F64, "C2C distance (m)")],
                    ..Default::default()
                },
            )?;
            w.write(&compared_chunk, &[&d])?;
            w.finish()?;
            tracing::info!("wrote {} in {:.1} s", a.out.display(), t_w.elapsed().as_secs_f64());
            (
                d,
                serde_json::json!({"method": "c2c", "local_model": a.plane_k.map(|k| format!("least-squares plane of {k} neighbours")).unwrap_or("nearest point".into()), "max_distance_m": a.max_distance}),
            )
        }
        Method::M3c2 => {
            let core = match &a.core_points {
                Some(p) => read_all(p)?.to_rows(),
                None => {
                    if !(a.core_spacing > 0.0) {
                        return Err(BadInput(format!(
                            "--core-spacing {} must be a positive distance in metres",
                            a.core_spacing
                        ))
                        .into());
                    }
                    subsample(&reference, a.core_spacing)
                }
            };
            let orientation = if let Some(v) = &a.orient_toward {
                if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                    return Err(BadInput(format!("--orient-toward needs X,Y,Z (three numbers), got {v:?}")).into());
                }
                Orientation::TowardPoint([v[0], v[1], v[2]])
            } else if let Some(p) = &a.profile {
                let text = std::fs::read_to_string(p).map_err(|e| BadInput(format!("{}: {e}", p.display())))?;
                let j: serde_json::Value = serde_json::from_str(&text)
                    .map_err(|e| BadInput(format!("{}: not a profile.json: {e}", p.display())))?;
                let v3 = |v: &serde_json::Value| -> Option<[f64; 3]> {
                    Some([v[0].as_f64()?, v[1].as_f64()?, v[2].as_f64()?])
                };
                match (v3(&j["axis"]["origin_world"]), v3(&j["axis"]["axis"])) {
                    (Some(point), Some(direction)) => Orientation::TowardAxis { point, direction },
                    _ => return Err(BadInput(format!("{}: no axis.origin_world / axis.axis", p.display())).into()),
                }
            } else {
                let l = fit_line(&reference).map_err(|e| BadInput(format!("{}: {e}", a.reference.display())))?;
                Orientation::TowardAxis { point: l.point, direction: l.direction }
            };
            let p = M3c2Params {
                normal_radii_m: a.normal_radius.clone(),
                cylinder_radius_m: a.cylinder_radius,
                max_depth_m: a.max_depth,
                registration_error_m: a.registration_error,
                orientation,
                aggregate: match a.aggregate {
                    AggregateArg::Mean => Aggregate::MeanStd,
                    AggregateArg::Median => Aggregate::MedianIqr,
                },
            };
            let t_alg = Instant::now();
            let r = m3c2(&reference, &compared, &core, &p).map_err(|e| BadInput(e.to_string()))?;
            t_compute = t_alg.elapsed().as_secs_f64();
            if r.iter().all(|x| x.distance_m.is_nan()) {
                return Err(BadInput(format!(
                    "no core point has points of both clouds in its cylinder (radius {} m, depth {} m): the clouds do not overlap there, or the radii are too small",
                    a.cylinder_radius, a.max_depth
                ))
                .into());
            }
            let mut chunk = PointChunk::default();
            for c in &core {
                chunk.push(*c, 0);
            }
            let col = |f: &dyn Fn(&tunnelrecon_compare::m3c2::M3c2Point) -> f64| r.iter().map(f).collect::<Vec<f64>>();
            let cols = [
                col(&|x| x.distance_m),
                col(&|x| x.lod95_m),
                col(&|x| x.n1 as f64),
                col(&|x| x.n2 as f64),
                col(&|x| x.normal[0]),
                col(&|x| x.normal[1]),
                col(&|x| x.normal[2]),
                col(&|x| x.significant as u8 as f64),
                col(&|x| x.normal_radius_m),
            ];
            let extras = vec![
                ExtraDim::new("m3c2_distance", ExtraType::F64, "M3C2 distance (m)"),
                ExtraDim::new("lod95", ExtraType::F64, "level of detection 95% (m)"),
                ExtraDim::new("n1", ExtraType::U32, "reference points in cylinder"),
                ExtraDim::new("n2", ExtraType::U32, "compared points in cylinder"),
                ExtraDim::new("nx", ExtraType::F32, "normal x"),
                ExtraDim::new("ny", ExtraType::F32, "normal y"),
                ExtraDim::new("nz", ExtraType::F32, "normal z"),
                ExtraDim::new("significant", ExtraType::U8, "|distance| > lod95"),
                ExtraDim::new("normal_radius", ExtraType::F32, "normal radius used (m)"),
            ];
            let mut w = create(&a.out, WriteOptions { extras, ..Default::default() })?;
            let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
            w.write(&chunk, &refs)?;
            w.finish()?;
            let significant = r.iter().filter(|x| x.significant).count();
            (
                cols[0].clone(),
                serde_json::json!({"method": "m3c2", "core_points": core.len(), "normal_radii_m": a.normal_radius, "cylinder_radius_m": a.cylinder_radius, "max_depth_m": a.max_depth, "registration_error_m": a.registration_error,
                    "aggregate": match a.aggregate { AggregateArg::Mean => "mean/std", AggregateArg::Median => "median/iqr" }, "significant": significant,
                    "radii_note": "radii; CloudCompare's dialog uses diameters (2x)"}),
            )
        }
    };
    let t_write = t.elapsed().as_secs_f64() - t_compute;
    let s = summarize(&values, 60);
    if let Some(rp) = &a.report {
        let j = serde_json::json!({"reference": a.reference, "compared": a.compared, "params": params, "summary": s, "timing_s": {"read": t_read, "compute": t_compute, "write_and_core_points": t_write}, "n_reference": reference.len(), "n_compared": compared.len()});
        tunnelrecon_survey::output::write_atomic(rp, serde_json::to_string_pretty(&j)?.as_bytes())?;
        let comps: Vec<(f64, f64, f64)> = s
            .mixture
            .as_ref()
            .map(|m| m.components.iter().map(|c| (c.weight, c.mean, c.sigma)).collect())
            .unwrap_or_default();
        let svg = tunnelrecon_report::distance_figure(
            &format!("{} distances, {} values", params["method"].as_str().unwrap_or(""), s.n),
            &s.histogram_edges_m,
            &s.histogram_counts,
            &comps,
        );
        tunnelrecon_survey::output::write_atomic(&rp.with_extension("svg"), svg.as_bytes())?;
    }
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
            t_read,
            t_compute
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

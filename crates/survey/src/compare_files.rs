//! The comparison of two cloud files (the `compare` command): C2C or M3C2,
//! the distances as extra dimensions of an output cloud, the statistics as
//! JSON with a histogram figure beside it.
//!
//! C2C writes the compared cloud, in its order, with `c2c_distance`. M3C2
//! writes the core points with `m3c2_distance`, `lod95`, `n1`, `n2`, `nx`,
//! `ny`, `nz`, `significant` and `normal_radius` (the dimensions PDAL's
//! filters.m3c2 and CloudCompare name alike). The normals point toward a
//! point, the axis of a run's profile.json, or the reference cloud's
//! principal line ([`NormalsToward`]): a tunnel's normals must never be
//! oriented to +Z.

use crate::output::write_atomic;
use crate::SurveyError;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tunnelrecon_cloud::{create, read_all, ExtraDim, ExtraType, PointChunk, WriteOptions};
use tunnelrecon_compare::c2c::c2c;
use tunnelrecon_compare::m3c2::{m3c2, output_columns, output_dims, subsample, Orientation};
use tunnelrecon_compare::summary::summarize;
use tunnelrecon_geometry::line_fit::fit_line;
use tunnelrecon_geometry::P3;
use tunnelrecon_rundir::{CompareReportParams, CompareReportRecord, ProfileRecord};

// the parameter and result types of the comparison, for the callers
pub use tunnelrecon_compare::c2c::{C2cParams, LocalModel};
pub use tunnelrecon_compare::m3c2::{Aggregate, M3c2Params, DEFAULT_CORE_SPACING_M};
pub use tunnelrecon_compare::summary::Summary;

/// Where the M3C2 normals point.
#[derive(Debug, Clone, PartialEq)]
pub enum NormalsToward {
    /// toward this world point
    Point(P3),
    /// toward the tunnel axis of this profile.json (a run's `profile` output)
    ProfileAxis(PathBuf),
    /// toward the reference cloud's principal line (its PCA axis)
    ReferenceLine,
}

/// Where the M3C2 core points come from.
#[derive(Debug, Clone, PartialEq)]
pub enum CorePoints {
    /// the points of this cloud file
    File(PathBuf),
    /// the reference subsampled on a voxel grid of this spacing (m)
    Spacing(f64),
}

/// The comparison and its parameters.
#[derive(Debug, Clone)]
pub enum Method {
    /// cloud-to-cloud distance
    C2c(C2cParams),
    /// M3C2 (Lague et al. 2013); `params.orientation` is replaced by `toward`
    M3c2 {
        /// radii, depth, registration error, aggregation
        params: M3c2Params,
        /// the core points
        core: CorePoints,
        /// the normals' orientation
        toward: NormalsToward,
    },
}

/// What [`compare_files`] reads and writes.
#[derive(Debug, Clone)]
pub struct CompareFiles {
    /// the reference cloud (e.g. the MLS cloud)
    pub reference: PathBuf,
    /// the compared cloud
    pub compared: PathBuf,
    /// the output cloud (.las .laz .ply .xyz)
    pub out: PathBuf,
    /// the statistics as JSON (and an SVG with the same stem), if wanted
    pub report: Option<PathBuf>,
    /// the comparison
    pub method: Method,
}

/// Wall times of [`compare_files`] (s).
pub use tunnelrecon_rundir::CompareReportTiming as CompareTiming;

/// What [`compare_files`] found.
#[derive(Debug, Clone)]
pub struct CompareOutcome {
    /// the statistics of the distances
    pub summary: Summary,
    /// reference points
    pub n_reference: usize,
    /// compared points
    pub n_compared: usize,
    /// wall times
    pub timing: CompareTiming,
}

fn local_model_name(m: LocalModel) -> String {
    match m {
        LocalModel::Plane { k } => format!("least-squares plane of {k} neighbours"),
        LocalModel::None => "nearest point".into(),
    }
}

/// The tunnel axis of a run's profile.json.
fn profile_axis(p: &Path) -> Result<Orientation, SurveyError> {
    let r: ProfileRecord = tunnelrecon_rundir::read_json(p, "profile.json")?;
    Ok(Orientation::TowardAxis { point: r.axis.frame.origin_world, direction: r.axis.frame.axis })
}

/// Compare two cloud files (see the module doc); write the output cloud
/// and, if asked, the report JSON and its histogram SVG.
///
/// # Errors
/// Unreadable or empty clouds, parameters out of range, a profile.json
/// without an axis, a reference without a principal line, M3C2 core points
/// none of which sees both clouds, writing.
pub fn compare_files(job: &CompareFiles) -> Result<CompareOutcome, SurveyError> {
    let t0 = Instant::now();
    let reference = read_all(&job.reference)?.to_rows();
    let compared_chunk = read_all(&job.compared)?;
    let compared = compared_chunk.to_rows();
    let t_read = t0.elapsed().as_secs_f64();
    let failed =
        |source| SurveyError::Compare { reference: job.reference.clone(), compared: job.compared.clone(), source };
    let t = Instant::now();
    let t_compute;
    let (values, params) = match &job.method {
        Method::C2c(p) => {
            let d = c2c(&reference, &compared, p).map_err(failed)?;
            t_compute = t.elapsed().as_secs_f64();
            let t_w = Instant::now();
            let mut w = create(
                &job.out,
                WriteOptions {
                    extras: vec![ExtraDim::new("c2c_distance", ExtraType::F64, "C2C distance (m)")],
                    ..Default::default()
                },
            )?;
            w.write(&compared_chunk, &[&d])?;
            w.finish()?;
            tracing::info!("wrote {} in {:.1} s", job.out.display(), t_w.elapsed().as_secs_f64());
            (d, CompareReportParams::C2c { local_model: local_model_name(p.model), max_distance_m: p.max_distance_m })
        }
        Method::M3c2 { params, core, toward } => {
            let core = match core {
                CorePoints::File(p) => read_all(p)?.to_rows(),
                CorePoints::Spacing(s) => subsample(&reference, *s),
            };
            let orientation = match toward {
                NormalsToward::Point(q) => Orientation::TowardPoint(*q),
                NormalsToward::ProfileAxis(p) => profile_axis(p)?,
                NormalsToward::ReferenceLine => {
                    let l = fit_line(&reference)
                        .map_err(|source| SurveyError::Fit { path: job.reference.clone(), source })?;
                    Orientation::TowardAxis { point: l.point, direction: l.direction }
                }
            };
            let p = M3c2Params { orientation, ..params.clone() };
            let t_alg = Instant::now();
            let r = m3c2(&reference, &compared, &core, &p).map_err(failed)?;
            t_compute = t_alg.elapsed().as_secs_f64();
            if r.iter().all(|x| x.distance_m.is_nan()) {
                return Err(SurveyError::NoOverlap {
                    cylinder_radius_m: p.cylinder_radius_m,
                    max_depth_m: p.max_depth_m,
                });
            }
            let mut chunk = PointChunk::default();
            for c in &core {
                chunk.push(*c, 0);
            }
            let cols = output_columns(&r);
            let extras = output_dims();
            let mut w = create(&job.out, WriteOptions { extras, ..Default::default() })?;
            let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
            w.write(&chunk, &refs)?;
            w.finish()?;
            let significant = r.iter().filter(|x| x.significant).count();
            let params = CompareReportParams::M3c2 {
                core_points: core.len(),
                normal_radii_m: p.normal_radii_m.clone(),
                cylinder_radius_m: p.cylinder_radius_m,
                max_depth_m: p.max_depth_m,
                registration_error_m: p.registration_error_m,
                aggregate: match p.aggregate {
                    Aggregate::MeanStd => "mean/std",
                    Aggregate::MedianIqr => "median/iqr",
                }
                .into(),
                significant,
                radii_note: "radii; CloudCompare's dialog uses diameters (2x)".into(),
            };
            (cols.into_iter().next().unwrap_or_default(), params)
        }
    };
    let timing = CompareTiming {
        read: t_read,
        compute: t_compute,
        write_and_core_points: t.elapsed().as_secs_f64() - t_compute,
    };
    let s = summarize(&values, 60);
    if let Some(rp) = &job.report {
        let record = CompareReportRecord {
            schema_version: tunnelrecon_rundir::SCHEMA_VERSION,
            reference: job.reference.clone(),
            compared: job.compared.clone(),
            params: params.clone(),
            summary: s.clone(),
            timing_s: timing,
            n_reference: reference.len(),
            n_compared: compared.len(),
        };
        tunnelrecon_rundir::write_json(rp, &record)?;
        let comps: Vec<(f64, f64, f64)> = s
            .mixture
            .as_ref()
            .map(|m| m.components.iter().map(|c| (c.weight, c.mean, c.sigma)).collect())
            .unwrap_or_default();
        let svg = tunnelrecon_report::distance_figure(
            &format!("{} distances, {} values", params.method(), s.n),
            &s.histogram_edges_m,
            &s.histogram_counts,
            &comps,
        );
        write_atomic(&rp.with_extension("svg"), svg.as_bytes())?;
    }
    Ok(CompareOutcome { summary: s, n_reference: reference.len(), n_compared: compared.len(), timing })
}

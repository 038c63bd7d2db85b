//! `GET /api/run`: what the app shows of the run at a glance, built once
//! from the run folder's records when the server starts.

use serde_json::{json, Value};
use tunnelrecon_rundir::{CompareRecord, OrthoRecord, ProfileRecord, SensorRecord};

/// An orthophoto as the app shows it: its sidecar, its pyramid's top
/// level and its 16-bit display stretch `(lo, hi)`.
pub type OrthoShown = (OrthoRecord, u32, Option<(f64, f64)>);

/// One block's records, as far as its stages have run.
#[derive(Debug, Clone, Default)]
pub struct BlockRecords {
    /// the orthophoto sidecar, its pyramid's top level and its 16-bit display stretch
    pub ortho: Option<OrthoShown>,
    /// the pyramid level read from the ortho stage's overview, if any
    pub overview_level: Option<u32>,
    /// whether clouds/block-KK.laz exists
    pub cloud: bool,
    /// the comparison with the LiDAR cloud
    pub compare: Option<CompareRecord>,
}

/// The axis as a polyline `[chainage_m, x, y, z]`: the centre line of a
/// curved axis, else the straight axis' two ends.
pub fn axis_polyline(p: &ProfileRecord) -> Vec<[f64; 4]> {
    if !p.axis.polyline_world.is_empty() {
        return p.axis.polyline_world.clone();
    }
    let f = &p.axis.frame;
    let at = |c: f64| {
        let d = c - f.chainage_at_origin_m;
        [c, f.origin_world[0] + f.axis[0] * d, f.origin_world[1] + f.axis[1] * d, f.origin_world[2] + f.axis[2] * d]
    };
    let c0 = f.chainage_at_origin_m;
    vec![at(c0), at(c0 + p.length_m)]
}

/// The JSON of `GET /api/run` (docs/view.md lists its keys).
pub fn run_json(
    name: &str,
    profile: Option<&ProfileRecord>,
    sensors: &[SensorRecord],
    blocks: &[(usize, BlockRecords)],
    tile_px: u32,
) -> Value {
    let images: Vec<Value> = sensors
        .iter()
        .map(|s| {
            json!({
                "id": s.image, "camera": s.camera, "block": s.block,
                "rmse_m": s.rmse_m, "check_rmse_m": s.check_rmse_m, "loo_rmse_m": s.loo_rmse_m,
                "std": s.std, "warnings": s.warnings,
            })
        })
        .collect();
    let block_json: Vec<Value> = blocks
        .iter()
        .map(|(k, b)| {
            let summary = profile.and_then(|p| p.blocks.iter().find(|s| s.block == *k));
            let ortho = b.ortho.as_ref().map(|(o, top, stretch)| {
                json!({
                    "width_px": o.width_px, "height_px": o.height_px, "bit_depth": o.bit_depth,
                    "resolution_m": o.geometry.resolution_m, "chainage_origin_m": o.geometry.chainage_origin_m,
                    "arc_origin_m": o.geometry.arc_origin_m, "tile_px": tile_px, "top_level": top, "display_stretch": stretch,
                    "images": o.images, "seams": o.seams, "lofted": o.lining.is_some(),
                    "covered_fraction": o.covered_fraction, "overview_level": b.overview_level,
                })
            });
            let stat = |s: &tunnelrecon_compare::summary::Summary| json!({"n": s.n, "median_m": s.median_m, "p95_abs_m": s.p95_abs_m});
            let compare = b.compare.as_ref().map(|c| json!({"c2c": stat(&c.c2c.summary), "m3c2": stat(&c.m3c2.summary)}));
            json!({
                "block": k,
                "chainage_start_m": summary.map(|s| s.chainage_start_m),
                "chainage_end_m": summary.map(|s| s.chainage_end_m),
                "frame": summary.map(|s| s.frame),
                "mean": summary.map(|s| &s.mean),
                "lining_floor_y_m": summary.and_then(|s| s.lining_floor_y_m),
                "ortho": ortho, "cloud": b.cloud, "compare": compare,
            })
        })
        .collect();
    let sections: Vec<Value> = profile
        .map(|p| {
            p.sections
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    json!({
                        "index": i, "block": s.block, "section": s.section, "chainage_m": s.chainage_m,
                        "a_m": s.a_m, "b_m": s.b_m, "phi_rad": s.phi_rad, "x0_m": s.x0_m, "y0_m": s.y0_m,
                        "rms_m": s.rms_m, "n_points": s.n_points, "center_world": s.center_world,
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    json!({
        "name": name,
        "model": profile.map(|p| p.model.clone()),
        "length_m": profile.map(|p| p.length_m),
        "axis": profile.map(|p| json!({"curved": p.axis.is_curved(), "polyline_world": axis_polyline(p), "frame": p.axis.frame})),
        "blocks": block_json,
        "sections": sections,
        "lining": profile.map(|p| p.lining.iter().map(|l| json!({"block": l.block, "chainage_m": l.chainage_m, "points_m": l.points_m, "rms_m": l.rms_m})).collect::<Vec<_>>()).unwrap_or_default(),
        "images": images,
    })
}

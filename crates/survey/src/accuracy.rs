//! Accuracy of a run against a simulated survey's truth (truth/truth.json),
//! for `tunnelrecon demo` and the end-to-end tests. Compares in world
//! coordinates, so the run's own frames (fitted axes) do not matter.

use crate::SurveyError;
use serde::Serialize;
use std::path::Path;

/// Profile accuracy over all fitted sections.
#[derive(Debug, Clone, Serialize)]
pub struct ProfileAccuracy {
    /// sections compared
    pub sections: usize,
    /// largest |a - a_true| (m)
    pub max_abs_da_m: f64,
    /// largest |b - b_true| (m)
    pub max_abs_db_m: f64,
    /// largest distance of a fitted centre from the true axis (m)
    pub max_centre_error_m: f64,
    /// mean |a - a_true| (m)
    pub mean_abs_da_m: f64,
    /// mean |b - b_true| (m)
    pub mean_abs_db_m: f64,
    /// largest |a - a_true| in the fit's standard deviations
    pub max_da_sigmas: f64,
    /// largest |b - b_true| in standard deviations
    pub max_db_sigmas: f64,
    /// largest centre error in standard deviations (of the 2D centre)
    pub max_centre_sigmas: f64,
    /// the true lining (ellipse or horseshoe)
    pub lining: String,
}

fn read_json(path: &Path) -> Result<serde_json::Value, SurveyError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| SurveyError::Read { path: path.to_path_buf(), source })?;
    serde_json::from_str(&text).map_err(|e| SurveyError::Syntax { path: path.to_path_buf(), message: e.to_string() })
}

fn v3(v: &serde_json::Value) -> Option<[f64; 3]> {
    Some([v.get(0)?.as_f64()?, v.get(1)?.as_f64()?, v.get(2)?.as_f64()?])
}

/// Compare `run_dir/profile.json` with `truth.json`.
///
/// # Errors
/// Missing or malformed files.
pub fn profile_accuracy(run_dir: &Path, truth: &Path) -> Result<ProfileAccuracy, SurveyError> {
    let p = read_json(&run_dir.join("profile.json"))?;
    let t = read_json(truth)?;
    let bad = |key: &str| SurveyError::Value {
        path: truth.to_path_buf(),
        key: key.into(),
        message: "missing or malformed".into(),
    };
    let origin = v3(&t["frame"]["origin_world"]).ok_or_else(|| bad("frame.origin_world"))?;
    let axis = v3(&t["frame"]["axis"]).ok_or_else(|| bad("frame.axis"))?;
    let secs = t["sections"].as_array().ok_or_else(|| bad("sections"))?;
    let truth_at = |c: f64| -> Option<(f64, f64)> {
        // linear interpolation of the true sections (every 0.5 m)
        let pts: Vec<(f64, f64, f64)> = secs
            .iter()
            .filter_map(|s| Some((s["chainage_m"].as_f64()?, s["a_m"].as_f64()?, s["b_m"].as_f64()?)))
            .collect();
        let k = pts.partition_point(|q| q.0 <= c).clamp(1, pts.len() - 1);
        let (p0, p1) = (pts[k - 1], pts[k]);
        let f = ((c - p0.0) / (p1.0 - p0.0)).clamp(0.0, 1.0);
        Some((p0.1 + f * (p1.1 - p0.1), p0.2 + f * (p1.2 - p0.2)))
    };
    let fitted = p["sections"].as_array().ok_or_else(|| SurveyError::Value {
        path: run_dir.join("profile.json"),
        key: "sections".into(),
        message: "missing".into(),
    })?;
    let (mut n, mut mda, mut mdb, mut mc, mut sda, mut sdb) = (0, 0.0f64, 0.0f64, 0.0f64, 0.0, 0.0);
    let (mut za, mut zb, mut zc) = (0.0f64, 0.0f64, 0.0f64);
    for s in fitted {
        let (Some(cw), Some(a), Some(b)) = (v3(&s["center_world"]), s["a_m"].as_f64(), s["b_m"].as_f64()) else {
            continue;
        };
        let d = [cw[0] - origin[0], cw[1] - origin[1], cw[2] - origin[2]];
        let c = d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2];
        let Some((ta, tb)) = truth_at(c) else { continue };
        let on_axis = [origin[0] + c * axis[0], origin[1] + c * axis[1], origin[2] + c * axis[2]];
        let ce = ((0..3).map(|k| (cw[k] - on_axis[k]).powi(2)).sum::<f64>()).sqrt();
        let sd = |k: &str| s["std"][k].as_f64().unwrap_or(f64::NAN);
        za = za.max((a - ta).abs() / sd("a_m"));
        zb = zb.max((b - tb).abs() / sd("b_m"));
        zc = zc.max(ce / sd("x0_m").hypot(sd("y0_m")));
        mda = mda.max((a - ta).abs());
        mdb = mdb.max((b - tb).abs());
        mc = mc.max(ce);
        sda += (a - ta).abs();
        sdb += (b - tb).abs();
        n += 1;
    }
    let lining = if t["tunnel"]["horseshoe"].is_null() { "ellipse" } else { "horseshoe" };
    Ok(ProfileAccuracy {
        sections: n,
        max_abs_da_m: mda,
        max_abs_db_m: mdb,
        max_centre_error_m: mc,
        mean_abs_da_m: sda / n.max(1) as f64,
        mean_abs_db_m: sdb / n.max(1) as f64,
        max_da_sigmas: za,
        max_db_sigmas: zb,
        max_centre_sigmas: zc,
        lining: lining.into(),
    })
}

/// Calibration and mapping accuracy of one image against the truth.
#[derive(Debug, Clone, Serialize)]
pub struct ImageAccuracy {
    /// image id
    pub image: String,
    /// check RMSE as reported (against the picked, noisy check targets) (m)
    pub check_rmse_m: Option<f64>,
    /// median error of the truth's check pixels mapped to world (m)
    pub map_median_m: f64,
    /// 95th percentile of the same (m)
    pub map_p95_m: f64,
    /// distance of the sensor at line 0 from the true one (m)
    pub sensor_error_m: f64,
    /// the reported standard deviation of the sensor position (m)
    pub sensor_std_m: f64,
    /// axis angle error (deg)
    pub theta_error_deg: f64,
    /// the reported standard deviation of theta (deg)
    pub theta_std_deg: f64,
}

/// Compare every `run_dir/sensors/<id>.json` with the truth: the mapping at
/// the truth's check pixels and the sensor pose.
///
/// # Errors
/// Missing or malformed files.
pub fn calibration_accuracy(run_dir: &Path, truth: &Path) -> Result<Vec<ImageAccuracy>, SurveyError> {
    let t = read_json(truth)?;
    let sensors = t["sensors"].as_object().cloned().unwrap_or_default();
    let mut out = Vec::new();
    for (id, ts) in sensors {
        let Ok(model) = crate::mapping::load_sensor(run_dir, &id) else { continue };
        let reported = read_json(&run_dir.join("sensors").join(format!("{id}.json")))?;
        let mut errs = Vec::new();
        for c in t["check_pixels"].as_array().into_iter().flatten().filter(|c| c["image"] == id.as_str()) {
            let (Some(i), Some(k), Some(w)) = (c["image_row"].as_f64(), c["image_col"].as_f64(), v3(&c["world"]))
            else {
                continue;
            };
            if let Ok(p) = model.pixel_to_world(i, k) {
                let p: [f64; 3] = p;
                errs.push(((0..3).map(|j| (p[j] - w[j]).powi(2)).sum::<f64>()).sqrt());
            }
        }
        let tw = v3(&ts["sensor_world_first_line"]).unwrap_or([f64::NAN; 3]);
        let rw = v3(&reported["sensor_world_first_line"]).unwrap_or([f64::NAN; 3]);
        // the sensor's position in the section (the along-track offset is c0's, not the pose's)
        let axis = model.frame.axis;
        let d = [rw[0] - tw[0], rw[1] - tw[1], rw[2] - tw[2]];
        let along = d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2];
        let across = ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) - along * along).max(0.0).sqrt();
        let pi = std::f64::consts::PI;
        let te = ((model.pose.theta_rad - ts["theta_deg"].as_f64().unwrap_or(f64::NAN).to_radians() + pi)
            .rem_euclid(2.0 * pi)
            - pi)
            .to_degrees();
        out.push(ImageAccuracy {
            image: id.clone(),
            check_rmse_m: reported["check_rmse_m"].as_f64(),
            map_median_m: tunnelrecon_geometry::stats::percentile(&errs, 50.0).unwrap_or(f64::NAN),
            map_p95_m: tunnelrecon_geometry::stats::percentile(&errs, 95.0).unwrap_or(f64::NAN),
            sensor_error_m: across,
            sensor_std_m: reported["std"]["x_s_m"]
                .as_f64()
                .unwrap_or(f64::NAN)
                .hypot(reported["std"]["y_s_m"].as_f64().unwrap_or(f64::NAN)),
            theta_error_deg: te,
            theta_std_deg: reported["std"]["theta_deg"].as_f64().unwrap_or(f64::NAN),
        });
    }
    Ok(out)
}

/// The truth's 20 cm square measured in a block's orthophoto: its sides
/// along the chainage and along the lining (m), from the dark run through
/// its centre with sub-pixel edges half-way between the plate and the square.
///
/// # Errors
/// Missing or malformed files, no square in the truth.
pub fn ortho_square(run_dir: &Path, truth: &Path, block: usize) -> Result<(f64, f64), SurveyError> {
    use tunnelrecon_recon::ortho::OrthoGeometry;
    let t = read_json(truth)?;
    let side_path = run_dir.join(format!("ortho/block-{block:02}.json"));
    let side = read_json(&side_path)?;
    let g: OrthoGeometry = serde_json::from_value(serde_json::json!({
        "resolution_m": side["resolution_m"], "chainage_origin_m": side["chainage_origin_m"], "arc_origin_m": side["arc_origin_m"],
        "profile": side["profile"], "frame": side["frame"]}))
    .map_err(|e| SurveyError::Syntax { path: side_path.clone(), message: e.to_string() })?;
    let img = tunnelrecon_raster::read_tiff(&run_dir.join(format!("ortho/block-{block:02}.tif")))?;
    let corners: Vec<[f64; 3]> =
        t["squares"][0]["corners_world"].as_array().into_iter().flatten().filter_map(v3).collect();
    if corners.len() != 4 {
        return Err(SurveyError::Value {
            path: truth.to_path_buf(),
            key: "squares[0]".into(),
            message: "no square in the truth".into(),
        });
    }
    let px: Vec<(f64, f64)> = corners.iter().map(|w| g.world_to_pixel(*w)).collect();
    let (rc, cc) = (px.iter().map(|p| p.0).sum::<f64>() / 4.0, px.iter().map(|p| p.1).sum::<f64>() / 4.0);
    let run_length = |vals: Vec<f64>| -> f64 {
        let mid = vals.len() / 2;
        let dark = vals[mid];
        let white = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let thr = 0.5 * (dark + white);
        let (mut a, mut b) = (mid, mid);
        while a > 1 && vals[a - 1] < thr {
            a -= 1;
        }
        while b + 2 < vals.len() && vals[b + 1] < thr {
            b += 1;
        }
        let fa = (thr - vals[a]) / (vals[a - 1] - vals[a]);
        let fb = (thr - vals[b]) / (vals[b + 1] - vals[b]);
        (b - a) as f64 + fa + fb
    };
    let res = g.resolution_m;
    let half = (0.14 / res) as i64;
    let (r0, c0) = (rc.round() as i64, cc.round() as i64);
    let inside = |r: i64, c: i64| r >= 0 && c >= 0 && (r as u32) < img.height && (c as u32) < img.width;
    if !inside(r0 - half, c0 - half) || !inside(r0 + half, c0 + half) {
        return Err(SurveyError::Value {
            path: side_path,
            key: "squares[0]".into(),
            message: "the square is not inside this orthophoto".into(),
        });
    }
    let along_c: Vec<f64> = (-half..=half).map(|d| img.get(r0 as u32, (c0 + d) as u32) as f64).collect();
    let along_s: Vec<f64> = (-half..=half).map(|d| img.get((r0 + d) as u32, c0 as u32) as f64).collect();
    Ok((run_length(along_c) * res, run_length(along_s) * res))
}

/// One measured crack against its truth.
#[derive(Debug, Clone, Serialize)]
pub struct CrackAccuracy {
    /// image measured on
    pub image: String,
    /// crack id
    pub id: String,
    /// true width (mm)
    pub true_width_mm: f64,
    /// measured mean width (mm), NaN without one
    pub width_mm: f64,
    /// the pixel footprint across the crack (mm)
    pub footprint_mm: f64,
    /// measured 3D length (m)
    pub length_m: f64,
    /// true 3D length (m)
    pub true_length_m: f64,
}

/// `measure` on every image of a simulated run at the features' true pixels
/// (SIM/truth/pixels/<image>.csv), into RUN/measure/<image>/, against the truth.
#[derive(Debug, Clone, Serialize, Default)]
pub struct MeasureAccuracy {
    /// cracks
    pub cracks: Vec<CrackAccuracy>,
    /// gauge bars: (image, true width mm, measured mm, footprint mm)
    pub gauge: Vec<(String, f64, f64, f64)>,
    /// squares: (image, four sides and two diagonals in m)
    pub squares: Vec<(String, [f64; 4], [f64; 2])>,
}

impl MeasureAccuracy {
    /// The smallest gauge bar from which every wider bar is measured within `tol_mm`.
    pub fn smallest_reliable_bar_mm(&self, tol_mm: f64) -> Option<f64> {
        let mut g: Vec<(f64, f64)> = self.gauge.iter().map(|x| (x.1, x.2)).collect();
        g.sort_by(|a, b| a.0.total_cmp(&b.0));
        (0..g.len()).find(|&k| g[k..].iter().all(|x| (x.1 - x.0).abs() <= tol_mm)).map(|k| g[k].0)
    }
}

/// Measure every feature of a simulated survey on every image of its run.
///
/// # Errors
/// Missing truth or run files; a measurement that fails.
pub fn measure_accuracy(sim_dir: &Path, run_dir: &Path, images: &[String]) -> Result<MeasureAccuracy, SurveyError> {
    use crate::measure_stage::{run as measure, Request, Target};
    let truth = read_json(&sim_dir.join("truth/truth.json"))?;
    let mut acc = MeasureAccuracy::default();
    for id in images {
        let pixels = sim_dir.join("truth/pixels").join(format!("{id}.csv"));
        let text =
            std::fs::read_to_string(&pixels).map_err(|source| SurveyError::Read { path: pixels.clone(), source })?;
        if text.lines().filter(|l| !l.starts_with('#')).count() < 2 {
            continue;
        }
        let mut squares: Vec<String> = text
            .lines()
            .filter_map(|l| l.rsplit(',').next())
            .filter(|p| p.starts_with("square-"))
            .map(String::from)
            .collect();
        squares.dedup();
        let req = Request {
            run_dir: run_dir.to_path_buf(),
            target: Target::Image(id.clone()),
            pixels,
            out: run_dir.join("measure").join(id),
            squares,
            contrast: None,
        };
        let (m, _) = measure(&req)?;
        for p in &m.polylines {
            if let Some((s, d)) = p.square {
                acc.squares.push((id.clone(), s, d));
                continue;
            }
            let Some(w) = &p.widths else { continue };
            if let Some(bar) = p.name.strip_prefix("gauge-") {
                if let Ok(t) = bar.trim_end_matches("mm").parse::<f64>() {
                    acc.gauge.push((id.clone(), t, w.mean_m * 1e3, w.footprint_m * 1e3));
                }
                continue;
            }
            let Some(t) = truth["cracks"].as_array().and_then(|c| c.iter().find(|c| c["id"] == p.name.as_str())) else {
                continue;
            };
            acc.cracks.push(CrackAccuracy {
                image: id.clone(),
                id: p.name.clone(),
                true_width_mm: t["width_mm"].as_f64().unwrap_or(f64::NAN),
                width_mm: w.mean_m * 1e3,
                footprint_mm: w.footprint_m * 1e3,
                length_m: p.length_m,
                true_length_m: t["length_3d_m"].as_f64().unwrap_or(f64::NAN),
            });
        }
    }
    Ok(acc)
}

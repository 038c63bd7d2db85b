//! A second epoch of a simulated survey: the same tunnel scanned again,
//! with known geometric changes and a known misregistration.
//!
//! The tunnel is the reference epoch's (`truth.json`'s `tunnel`), scanned
//! by another pass: another seed for the noise, the outliers and the scan
//! lines' phases, and another scan-line spacing (the pattern of the cloud
//! differs, not only its noise). On the lining, the changes of
//! [`EpochChanges`] move each point along the true lining's normal:
//!
//! - **ovalisation** over one block: the radial displacement
//!   `da cos^2 theta + db sin^2 theta` (theta the polar angle about the true
//!   centre), to first order the ellipse `a + da`, `b + db`;
//! - **bulge**: a square patch `side x side` (arc x chainage) pushed toward
//!   the axis by `amplitude`, with cosine ramps centred on its edges (the
//!   half-amplitude contour is the square);
//! - **spall**: a disk of `diameter` (arc x chainage) whose surface moves
//!   away from the axis by its depth, with a short cosine ramp centred on
//!   its rim.
//!
//! What is fixed to the lining (the cable tray, the lamps, the sign) moves
//! with the lining behind it (the displacement where the ray from the
//! centre through the point meets the lining); the road and the kerbs stay.
//! Then the whole cloud, clutter included, is moved by a rigid transform
//! (`world_b = R (p - pivot) + pivot + t`): the misregistration that
//! `tunnelrecon change` must undo.
//!
//! The second epoch's images, targets and image changes (a grown crack, a
//! new crack, the spall seen, a new stain) are [`crate::epoch_images`]'s:
//! the folder is a whole survey, which `tunnelrecon run` takes as any.

use crate::epoch_images::{epoch_scenario, move_truth};
use crate::mls::{simulate_mls, MlsParams, PointKind};
use crate::survey::write_survey::{
    cloud_blocks, survey_toml_with, truth_of, write_file, write_images_and_targets, write_truth, CloudBlock,
};
use crate::survey::{Lining, Preset, Scenario, SimError, SimProgress};
use crate::truth::Truth;
use crate::tunnel::{ArcTable, TrueTunnel};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::Path;
use tunnelrecon_cloud::{create, PointChunk, WriteOptions};

/// The schema version of `truth/changes.json`.
pub const EPOCH_SCHEMA_VERSION: u32 = 1;

/// Half-width of the cosine ramp around a bulge's edges (m).
const BULGE_RAMP_M: f64 = 0.05;
/// Half-width of the cosine ramp around a spall's rim (m).
const SPALL_RAMP_M: f64 = 0.01;

/// The changes between the epochs and the misregistration of the second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochChanges {
    /// ovalisation: block chainage range `[from, to)` (m) and the change of
    /// the horizontal and vertical semi-axes (m)
    pub ovalisation: Option<Ovalisation>,
    /// local bulges toward the axis
    pub bulges: Vec<Patch>,
    /// spalls (loss of material: the surface moves away from the axis)
    pub spalls: Vec<Patch>,
    /// the rigid misregistration of the whole cloud
    pub misregistration: RigidMotion,
}

/// An ovalisation over a chainage range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ovalisation {
    /// first chainage (m)
    pub from_m: f64,
    /// end chainage (m)
    pub to_m: f64,
    /// change of the horizontal semi-axis (m, + outward)
    pub delta_a_m: f64,
    /// change of the vertical semi-axis (m, + outward)
    pub delta_b_m: f64,
}

/// A local change centred at `(sigma, chainage)` on the lining.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Patch {
    /// arc coordinate of the centre (m, truth.json's sigma: ccw from the invert)
    pub sigma_m: f64,
    /// chainage of the centre (m)
    pub chainage_m: f64,
    /// side of the square (bulge) or diameter of the disk (spall), m
    pub size_m: f64,
    /// displacement at the centre (m, + toward the axis: M3C2's sign)
    pub amplitude_m: f64,
}

/// A rigid motion `world_b = R (p - pivot) + pivot + t`, R a rotation of
/// `angle_rad` about the unit `axis`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidMotion {
    /// the point the rotation turns about (world, m)
    pub pivot_world: [f64; 3],
    /// unit rotation axis (world)
    pub axis: [f64; 3],
    /// rotation angle (rad)
    pub angle_rad: f64,
    /// translation (world, m)
    pub translation_m: [f64; 3],
}

impl RigidMotion {
    /// The rotation matrix (rows), Rodrigues' formula.
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        let [x, y, z] = self.axis;
        let (s, c) = self.angle_rad.sin_cos();
        let k = 1.0 - c;
        [
            [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
            [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
            [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
        ]
    }
    /// The moved point.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotation();
        let d = [0, 1, 2].map(|k| p[k] - self.pivot_world[k]);
        [0, 1, 2].map(|i| (0..3).map(|j| r[i][j] * d[j]).sum::<f64>() + self.pivot_world[i] + self.translation_m[i])
    }
}

/// One change as truth/changes.json lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueChange {
    /// `ovalisation`, `bulge` or `spall`
    pub kind: String,
    /// chainage of its centre (m)
    pub chainage_m: f64,
    /// its chainage range (m)
    pub chainage_range_m: [f64; 2],
    /// arc coordinate of its centre (m, sigma)
    pub arc_m: f64,
    /// its arc range (m, sigma)
    pub arc_range_m: [f64; 2],
    /// area where |displacement| >= half its amplitude (m^2; the
    /// ovalisation's over the lining above the road)
    pub area_m2: f64,
    /// largest displacement (m, + toward the axis: M3C2's sign)
    pub amplitude_m: f64,
    /// the ovalisation's semi-axis changes (m, + outward)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delta_a_m: Option<f64>,
    /// see `delta_a_m`
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delta_b_m: Option<f64>,
}

/// DIR/truth/changes.json of a second epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochTruth {
    /// record layout version
    pub schema_version: u32,
    /// the reference epoch's seed
    pub reference_seed: u64,
    /// this epoch's seed
    pub seed: u64,
    /// how the changes and the motion are written
    pub conventions: String,
    /// the tunnel (the reference epoch's, unchanged)
    pub tunnel: TrueTunnel,
    /// what was put in
    pub input: EpochChanges,
    /// each change with its size and area
    pub changes: Vec<TrueChange>,
    /// the rigid motion that moved the second epoch's cloud (the
    /// registration of B to A is its inverse)
    pub misregistration: RigidMotion,
}

/// Cosine step: 1 inside `half - ramp`, 0 beyond `half + ramp`, 0.5 at `half`.
fn window(u: f64, half: f64, ramp: f64) -> f64 {
    let u = u.abs();
    if u <= half - ramp {
        1.0
    } else if u >= half + ramp {
        0.0
    } else {
        0.5 * (1.0 + (PI * (u - (half - ramp)) / (2.0 * ramp)).cos())
    }
}

impl EpochChanges {
    /// The default changes on a tunnel of the small preset (40 m, two
    /// 20 m blocks): ovalisation +4/-4 mm over the second block, a 10 mm
    /// bulge over 1 m x 1 m of the right wall at 12 m, a spall 20 mm deep
    /// and 0.3 m across right of the crown at 12.4 m (in the images' view,
    /// 7-13 m, clear of the painted features), and a misregistration
    /// of (3, -2, 2) cm and 0.05 deg turned about the tunnel's middle.
    pub fn default_for(t: &TrueTunnel, table: &ArcTable, block_length_m: f64) -> Self {
        // arc coordinates of polar angles at the sites (right wall 20 deg
        // above the springline, crown-right 70 deg)
        let sigma_at = |c: f64, theta_deg: f64| {
            let th = theta_deg.to_radians();
            t.cast(table, c, [0.0, 0.0], [th.cos(), th.sin()]).map_or(0.0, |h| h.sigma_m)
        };
        let mid = 0.5 * t.length_m;
        let ovalisation = (t.length_m > block_length_m).then(|| Ovalisation {
            from_m: block_length_m,
            to_m: (2.0 * block_length_m).min(t.length_m),
            delta_a_m: 0.004,
            delta_b_m: -0.004,
        });
        let n = 6f64.sqrt();
        EpochChanges {
            ovalisation,
            bulges: vec![Patch { sigma_m: sigma_at(12.0, 20.0), chainage_m: 12.0, size_m: 1.0, amplitude_m: 0.010 }],
            spalls: vec![Patch { sigma_m: sigma_at(12.4, 70.0), chainage_m: 12.4, size_m: 0.3, amplitude_m: -0.020 }],
            misregistration: RigidMotion {
                pivot_world: t.to_world(0.0, mid, 0.0),
                axis: [1.0 / n, 1.0 / n, 2.0 / n],
                angle_rad: 0.05f64.to_radians(),
                translation_m: [0.03, -0.02, 0.02],
            },
        }
    }

    /// The displacement of the lining at chainage `c`, arc `sigma`, section
    /// point `q` (m, + away from the axis, along the outward normal).
    pub fn outward_m(&self, c: f64, sigma: f64, q: [f64; 2]) -> f64 {
        let mut d = 0.0;
        if let Some(o) = self.ovalisation {
            if c >= o.from_m && c < o.to_m {
                let th = q[1].atan2(q[0]);
                d += o.delta_a_m * th.cos().powi(2) + o.delta_b_m * th.sin().powi(2);
            }
        }
        for b in &self.bulges {
            let h = 0.5 * b.size_m;
            d -= b.amplitude_m * window(sigma - b.sigma_m, h, BULGE_RAMP_M) * window(c - b.chainage_m, h, BULGE_RAMP_M);
        }
        for s in &self.spalls {
            let r = (sigma - s.sigma_m).hypot(c - s.chainage_m);
            d -= s.amplitude_m * window(r, 0.5 * s.size_m, SPALL_RAMP_M);
        }
        d
    }

    /// Each change with its area (where |displacement| >= half its
    /// amplitude), integrated on a fine grid of the true lining.
    pub fn truth(&self, t: &TrueTunnel, table: &ArcTable) -> Vec<TrueChange> {
        let mut out = Vec::new();
        if let Some(o) = self.ovalisation {
            // the lining above the road, at the block's middle (the drift
            // changes the arc by < 0.06 %)
            let c = 0.5 * (o.from_m + o.to_m);
            let step = 0.005;
            let per = table_perimeter(t, table, c);
            let amp = o.delta_a_m.abs().max(o.delta_b_m.abs());
            let (mut arc, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
            let mut k = 0.0;
            while k < per {
                let (q, _) = t.lining_at_sigma(table, c, k + 0.5 * step);
                if q[1] >= t.road_y_m {
                    lo = lo.min(k);
                    hi = hi.max(k + step);
                    let th = q[1].atan2(q[0]);
                    let d = o.delta_a_m * th.cos().powi(2) + o.delta_b_m * th.sin().powi(2);
                    if d.abs() >= 0.5 * amp {
                        arc += step;
                    }
                }
                k += step;
            }
            out.push(TrueChange {
                kind: "ovalisation".into(),
                chainage_m: c,
                chainage_range_m: [o.from_m, o.to_m],
                arc_m: 0.5 * (lo + hi),
                arc_range_m: [lo, hi],
                area_m2: arc * (o.to_m - o.from_m),
                amplitude_m: amp,
                delta_a_m: Some(o.delta_a_m),
                delta_b_m: Some(o.delta_b_m),
            });
        }
        let patch = |kind: &str, p: &Patch, ramp: f64, step: f64, f: &dyn Fn(f64, f64) -> f64| {
            let h = 0.5 * p.size_m + ramp;
            let n = (2.0 * h / step).ceil() as usize;
            let mut cells = 0usize;
            for i in 0..n {
                for j in 0..n {
                    let (ds, dc) = (-h + (i as f64 + 0.5) * step, -h + (j as f64 + 0.5) * step);
                    if f(ds, dc) >= 0.5 {
                        cells += 1;
                    }
                }
            }
            TrueChange {
                kind: kind.into(),
                chainage_m: p.chainage_m,
                chainage_range_m: [p.chainage_m - h, p.chainage_m + h],
                arc_m: p.sigma_m,
                arc_range_m: [p.sigma_m - h, p.sigma_m + h],
                area_m2: cells as f64 * step * step,
                amplitude_m: p.amplitude_m,
                delta_a_m: None,
                delta_b_m: None,
            }
        };
        for b in &self.bulges {
            let h = 0.5 * b.size_m;
            out.push(patch("bulge", b, BULGE_RAMP_M, 0.002, &|ds, dc| {
                window(ds, h, BULGE_RAMP_M) * window(dc, h, BULGE_RAMP_M)
            }));
        }
        for s in &self.spalls {
            let h = 0.5 * s.size_m;
            out.push(patch("spall", s, SPALL_RAMP_M, 0.001, &|ds, dc| window(ds.hypot(dc), h, SPALL_RAMP_M)));
        }
        out
    }
}

/// The lining's perimeter at chainage `c`: the length of its outline at
/// 20 000 parametric steps (1e-8 relative).
fn table_perimeter(t: &TrueTunnel, _table: &ArcTable, c: f64) -> f64 {
    let n = 20_000;
    let pts: Vec<[f64; 2]> = (0..=n).map(|k| t.lining_point(c, 2.0 * PI * k as f64 / n as f64).0).collect();
    pts.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum()
}

/// What [`simulate_epoch`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct EpochSummary {
    /// the survey.toml
    pub survey: std::path::PathBuf,
    /// points in the cloud
    pub cloud_points: u64,
    /// images written
    pub images: Vec<String>,
    /// targets written
    pub targets: usize,
    /// the changes, as truth/changes.json lists them
    pub changes: Vec<TrueChange>,
}

/// The reference epoch's scenario, rebuilt from its truth: the same tunnel,
/// the preset's cloud parameters.
///
/// # Errors
/// A preset or a scanner this slice does not re-survey (named).
pub fn reference_scenario(truth: &Truth) -> Result<Scenario, String> {
    let preset = match truth.preset.as_str() {
        "small" => Preset::Small,
        "paper" => Preset::Paper,
        other => return Err(format!("preset {other:?}: a second epoch is made of the small or paper preset")),
    };
    if let Some(l) = &truth.lining {
        if l.scanner.mode != "mls" {
            return Err(format!(
                "scanner {:?}: a second epoch is made of an MLS survey for now (not of a profile scanner's)",
                l.scanner.mode
            ));
        }
    }
    let mut s = Scenario::preset(preset, Lining::Ellipse, truth.seed);
    s.tunnel = truth.tunnel.clone();
    if let Some(l) = &truth.lining {
        s.clutter = l.clutter;
    }
    // the wall is rebuilt from the preset: a survey of other images
    // (--lines, --blocks) had its features placed for those
    let same = s.images.len() == truth.sensors.len()
        && s.images.iter().all(|im| truth.sensors.get(&im.id).is_some_and(|t| t.lines == im.lines));
    if !same {
        return Err(format!(
            "its images ({}) are not the {} preset's own ({}): a second epoch is made of a preset's survey (without --lines or --blocks)",
            truth.sensors.keys().cloned().collect::<Vec<_>>().join(", "),
            truth.preset,
            s.images.iter().map(|im| im.id.clone()).collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(s)
}

/// Write the second epoch of the survey whose truth is `reference`:
/// `out/cloud/block-KK.laz`, `out/images/<id>.tif`, `out/targets/<id>.csv`,
/// `out/survey.toml`, `out/truth/truth.json` (the second epoch's survey in
/// its own world frame, with `epoch`: its image changes),
/// `out/truth/pixels/<id>.csv`, `out/truth/changes.json`.
///
/// # Errors
/// A reference this slice does not re-survey, a file that cannot be written.
pub fn simulate_epoch(
    reference: &Truth,
    changes: &EpochChanges,
    seed: u64,
    out: &Path,
    progress: &(dyn Fn(SimProgress) + Sync),
) -> Result<EpochSummary, SimError> {
    let s = reference_scenario(reference).map_err(|reason| SimError::Lining { reason })?;
    let t = &s.tunnel;
    t.shape.validate().map_err(|reason| SimError::Lining { reason })?;
    let table = t.arc_table();
    let (sb, image_changes) =
        epoch_scenario(&s, &table, changes, seed).map_err(|reason| SimError::Lining { reason })?;
    let mut files = Vec::new();
    let mut cloud_points = 0u64;
    for CloudBlock { block: b, name, path, from_m: from, to_m: to } in cloud_blocks(&s, out)? {
        // another pass: other noise and phases, scan lines 7 % closer
        let p = MlsParams {
            from_m: from,
            to_m: to,
            seed: seed.wrapping_mul(0x9e37_79b9).wrapping_add(b as u64),
            line_spacing_m: s.mls.line_spacing_m * 0.93,
            extra: s.clutter,
            ..s.mls.clone()
        };
        let mut w = create(&path, WriteOptions::default())?;
        let mut moved = PointChunk::default();
        simulate_mls(t, &p, |c: &PointChunk, kinds: &[PointKind]| {
            moved.clear();
            for i in 0..c.len() {
                let mut q = [c.x[i], c.y[i], c.z[i]];
                // the lining and what is fixed to it move together
                if matches!(kinds[i], PointKind::Lining | PointKind::CableTray | PointKind::Lamp | PointKind::Sign) {
                    q = displaced(t, &table, changes, q);
                }
                moved.push(changes.misregistration.apply(q), c.intensity[i]);
            }
            cloud_points += moved.len() as u64;
            w.write(&moved, &[])
        })?;
        w.finish()?;
        files.push(name);
    }
    let m = changes.misregistration;
    let (targets, n_targets) = write_images_and_targets(&sb, &table, out, &|w| m.apply(w), progress)?;
    let survey = out.join("survey.toml");
    write_file(&survey, survey_toml(&sb, reference.seed, &files).as_bytes())?;
    let mut truth_b = truth_of(&sb, &table, targets);
    move_truth(&mut truth_b, &m);
    truth_b.conventions.push_str("; a second epoch: every world coordinate is in its own frame, world_b = epoch.misregistration(world_a); tunnel, sections' and sensors' section coordinates are the reference's");
    truth_b.epoch = Some(image_changes);
    write_truth(out, &truth_b)?;
    let list = changes.truth(t, &table);
    let truth = EpochTruth {
        schema_version: EPOCH_SCHEMA_VERSION,
        reference_seed: reference.seed,
        seed,
        conventions: "displacements along the true lining's normal, + toward the axis (M3C2's sign: mean(B) - mean(A) along the inward normal); arc: truth.json's sigma (ccw from the invert along the true profile); the misregistration moved every point of B: world_b = R (p - pivot) + pivot + t, R = rotation of angle_rad about axis".into(),
        tunnel: t.clone(),
        input: changes.clone(),
        changes: list.clone(),
        misregistration: changes.misregistration,
    };
    let path = out.join("truth/changes.json");
    let text = serde_json::to_string_pretty(&truth)
        .map_err(|e| SimError::Io { path: path.clone(), source: std::io::Error::other(e) })?;
    write_file(&path, text.as_bytes())?;
    Ok(EpochSummary {
        survey,
        cloud_points,
        images: sb.images.iter().map(|i| i.id.clone()).collect(),
        targets: n_targets,
        changes: list,
    })
}

/// A point of the lining (or fixed to it) moved by the changes along the
/// true normal of the lining behind it.
fn displaced(t: &TrueTunnel, table: &ArcTable, changes: &EpochChanges, p: [f64; 3]) -> [f64; 3] {
    let [x, c, y] = t.to_section(p);
    let r = x.hypot(y);
    if r == 0.0 {
        return p;
    }
    let Some(h) = t.cast(table, c, [0.0, 0.0], [x / r, y / r]) else { return p };
    let d = changes.outward_m(c, h.sigma_m, h.point);
    t.to_world(x + d * h.normal[0], c, y + d * h.normal[1])
}

/// The second epoch's survey.toml (`s` its scenario, `reference_seed` the first's).
fn survey_toml(s: &Scenario, reference_seed: u64, cloud_files: &[String]) -> String {
    let seed = s.seed;
    survey_toml_with(
        s,
        &format!(
            "# the second epoch of the {} preset (seed {reference_seed}), simulated by tunnelrecon simulate --epoch-of --seed {seed};\n# the changes are in truth/changes.json, the images' in truth/truth.json (epoch)",
            s.name
        ),
        &format!("simulated tunnel ({} preset, seed {reference_seed}), epoch seed {seed}", s.name),
        cloud_files,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_motion_is_a_rotation_about_the_pivot_plus_the_translation() {
        let m = RigidMotion {
            pivot_world: [10.0, 20.0, 30.0],
            axis: [0.0, 0.0, 1.0],
            angle_rad: PI / 2.0,
            translation_m: [0.1, 0.2, 0.3],
        };
        let q = m.apply([11.0, 20.0, 30.0]);
        assert!((q[0] - 10.1).abs() < 1e-12 && (q[1] - 21.2).abs() < 1e-12 && (q[2] - 30.3).abs() < 1e-12);
        let r = m.rotation();
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                assert!((d - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_areas_are_the_half_amplitude_footprints() {
        let s = Scenario::preset(Preset::Small, Lining::Ellipse, 1);
        let table = s.tunnel.arc_table();
        let ch = EpochChanges::default_for(&s.tunnel, &table, s.block_length_m);
        let list = ch.truth(&s.tunnel, &table);
        let get = |k: &str| list.iter().find(|c| c.kind == k).unwrap();
        // the square's half-amplitude contour is the square, but for its
        // rounded corners (the product of two ramps): within 0.5 %
        assert!((get("bulge").area_m2 - 1.0).abs() < 0.005, "{}", get("bulge").area_m2);
        let disk = PI * 0.15f64.powi(2);
        assert!((get("spall").area_m2 / disk - 1.0).abs() < 0.01, "{}", get("spall").area_m2);
        // ovalisation 4 cos 2 theta: |.| >= 2 mm on 2/3 of each quadrant's
        // arc; the arc above the road is ~ 5.14 (pi + 2 asin(2 / 5.14)) m
        let o = get("ovalisation");
        assert!(o.area_m2 > 0.5 * 20.0 * 16.0 && o.area_m2 < 0.8 * 20.0 * 21.0, "{}", o.area_m2);
        // the field at the sites
        let b = &ch.bulges[0];
        let (q, _) = s.tunnel.lining_at_sigma(&table, b.chainage_m, b.sigma_m);
        assert!((ch.outward_m(b.chainage_m, b.sigma_m, q) + 0.010).abs() < 1e-12);
        let sp = &ch.spalls[0];
        let (q, _) = s.tunnel.lining_at_sigma(&table, sp.chainage_m, sp.sigma_m);
        assert!((ch.outward_m(sp.chainage_m, sp.sigma_m, q) - 0.020).abs() < 1e-12);
        assert!((ch.outward_m(30.0, 0.0, [5.0, 0.0]) - 0.004).abs() < 1e-12);
        assert!((ch.outward_m(30.0, 0.0, [0.0, 5.0]) + 0.004).abs() < 1e-12);
    }
}

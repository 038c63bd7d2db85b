//! Whole simulated surveys: the presets, and the folder a survey crew would
//! hand over plus the truth no real survey has.
//!
//! ```text
//! DIR/survey.toml
//! DIR/cloud/block-KK.laz       MLS cloud, LAS 1.4 LAZ
//! DIR/images/<id>.tif          line-scan images (lines wide, pixels high)
//! DIR/targets/<id>.csv         id,image_row,image_col,x,y,z,role (picked: noisy)
//! DIR/truth/truth.json         true geometry, poses, targets, features, check pixels
//! ```

use crate::camera::{TrueCamera, TruePose};
use crate::features::{CircleTarget, Crack, Features, Rect};
use crate::mls::{simulate_mls, MlsParams};
use crate::render::{render_tiff, ImageSpec, RenderParams};
use crate::truth::{
    CheckPixel, Gauge, GaugeBar, ImageDescription, SurveyErrors, TrueCrack, TrueSensor, TrueSquare, TrueTarget, Truth,
    TruthFrame, TRUTH_SCHEMA_VERSION,
};
use crate::tunnel::{ArcTable, Shape, TrueTunnel};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;
use tunnelrecon_cloud::{create, CloudError, PointChunk, WriteOptions};
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_raster::{BitDepth, RasterError};

/// Errors writing a simulated survey.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// writing the cloud failed
    #[error(transparent)]
    Cloud(#[from] CloudError),
    /// writing an image failed
    #[error(transparent)]
    Raster(#[from] RasterError),
    /// writing another file failed
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
}

/// The presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// seconds, for tests: two 20 m blocks, four 2048-pixel images of 6 m
    Small,
    /// the paper's rig: one 20 m block, eight 20000 x 6144 images (Table 2 poses)
    Paper,
}

/// The lining of the simulated tunnel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lining {
    /// the paper's Table 1 ellipse
    Ellipse,
    /// a three-centre horseshoe (the ellipse model's own error shows)
    Horseshoe,
}

/// Progress of [`simulate`].
#[derive(Debug, Clone)]
pub enum SimProgress {
    /// points of the cloud written
    Cloud {
        /// so far
        points: u64,
    },
    /// scan lines of an image rendered
    Image {
        /// image id
        id: String,
        /// lines done
        lines: u32,
        /// lines in all
        total: u32,
    },
}

/// What [`simulate`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct SimSummary {
    /// the survey.toml
    pub survey: PathBuf,
    /// points in the cloud
    pub cloud_points: u64,
    /// images written
    pub images: Vec<String>,
    /// targets written
    pub targets: usize,
}

/// Everything that defines a simulated survey.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// the tunnel
    pub tunnel: TrueTunnel,
    /// block length (m)
    pub block_length_m: f64,
    /// the cloud
    pub mls: MlsParams,
    /// cameras by name, with their output bit depth
    pub cameras: Vec<(String, TrueCamera, BitDepth)>,
    /// images
    pub images: Vec<ImageSpec>,
    /// rendering
    pub render: RenderParams,
    /// what is painted on the lining
    pub features: Features,
    /// roles of the targets, by id: true = control
    pub target_roles: Vec<(String, String, bool)>,
    /// odometer error of `chainage_start_m` in survey.toml (m)
    pub chainage_start_error_m: f64,
    /// scale error of `line_step_m` in survey.toml (relative)
    pub line_step_error: f64,
    /// pick noise of the target pixels (px, sigma)
    pub pick_noise_px: f64,
    /// noise of the target world coordinates (m, sigma per axis)
    pub target_noise_m: f64,
    /// seed
    pub seed: u64,
    /// preset name
    pub name: &'static str,
}

/// The paper's Table 2: (camera, sector, x_s, y_s, beta0 in degrees).
pub const PAPER_TABLE_2: [(&str, &str, f64, f64, f64); 8] = [
    ("cam01", "lw", -1.5356, 0.9847, 127.52),
    ("cam02", "lw", -1.6727, 1.2573, 186.91),
    ("cam01", "lc", -1.8818, 0.5954, 34.54),
    ("cam02", "lc", -1.6821, 0.5172, 89.58),
    ("cam01", "rc", 2.0000, 0.6803, 37.69),
    ("cam02", "rc", 2.1116, 0.7176, 87.99),
    ("cam01", "rw", 1.7000, 0.9551, -61.99),
    ("cam02", "rw", 1.7574, 0.5771, 0.43),
];

fn pose_from_table(cam: &TrueCamera, x: f64, y: f64, beta0_deg: f64) -> TruePose {
    // the table's beta0 is the lower end of the view; the optical axis is
    // half a view above it
    let half = 0.5 * cam.view_angle();
    TruePose { x_s_m: x, y_s_m: y, theta_rad: beta0_deg.to_radians() + half }
}

impl Scenario {
    /// A preset with a seed.
    pub fn preset(preset: Preset, lining: Lining, seed: u64) -> Scenario {
        let horseshoe = match lining {
            Lining::Ellipse => None,
            Lining::Horseshoe => {
                Some(Shape::Horseshoe { crown_radius_m: 5.15, side_radius_m: 6.6, junction_deg: 12.0 })
            }
        };
        let mut rng = Rng::derive(seed, 0x5ce9);
        let (length, step, lines, c0, pixels, pitch) = match preset {
            Preset::Small => (40.0, 0.002, 3000u32, 7.0, 2048u32, 21.0),
            Preset::Paper => (20.0, 0.001, 20000u32, 0.0, 6144u32, 7.0),
        };
        let tunnel = TrueTunnel {
            origin_world: [350_123.4 + rng.uniform(0.0, 100.0), 4_800_456.7 + rng.uniform(0.0, 100.0), 512.3],
            azimuth_rad: rng.uniform(0.2, 1.2),
            slope_rad: rng.uniform(-0.02, 0.02),
            a_m: 5.113,
            b_m: 5.168,
            phi_rad: -0.001,
            drift_m: 0.003,
            drift_wavelength_m: 37.0,
            length_m: length,
            road_y_m: -2.0,
            horseshoe,
        };
        let (cam01, cam02, depth02) = match preset {
            Preset::Small => (
                TrueCamera {
                    pixels,
                    pixel_pitch_um: pitch,
                    focal_length_mm: 35.0,
                    principal_point_px: 1023.5,
                    k1: 0.01,
                    k2: 0.0,
                    ccw: true,
                },
                TrueCamera {
                    pixels,
                    pixel_pitch_um: pitch,
                    focal_length_mm: 35.0,
                    principal_point_px: 1025.0,
                    k1: -0.008,
                    k2: 0.0,
                    ccw: false,
                },
                BitDepth::U8,
            ),
            Preset::Paper => (
                TrueCamera {
                    pixels,
                    pixel_pitch_um: pitch,
                    focal_length_mm: 35.0,
                    principal_point_px: 3071.5,
                    k1: 0.0,
                    k2: 0.0,
                    ccw: true,
                },
                TrueCamera {
                    pixels,
                    pixel_pitch_um: pitch,
                    focal_length_mm: 35.0,
                    principal_point_px: 3071.5,
                    k1: 0.012,
                    k2: 0.0,
                    ccw: true,
                },
                BitDepth::U16,
            ),
        };
        let cameras = vec![("cam01".to_string(), cam01, BitDepth::U16), ("cam02".to_string(), cam02, depth02)];
        let rows: Vec<(&str, &str, f64, f64, f64)> = match preset {
            Preset::Paper => PAPER_TABLE_2.to_vec(),
            // one image per sector, turned a few degrees from Table 2 so that
            // neighbours overlap: the lining from the left wall over the crown
            // to the right wall
            Preset::Small => {
                let turn = |r: (&'static str, &'static str, f64, f64, f64), d: f64| (r.0, r.1, r.2, r.3, r.4 + d);
                vec![
                    turn(PAPER_TABLE_2[0], 0.0),
                    turn(PAPER_TABLE_2[2], -5.0),
                    turn(PAPER_TABLE_2[5], 4.0),
                    turn(PAPER_TABLE_2[7], 0.0),
                ]
            }
        };
        let images: Vec<ImageSpec> = rows
            .iter()
            .map(|&(cam, sector, x, y, b0)| {
                let intr = if cam == "cam01" { cam01 } else { cam02 };
                let mut pose = pose_from_table(&intr, x, y, b0);
                if !intr.ccw {
                    // a cw camera turned to see the same sector
                    pose.theta_rad = b0.to_radians() + 0.5 * intr.view_angle();
                }
                // a few mm and a tenth of a degree from the table
                pose.x_s_m += rng.gauss(0.0, 0.01);
                pose.y_s_m += rng.gauss(0.0, 0.01);
                pose.theta_rad += rng.gauss(0.0, 0.002);
                ImageSpec {
                    id: format!("{sector}-{cam}-b00"),
                    camera_name: cam.to_string(),
                    camera: intr,
                    pose,
                    chainage_start_m: c0,
                    line_step_m: step,
                    lines,
                    block: 0,
                }
            })
            .collect();
        let render = match preset {
            Preset::Small => RenderParams { supersample: 1, seed, ..Default::default() },
            Preset::Paper => RenderParams { supersample: 1, seed, ..Default::default() },
        };
        let mls = match preset {
            Preset::Small => MlsParams {
                from_m: 0.0,
                to_m: length,
                line_spacing_m: 0.045,
                point_spacing_m: 0.04,
                seed,
                ..Default::default()
            },
            Preset::Paper => MlsParams { from_m: 0.0, to_m: length, seed, ..Default::default() },
        };
        let mut s = Scenario {
            tunnel,
            block_length_m: 20.0,
            mls,
            cameras,
            images,
            render,
            features: Features::default(),
            target_roles: Vec::new(),
            chainage_start_error_m: 0.04,
            line_step_error: 0.001,
            pick_noise_px: 0.5,
            target_noise_m: 0.003,
            seed,
            name: match preset {
                Preset::Small => "small",
                Preset::Paper => "paper",
            },
        };
        s.place_features(&mut rng);
        s
    }

    /// The same survey with shorter images (`lines` scan lines each), the
    /// features placed anew for them: the paper's rig in a test's time.
    pub fn with_lines(mut self, lines: u32) -> Self {
        for im in self.images.iter_mut() {
            im.lines = lines;
        }
        self.target_roles.clear();
        let mut rng = Rng::derive(self.seed, 0x11e5);
        self.place_features(&mut rng);
        self
    }

    /// Arc range (sigma) of the lining an image sees at its middle line,
    /// low to high; only lining at least 0.3 m above the road counts.
    pub fn sigma_range(&self, table: &ArcTable, im: &ImageSpec) -> (f64, f64) {
        let c = im.chainage_start_m + 0.5 * im.lines as f64 * im.line_step_m;
        let o = [im.pose.x_s_m, im.pose.y_s_m];
        let n = im.camera.pixels as f64 - 1.0;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for q in 0..=128 {
            let b = im.camera.beta(&im.pose, n * q as f64 / 128.0);
            if let Some(h) = self.tunnel.cast(table, c, o, [b.cos(), b.sin()]) {
                if h.point[1] >= self.tunnel.road_y_m + 0.3 {
                    lo = lo.min(h.sigma_m);
                    hi = hi.max(h.sigma_m);
                }
            }
        }
        (lo, hi)
    }

    fn place_features(&mut self, rng: &mut Rng) {
        let table = self.tunnel.arc_table();
        let mut f = Features::default();
        let widths_mm = [0.5, 1.0, 1.6, 2.0, 3.0, 5.0];
        let images = self.images.clone();
        for (n, im) in images.iter().enumerate() {
            let (s0, s1) = self.sigma_range(&table, im);
            let (c_lo, c_hi) = (im.chainage_start_m, im.chainage_start_m + im.lines as f64 * im.line_step_m);
            let span = s1 - s0;
            let clen = c_hi - c_lo;
            // eight circular targets: three controls spread over the view, five checks
            for (j, frac) in [0.1, 0.5, 0.9, 0.25, 0.38, 0.62, 0.75, 0.95].iter().enumerate() {
                let id = format!("T{:02}{}", n, j);
                let sigma = s0 + span * frac;
                let c = c_lo + clen * (0.15 + 0.7 * ((j * 3 + 1) % 8) as f64 / 7.0);
                f.targets.push(CircleTarget { id: id.clone(), centre: [sigma, c], radius_m: 0.03 });
                self.target_roles.push((id, im.id.clone(), j < 3));
            }
            match n % 4 {
                // longitudinal cracks (along the tunnel) of the test widths
                0 => {
                    for (j, w) in widths_mm.iter().enumerate() {
                        let sigma = s0 + span * (0.2 + 0.1 * j as f64);
                        let c = c_lo + clen * 0.3;
                        let poly: Vec<[f64; 2]> =
                            (0..=20).map(|q| [sigma + 0.004 * (q as f64 * 0.7).sin(), c + 0.03 * q as f64]).collect();
                        f.cracks.push(Crack { id: format!("L{}-{}", n, j), polyline: poly, width_m: w * 1e-3 });
                    }
                }
                // the square target on a white plate
                1 => {
                    let sc = s0 + span * 0.55;
                    let cc = c_lo + clen * 0.5;
                    f.plates.push(Rect { sigma0_m: sc - 0.15, sigma1_m: sc + 0.15, c0_m: cc - 0.15, c1_m: cc + 0.15 });
                    f.marks.push(Rect { sigma0_m: sc - 0.1, sigma1_m: sc + 0.1, c0_m: cc - 0.1, c1_m: cc + 0.1 });
                }
                // a crack across the crown, 0.3 mm
                2 => {
                    let poly: Vec<[f64; 2]> = (0..=30)
                        .map(|q| {
                            [
                                s0 + span * (0.1 + 0.8 * q as f64 / 30.0),
                                c_lo + clen * 0.6 + 0.02 * (q as f64 * 0.5).sin() + 0.01 * q as f64,
                            ]
                        })
                        .collect();
                    f.cracks.push(Crack { id: format!("X{n}"), polyline: poly, width_m: 0.0003 });
                }
                // circumferential cracks and the thickness gauge
                _ => {
                    for (j, w) in widths_mm.iter().enumerate() {
                        let sigma = s0 + span * 0.2;
                        let c = c_lo + clen * (0.2 + 0.08 * j as f64);
                        let poly: Vec<[f64; 2]> =
                            (0..=20).map(|q| [sigma + 0.025 * q as f64, c + 0.003 * (q as f64 * 0.9).sin()]).collect();
                        f.cracks.push(Crack { id: format!("C{}-{}", n, j), polyline: poly, width_m: w * 1e-3 });
                    }
                    let gs = s0 + span * 0.75;
                    let gc = c_lo + clen * 0.45;
                    // a white card with 25 mm of margin around the bars
                    f.plates.push(Rect {
                        sigma0_m: gs - 0.025,
                        sigma1_m: gs + 0.245,
                        c0_m: gc - 0.025,
                        c1_m: gc + 0.075,
                    });
                    let mut s = gs;
                    for w in GAUGE_BARS_MM {
                        f.marks.push(Rect { sigma0_m: s, sigma1_m: s + w * 1e-3, c0_m: gc, c1_m: gc + 0.05 });
                        s += w * 1e-3 + 0.015;
                    }
                }
            }
        }
        // a ring joint in the middle of the images, a longitudinal joint at the springline
        let c_mid = images[0].chainage_start_m + 0.5 * images[0].lines as f64 * images[0].line_step_m;
        f.ring_joints.push((c_mid + 0.35 + rng.uniform(0.0, 0.1), 0.005));
        f.longitudinal_joints.push((table_sigma_of_height(&self.tunnel, &table, 2.0), 0.004));
        self.features = f;
    }
}

/// Widths of the thickness gauge's bars (mm), as the paper's Fig. 15.
pub const GAUGE_BARS_MM: [f64; 10] = [0.1, 0.2, 0.3, 0.5, 0.8, 1.0, 1.6, 2.0, 3.0, 5.0];

fn table_sigma_of_height(t: &TrueTunnel, table: &ArcTable, y: f64) -> f64 {
    t.cast(table, 0.0, [0.0, y], [1.0, 0.0]).map_or(0.0, |h| h.sigma_m)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    let err = |source| SimError::Io { path: path.to_path_buf(), source };
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(err)?;
    }
    let tmp = path.with_extension("tmp-sim");
    std::fs::write(&tmp, bytes).map_err(err)?;
    std::fs::rename(&tmp, path).map_err(err)
}

/// The true world point of a pixel (fractional row `i`, column `k`) of an image.
pub fn true_world_of_pixel(s: &Scenario, table: &ArcTable, im: &ImageSpec, i: f64, k: f64) -> Option<[f64; 3]> {
    let c = im.chainage_start_m + im.line_step_m * k;
    let b = im.camera.beta(&im.pose, i);
    let h = s.tunnel.cast(table, c, [im.pose.x_s_m, im.pose.y_s_m], [b.cos(), b.sin()])?;
    (h.point[1] >= s.tunnel.road_y_m).then(|| s.tunnel.to_world(h.point[0], c, h.point[1]))
}

/// The true (noise-free) pixel of a surface point `(sigma, c)` in an image.
pub fn true_pixel_of(s: &Scenario, table: &ArcTable, im: &ImageSpec, sigma: f64, c: f64) -> Option<(f64, f64)> {
    let (p, _) = s.tunnel.lining_at_sigma(table, c, sigma);
    let beta = (p[1] - im.pose.y_s_m).atan2(p[0] - im.pose.x_s_m);
    let i = im.camera.pixel_of_beta(&im.pose, beta)?;
    let k = (c - im.chainage_start_m) / im.line_step_m;
    (i >= 0.0 && i <= im.camera.pixels as f64 - 1.0 && k >= 0.0 && k <= im.lines as f64 - 1.0).then_some((i, k))
}

/// Write the survey folder and its truth.
///
/// # Errors
/// Any file that cannot be written.
pub fn simulate(s: &Scenario, out: &Path, progress: &(dyn Fn(SimProgress) + Sync)) -> Result<SimSummary, SimError> {
    let table = s.tunnel.arc_table();
    let t = &s.tunnel;
    // the cloud, one LAZ per block
    let n_blocks = (t.length_m / s.block_length_m).ceil() as usize;
    let mut cloud_files = Vec::new();
    let mut cloud_points = 0u64;
    for b in 0..n_blocks {
        let name = format!("cloud/block-{b:02}.laz");
        let path = out.join(&name);
        std::fs::create_dir_all(path.parent().expect("has a parent"))
            .map_err(|source| SimError::Io { path: path.clone(), source })?;
        let mut w = create(&path, WriteOptions::default())?;
        let from = b as f64 * s.block_length_m;
        let p = MlsParams {
            from_m: from,
            to_m: (from + s.block_length_m).min(t.length_m),
            seed: s.mls.seed.wrapping_add(b as u64),
            ..s.mls.clone()
        };
        simulate_mls(t, &p, |c: &PointChunk, _| {
            cloud_points += c.len() as u64;
            progress(SimProgress::Cloud { points: cloud_points });
            w.write(c, &[])
        })?;
        w.finish()?;
        cloud_files.push(name);
    }
    // images
    for im in &s.images {
        let depth = s.cameras.iter().find(|c| c.0 == im.camera_name).map_or(BitDepth::U16, |c| c.2);
        // an 8-bit camera exposes longer, so the lining fills its range
        let gain = if depth == BitDepth::U8 { 2.5 } else { 1.0 };
        let params = RenderParams { bit_depth: depth, gain, ..s.render };
        let desc = serde_json::to_string(&ImageDescription {
            camera: im.camera_name.clone(),
            layout: "columns are scan lines, rows are sensor pixels".into(),
            lines: im.lines,
            pixels: im.camera.pixels,
            tunnelrecon_image: im.id.clone(),
        })
        .map_err(|e| SimError::Io {
            path: out.join(format!("images/{}.tif", im.id)),
            source: std::io::Error::other(e),
        })?;
        let path = out.join(format!("images/{}.tif", im.id));
        std::fs::create_dir_all(path.parent().expect("has a parent"))
            .map_err(|source| SimError::Io { path: path.clone(), source })?;
        render_tiff(&path, t, &table, &s.features, im, &params, &desc, &|lines| {
            progress(SimProgress::Image { id: im.id.clone(), lines, total: im.lines })
        })?;
    }
    // targets: picked with noise
    let mut rng = Rng::derive(s.seed, 0x7a59);
    let mut targets_truth = Vec::new();
    let mut n_targets = 0;
    for im in &s.images {
        let mut csv = String::from("id,image_row,image_col,x,y,z,role\n");
        for tg in &s.features.targets {
            let Some((_, img, control)) = s.target_roles.iter().find(|r| r.0 == tg.id) else { continue };
            if img != &im.id {
                continue;
            }
            let Some((i, k)) = true_pixel_of(s, &table, im, tg.centre[0], tg.centre[1]) else { continue };
            let (p, _) = t.lining_at_sigma(&table, tg.centre[1], tg.centre[0]);
            let w = t.to_world(p[0], tg.centre[1], p[1]);
            let (pi, pk) = (i + rng.gauss(0.0, s.pick_noise_px), k + rng.gauss(0.0, s.pick_noise_px));
            let pw = [
                w[0] + rng.gauss(0.0, s.target_noise_m),
                w[1] + rng.gauss(0.0, s.target_noise_m),
                w[2] + rng.gauss(0.0, s.target_noise_m),
            ];
            let role = if *control { "control" } else { "check" };
            let _ = writeln!(csv, "{},{:.3},{:.3},{:.4},{:.4},{:.4},{}", tg.id, pi, pk, pw[0], pw[1], pw[2], role);
            targets_truth.push(TrueTarget {
                id: tg.id.clone(),
                image: im.id.clone(),
                role: role.into(),
                image_row: i,
                image_col: k,
                world: w,
                sigma_m: tg.centre[0],
                chainage_m: tg.centre[1],
                picked_image_row: pi,
                picked_image_col: pk,
                picked_world: pw,
            });
            n_targets += 1;
        }
        write_file(&out.join(format!("targets/{}.csv", im.id)), csv.as_bytes())?;
    }
    // the features' true pixels, one measure pixel file per image
    for im in &s.images {
        let csv = feature_pixels(s, &table, im);
        write_file(&out.join(format!("truth/pixels/{}.csv", im.id)), csv.as_bytes())?;
    }
    write_file(&out.join("survey.toml"), survey_toml(s, &cloud_files).as_bytes())?;
    let truth = truth_of(s, &table, targets_truth);
    let truth_path = out.join("truth/truth.json");
    let text = serde_json::to_string_pretty(&truth)
        .map_err(|e| SimError::Io { path: truth_path.clone(), source: std::io::Error::other(e) })?;
    write_file(&truth_path, text.as_bytes())?;
    Ok(SimSummary {
        survey: out.join("survey.toml"),
        cloud_points,
        images: s.images.iter().map(|i| i.id.clone()).collect(),
        targets: n_targets,
    })
}

/// The true (noise-free) pixels of the features an image sees whole, as a
/// `measure` pixel file: each crack's vertices (polyline = the crack id),
/// each gauge bar's centreline at 5 mm steps 5 mm in from its ends
/// (polyline `gauge-<width>mm`, on the image that holds the gauge), the
/// square's corners in order around it (polyline `square-<n>`).
pub fn feature_pixels(s: &Scenario, table: &ArcTable, im: &ImageSpec) -> String {
    let mut csv = String::from("# true pixels of the simulated features (truth/truth.json has their widths and lengths)\nid,image_row,image_col,polyline\n");
    let mut emit = |name: &str, pts: &[[f64; 2]]| {
        let px: Option<Vec<(f64, f64)>> = pts.iter().map(|p| true_pixel_of(s, table, im, p[0], p[1])).collect();
        if let Some(px) = px {
            for (j, (i, k)) in px.iter().enumerate() {
                let _ = writeln!(csv, "{name}.{j},{i:.3},{k:.3},{name}");
            }
        }
    };
    for k in &s.features.cracks {
        emit(&k.id, &k.polyline);
    }
    for (n, m) in s.features.marks.iter().enumerate() {
        let w = m.sigma1_m - m.sigma0_m;
        if (m.c1_m - m.c0_m - 0.05).abs() < 1e-9 {
            let sc = 0.5 * (m.sigma0_m + m.sigma1_m);
            let pts: Vec<[f64; 2]> = (0..=8).map(|q| [sc, m.c0_m + 0.005 + 0.005 * q as f64]).collect();
            emit(&format!("gauge-{:.1}mm", w * 1e3), &pts);
        } else if (w - 0.2).abs() < 1e-9 {
            let c = [[m.sigma0_m, m.c0_m], [m.sigma1_m, m.c0_m], [m.sigma1_m, m.c1_m], [m.sigma0_m, m.c1_m]];
            emit(&format!("square-{n}"), &c);
        }
    }
    csv
}

fn survey_toml(s: &Scenario, cloud_files: &[String]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# simulated by tunnelrecon simulate --preset {} --seed {}; the truth is in truth/truth.json",
        s.name, s.seed
    );
    let _ = writeln!(t, "name = \"simulated tunnel ({} preset, seed {})\"", s.name, s.seed);
    let _ = writeln!(t, "block_length_m = {:?}\n", s.block_length_m);
    let files: Vec<String> = cloud_files.iter().map(|f| format!("\"{f}\"")).collect();
    let _ = writeln!(t, "[cloud]\nfiles = [{}]\n", files.join(", "));
    let _ = writeln!(t, "[profile]\nmodel = \"ellipse\"\nslice_width_m = 0.1\nsections_per_block = 6\n");
    for (name, c, depth) in &s.cameras {
        let _ = writeln!(
            t,
            "[cameras.{name}]\npixels = {}\npixel_pitch_um = {:?}\nfocal_length_mm = {:?}\nprincipal_point_px = {:?}\nk1 = {:?}\nk2 = {:?}\npixel_direction = \"{}\"\nbit_depth = {}\n",
            c.pixels,
            c.pixel_pitch_um,
            c.focal_length_mm,
            c.principal_point_px,
            c.k1,
            c.k2,
            if c.ccw { "ccw" } else { "cw" },
            8 * depth.bytes()
        );
    }
    for im in &s.images {
        let _ = writeln!(
            t,
            "[[images]]\nid = \"{}\"\nfile = \"images/{}.tif\"\ncamera = \"{}\"\nblock = {}\nline_step_m = {:?}\nchainage_start_m = {:.3}\ntargets = \"targets/{}.csv\"\n",
            im.id,
            im.id,
            im.camera_name,
            im.block,
            (im.line_step_m * (1.0 + s.line_step_error) * 1e9).round() / 1e9,
            im.chainage_start_m + s.chainage_start_error_m,
            im.id
        );
    }
    let _ = writeln!(t, "[output]\nformat = \"laz\"\nevery = 1\nframe = \"world\"\northo_resolution_m = 0.001");
    t
}

/// The truth of a simulated survey (DIR/truth/truth.json).
fn truth_of(s: &Scenario, table: &ArcTable, targets: Vec<TrueTarget>) -> Truth {
    let t = &s.tunnel;
    let (axis, right, up) = t.basis();
    let sections: Vec<_> = (0..=(t.length_m * 2.0) as usize).map(|k| t.section(k as f64 * 0.5)).collect();
    let sensors = s
        .images
        .iter()
        .map(|im| {
            let cam = &im.camera;
            let b0 = cam.beta(&im.pose, 0.0).to_degrees();
            let b1 = cam.beta(&im.pose, cam.pixels as f64).to_degrees();
            (
                im.id.clone(),
                TrueSensor {
                    camera: im.camera_name.clone(),
                    block: im.block,
                    x_s_m: im.pose.x_s_m,
                    y_s_m: im.pose.y_s_m,
                    theta_deg: im.pose.theta_rad.to_degrees(),
                    beta0_deg: b0,
                    beta1_deg: b1,
                    chainage_start_m: im.chainage_start_m,
                    line_step_m: im.line_step_m,
                    lines: im.lines,
                    sensor_world_first_line: t.to_world(im.pose.x_s_m, im.chainage_start_m, im.pose.y_s_m),
                    intrinsics: *cam,
                },
            )
        })
        .collect();
    // check pixels: a 9 x 9 grid per image with the true world points
    let mut checks = Vec::new();
    for im in &s.images {
        for a in 0..9 {
            for b in 0..9 {
                let i = (im.camera.pixels - 1) as f64 * (0.05 + 0.9 * a as f64 / 8.0);
                let k = (im.lines - 1) as f64 * (0.05 + 0.9 * b as f64 / 8.0);
                if let Some(w) = true_world_of_pixel(s, table, im, i, k) {
                    checks.push(CheckPixel { image: im.id.clone(), image_row: i, image_col: k, world: w });
                }
            }
        }
    }
    let cracks = s
        .features
        .cracks
        .iter()
        .map(|k| {
            let world: Vec<[f64; 3]> = k
                .polyline
                .iter()
                .map(|p| {
                    let (q, _) = t.lining_at_sigma(table, p[1], p[0]);
                    t.to_world(q[0], p[1], q[1])
                })
                .collect();
            let len3d: f64 =
                world.windows(2).map(|w| ((0..3).map(|j| (w[1][j] - w[0][j]).powi(2)).sum::<f64>()).sqrt()).sum();
            TrueCrack {
                id: k.id.clone(),
                width_mm: k.width_m * 1e3,
                length_surface_m: k.length_m(),
                length_3d_m: len3d,
                polyline_sigma_c: k.polyline.clone(),
                polyline_world: world,
            }
        })
        .collect();
    let corners = |r: &Rect| {
        let c = [[r.sigma0_m, r.c0_m], [r.sigma1_m, r.c0_m], [r.sigma1_m, r.c1_m], [r.sigma0_m, r.c1_m]];
        c.map(|p| {
            let (q, _) = t.lining_at_sigma(table, p[1], p[0]);
            t.to_world(q[0], p[1], q[1])
        })
    };
    let squares = s
        .features
        .marks
        .iter()
        .filter(|m| (m.sigma1_m - m.sigma0_m - 0.2).abs() < 1e-9)
        .map(|m| TrueSquare { side_m: 0.2, rect_sigma_c: *m, corners_world: corners(m) })
        .collect();
    let bars = s
        .features
        .marks
        .iter()
        .filter(|m| (m.c1_m - m.c0_m - 0.05).abs() < 1e-9)
        .map(|m| GaugeBar {
            width_mm: (m.sigma1_m - m.sigma0_m) * 1e3,
            length_mm: 50.0,
            rect_sigma_c: *m,
            corners_world: corners(m),
        })
        .collect();
    Truth {
        schema_version: TRUTH_SCHEMA_VERSION,
        preset: s.name.to_string(),
        seed: s.seed,
        conventions: "section coordinates (x right, y up) relative to the true lining centre on the true axis; chainage from tunnel.origin_world; sigma: arc length ccw along the mean profile from its bottom (the invert)".into(),
        tunnel: t.clone(),
        frame: TruthFrame { origin_world: t.origin_world, axis, right, up, chainage_at_origin_m: 0.0 },
        block_length_m: s.block_length_m,
        sections,
        sensors,
        targets,
        check_pixels: checks,
        cracks,
        squares,
        gauge: Gauge { bars },
        ring_joints: s.features.ring_joints.clone(),
        longitudinal_joints: s.features.longitudinal_joints.clone(),
        survey_errors: SurveyErrors {
            chainage_start_m: s.chainage_start_error_m,
            line_step_relative: s.line_step_error,
            pick_noise_px: s.pick_noise_px,
            target_noise_m: s.target_noise_m,
        },
    }
}

//! The presets: the small test survey and the paper's rig (its Table 2
//! poses), each with an elliptical or a horseshoe lining, or one of the
//! design-like linings of [`crate::linings`] (3- and 5-centre polycentric
//! arches, a design with known over- and under-break, a drifting masonry
//! lining), and either cloud: the dense MLS or a profile scanner, with or
//! without the clutter of [`crate::clutter`].

use crate::camera::{TrueCamera, TruePose};
use crate::centre_line::Curve;
use crate::clutter::Clutter;
use crate::features::Features;
use crate::linings::{Break, Bulge, DesignLining, Layby, MasonryLining, Niche, Polycentric, Rise, Site};
use crate::mls::MlsParams;
use crate::render::{ImageSpec, RenderParams};
use crate::tunnel::{ArcTable, Shape, TrueTunnel, PAPER_TABLE_1_SEMI_AXES_M};
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_raster::BitDepth;

/// The presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// seconds, for tests: two 20 m blocks, four 2048-pixel images of 6 m
    Small,
    /// the paper's rig: one 20 m block, eight 20000 x 6144 images (Table 2 poses)
    Paper,
    /// a curved tunnel ([`CURVE`]): 200 m (ten blocks) on a horizontal curve of
    /// R = 300 m and a crest vertical curve, the small preset's cloud density
    /// and its four images (in block 0, the sensors fixed in the section)
    Curve,
    /// the same curve over 60 m (three blocks), for tests
    CurveSmall,
}

/// The centre line of [`Preset::Curve`] and [`Preset::CurveSmall`]: a left-hand
/// horizontal curve of R = 300 m; a crest vertical curve of R = 5000 m, the
/// grade +2 % at chainage 0 (so -2 % after 200 m).
pub const CURVE: Curve = Curve { horizontal_radius_m: 300.0, vertical_radius_m: -5000.0 };

/// The grade of the curve presets at chainage 0.
pub const CURVE_GRADE_AT_START: f64 = 0.02;

/// The lining of the simulated tunnel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lining {
    /// the paper's Table 1 ellipse
    Ellipse,
    /// a three-centre horseshoe (the ellipse model's own error shows)
    Horseshoe,
    /// a 3-centre polycentric arch with an invert, a railway horseshoe ([`POLYCENTRIC_3`])
    Polycentric3,
    /// a 5-centre polycentric arch with an invert ([`POLYCENTRIC_5`])
    Polycentric5,
    /// a masonry lining that drifts along the chainage ([`MASONRY`])
    Masonry,
    /// the 5-centre design, placed, with known over- and under-break ([`DESIGN`])
    Design,
}

/// The 3-centre arch of [`Lining::Polycentric3`]: a railway horseshoe, a
/// 4.5 m crown on nearly straight 20 m-radius walls that close in towards
/// the invert (the best ellipse is 65 mm rms off it above the road).
pub const POLYCENTRIC_3: Polycentric = Polycentric::Three {
    crown_radius_m: 4.5,
    side_radius_m: 20.0,
    crown_junction_deg: 5.0,
    invert_junction_deg: -12.0,
};

/// Where [`POLYCENTRIC_3`]'s crown centre sits in the section (m).
pub const POLYCENTRIC_3_CROWN_CENTRE_M: [f64; 2] = [0.0, 1.0];

/// The 5-centre arch of [`Lining::Polycentric5`] and [`Lining::Design`].
pub const POLYCENTRIC_5: Polycentric = Polycentric::Five {
    crown_radius_m: 5.0,
    wall_radius_m: 6.5,
    corner_radius_m: 1.2,
    crown_junction_deg: 35.0,
    wall_junction_deg: -30.0,
    invert_junction_deg: -75.0,
};

/// The design twin: [`POLYCENTRIC_5`] placed 12 mm right of and 8 mm below
/// the axis, turned 1.5 mrad, with +80 mm of over-break over 2 m of the
/// right wall and -30 mm of under-break over 3 m of the left wall (0.2 m
/// ramps), constant along the tunnel.
pub const DESIGN: DesignLining = DesignLining {
    design: POLYCENTRIC_5,
    placement_m: [0.012, -0.008],
    rotation_rad: 0.0015,
    over_break: Break { side: 1, arc: 1, start_m: 3.0, plateau_m: 2.0, ramp_m: 0.2, depth_m: 0.08 },
    under_break: Break { side: -1, arc: 1, start_m: 2.5, plateau_m: 3.0, ramp_m: 0.2, depth_m: -0.03 },
};

/// The masonry twin: a 4.4 m vault on vertical walls (springline 0.8 m
/// above the axis, 2.8 m above the road), the springline rising 0.5 m over
/// the first 50 m (smoothstep); three bulges of a few cm over 1 m (vault in
/// at 7.5 m, right wall out at 11.6 m, left wall in at 12.4 m: in the
/// images' view, 7-13 m, but clear of the sized features — cracks, square,
/// gauge — at 8.2-10.9 m, whose painted sizes would stretch on a bulge's
/// ramp); a niche 2 m high and 0.5 m deep in the left wall from 15 to
/// 16.5 m; a lay-by widening the right wall by 1 m from 22 to 32 m (2 m tapers).
pub const MASONRY: MasonryLining = MasonryLining {
    crown_radius_m: 4.4,
    springline_y_m: 0.8,
    foot_y_m: -2.6,
    rise: Rise { amount_m: 0.5, from_m: 0.0, to_m: 50.0 },
    bulges: [
        Bulge { site: Site::RightWall, centre: -1.0, arc_m: 1.0, chainage_m: 11.6, length_m: 1.0, depth_m: 0.04 },
        Bulge { site: Site::LeftWall, centre: -0.6, arc_m: 1.0, chainage_m: 12.4, length_m: 1.0, depth_m: -0.03 },
        Bulge { site: Site::Vault, centre: 60.0, arc_m: 1.0, chainage_m: 7.5, length_m: 1.0, depth_m: -0.025 },
    ],
    niche: Niche { side: -1, from_m: 15.0, to_m: 16.5, bottom_y_m: -2.0, height_m: 2.0, depth_m: 0.5 },
    layby: Layby { side: 1, from_m: 22.0, to_m: 32.0, taper_m: 2.0, width_m: 1.0 },
};

/// Which cloud the survey holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scanner {
    /// the dense mobile laser scan of [`crate::mls`]
    Mls,
    /// planar profiles of [`crate::profile_scan`]
    Profile {
        /// distance between profiles (m)
        spacing_m: f64,
        /// tilt of the profile plane about the vertical (rad)
        tilt_rad: f64,
    },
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
    /// the cloud's scanner (the presets: MLS)
    pub scanner: Scanner,
    /// catenary, cables, lamps and portal added to the cloud, MLS or profile
    /// scanner (the presets: none; it replaces `mls.extra`)
    pub clutter: Clutter,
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
        let (a_m, b_m) = PAPER_TABLE_1_SEMI_AXES_M;
        let shape = match lining {
            Lining::Ellipse => Shape::Ellipse { a_m, b_m },
            Lining::Horseshoe => Shape::Horseshoe { crown_radius_m: 5.15, side_radius_m: 6.6, junction_deg: 12.0 },
            Lining::Polycentric3 => {
                Shape::Polycentric { arch: POLYCENTRIC_3, crown_centre_m: POLYCENTRIC_3_CROWN_CENTRE_M }
            }
            Lining::Polycentric5 => Shape::Polycentric { arch: POLYCENTRIC_5, crown_centre_m: [0.0, 0.0] },
            Lining::Masonry => Shape::Masonry { masonry: MASONRY },
            Lining::Design => Shape::Design { design: DESIGN },
        };
        // the design-like linings are exactly their parameters: no size drift
        let drift_m = match lining {
            Lining::Ellipse | Lining::Horseshoe => 0.003,
            Lining::Polycentric3 | Lining::Polycentric5 | Lining::Masonry | Lining::Design => 0.0,
        };
        let mut rng = Rng::derive(seed, 0x5ce9);
        let (length, step, lines, c0, pixels, pitch) = match preset {
            Preset::Small => (40.0, 0.002, 3000u32, 7.0, 2048u32, 21.0),
            Preset::Paper => (20.0, 0.001, 20000u32, 0.0, 6144u32, 7.0),
            Preset::Curve => (200.0, 0.002, 3000u32, 7.0, 2048u32, 21.0),
            Preset::CurveSmall => (60.0, 0.002, 3000u32, 7.0, 2048u32, 21.0),
        };
        let curved = matches!(preset, Preset::Curve | Preset::CurveSmall);
        let tunnel = TrueTunnel {
            origin_world: [350_123.4 + rng.uniform(0.0, 100.0), 4_800_456.7 + rng.uniform(0.0, 100.0), 512.3],
            azimuth_rad: rng.uniform(0.2, 1.2),
            slope_rad: {
                // drawn on the curve too, so that the rest of the stream is the small preset's
                let slope = rng.uniform(-0.02, 0.02);
                if curved {
                    CURVE_GRADE_AT_START.atan()
                } else {
                    slope
                }
            },
            shape,
            phi_rad: -0.001,
            drift_m,
            drift_wavelength_m: 37.0,
            length_m: length,
            road_y_m: -2.0,
            curve: curved.then_some(CURVE),
        };
        let (cam01, cam02, depth02) = match preset {
            Preset::Small | Preset::Curve | Preset::CurveSmall => (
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
            Preset::Small | Preset::Curve | Preset::CurveSmall => {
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
        let render = RenderParams { supersample: 1, seed, ..Default::default() };
        let mls = match preset {
            Preset::Small | Preset::Curve | Preset::CurveSmall => MlsParams {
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
                Preset::Curve => "curve",
                Preset::CurveSmall => "curve-small",
            },
            scanner: Scanner::Mls,
            clutter: Clutter::default(),
        };
        s.place_features(&mut rng);
        s
    }

    /// The same survey scanned by `scanner`.
    pub fn with_scanner(mut self, scanner: Scanner) -> Self {
        self.scanner = scanner;
        self
    }

    /// The same survey with `clutter` in its cloud (a portal at
    /// `clutter.portal_m` ends the lining there).
    pub fn with_clutter(mut self, clutter: Clutter) -> Self {
        self.clutter = clutter;
        self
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

    /// The same survey over `blocks` blocks, each with the preset's images
    /// (the same poses, `chainage_start_m` moved by the block's start, ids
    /// ending `-bKK`), the tunnel and its cloud lengthened to cover them and
    /// the features placed anew: a survey with work in every block, for the
    /// distributed run's tests. Straight tunnels only (the curve presets'
    /// sensors are fixed in block 0's section).
    pub fn with_blocks(mut self, blocks: usize) -> Self {
        let bl = self.block_length_m;
        self.tunnel.length_m = self.tunnel.length_m.max(bl * blocks as f64);
        self.mls.to_m = self.tunnel.length_m;
        let base: Vec<ImageSpec> = self.images.iter().filter(|im| im.block == 0).cloned().collect();
        self.images = (0..blocks)
            .flat_map(|k| {
                base.iter().map(move |im| ImageSpec {
                    id: format!("{}-b{k:02}", im.id.strip_suffix("-b00").unwrap_or(&im.id)),
                    chainage_start_m: im.chainage_start_m + k as f64 * bl,
                    block: k,
                    ..im.clone()
                })
            })
            .collect();
        self.target_roles.clear();
        let mut rng = Rng::derive(self.seed, 0xb10c);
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
}

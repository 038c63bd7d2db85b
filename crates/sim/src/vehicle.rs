//! The survey vehicle on a curved twin (`simulate --preset curve --vehicle`):
//! its true motion, its INS output, two cameras each imaging the whole run,
//! targets in groups, and the truth of every pose. Written apart from the
//! pipeline's `tunnelrecon_camera::trajectory` (which it checks).
//!
//! # Motion (smooth, seeded)
//! - Speed `v(t) = v0 (1 + 0.2 (0.7 sin(2 pi t / 7 s + p1) + 0.3 sin(2 pi t / 3.1 s + p2)))`:
//!   within +/-20 % of `v0` (40 km/h; 32-48 km/h). The body's chainage along
//!   the true centre line is its integral, in closed form.
//! - Lateral sway `0.05 m (0.7 sin(2 pi c / 23 m + q1) + 0.3 sin(2 pi c / 9.7 m + q2))`
//!   to the right of the centre line, the body origin `body_y_m` above it
//!   (`-1.0`: 1 m above the road).
//! - Roll and pitch (about the path): `0.3 deg (0.6 sin(2 pi t / T1 + r1) + 0.4 sin(2 pi t / T2 + r2))`,
//!   periods 1.7 s and 0.63 s (roll), 2.3 s and 0.81 s (pitch). Heading and
//!   the grade follow the swayed path's tangent.
//!
//! # Conventions (SPEC.md)
//! World ENU; body frame x forward, y left, z up; heading clockwise from grid
//! north, roll positive right side down, pitch positive nose up:
//! `world <- body = Rz(90 deg - heading) Ry(-pitch) Rx(roll)`.
//!
//! # The mounting
//! `body <- camera = (lever_arm_m, C0 Rz(theta) Ry(phi) Rx(omega))` with
//! `boresight_deg = [theta, phi, omega]` and `C0` the camera frame of a
//! camera looking right in the section (camera x = body -y, y = body z,
//! z = body -x; docs/trajectory.md). With `phi = omega = 0` and a level,
//! un-swayed body this is today's camera fixed in the section at optical
//! axis angle `theta`.
//!
//! # The INS
//! Rows at 200 Hz, each channel the truth plus a first-order Gauss-Markov
//! error (correlation time 1 s): position 5 mm 3-D rms (2.9 mm per axis),
//! attitude 0.005 deg per angle.
//!
//! # Lines
//! The line clock: every `lines_table_every` lines the time is exact (the
//! line at which the body has driven the nominal step times the line
//! index); between those rows the line rate is constant, so the sparse
//! `line,time_s` table, read linearly, gives every line's time exactly.

use crate::camera::TrueCamera;
use crate::features::{CircleTarget, Features, Rect};
use crate::mls::LaserTexture;
use crate::render::{image_seed, quantise, RenderParams};
use crate::survey::scenario::Scenario;
use crate::texture::concrete;
use crate::tunnel::{ArcTable, TrueTunnel};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_raster::BitDepth;

type M3 = [[f64; 3]; 3];

fn mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}
fn apply(a: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}
fn apply_t(a: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[0][i] * v[0] + a[1][i] * v[1] + a[2][i] * v[2])
}
fn rx(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}
fn ry(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}
fn rz(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// world <- body for an attitude in degrees (the module's conventions).
pub fn world_from_body_rotation(roll_deg: f64, pitch_deg: f64, heading_deg: f64) -> [[f64; 3]; 3] {
    mul(&mul(&rz((90.0 - heading_deg).to_radians()), &ry(-pitch_deg.to_radians())), &rx(roll_deg.to_radians()))
}

/// The camera frame of a camera looking right in the section, in body axes (columns).
const C0: M3 = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

/// A camera's mounting on the body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueMount {
    /// the projection centre in the body frame (m)
    pub lever_arm_m: [f64; 3],
    /// `[theta, phi, omega]` (deg): see the module docs
    pub boresight_deg: [f64; 3],
}

impl TrueMount {
    /// body <- camera rotation.
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        let [t, p, o] = self.boresight_deg.map(f64::to_radians);
        mul(&mul(&mul(&C0, &rz(t)), &ry(p)), &rx(o))
    }
}

/// A pose: world <- frame (rotation columns are the frame's axes in world).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruePose3 {
    /// origin (world)
    pub position: [f64; 3],
    /// rotation world <- frame
    pub rotation: [[f64; 3]; 3],
}

/// A body pose with its attitude angles.
#[derive(Debug, Clone, Copy)]
pub struct BodyState {
    /// the pose
    pub pose: TruePose3,
    /// roll (deg)
    pub roll_deg: f64,
    /// pitch (deg)
    pub pitch_deg: f64,
    /// heading (deg, clockwise from north, in [0, 360))
    pub heading_deg: f64,
}

/// The vehicle's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleParams {
    /// mean speed (km/h)
    pub speed_kmh: f64,
    /// relative speed variation (amplitude)
    pub speed_variation: f64,
    /// lateral sway amplitude (m)
    pub sway_m: f64,
    /// roll and pitch amplitude (deg)
    pub attitude_deg: f64,
    /// section height of the body origin (m)
    pub body_y_m: f64,
    /// INS rate (Hz)
    pub ins_rate_hz: f64,
    /// INS position error, 3-D rms (m)
    pub ins_position_m: f64,
    /// INS attitude error per angle (deg)
    pub ins_attitude_deg: f64,
    /// correlation time of the INS errors (s)
    pub ins_correlation_s: f64,
    /// nominal along-track step per scan line (m)
    pub line_step_m: f64,
    /// a lines-table row every this many lines
    pub lines_table_every: u32,
    /// sensor pixels of the two cameras
    pub pixels: u32,
    /// time of chainage 0 (s, the INS clock)
    pub t0_s: f64,
}

/// Reflectance of the squares' plates: a grey card, not the white paint
/// (0.92), which the 8-bit camera's 2.5x exposure puts at 1.76x its full
/// scale on the outer wall: the clipped plate eroded the square's edges by
/// a quarter of a pixel's footprint each (1.1-1.3 % small, docs/trajectory.md).
pub const SQUARE_PLATE: f64 = 0.4;

/// One camera imaging the whole run.
#[derive(Debug, Clone, Serialize)]
pub struct VehicleImage {
    /// image id
    pub id: String,
    /// camera name
    pub camera_name: String,
    /// intrinsics
    pub camera: TrueCamera,
    /// the true mounting
    pub mount: TrueMount,
    /// the lines table: (line, time_s), exact; linear between rows
    pub table: Vec<(u32, f64)>,
    /// scan lines
    pub lines: u32,
}

impl VehicleImage {
    /// The time of a (fractional) scan line.
    pub fn time_of_line(&self, k: f64) -> f64 {
        let t = &self.table;
        let j = t.partition_point(|r| (r.0 as f64) <= k).clamp(1, t.len() - 1);
        let (a, b) = (t[j - 1], t[j]);
        a.1 + (b.1 - a.1) * (k - a.0 as f64) / (b.0 - a.0) as f64
    }
}

/// The vehicle's run through a curved twin.
#[derive(Debug, Clone)]
pub struct VehicleRun {
    /// the survey (tunnel, cloud, cameras); its `images` are not used
    pub scenario: Scenario,
    /// the vehicle
    pub params: VehicleParams,
    /// phases of the smooth motions (speed 2, sway 2, roll 2, pitch 2)
    pub phases: [f64; 8],
    /// the two whole-run images
    pub images: Vec<VehicleImage>,
    /// the targets (in `scenario.features.targets`): (id, image, control)
    pub roles: Vec<(String, String, bool)>,
    /// chainage of the target groups (m)
    pub groups_m: Vec<f64>,
}

fn smooth(t: f64, periods: [f64; 2], phases: [f64; 2]) -> f64 {
    0.6 * (2.0 * PI * t / periods[0] + phases[0]).sin() + 0.4 * (2.0 * PI * t / periods[1] + phases[1]).sin()
}

/// A hit of a 3-D ray on the true lining.
#[derive(Debug, Clone, Copy)]
pub struct Hit3 {
    /// world point
    pub world: [f64; 3],
    /// its chainage (m)
    pub chainage_m: f64,
    /// its arc coordinate (m)
    pub sigma_m: f64,
    /// range from the origin (m)
    pub range_m: f64,
    /// cosine of incidence
    pub incidence: f64,
    /// section y (m)
    pub y_m: f64,
}

/// The first hit of the world ray `o + s d` (`d` unit) on the true lining:
/// the 2-D cast in the section at chainage `c`, `c` moved to the hit's own
/// chainage until the hit lies in its section plane (exact at convergence).
pub fn cast_world(t: &TrueTunnel, table: &ArcTable, c_start: f64, o: [f64; 3], d: [f64; 3]) -> Option<Hit3> {
    let mut c = c_start;
    for _ in 0..20 {
        let (p, a, r, u) = t.frame_at(c);
        let ol = sub(o, p);
        let (ox, oa, oy) = (dot(ol, r), dot(ol, a), dot(ol, u));
        let (dx, da, dy) = (dot(d, r), dot(d, a), dot(d, u));
        let n2 = dx.hypot(dy);
        let h = t.cast(table, c, [ox, oy], [dx / n2, dy / n2])?;
        let s = h.range_m / n2;
        let along = oa + s * da;
        if along.abs() < 1e-9 {
            let w = [0, 1, 2].map(|k| o[k] + s * d[k]);
            let inc = (h.normal[0] * dx + h.normal[1] * dy) / n2;
            return Some(Hit3 {
                world: w,
                chainage_m: c,
                sigma_m: h.sigma_m,
                range_m: s,
                incidence: inc,
                y_m: h.point[1],
            });
        }
        c += along;
    }
    None
}

impl VehicleRun {
    /// The vehicle on the curve presets: `scenario` is `Preset::Curve` or
    /// `Preset::CurveSmall`; the small one gets 512-pixel images, the full one
    /// 1024 pixels, both a 5 mm step (11 800 and 39 800 lines).
    pub fn new(scenario: Scenario, seed: u64) -> VehicleRun {
        let small = scenario.tunnel.length_m < 100.0;
        let mut rng = Rng::derive(seed, 0x7e41);
        let phases = [0; 8].map(|_| rng.uniform(0.0, 2.0 * PI));
        let params = VehicleParams {
            speed_kmh: 40.0,
            speed_variation: 0.2,
            sway_m: 0.05,
            attitude_deg: 0.3,
            body_y_m: -1.0,
            ins_rate_hz: 200.0,
            ins_position_m: 0.005,
            ins_attitude_deg: 0.005,
            ins_correlation_s: 1.0,
            line_step_m: 0.005,
            lines_table_every: 100,
            pixels: if small { 512 } else { 1024 },
            t0_s: 36_000.0,
        };
        let mut run =
            VehicleRun { scenario, params, phases, images: Vec::new(), roles: Vec::new(), groups_m: Vec::new() };
        // two cameras: cam01 on the left wall, cam02 on the right (the small preset's
        // first and last sectors), their pixels scaled to the view of 2048 x 21 um
        let n = params.pixels;
        let scale = 2048.0 / n as f64;
        let cams: Vec<(String, TrueCamera)> = run
            .scenario
            .cameras
            .iter()
            .map(|(name, c, _)| {
                let cam = TrueCamera {
                    pixels: n,
                    pixel_pitch_um: c.pixel_pitch_um * scale,
                    principal_point_px: (c.principal_point_px + 0.5) / scale - 0.5,
                    ..*c
                };
                (name.clone(), cam)
            })
            .collect();
        let rows: [(&str, usize, f64, f64, f64, f64); 2] =
            [("lw", 0usize, -1.5356, 0.9847, 127.52, 0.8), ("rw", 1, 1.7574, 0.5771, 0.43, -0.6)];
        let (c_first, c_last) = (0.5, run.scenario.tunnel.length_m - 0.5);
        let lines = ((c_last - c_first) / params.line_step_m).floor() as u32;
        for (sector, ci, x, y, b0, forward) in rows {
            let (name, cam) = cams[ci].clone();
            let half = 0.5 * cam.view_angle();
            // the table's beta0 is the lower end of the view (either direction)
            let theta = b0.to_radians() + half;
            let mount = TrueMount {
                lever_arm_m: [
                    forward + rng.gauss(0.0, 0.01),
                    -x + rng.gauss(0.0, 0.01),
                    y - params.body_y_m + rng.gauss(0.0, 0.01),
                ],
                boresight_deg: [theta.to_degrees() + rng.gauss(0.0, 0.1), rng.gauss(0.0, 0.3), rng.gauss(0.0, 0.3)],
            };
            // the line clock: exact times every `lines_table_every` lines
            let mut table = Vec::new();
            let mut k = 0u32;
            loop {
                let kk = k.min(lines - 1);
                let c = c_first + params.line_step_m * kk as f64;
                table.push((kk, run.time_of_chainage(c)));
                if kk == lines - 1 {
                    break;
                }
                k += params.lines_table_every;
            }
            run.images.push(VehicleImage {
                id: format!("{sector}-{name}"),
                camera_name: name,
                camera: cam,
                mount,
                table,
                lines,
            });
        }
        run.place_targets();
        run.place_squares();
        run
    }

    /// The laser's texture on this run (opt-in; issue 16's twin): the cloud's
    /// lining points carry the concrete the cameras see ([`LaserTexture`]:
    /// 8 mm footprint, gain 40 000 and offset 3 000 counts, 2 500 counts of
    /// its own noise, wet patches only it sees; the targets' paper it does
    /// not see), at 20 mm point and line spacing (the preset's 40/45 mm
    /// would not resolve the texture). `uniform`: the weak-texture twin,
    /// the lining one uniform reflectance (0.55) for the cameras and the
    /// laser alike (the ring joints remain). Today's presets are untouched
    /// unless this is called.
    pub fn with_laser_texture(mut self, uniform: bool) -> VehicleRun {
        let flat = uniform.then_some(0.55);
        let s = &mut self.scenario;
        s.render.flat_texture = flat;
        let features = Features { targets: Vec::new(), ..s.features.clone() };
        s.mls.line_spacing_m = 0.02;
        s.mls.point_spacing_m = 0.02;
        s.mls.laser = Some(LaserTexture {
            texture_seed: s.render.seed,
            flat,
            features,
            footprint_m: 0.008,
            gain: 40_000.0,
            offset: 3_000.0,
            noise: 2_500.0,
            wet: 0.3,
        });
        self
    }

    /// Issue 16 part 2's overlapping neighbour (opt-in; today's presets are
    /// untouched unless this is called): a third image, `lu-cam01`, of
    /// cam01's model beside `lw-cam01` on the vehicle (its own lever arm
    /// and boresight, drawn from their own random stream), aimed up the
    /// left wall so that its view shares `overlap_deg` of the view with
    /// `lw-cam01`'s upper end (8 deg: a band of 0.38 m of lining on
    /// curve-small, `tests/vehicle.rs`). Its targets are not placed (ties alone calibrate it); the
    /// line clock is `lw-cam01`'s. Returns the run unchanged when there is
    /// no `lw-cam01`.
    pub fn with_overlapping_neighbour(mut self, overlap_deg: f64) -> VehicleRun {
        let Some(lw) = self.images.iter().find(|im| im.id.starts_with("lw-")).cloned() else { return self };
        let mut rng = Rng::derive(self.scenario.seed, 0x0e71);
        let turn = lw.camera.view_angle().to_degrees() - overlap_deg;
        // the view's upper end (towards the crown) is its lower beta: turn the boresight back
        let mount = TrueMount {
            lever_arm_m: [
                lw.mount.lever_arm_m[0] + 0.25 + rng.gauss(0.0, 0.01),
                lw.mount.lever_arm_m[1] + rng.gauss(0.0, 0.01),
                lw.mount.lever_arm_m[2] + 0.15 + rng.gauss(0.0, 0.01),
            ],
            boresight_deg: [
                lw.mount.boresight_deg[0] - turn + rng.gauss(0.0, 0.1),
                rng.gauss(0.0, 0.3),
                rng.gauss(0.0, 0.3),
            ],
        };
        self.images.push(VehicleImage { id: format!("lu-{}", lw.camera_name), mount, ..lw });
        self
    }

    fn speed_m_s(&self) -> f64 {
        self.params.speed_kmh / 3.6
    }

    /// The body's chainage at time `t` (closed form).
    pub fn chainage_at(&self, t: f64) -> f64 {
        let (v0, e) = (self.speed_m_s(), self.params.speed_variation);
        let tau = t - self.params.t0_s;
        let mut c = tau;
        for (amp, per, ph) in [(0.7, 7.0, self.phases[0]), (0.3, 3.1, self.phases[1])] {
            let w = 2.0 * PI / per;
            c -= e * amp / w * ((w * tau + ph).cos() - ph.cos());
        }
        v0 * c
    }

    /// The body's speed at time `t` (m/s).
    pub fn speed_at(&self, t: f64) -> f64 {
        let tau = t - self.params.t0_s;
        let f =
            0.7 * (2.0 * PI * tau / 7.0 + self.phases[0]).sin() + 0.3 * (2.0 * PI * tau / 3.1 + self.phases[1]).sin();
        self.speed_m_s() * (1.0 + self.params.speed_variation * f)
    }

    /// The time at which the body is at chainage `c` (Newton).
    pub fn time_of_chainage(&self, c: f64) -> f64 {
        let mut t = self.params.t0_s + c / self.speed_m_s();
        for _ in 0..50 {
            let step = (self.chainage_at(t) - c) / self.speed_at(t);
            t -= step;
            if step.abs() < 1e-13 {
                break;
            }
        }
        t
    }

    fn sway(&self, c: f64) -> f64 {
        self.params.sway_m
            * (0.7 * (2.0 * PI * c / 23.0 + self.phases[2]).sin() + 0.3 * (2.0 * PI * c / 9.7 + self.phases[3]).sin())
    }

    fn path_point(&self, c: f64) -> [f64; 3] {
        self.scenario.tunnel.to_world(self.sway(c), c, self.params.body_y_m)
    }

    /// The true body pose at time `t`.
    pub fn body_at(&self, t: f64) -> BodyState {
        let c = self.chainage_at(t);
        let p = self.path_point(c);
        let h = 0.01;
        let f = sub(self.path_point(c + h), self.path_point(c - h));
        let n = dot(f, f).sqrt();
        let f = f.map(|v| v / n);
        let heading = f[0].atan2(f[1]).to_degrees().rem_euclid(360.0);
        let path_pitch = f[2].asin().to_degrees();
        let a = self.params.attitude_deg;
        let tau = t - self.params.t0_s;
        let roll = a * smooth(tau, [1.7, 0.63], [self.phases[4], self.phases[5]]);
        let pitch = path_pitch + a * smooth(tau, [2.3, 0.81], [self.phases[6], self.phases[7]]);
        BodyState {
            pose: TruePose3 { position: p, rotation: world_from_body_rotation(roll, pitch, heading) },
            roll_deg: roll,
            pitch_deg: pitch,
            heading_deg: heading,
        }
    }

    /// The true camera pose (world <- camera) of image `im` at (fractional) line `k`.
    pub fn camera_at(&self, im: &VehicleImage, k: f64) -> TruePose3 {
        let b = self.body_at(im.time_of_line(k)).pose;
        let m = im.mount.rotation();
        let l = apply(&b.rotation, im.mount.lever_arm_m);
        TruePose3 { position: [0, 1, 2].map(|q| b.position[q] + l[q]), rotation: mul(&b.rotation, &m) }
    }

    /// The world ray direction of pixel `i` at a camera pose.
    pub fn ray(&self, im: &VehicleImage, pose: &TruePose3, i: f64) -> [f64; 3] {
        let s = if im.camera.ccw { 1.0 } else { -1.0 };
        let d = s * im.camera.u_of_pixel(i).atan();
        apply(&pose.rotation, [d.cos(), d.sin(), 0.0])
    }

    /// The true hit of pixel `i` of line `k`, on the lining above the road.
    pub fn hit_of_pixel(&self, table: &ArcTable, im: &VehicleImage, i: f64, k: f64) -> Option<Hit3> {
        let pose = self.camera_at(im, k);
        let c = self.scenario.tunnel.to_section(pose.position)[1];
        let h = cast_world(&self.scenario.tunnel, table, c, pose.position, self.ray(im, &pose, i))?;
        (h.y_m >= self.scenario.tunnel.road_y_m).then_some(h)
    }

    /// The true (noise-free) pixel `(row i, column k)` that sees the world point `w`.
    pub fn pixel_of_world(&self, im: &VehicleImage, w: [f64; 3]) -> Option<(f64, f64)> {
        // the line whose scan plane holds w: secant on the camera-frame z
        let z_at = |k: f64| {
            let p = self.camera_at(im, k);
            apply_t(&p.rotation, sub(w, p.position))
        };
        let c = self.scenario.tunnel.to_section(w)[1];
        let c0 = self.chainage_at(im.table[0].1);
        let step = self.params.line_step_m;
        let mut k0 = (c - c0 - im.mount.lever_arm_m[0]) / step;
        let mut k1 = k0 + 1.0;
        let (mut z0, mut z1) = (z_at(k0)[2], z_at(k1)[2]);
        for _ in 0..40 {
            if z1 == z0 {
                break;
            }
            let k2 = k1 - z1 * (k1 - k0) / (z1 - z0);
            (k0, z0) = (k1, z1);
            k1 = k2;
            z1 = z_at(k1)[2];
            if (k1 - k0).abs() < 1e-9 {
                break;
            }
        }
        let v = z_at(k1);
        let s = if im.camera.ccw { 1.0 } else { -1.0 };
        let d = s * v[1].atan2(v[0]);
        if d.abs() >= 0.5 * PI {
            return None;
        }
        let u = d.tan();
        let u2 = u * u;
        let ud = u * (1.0 + im.camera.k1 * u2 + im.camera.k2 * u2 * u2);
        let i = im.camera.principal_point_px + ud * im.camera.focal_length_mm / (im.camera.pixel_pitch_um * 1e-3);
        let n = im.camera.pixels as f64;
        (i >= 0.0 && i <= n - 1.0 && k1 >= 0.0 && k1 <= im.lines as f64 - 1.0).then_some((i, k1))
    }

    /// The mounting of image `n` as a crew would measure it on the vehicle:
    /// the truth plus seeded normal noise of the stated standard deviations
    /// per axis (lever arm, m) and per angle (boresight, deg); never the truth
    /// itself for a non-zero sd.
    pub fn measured_mount(&self, n: usize, lever_arm_sd_m: f64, boresight_sd_deg: f64) -> TrueMount {
        let mut rng = Rng::derive(self.scenario.seed, 0x3a7 + n as u64);
        let m = self.images[n].mount;
        TrueMount {
            lever_arm_m: m.lever_arm_m.map(|v| v + lever_arm_sd_m * rng.normal()),
            boresight_deg: m.boresight_deg.map(|v| v + boresight_sd_deg * rng.normal()),
        }
    }

    /// Targets in groups: four groups a quarter of the tunnel apart (every
    /// 50 m on the 200 m curve, every 15 m on the 60 m one), per image five
    /// controls across its view and two checks, spread over 1 m of chainage.
    fn place_targets(&mut self) {
        let table = self.scenario.tunnel.arc_table();
        let len = self.scenario.tunnel.length_m;
        self.groups_m = (0..4).map(|g| len * (0.125 + 0.25 * g as f64)).collect();
        let mut f = Features::default();
        let mut roles = Vec::new();
        for (n, im) in self.images.iter().enumerate() {
            for (g, &cg) in self.groups_m.iter().enumerate() {
                // the arc the image sees near the group
                let (s0, s1) = self.view_arc(&table, im, cg);
                for (j, (frac, dc)) in
                    [(0.04, -0.4), (0.27, 0.3), (0.5, -0.1), (0.73, 0.45), (0.96, 0.0), (0.38, -0.25), (0.62, 0.2)]
                        .iter()
                        .enumerate()
                {
                    let id = format!("V{n}{g}{j}");
                    f.targets.push(CircleTarget {
                        id: id.clone(),
                        centre: [s0 + (s1 - s0) * frac, cg + dc],
                        radius_m: 0.03,
                    });
                    roles.push((id, im.id.clone(), j < 5));
                }
            }
        }
        // a ring joint at each group, for the eye
        f.ring_joints = self.groups_m.iter().map(|c| (c + 0.6, 0.005)).collect();
        self.scenario.features = f;
        self.roles = roles;
    }

    /// The arc (sigma, m) image `im` sees at chainage `c`, above 0.3 m over
    /// the road: its extremes over 33 pixels across the sensor.
    fn view_arc(&self, table: &ArcTable, im: &VehicleImage, c: f64) -> (f64, f64) {
        let k = (c - self.chainage_at(im.table[0].1)) / self.params.line_step_m;
        let px = im.camera.pixels as f64 - 1.0;
        (0..=32)
            .filter_map(|q| self.hit_of_pixel(table, im, px * q as f64 / 32.0, k))
            .filter(|h| h.y_m >= self.scenario.tunnel.road_y_m + 0.3)
            .map(|h| h.sigma_m)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| (a.min(s), b.max(s)))
    }

    /// A 20 cm square on a 30 cm grey plate ([`SQUARE_PLATE`]) in the middle
    /// of each image's view, half a block in (block 0's middle: 10 m on the
    /// presets, clear of the target groups and their ring joints): the
    /// ortho's square check on both walls, the outer and the inner of the
    /// curve (truth `squares`).
    fn place_squares(&mut self) {
        let table = self.scenario.tunnel.arc_table();
        let cs = 0.5 * self.scenario.block_length_m;
        let mut plates = Vec::new();
        for im in &self.images {
            let (s0, s1) = self.view_arc(&table, im, cs);
            plates.push(0.5 * (s0 + s1));
        }
        let f = &mut self.scenario.features;
        for sc in plates {
            let plate = Rect { sigma0_m: sc - 0.15, sigma1_m: sc + 0.15, c0_m: cs - 0.15, c1_m: cs + 0.15 };
            f.grey_plates.push((plate, SQUARE_PLATE));
            f.marks.push(Rect { sigma0_m: sc - 0.1, sigma1_m: sc + 0.1, c0_m: cs - 0.1, c1_m: cs + 0.1 });
        }
    }

    /// The render parameters of image `im` (its camera's bit depth; the
    /// 8-bit cameras expose 2.5x longer).
    pub fn render_params(&self, im: &VehicleImage) -> RenderParams {
        let s = &self.scenario;
        let depth = s.cameras.iter().find(|c| c.0 == im.camera_name).map_or(BitDepth::U16, |c| c.2);
        let gain = if depth == BitDepth::U8 { 2.5 } else { 1.0 };
        RenderParams { bit_depth: depth, gain, ..s.render }
    }

    /// The INS output: rows `(time_s, x, y, z, roll, pitch, heading)` at the
    /// INS rate covering `[t_from, t_to]`, with the module's noise.
    pub fn ins_rows(&self, t_from: f64, t_to: f64, seed: u64) -> Vec<[f64; 7]> {
        let p = &self.params;
        let dt = 1.0 / p.ins_rate_hz;
        let rho = (-dt / p.ins_correlation_s).exp();
        let q = (1.0 - rho * rho).sqrt();
        let sp = p.ins_position_m / 3f64.sqrt();
        let mut rng = Rng::derive(seed, 0x1e5);
        let mut e: [f64; 6] = [0.0; 6].map(|_| rng.normal());
        let n = ((t_to - t_from) / dt).ceil() as usize + 1;
        let mut out = Vec::with_capacity(n);
        for j in 0..n {
            let t = p.t0_s + ((t_from - p.t0_s) / dt).floor() * dt + j as f64 * dt;
            let b = self.body_at(t);
            let pos = b.pose.position;
            out.push([
                t,
                pos[0] + sp * e[0],
                pos[1] + sp * e[1],
                pos[2] + sp * e[2],
                b.roll_deg + p.ins_attitude_deg * e[3],
                b.pitch_deg + p.ins_attitude_deg * e[4],
                (b.heading_deg + p.ins_attitude_deg * e[5]).rem_euclid(360.0),
            ]);
            for v in e.iter_mut() {
                *v = rho * *v + q * rng.normal();
            }
        }
        out
    }

    /// One scan line of an image, `pixels` values in [0, 1] (one
    /// footprint per pixel: the sigma between its edge rays' hits, the
    /// chainage the line's step around its centre's hit).
    pub fn line_values(&self, table: &ArcTable, im: &VehicleImage, p: &RenderParams, k: u32) -> Vec<f64> {
        let t = &self.scenario.tunnel;
        let pose = self.camera_at(im, k as f64);
        let c_cam = t.to_section(pose.position)[1];
        let n = im.camera.pixels as usize;
        let hits: Vec<Option<Hit3>> = (0..=n)
            .map(|e| {
                let d = self.ray(im, &pose, e as f64 - 0.5);
                cast_world(t, table, c_cam, pose.position, d).filter(|h| h.y_m >= t.road_y_m)
            })
            .collect();
        let step = self.params.line_step_m;
        let lf = self.scenario.features.slice(c_cam - 1.5, c_cam + 1.5);
        (0..n)
            .map(|i| match (hits[i], hits[i + 1]) {
                (Some(a), Some(b)) => {
                    let (s0, s1) = (a.sigma_m.min(b.sigma_m), a.sigma_m.max(b.sigma_m));
                    let cm = 0.5 * (a.chainage_m + b.chainage_m);
                    let base = p.flat_texture.unwrap_or_else(|| concrete(0.5 * (s0 + s1), cm, p.seed));
                    let refl = lf.shade(base, s0, s1, cm - 0.5 * step, cm + 0.5 * step);
                    let range = 0.5 * (a.range_m + b.range_m);
                    let inc = (0.5 * (a.incidence + b.incidence)).max(0.0);
                    let u = im.camera.u_of_pixel(i as f64);
                    let vig = 1.0 / (1.0 + u * u);
                    if p.illumination {
                        refl * p.gain * 0.9 * inc * (3.0 / range).powf(1.5) * vig * vig
                    } else {
                        refl
                    }
                }
                _ => 0.12 * if p.illumination { 0.1 * p.gain } else { 1.0 },
            })
            .collect()
    }

    /// One quantised scan line (with the line's own noise stream).
    pub fn render_line(&self, table: &ArcTable, im: &VehicleImage, p: &RenderParams, k: u32) -> Vec<u16> {
        quantise(&self.line_values(table, im, p, k), p, image_seed(&im.id), k)
    }
}

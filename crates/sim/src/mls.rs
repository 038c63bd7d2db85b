//! A mobile-laser-scanning cloud of the true tunnel.
//!
//! The scanner sweeps planes across the axis: one scan line every
//! `line_spacing_m` along the tunnel, points every `point_spacing_m` along
//! the lining (both 1.83 cm by default, the paper's ~3000 points/m^2). Each
//! lining point is displaced along the lining's normal by Gaussian noise.
//! Clutter, all of it what the paper cleaned by hand: the road between two
//! kerbs, a cable tray on the left wall, lamps under the vault every 10 m,
//! a sign panel on the right wall, and uniformly scattered outliers.
//!
//! With [`MlsParams::extra`] (off in the presets): catenary wires, a cable
//! bundle, lamps and a portal (see [`crate::clutter`]), drawn from their own
//! random stream so that the rest of the cloud keeps its bytes.
//!
//! Every scan line has its own random stream derived from the seed and the
//! line index, so the cloud is the same whatever the batching or threading.

use crate::chain::Chain;
use crate::clutter::{terrain, Clutter};
use crate::features::Features;
use crate::texture::{concrete, wet_factor};
use crate::tunnel::{ArcTable, TrueTunnel};
use rayon::prelude::*;
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::rng::Rng;

/// What a simulated point belongs to (the truth that no real survey has).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointKind {
    /// the tunnel lining
    Lining,
    /// road surface
    Road,
    /// kerb tops and faces
    Kerb,
    /// cable tray on the left wall
    CableTray,
    /// lamp under the vault
    Lamp,
    /// sign panel on the right wall
    Sign,
    /// scattered outlier
    Outlier,
    /// a catenary wire
    Catenary,
    /// the cable bundle on the right wall
    Cable,
    /// the ground beyond the portal
    Terrain,
}

/// Parameters of [`simulate_mls`].
#[derive(Debug, Clone)]
pub struct MlsParams {
    /// chainage of the first scan line (m)
    pub from_m: f64,
    /// chainage after the last scan line (m)
    pub to_m: f64,
    /// distance between scan lines (default 0.0183 m)
    pub line_spacing_m: f64,
    /// distance between points along a scan line (default 0.0183 m)
    pub point_spacing_m: f64,
    /// noise of the lining points along the normal, sigma (default 0.004 m)
    pub noise_m: f64,
    /// fraction of outliers (default 0.003)
    pub outlier_fraction: f64,
    /// road, kerbs, tray, lamps, sign (default true)
    pub clutter: bool,
    /// seed
    pub seed: u64,
    /// scan lines per batch handed to the sink (default 256)
    pub batch_lines: usize,
    /// catenary, cables, lamps of [`crate::clutter`], and the portal (default: none)
    pub extra: Clutter,
    /// the lining points' intensity from the lining's own texture (default:
    /// none, today's white noise `22000 + 3000 N`, the presets' bytes)
    pub laser: Option<LaserTexture>,
}

/// The laser's response to the lining's own texture ([`MlsParams::laser`],
/// opt-in): the concrete the cameras see ([`crate::texture::concrete`]),
/// blurred over the laser's footprint, its painted features shaded over the
/// footprint, darkened in wet patches the cameras do not see alike, through
/// the laser's own gain and offset, plus its own noise (a random stream of
/// its own, so the points' positions keep their draws):
/// `offset + gain * shade(mean of concrete over the footprint) * wet + noise * N`.
#[derive(Debug, Clone)]
pub struct LaserTexture {
    /// the concrete's seed (the renderer's `RenderParams::seed`)
    pub texture_seed: u64,
    /// a uniform lining of this reflectance instead of the concrete (the weak-texture twin)
    pub flat: Option<f64>,
    /// what the laser sees of the painted features (not the targets' paper)
    pub features: Features,
    /// the footprint's diameter (m)
    pub footprint_m: f64,
    /// counts per unit of reflectance
    pub gain: f64,
    /// counts at zero reflectance
    pub offset: f64,
    /// the laser's own noise (counts, sigma)
    pub noise: f64,
    /// darkening of the wet patches (0: none)
    pub wet: f64,
}

impl LaserTexture {
    /// The intensity of a lining point at `(sigma, c)` (m).
    pub fn intensity(&self, features: &Features, sigma: f64, c: f64, rng: &mut Rng) -> u16 {
        let f = self.footprint_m;
        let base = self.flat.unwrap_or_else(|| {
            let q = f / 3.0;
            let pts = [(0.0, 0.0), (q, 0.0), (-q, 0.0), (0.0, q), (0.0, -q)];
            pts.iter().map(|(a, b)| concrete(sigma + a, c + b, self.texture_seed)).sum::<f64>() / pts.len() as f64
        });
        let refl = features.shade(base, sigma - 0.5 * f, sigma + 0.5 * f, c - 0.5 * f, c + 0.5 * f);
        let wet = if self.wet > 0.0 { wet_factor(sigma, c, self.texture_seed, self.wet) } else { 1.0 };
        (self.offset + self.gain * refl * wet + self.noise * rng.normal()).clamp(0.0, 65535.0) as u16
    }
}

impl Default for MlsParams {
    fn default() -> Self {
        MlsParams {
            from_m: 0.0,
            to_m: 20.0,
            line_spacing_m: 0.0183,
            point_spacing_m: 0.0183,
            noise_m: 0.004,
            outlier_fraction: 0.003,
            clutter: true,
            seed: 1,
            batch_lines: 256,
            extra: Clutter::default(),
            laser: None,
        }
    }
}

const KERB_WIDTH_M: f64 = 0.6;
const KERB_HEIGHT_M: f64 = 0.15;
const TRAY_Y_M: f64 = 1.0;
const TRAY_DEPTH_M: f64 = 0.35;
const TRAY_HEIGHT_M: f64 = 0.12;
const LAMP_EVERY_M: f64 = 10.0;
const LAMP_LENGTH_M: f64 = 1.2;
const SIGN_FROM_M: f64 = 2.5;
const SIGN_TO_M: f64 = 4.0;

/// Stream label of the laser texture's noise.
const LASER_STREAM: u64 = 0x1a5e_7e47;

/// Stream label of the extra clutter's random draws.
const EXTRA_STREAM: u64 = 0xc1a7_7e55;

/// Points every `spacing` along `chain`, displaced by noise along the normal.
fn sample_outline(
    t: &TrueTunnel,
    chain: &Chain,
    c: f64,
    spacing: f64,
    noise: f64,
    kind: PointKind,
    rng: &mut Rng,
    out: &mut Vec<([f64; 3], u16, PointKind)>,
) {
    let n = (chain.length_m() / spacing).ceil().max(3.0) as usize;
    let phase = rng.uniform(0.0, 1.0);
    for i in 0..n {
        let (q, nrm) = chain.point_at_sigma((i as f64 + phase) * chain.length_m() / n as f64);
        let d = rng.gauss(0.0, noise);
        let inten = (18_000.0 + 3000.0 * rng.normal()).clamp(0.0, 65535.0) as u16;
        out.push((t.to_world(q[0] + d * nrm[0], c, q[1] + d * nrm[1]), inten, kind));
    }
}

fn one_line(
    t: &TrueTunnel,
    table: &ArcTable,
    p: &MlsParams,
    k: u64,
    c: f64,
    out: &mut Vec<([f64; 3], u16, PointKind)>,
) {
    if p.extra.beyond_portal(c) {
        let mut rng = Rng::derive(p.seed ^ EXTRA_STREAM, k);
        sample_outline(t, &terrain(t), c, p.point_spacing_m, p.noise_m, PointKind::Terrain, &mut rng, out);
        return;
    }
    let mut rng = Rng::derive(p.seed, k);
    let s = t.section(c);
    let road = t.road_y_m;
    // the lining above the road: parametric angles where y > road
    let mean_r = 0.5 * (s.a_m + s.b_m);
    let dt = p.point_spacing_m / mean_r;
    let n = (2.0 * std::f64::consts::PI / dt) as usize;
    let phase = rng.uniform(0.0, dt);
    let mut lining_points = 0usize;
    let mut laser =
        p.laser.as_ref().map(|l| (l, l.features.slice(c - 0.1, c + 0.1), Rng::derive(p.seed ^ LASER_STREAM, k)));
    for i in 0..n {
        let ang = phase + i as f64 * dt;
        let (q, nrm) = t.lining_point(c, ang);
        if q[1] < road {
            continue;
        }
        let d = rng.gauss(0.0, p.noise_m);
        let x = q[0] + d * nrm[0];
        let y = q[1] + d * nrm[1];
        let cc = c + rng.gauss(0.0, 0.002);
        let mut inten = (22_000.0 + 3000.0 * rng.normal()).clamp(0.0, 65535.0) as u16;
        if let Some((l, f, lr)) = laser.as_mut() {
            inten = l.intensity(f, t.sigma_at_angle(table, c, ang), cc, lr);
        }
        out.push((t.to_world(x, cc, y), inten, PointKind::Lining));
        lining_points += 1;
    }
    if p.clutter {
        // each wall's own half-width: a lay-by or a placed design is not
        // symmetric (the left kerb and the tray at the right wall's
        // half-width stood in the rock along the lay-by); past a niche the
        // walkway runs straight on
        let (hw_left, hw_right) = t.walkway_half_widths(c, road + KERB_HEIGHT_M);
        let jitter = |rng: &mut Rng| rng.gauss(0.0, p.noise_m);
        // road between the kerbs
        let mut x = -hw_left + KERB_WIDTH_M + rng.uniform(0.0, p.point_spacing_m);
        while x < hw_right - KERB_WIDTH_M {
            let y = road + jitter(&mut rng);
            out.push((t.to_world(x, c, y), 9000, PointKind::Road));
            x += p.point_spacing_m;
        }
        // kerbs: top and inner face on both sides
        for (side, hw) in [(-1.0, hw_left), (1.0, hw_right)] {
            let mut u = 0.0;
            while u < KERB_WIDTH_M {
                let x = side * (hw - u);
                out.push((t.to_world(x, c, road + KERB_HEIGHT_M + jitter(&mut rng)), 15000, PointKind::Kerb));
                u += p.point_spacing_m;
            }
            let mut h = 0.0;
            while h < KERB_HEIGHT_M {
                let x = side * (hw - KERB_WIDTH_M) + jitter(&mut rng);
                out.push((t.to_world(x, c, road + h), 15000, PointKind::Kerb));
                h += p.point_spacing_m;
            }
        }
        // cable tray on the left wall: bottom and inner face
        let wall_x = -t.walkway_half_widths(c, TRAY_Y_M).0;
        let mut u = 0.0;
        while u < TRAY_DEPTH_M {
            out.push((t.to_world(wall_x + u, c, TRAY_Y_M + jitter(&mut rng)), 12000, PointKind::CableTray));
            u += p.point_spacing_m;
        }
        let mut h = 0.0;
        while h < TRAY_HEIGHT_M {
            out.push((
                t.to_world(wall_x + TRAY_DEPTH_M + jitter(&mut rng), c, TRAY_Y_M + h),
                12000,
                PointKind::CableTray,
            ));
            h += p.point_spacing_m;
        }
        // lamps hanging under the vault, left of the crown
        if c.rem_euclid(LAMP_EVERY_M) < LAMP_LENGTH_M {
            let lx = -1.5;
            let ly = s.b_m * (1.0 - (lx / s.a_m).powi(2)).sqrt() - 0.25;
            let mut u = -0.15;
            while u < 0.15 {
                out.push((t.to_world(lx + u, c, ly + jitter(&mut rng)), 40000, PointKind::Lamp));
                u += p.point_spacing_m;
            }
        }
        // a sign panel standing off the right wall
        if (SIGN_FROM_M..SIGN_TO_M).contains(&c) {
            let mut h = 2.5;
            while h < 3.5 {
                let wx = t.half_width_at(c, h) - 0.2;
                out.push((t.to_world(wx + jitter(&mut rng), c, h), 50000, PointKind::Sign));
                h += p.point_spacing_m;
            }
        }
    }
    // outliers: a fraction of the line's lining points, scattered in the section
    let n_out = lining_points as f64 * p.outlier_fraction;
    let n_out = n_out.floor() as usize + usize::from(rng.next_f64() < n_out.fract());
    for _ in 0..n_out {
        let x = rng.uniform(-s.a_m * 1.1, s.a_m * 1.1);
        let y = rng.uniform(road - 0.5, s.b_m * 1.1);
        out.push((t.to_world(x, c + rng.uniform(-0.01, 0.01), y), rng.below(65535) as u16, PointKind::Outlier));
    }
    let objects = p.extra.objects_at(t, table, c);
    if !objects.is_empty() {
        let mut rng = Rng::derive(p.seed ^ EXTRA_STREAM, k);
        for (kind, chain) in &objects {
            sample_outline(t, chain, c, p.point_spacing_m, p.noise_m.min(0.002), *kind, &mut rng, out);
        }
    }
}

/// Simulate the cloud between `params.from_m` and `params.to_m`, handing
/// batches of scan lines to `sink` in chainage order.
///
/// # Errors
/// Whatever the sink returns.
pub fn simulate_mls<E>(
    tunnel: &TrueTunnel,
    params: &MlsParams,
    mut sink: impl FnMut(&PointChunk, &[PointKind]) -> Result<(), E>,
) -> Result<(), E> {
    let n_lines = ((params.to_m - params.from_m) / params.line_spacing_m).floor().max(0.0) as u64;
    let table = tunnel.arc_table();
    let mut start = 0u64;
    let mut chunk = PointChunk::default();
    let mut kinds = Vec::new();
    while start < n_lines {
        let end = (start + params.batch_lines.max(1) as u64).min(n_lines);
        let lines: Vec<Vec<([f64; 3], u16, PointKind)>> = (start..end)
            .into_par_iter()
            .map(|k| {
                let mut v = Vec::with_capacity(2000);
                let c = params.from_m + (k as f64 + 0.5) * params.line_spacing_m;
                one_line(tunnel, &table, params, k, c, &mut v);
                v
            })
            .collect();
        chunk.clear();
        kinds.clear();
        for line in lines {
            for (p, i, kind) in line {
                chunk.push(p, i);
                kinds.push(kind);
            }
        }
        sink(&chunk, &kinds)?;
        start = end;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tunnel() -> TrueTunnel {
        TrueTunnel {
            origin_world: [350_100.0, 4_800_200.0, 512.0],
            azimuth_rad: 0.3,
            slope_rad: 0.01,
            shape: crate::tunnel::Shape::Ellipse { a_m: 5.113, b_m: 5.168 },
            phi_rad: 0.0,
            drift_m: 0.003,
            drift_wavelength_m: 60.0,
            length_m: 20.0,
            road_y_m: -1.6,
            curve: None,
        }
    }

    #[test]
    fn lining_points_lie_on_the_truth_within_noise_and_density_is_paper_like() {
        let t = tunnel();
        let p = MlsParams { to_m: 1.0, ..Default::default() };
        let (ax, r, u) = t.basis();
        let mut n_lining = 0;
        let mut sq = 0.0;
        let mut total = 0;
        simulate_mls(&t, &p, |c, k| -> Result<(), ()> {
            total += c.len();
            for i in 0..c.len() {
                if k[i] != PointKind::Lining {
                    continue;
                }
                let d = [c.x[i] - t.origin_world[0], c.y[i] - t.origin_world[1], c.z[i] - t.origin_world[2]];
                let dot = |v: [f64; 3]| d[0] * v[0] + d[1] * v[1] + d[2] * v[2];
                let (x, ch, y) = (dot(r), dot(ax), dot(u));
                let s = t.section(ch);
                let rr = (x / s.a_m).powi(2) + (y / s.b_m).powi(2);
                // algebraic to metric: ~ (rr - 1) * r / 2
                sq += ((rr.sqrt() - 1.0) * 0.5 * (s.a_m + s.b_m)).powi(2);
                n_lining += 1;
            }
            Ok(())
        })
        .unwrap();
        let rms = (sq / n_lining as f64).sqrt();
        assert!((rms - 0.004).abs() < 0.0005, "rms {rms}");
        // ~3000 points per m^2 of lining above the road
        let crate::tunnel::Shape::Ellipse { a_m, b_m } = t.shape else { panic!("the test tunnel is elliptical") };
        let r = 0.5 * (a_m + b_m);
        let arc = r * (std::f64::consts::PI + 2.0 * (-t.road_y_m / r).asin());
        let density = n_lining as f64 / (1.0 * arc);
        assert!(density > 2500.0 && density < 3500.0, "density {density}");
        assert!(total > n_lining);
    }

    #[test]
    fn same_seed_same_cloud_whatever_the_batching() {
        let t = tunnel();
        let collect = |batch: usize| {
            let mut all = PointChunk::default();
            simulate_mls(
                &t,
                &MlsParams { to_m: 0.5, batch_lines: batch, ..Default::default() },
                |c, _| -> Result<(), ()> {
                    all.extend_from(c);
                    Ok(())
                },
            )
            .unwrap();
            all
        };
        assert_eq!(collect(3), collect(1000));
    }

    #[test]
    fn the_left_kerb_runs_straight_past_the_niche() {
        // the masonry niche (left wall, 15-16.5 m, 0.5 m deep, its floor at
        // the road): the kerb stays on the wall's line, 0.5 m in front of the
        // niche's back wall, as a walkway past a refuge niche does
        use crate::survey::{Lining, Preset, Scenario};
        let t = Scenario::preset(Preset::Small, Lining::Masonry, 1).tunnel;
        let p = MlsParams { from_m: 15.6, to_m: 15.8, outlier_fraction: 0.0, ..Default::default() };
        let mut outermost = (f64::INFINITY, 0.0, 0.0); // (x, chainage, y) of the leftmost kerb point
        simulate_mls(&t, &p, |c, k| -> Result<(), ()> {
            for i in 0..c.len() {
                let [x, ch, y] = t.to_section([c.x[i], c.y[i], c.z[i]]);
                if matches!(k[i], PointKind::Kerb) && x < outermost.0 {
                    outermost = (x, ch, y);
                }
            }
            Ok(())
        })
        .unwrap();
        let (x, ch, y) = outermost;
        assert!(x.is_finite());
        // the niche's back wall at that height, and the wall's line without it
        let back = t.half_width_at_left(ch, y);
        assert!(
            (-x - (back - 0.5)).abs() < 4.0 * p.noise_m,
            "the kerb at x {x:.3} m, the niche's back wall at -{back:.3} m"
        );
    }

    #[test]
    fn kerbs_and_the_tray_stand_against_their_own_wall_on_asymmetric_linings() {
        // the masonry lining's lay-by widens the right wall by 1 m (22-32 m);
        // the design twin is placed 12 mm right of the axis: the left kerb and
        // the tray must touch the left wall, not stand in the rock at the
        // right wall's half-width (the truth's signed distance is the oracle)
        use crate::survey::{Lining, Preset, Scenario};
        for (lining, c0) in [(Lining::Masonry, 27.0), (Lining::Masonry, 5.0), (Lining::Design, 5.0)] {
            let t = Scenario::preset(Preset::Small, lining, 1).tunnel;
            let p = MlsParams { from_m: c0, to_m: c0 + 0.2, outlier_fraction: 0.0, ..Default::default() };
            // per side: the deepest kerb or tray point (m, + in the rock)
            let mut deepest = [f64::NEG_INFINITY; 2];
            simulate_mls(&t, &p, |c, k| -> Result<(), ()> {
                for i in 0..c.len() {
                    if !matches!(k[i], PointKind::Kerb | PointKind::CableTray) {
                        continue;
                    }
                    let [x, ch, y] = t.to_section([c.x[i], c.y[i], c.z[i]]);
                    let side = usize::from(x > 0.0);
                    deepest[side] = deepest[side].max(t.lining_distance_m(ch, [x, y]));
                }
                Ok(())
            })
            .unwrap();
            // against the wall within the noise (4 sigma), on both sides
            for d in deepest {
                assert!(d.abs() < 4.0 * p.noise_m, "{lining:?} at {c0} m: kerb/tray {:.1} mm from its wall", d * 1e3);
            }
        }
    }
}

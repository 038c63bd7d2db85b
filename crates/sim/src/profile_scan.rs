//! A profile-scanner cloud of the true tunnel: what a rail survey trolley's
//! rotating scanner (Amberg, Leica, Z+F profilers) delivers, beside the dense
//! MLS of [`crate::mls`].
//!
//! One planar profile every `spacing_m` (default 0.5 m), each a full turn
//! of `points_per_profile` rays (default 4400) from the scanner head, ray-cast
//! exactly into the lining, the road, the clutter of [`crate::clutter`] and,
//! beyond a portal, the terrain: the nearest hit wins, so clutter occludes
//! the lining behind it, and rays to the sky give no point. Range noise is
//! Gaussian along the ray (default 3 mm). The profile plane may be tilted
//! about the vertical by `tilt_rad` (a scanner not quite square to the
//! track): a ray then drifts along the chainage, and its hit is found by
//! fixed-point iteration on the chainage (the lining changes slowly along
//! the tunnel, so it converges to below a micrometre in a few steps).
//! Written files hold coordinates rounded to whole millimetres, as the
//! scanners export them.

use crate::chain::ChainHit;
use crate::clutter::{road, terrain, Clutter};
use crate::mls::PointKind;
use crate::tunnel::{ArcTable, TrueTunnel};
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::rng::Rng;

/// Parameters of [`simulate_profiles`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileScanParams {
    /// chainage of the first profile's slot (m); profiles sit at
    /// `from_m + (k + 1/2) spacing_m`
    pub from_m: f64,
    /// chainage after the last profile (m)
    pub to_m: f64,
    /// distance between profiles (default 0.5 m)
    pub spacing_m: f64,
    /// rays per profile, one full turn (default 4400)
    pub points_per_profile: u32,
    /// range noise, sigma (default 0.003 m)
    pub range_noise_m: f64,
    /// tilt of the profile plane about the vertical (default 0 rad)
    pub tilt_rad: f64,
    /// scanner head in section coordinates (default 1.5 m above the road on the centre line)
    pub head_m: [f64; 2],
    /// round the coordinates to whole millimetres (default true)
    pub round_to_mm: bool,
    /// clutter and portal
    pub clutter: Clutter,
    /// seed
    pub seed: u64,
}

impl ProfileScanParams {
    /// The defaults for a tunnel whose road is at section height `road_y_m`.
    pub fn for_road(road_y_m: f64) -> Self {
        ProfileScanParams {
            from_m: 0.0,
            to_m: 20.0,
            spacing_m: 0.5,
            points_per_profile: 4400,
            range_noise_m: 0.003,
            tilt_rad: 0.0,
            head_m: [0.0, road_y_m + 1.5],
            round_to_mm: true,
            clutter: Clutter::default(),
            seed: 1,
        }
    }
}

/// The nearest hit at chainage `c` of the in-section ray from `o` along `d`
/// (unit) on everything the scanner sees there.
fn hit_at(
    t: &TrueTunnel,
    table: &ArcTable,
    p: &ProfileScanParams,
    c: f64,
    o: [f64; 2],
    d: [f64; 2],
) -> Option<(ChainHit, PointKind)> {
    let mut best: Option<(ChainHit, PointKind)> = None;
    let mut take = |h: Option<ChainHit>, kind: PointKind| {
        if let Some(h) = h {
            if best.as_ref().is_none_or(|(b, _)| h.range_m < b.range_m) {
                best = Some((h, kind));
            }
        }
    };
    if p.clutter.beyond_portal(c) {
        take(terrain(t).cast(o, d), PointKind::Terrain);
        return best;
    }
    let lining = t.cast(table, c, o, d).map(|h| ChainHit {
        range_m: h.range_m,
        point: h.point,
        normal: h.normal,
        sigma_m: h.sigma_m,
    });
    take(lining, PointKind::Lining);
    take(road(t, c).cast(o, d), PointKind::Road);
    for (kind, ch) in p.clutter.objects_at(t, table, c) {
        take(ch.cast(o, d), kind);
    }
    best
}

/// One profile at chainage `c0`: its points (world) and what each hit.
pub fn profile(
    t: &TrueTunnel,
    table: &ArcTable,
    p: &ProfileScanParams,
    k: u64,
    c0: f64,
) -> Vec<([f64; 3], u16, PointKind)> {
    let mut rng = Rng::derive(p.seed, k);
    let n = p.points_per_profile.max(1);
    let phase = rng.uniform(0.0, 1.0);
    let (st, ct) = p.tilt_rad.sin_cos();
    let mut out = Vec::with_capacity(n as usize);
    for i in 0..n {
        let ang = (i as f64 + phase) / n as f64 * std::f64::consts::TAU;
        let (uy, ux) = ang.sin_cos();
        // the 3-D ray (x, c, y) = (ux cos tilt, ux sin tilt, uy); its section part
        let inplane = (ux * ct).hypot(uy);
        let d = [ux * ct / inplane, uy / inplane];
        let dc_per_m = ux * st;
        let mut c = c0;
        let mut found = None;
        for _ in 0..12 {
            let Some((h, kind)) = hit_at(t, table, p, c, p.head_m, d) else { break };
            let range_3d = h.range_m / inplane;
            let c_next = c0 + range_3d * dc_per_m;
            found = Some((range_3d, kind));
            if (c_next - c).abs() < 1e-9 {
                break;
            }
            c = c_next;
        }
        let Some((range_3d, kind)) = found else { continue };
        let r = range_3d + rng.gauss(0.0, p.range_noise_m);
        let (x, cc, y) = (p.head_m[0] + r * ux * ct, c0 + r * dc_per_m, p.head_m[1] + r * uy);
        let mut w = t.to_world(x, cc, y);
        if p.round_to_mm {
            w = w.map(|v| (v * 1000.0).round() / 1000.0);
        }
        let inten = (20_000.0 + 3000.0 * rng.normal()).clamp(0.0, 65535.0) as u16;
        out.push((w, inten, kind));
    }
    out
}

/// The chainages of the profiles between `p.from_m` and `p.to_m`.
pub fn profile_chainages(p: &ProfileScanParams) -> Vec<f64> {
    let n = ((p.to_m - p.from_m) / p.spacing_m).floor().max(0.0) as u64;
    (0..n).map(|k| p.from_m + (k as f64 + 0.5) * p.spacing_m).collect()
}

/// Simulate the profiles between `p.from_m` and `p.to_m`, one profile per
/// call of `sink`, in chainage order.
///
/// # Errors
/// Whatever the sink returns.
pub fn simulate_profiles<E>(
    tunnel: &TrueTunnel,
    p: &ProfileScanParams,
    mut sink: impl FnMut(&PointChunk, &[PointKind]) -> Result<(), E>,
) -> Result<(), E> {
    let table = tunnel.arc_table();
    let mut chunk = PointChunk::default();
    let mut kinds = Vec::new();
    for (k, c) in profile_chainages(p).into_iter().enumerate() {
        chunk.clear();
        kinds.clear();
        for (w, i, kind) in profile(tunnel, &table, p, k as u64, c) {
            chunk.push(w, i);
            kinds.push(kind);
        }
        sink(&chunk, &kinds)?;
    }
    Ok(())
}

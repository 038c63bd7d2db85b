//! Convergence per section: how the cross-section changed between the
//! epochs.
//!
//! # Algorithm
//! At a section of the reference (its ellipse in the block's section
//! coordinates), the lining points of both epochs within `half_width_m` of
//! the section's chainage and within `band_m` of the reference ellipse are
//! each fitted by the orthogonal-distance ellipse (Ahn, Rauh & Warnecke
//! 2001, doi:10.1016/S0031-3203(01)00127-5; [`tunnelrecon_geometry::odf`])
//! started from the reference's: the change of the paper's model is
//! `a_B - a_A`, `b_B - b_A`. Along the arc, each epoch's signed distances
//! to the reference ellipse are reduced to their median in bins of
//! `arc_bin_m`; the change of the measured lining is their difference, + toward
//! the axis (M3C2's sign), and its worst bin is reported.
//!
//! A slab of +-0.5 m holds ten times the points of the profile stage's
//! 0.1 m slice: on the small twin (550 points/m^2, 4 mm noise) the
//! semi-axes' difference is then within a few tenths of a millimetre. The
//! lining above the road is an arc of ~225 degrees without the invert, so
//! `b` and the centre's height are correlated (their standard deviations
//! are reported): a change of `b` is told from a settlement of the ring
//! only by the shape of the arc. So the change is also estimated with the
//! reference's centre and rotation held (the epochs are registered): each
//! epoch's signed distances `d` to the reference ellipse are fitted, by
//! linear least squares, as `da cos^2 psi + db sin^2 psi` (psi the normal's
//! angle from the `a` axis: the first-order normal displacement of an
//! ellipse whose semi-axes change by `da`, `db`), and B's minus A's is
//! `delta_a_held_m`, `delta_b_held_m`: ten times less noisy on the twin.

use crate::ChangeError;
use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::odf::{fit, OdfParams};
use tunnelrecon_geometry::profile::Profile;
use tunnelrecon_geometry::serde_f64::nan_if_null;
use tunnelrecon_geometry::{Ellipse, P2};

/// Parameters of [`section_change`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceParams {
    /// points within this of the section's chainage (m), default 0.5
    pub half_width_m: f64,
    /// points within this of the reference ellipse (m), default 0.1
    pub band_m: f64,
    /// arc bins of the measured lining's change (m), default 1.0
    pub arc_bin_m: f64,
    /// a bin needs this many points of each epoch, default 10, and half the
    /// median bin's (the partial bins at the lining's feet are left out)
    pub min_bin_points: usize,
}

impl Default for ConvergenceParams {
    fn default() -> Self {
        ConvergenceParams { half_width_m: 0.5, band_m: 0.1, arc_bin_m: 1.0, min_bin_points: 10 }
    }
}

/// The change at one section.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SectionChange {
    /// the reference epoch's fit (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub a_ref_m: f64,
    /// see `a_ref_m`
    #[serde(deserialize_with = "nan_if_null")]
    pub b_ref_m: f64,
    /// the compared epoch's fit (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub a_m: f64,
    /// see `a_m`
    #[serde(deserialize_with = "nan_if_null")]
    pub b_m: f64,
    /// `a - a_ref` (m, + outward)
    #[serde(deserialize_with = "nan_if_null")]
    pub delta_a_m: f64,
    /// `b - b_ref` (m, + outward)
    #[serde(deserialize_with = "nan_if_null")]
    pub delta_b_m: f64,
    /// the change of the semi-axes with the reference's centre and rotation held (m, + outward)
    #[serde(deserialize_with = "nan_if_null")]
    pub delta_a_held_m: f64,
    /// see `delta_a_held_m`
    #[serde(deserialize_with = "nan_if_null")]
    pub delta_b_held_m: f64,
    /// standard deviations of `delta_a_m`, `delta_b_m` (m, from both fits)
    #[serde(deserialize_with = "nan_if_null")]
    pub std_delta_a_m: f64,
    /// see `std_delta_a_m`
    #[serde(deserialize_with = "nan_if_null")]
    pub std_delta_b_m: f64,
    /// the centre's move `(x, y)` (m, block section coordinates)
    pub delta_centre_m: [f64; 2],
    /// points fitted, reference and compared
    pub n_ref: usize,
    /// see `n_ref`
    pub n: usize,
    /// arc coordinate of the worst bin of the lining's change (m, the reference ellipse's)
    #[serde(deserialize_with = "nan_if_null")]
    pub worst_arc_m: f64,
    /// the lining's change there (m, + toward the axis)
    #[serde(deserialize_with = "nan_if_null")]
    pub worst_change_m: f64,
    /// the change per arc bin: (bin centre arc m, change m), the bins with data
    pub along_arc: Vec<(f64, f64)>,
}

/// The points of `pts` (section coordinates) within `band_m` of `e`.
pub fn in_band(e: &Ellipse, pts: &[P2], band_m: f64) -> Vec<P2> {
    pts.iter().copied().filter(|p| e.signed_distance_m(*p).abs() <= band_m).collect()
}

/// The change at a section whose reference ellipse is `reference`, from
/// each epoch's lining points near it (section coordinates; the caller
/// keeps those within `half_width_m` of the chainage and above the floor).
///
/// # Errors
/// [`ChangeError::SectionFit`]: an epoch's points in the band give no fit
/// (too few, or degenerate), named by the epoch.
pub fn section_change(
    reference: &Ellipse,
    points_ref: &[P2],
    points: &[P2],
    p: &ConvergenceParams,
) -> Result<SectionChange, ChangeError> {
    let a = in_band(reference, points_ref, p.band_m);
    let b = in_band(reference, points, p.band_m);
    let fit_of = |pts: &[P2], which: &'static str| {
        fit(pts, None, *reference, &OdfParams::default())
            .map(|f| {
                let (e, swapped) = f.ellipse.normalized_with_swap();
                let (sa, sb) = if swapped { (f.std[3], f.std[2]) } else { (f.std[2], f.std[3]) };
                (e, sa, sb)
            })
            .map_err(|e| ChangeError::SectionFit { which, points: pts.len(), reason: e.to_string() })
    };
    let (fa, sa_a, sb_a) = fit_of(&a, "reference section")?;
    let (fb, sa_b, sb_b) = fit_of(&b, "compared section")?;
    let (ha, hb) = (held_axes(reference, &a), held_axes(reference, &b));
    // the measured lining along the arc: medians per bin of the signed distances
    let per = reference.perimeter_m();
    let nb = (per / p.arc_bin_m).ceil().max(1.0) as usize;
    let bins = |pts: &[P2]| {
        let mut v: Vec<Vec<f64>> = vec![Vec::new(); nb];
        for q in pts {
            let k = ((reference.arc_of(*q) / p.arc_bin_m) as usize).min(nb - 1);
            v[k].push(reference.signed_distance_m(*q));
        }
        v
    };
    let (mut ba, mut bb) = (bins(&a), bins(&b));
    let mut along = Vec::new();
    let half_median = |v: &[Vec<f64>]| {
        let mut n: Vec<usize> = v.iter().map(Vec::len).filter(|&n| n > 0).collect();
        n.sort_unstable();
        n.get(n.len() / 2).map_or(0, |m| m / 2)
    };
    let (min_a, min_b) = (p.min_bin_points.max(half_median(&ba)), p.min_bin_points.max(half_median(&bb)));
    for k in 0..nb {
        if ba[k].len() >= min_a && bb[k].len() >= min_b {
            let med = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                let n = v.len();
                if n % 2 == 1 {
                    v[n / 2]
                } else {
                    0.5 * (v[n / 2 - 1] + v[n / 2])
                }
            };
            // outward distances: the change toward the axis is A's minus B's
            along.push(((k as f64 + 0.5) * p.arc_bin_m, med(&mut ba[k]) - med(&mut bb[k])));
        }
    }
    let worst = along.iter().copied().max_by(|x, y| x.1.abs().total_cmp(&y.1.abs())).unwrap_or((f64::NAN, f64::NAN));
    Ok(SectionChange {
        a_ref_m: fa.a_m,
        b_ref_m: fa.b_m,
        a_m: fb.a_m,
        b_m: fb.b_m,
        delta_a_m: fb.a_m - fa.a_m,
        delta_b_m: fb.b_m - fa.b_m,
        delta_a_held_m: hb[0] - ha[0],
        delta_b_held_m: hb[1] - ha[1],
        std_delta_a_m: sa_a.hypot(sa_b),
        std_delta_b_m: sb_a.hypot(sb_b),
        delta_centre_m: [fb.x0_m - fa.x0_m, fb.y0_m - fa.y0_m],
        n_ref: a.len(),
        n: b.len(),
        worst_arc_m: worst.0,
        worst_change_m: worst.1,
        along_arc: along,
    })
}

/// `(da, db)` of `d = da cos^2 psi + db sin^2 psi` over `pts`, `d` their
/// signed distances to `e` and psi the angle of its normal there from its
/// `a` axis (NaN when the points do not determine both).
fn held_axes(e: &Ellipse, pts: &[P2]) -> [f64; 2] {
    let (mut s11, mut s12, mut s22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for q in pts {
        let d = e.signed_distance_m(*q);
        let l = e.to_local(*q);
        // the normal's direction in the ellipse frame (at the point's parameter: the
        // foot's within d / a)
        let t = (l[1] / e.b_m).atan2(l[0] / e.a_m);
        let (nu, nv) = (t.cos() / e.a_m, t.sin() / e.b_m);
        let n2 = nu * nu + nv * nv;
        let (c2, s2) = (nu * nu / n2, nv * nv / n2);
        s11 += c2 * c2;
        s12 += c2 * s2;
        s22 += s2 * s2;
        r1 += c2 * d;
        r2 += s2 * d;
    }
    let det = s11 * s22 - s12 * s12;
    if !(det > 1e-12 * (s11 + s22).powi(2)) {
        return [f64::NAN; 2];
    }
    [(s22 * r1 - s12 * r2) / det, (s11 * r2 - s12 * r1) / det]
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_section_change_with_nan_reads_back() {
        // serde_json writes NaN as null: what `held_axes` and an empty arc bin give
        let nan = f64::NAN;
        let c = SectionChange {
            a_ref_m: 5.1,
            b_ref_m: 5.2,
            a_m: 5.1,
            b_m: 5.2,
            delta_a_m: 0.001,
            delta_b_m: -0.001,
            delta_a_held_m: nan,
            delta_b_held_m: nan,
            std_delta_a_m: 1e-4,
            std_delta_b_m: 1e-4,
            delta_centre_m: [0.0, 0.0],
            n_ref: 10,
            n: 10,
            worst_arc_m: nan,
            worst_change_m: nan,
            along_arc: vec![],
        };
        let text = serde_json::to_string(&c).unwrap();
        assert!(text.contains("\"worst_arc_m\":null"), "{text}");
        let back: SectionChange = serde_json::from_str(&text).unwrap();
        assert!(back.delta_a_held_m.is_nan() && back.worst_change_m.is_nan() && back.a_m == 5.1);
    }

    use super::*;
    use tunnelrecon_geometry::rng::Rng;

    /// An ellipse sampled with noise, and the same with a + 4 mm, b - 4 mm:
    /// the fit differences recover the change, the arc profile +-4 mm at
    /// the springline and the crown.
    #[test]
    fn recovers_a_known_ovalisation() {
        let mut rng = Rng::new(3);
        let e = Ellipse::new(0.01, -0.02, 5.113, 5.168, -0.001).unwrap();
        let sample = |e: &Ellipse, rng: &mut Rng| -> Vec<P2> {
            (0..60_000)
                .filter_map(|_| {
                    let t = rng.uniform(0.0, std::f64::consts::TAU);
                    let (p, n) = (e.point_at(t), e.normal_at(t));
                    let d = rng.gauss(0.0, 0.004);
                    let q = [p[0] + d * n[0], p[1] + d * n[1]];
                    (q[1] > -2.0).then_some(q)
                })
                .collect()
        };
        let b = Ellipse { a_m: e.a_m + 0.004, b_m: e.b_m - 0.004, ..e };
        let r =
            section_change(&e, &sample(&e, &mut rng), &sample(&b, &mut rng), &ConvergenceParams::default()).unwrap();
        assert!((r.delta_a_m - 0.004).abs() < 0.0005, "{}", r.delta_a_m);
        assert!((r.delta_b_m + 0.004).abs() < 0.0005, "{}", r.delta_b_m);
        assert!((r.delta_a_held_m - 0.004).abs() < 0.0002, "{}", r.delta_a_held_m);
        assert!((r.delta_b_held_m + 0.004).abs() < 0.0002, "{}", r.delta_b_held_m);
        // the worst bin: the largest of ~120 noisy medians (0.3 mm each)
        assert!((r.worst_change_m.abs() - 0.004).abs() < 0.0012, "{}", r.worst_change_m);
        assert!(section_change(&e, &[], &[], &ConvergenceParams::default()).is_err());
    }
}

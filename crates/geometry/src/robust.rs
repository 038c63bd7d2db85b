//! Robust ellipse fit of a tunnel cross-section, with no manual cleaning.
//!
//! A slice of an MLS cloud holds the lining and much that is not lining: the
//! road (a long straight segment), kerbs, a cable tray on a wall, lamps and
//! signs hanging from the vault, people, noise. A plain least-squares fit is
//! pulled toward them; the paper cleaned its cloud by hand. Here:
//!
//! # Algorithm
//! 1. **RANSAC start** (M. A. Fischler, R. C. Bolles, "Random sample
//!    consensus", Comm. ACM 24(6), 1981, doi:10.1145/358669.358692): seeded
//!    samples of 6 points (as many as make an all-lining sample 99.99 %
//!    likely, 50 to 400) are fitted with Halir-Flusser
//!    ([`crate::halir_flusser`]); each candidate within the plausible size
//!    range is scored by the number of points whose Sampson (first-order
//!    geometric) distance is below `ransac_threshold_m`; the best wins.
//! 2. **Orthogonal-distance fit** ([`crate::odf`]) on the consensus set.
//! 3. **Iteratively reweighted least squares** with Tukey's biweight on the
//!    orthogonal residuals, the scale re-estimated each round by the MAD of
//!    the residuals of the points near the curve, one Gauss-Newton step per
//!    round, until the ellipse moves less than 1 um. The inliers (the lining)
//!    are the points within `inlier_sigmas` scale units.
//! 4. **Final least squares**: the ellipse minimising the plain MSE of the
//!    inliers (the paper's objective, on a cloud cleaned automatically);
//!    rms, MSE and radial error are over the inliers.
//!
//! An optional angular sector (degrees, about the RANSAC centre, counter-
//! clockwise from +x) restricts the points before steps 2-3.

use crate::lsq::{self, Accept, Damping, LeastSquares, LmParams, NormalEquations, StopRule, Trial};
use crate::odf;
use crate::rng::{Rng, DEFAULT_SEED};
use crate::{halir_flusser, stats, Ellipse, GeometryError, P2};

/// Parameters of [`fit`]; the defaults suit road and rail tunnels of 3-30 m span.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct RobustParams {
    /// most RANSAC samples (default 400)
    pub ransac_iterations: usize,
    /// fewest RANSAC samples before the adaptive stop (default 50)
    pub ransac_min_iterations: usize,
    /// consensus threshold on the Sampson distance (default 0.05 m)
    pub ransac_threshold_m: f64,
    /// points scored per RANSAC candidate, a fixed subsample (default 2000)
    pub ransac_score_points: usize,
    /// seed of the sampler (default [`DEFAULT_SEED`])
    pub seed: u64,
    /// smallest plausible semi-axis (default 1 m)
    pub min_semi_axis_m: f64,
    /// largest plausible semi-axis (default 30 m)
    pub max_semi_axis_m: f64,
    /// Tukey biweight constant in scale units (default 4.685)
    pub tukey_c: f64,
    /// inliers are within this many scale units (default 3)
    pub inlier_sigmas: f64,
    /// floor of the residual scale, the sensor's best noise (default 0.5 mm)
    pub min_scale_m: f64,
    /// maximum reweighting rounds, one Gauss-Newton step each (default 200)
    pub max_rounds: usize,
    /// optional sector `[from, to]` in degrees
    pub sector_deg: Option<[f64; 2]>,
    /// fewest inliers accepted (default 30)
    pub min_inliers: usize,
}

impl Default for RobustParams {
    fn default() -> Self {
        RobustParams {
            ransac_iterations: 400,
            ransac_min_iterations: 50,
            ransac_threshold_m: 0.05,
            ransac_score_points: 2000,
            seed: DEFAULT_SEED,
            min_semi_axis_m: 1.0,
            max_semi_axis_m: 30.0,
            tukey_c: 4.685,
            inlier_sigmas: 3.0,
            min_scale_m: 0.0005,
            max_rounds: 200,
            sector_deg: None,
            min_inliers: 30,
        }
    }
}

/// A robust section fit with the paper's Table 1 quality figures.
#[derive(Debug, Clone)]
pub struct RobustFit {
    /// the fitted ellipse
    pub ellipse: Ellipse,
    /// rms orthogonal distance of the inliers (m)
    pub rms_m: f64,
    /// mean squared orthogonal distance of the inliers (m^2)
    pub mse_m2: f64,
    /// the paper's radial error over the inliers (percent)
    pub radial_error_pct: f64,
    /// points given
    pub n_points: usize,
    /// points kept as lining
    pub n_inliers: usize,
    /// robust residual scale (m)
    pub scale_m: f64,
    /// inlier flags, one per input point
    pub inlier: Vec<bool>,
    /// signed orthogonal residuals, one per input point (m)
    pub residuals_m: Vec<f64>,
    /// standard deviations of `[x0, y0, a, b, phi]`
    pub std: [f64; 5],
    /// reweighting rounds used
    pub rounds: usize,
}

fn sampson(k: &[f64; 6], p: P2) -> f64 {
    let [a, b, c, d, e, f] = *k;
    let (x, y) = (p[0], p[1]);
    let q = a * x * x + b * x * y + c * y * y + d * x + e * y + f;
    let gx = 2.0 * a * x + b * y + d;
    let gy = b * x + 2.0 * c * y + e;
    q.abs() / (gx * gx + gy * gy).sqrt().max(1e-300)
}

fn plausible(e: &Ellipse, p: &RobustParams) -> bool {
    let lo = e.a_m.min(e.b_m);
    let hi = e.a_m.max(e.b_m);
    lo >= p.min_semi_axis_m && hi <= p.max_semi_axis_m && hi / lo < 3.0
}

/// RANSAC start (step 1 above).
pub fn ransac(points: &[P2], params: &RobustParams) -> Result<Ellipse, GeometryError> {
    let n = points.len();
    if n < 6 {
        return Err(GeometryError::TooFewPoints { n, min: 6 });
    }
    let stride = (n / params.ransac_score_points.max(1)).max(1);
    let scored: Vec<P2> = points.iter().step_by(stride).copied().collect();
    let mut rng = Rng::new(params.seed);
    let mut best: Option<(usize, Ellipse)> = None;
    let mut sample = [[0.0; 2]; 6];
    // adaptive stop (Hartley & Zisserman, Multiple View Geometry, 4.7.1):
    // after N samples with N >= log(1 - 0.9999) / log(1 - w^6), w the best
    // inlier fraction so far, an all-lining sample was drawn with 99.99 %
    // probability; never fewer than `ransac_min_iterations`
    let mut needed = params.ransac_iterations;
    let mut drawn = 0;
    while drawn < needed.max(params.ransac_min_iterations).min(params.ransac_iterations) {
        drawn += 1;
        for s in sample.iter_mut() {
            *s = points[rng.below(n)];
        }
        let Ok(e) = halir_flusser::fit(&sample) else {
            continue;
        };
        if !plausible(&e, params) {
            continue;
        }
        let k = e.to_conic();
        let score = scored.iter().filter(|&&p| sampson(&k, p) < params.ransac_threshold_m).count();
        if best.as_ref().is_none_or(|(s, _)| score > *s) {
            best = Some((score, e));
            let w = score as f64 / scored.len() as f64;
            let miss = 1.0 - w.powi(6);
            if miss <= 0.0 {
                needed = 0;
            } else if miss < 1.0 {
                needed = ((1e-4f64).ln() / miss.ln()).ceil() as usize;
            }
        }
    }
    match best {
        Some((score, e)) if score >= 6 => Ok(e),
        _ => Err(GeometryError::Degenerate {
            reason: format!("no plausible ellipse among {} samples", params.ransac_iterations),
        }),
    }
}

/// Robust fit (steps 1-3 above).
///
/// # Errors
/// Too few points or inliers, non-finite input, degenerate geometry, or a
/// fit that does not converge.
pub fn fit(points: &[P2], params: &RobustParams) -> Result<RobustFit, GeometryError> {
    if let Some(i) = points.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(GeometryError::NonFinite { index: i });
    }
    let min = params.min_inliers.max(6);
    if points.len() < min {
        return Err(GeometryError::TooFewPoints { n: points.len(), min });
    }
    let start = ransac(points, params)?;
    let in_sector: Vec<bool> = match params.sector_deg {
        None => vec![true; points.len()],
        Some([from, to]) => points
            .iter()
            .map(|p| {
                let ang = (p[1] - start.y0_m).atan2(p[0] - start.x0_m).to_degrees();
                let span = (to - from).rem_euclid(360.0);
                (ang - from).rem_euclid(360.0) <= span
            })
            .collect(),
    };
    // Reweighting and Gauss-Newton interleaved: each round evaluates the
    // foot points once, derives the weights from those residuals and takes
    // one damped step, accepted when it lowers the weighted cost.
    let mut e = start;
    let mut ev = odf::evaluate(&e, points);
    let mut weights: Vec<f64> = ev
        .distances_m
        .iter()
        .zip(&in_sector)
        .map(|(d, &s)| if s && d.abs() < params.ransac_threshold_m { 1.0 } else { 0.0 })
        .collect();
    let mut scale = params.ransac_threshold_m / 3.0;
    let mut damping = Damping::default();
    let mut rounds = 0;
    for round in 1..=params.max_rounds {
        rounds = round;
        if round > 1 {
            let near: Vec<f64> = ev
                .distances_m
                .iter()
                .zip(&in_sector)
                .filter(|(r, s)| **s && r.abs() < (params.tukey_c * scale).max(3.0 * params.min_scale_m))
                .map(|(r, _)| *r)
                .collect();
            if near.len() < min {
                return Err(GeometryError::TooFewPoints { n: near.len(), min });
            }
            scale = stats::mad_sigma(&near).unwrap_or(scale).max(params.min_scale_m);
            let c = params.tukey_c * scale;
            for ((w, r), s) in weights.iter_mut().zip(&ev.distances_m).zip(&in_sector) {
                let u = r / c;
                *w = if *s && u.abs() < 1.0 { (1.0 - u * u).powi(2) } else { 0.0 };
            }
        }
        let n = odf::accumulate(&ev, &weights);
        let moved = lm_step(points, &e, &n, &weights, &mut damping).map(|(cand, ev_c, m, _)| {
            e = cand;
            ev = ev_c;
            m
        });
        match moved {
            // no step lowers the cost: at the minimum
            None => break,
            Some(m) if m < 1e-6 && round > 2 => break,
            Some(m) if round == params.max_rounds => {
                return Err(GeometryError::NoConvergence {
                    iterations: round,
                    reason: format!("reweighting still moves the ellipse by {m:.2e} m"),
                });
            }
            _ => {}
        }
    }
    // the lining: points within `inlier_sigmas` scale units; then the
    // ellipse that minimises their plain MSE (the paper's objective on its
    // hand-cleaned cloud)
    let cut = params.inlier_sigmas * scale;
    let hard: Vec<f64> =
        ev.distances_m.iter().zip(&in_sector).map(|(r, s)| if *s && r.abs() <= cut { 1.0 } else { 0.0 }).collect();
    let mut polish = Polish { points, weights: &hard, last: None };
    let end = lsq::minimise(&mut polish, (e, ev), f64::NAN, &mut damping, &POLISH);
    let (e, ev) = end.point;
    // the normal equations at the last point (computed there by the loop)
    let n = polish.last.unwrap_or_else(|| odf::accumulate(&ev, &hard));
    let inlier: Vec<bool> = hard.iter().map(|w| *w > 0.0).collect();
    let mut std = odf::std_from(&n, inlier.iter().filter(|&&b| b).count());
    let (ellipse, swapped) = e.normalized_with_swap();
    if swapped {
        std.swap(2, 3);
    }
    let residuals = ev.distances_m;
    let n_inliers = inlier.iter().filter(|&&b| b).count();
    if n_inliers < min {
        return Err(GeometryError::TooFewPoints { n: n_inliers, min });
    }
    let (mut sq, mut rad) = (0.0, 0.0);
    for ((p, r), &ok) in points.iter().zip(&residuals).zip(&inlier) {
        if ok {
            sq += r * r;
            rad += ellipse.radial_error_pct(*p);
        }
    }
    let mse = sq / n_inliers as f64;
    Ok(RobustFit {
        ellipse,
        rms_m: mse.sqrt(),
        mse_m2: mse,
        radial_error_pct: rad / n_inliers as f64,
        n_points: points.len(),
        n_inliers,
        scale_m: scale,
        inlier,
        residuals_m: residuals,
        std,
        rounds,
    })
}

/// One damped Gauss-Newton step under fixed weights, accepted when it
/// lowers the weighted cost: the new ellipse, its evaluation, the step size
/// at the lining (m) and the new cost. `None` when no damping helps (the
/// minimum).
fn lm_step(
    points: &[P2],
    e: &Ellipse,
    n: &odf::Normal,
    weights: &[f64],
    damping: &mut Damping,
) -> Option<(Ellipse, odf::Evaluation, f64, f64)> {
    // lambda <= 1e10, as the loop always had it
    lsq::try_steps(&n.0, &n.1, damping, 1e10f64.next_up(), |step| {
        let cand = odf::apply_step(e, &step)?;
        let ev = odf::evaluate(&cand, points);
        let cost: f64 = ev.distances_m.iter().zip(weights).map(|(d, w)| w * d * d).sum();
        (cost <= n.2).then(|| (cand, ev, odf::step_size_m(e, &step), cost))
    })
}

/// The polish's settings: a step that does not raise the plain MSE of
/// the lining points is taken; stop when the ellipse moves by less than
/// 1e-8 m at the lining or the cost falls by at most 1e-10 of itself.
const POLISH: LmParams = LmParams {
    max_iterations: 50,
    // lambda <= 1e10, as the loop always had it
    lambda_limit: 1e10f64.next_up(),
    accept: Accept::NotHigher,
    stop: StopRule::StepOrDecreaseOfNewCost { step: 1e-8, relative: 1e-10 },
};

/// The final plain-MSE fit of the lining points (fixed 0/1 weights) as a
/// problem for [`lsq::minimise`]: the point is the ellipse with its foot
/// points; `last` keeps the normal equations last computed (at the end
/// point, for the standard deviations).
struct Polish<'a> {
    points: &'a [P2],
    weights: &'a [f64],
    last: Option<odf::Normal>,
}

impl LeastSquares<5> for Polish<'_> {
    type Point = (Ellipse, odf::Evaluation);
    fn normal_equations(&mut self, at: &Self::Point) -> NormalEquations<5> {
        let n = odf::accumulate(&at.1, self.weights);
        self.last = Some(n);
        NormalEquations { jtj: n.0, jtr: n.1, cost: Some(n.2) }
    }
    fn trial(&mut self, from: &Self::Point, step: &[f64; 5]) -> Option<Trial<Self::Point>> {
        let cand = odf::apply_step(&from.0, step)?;
        let ev = odf::evaluate(&cand, self.points);
        let cost: f64 = ev.distances_m.iter().zip(self.weights).map(|(d, w)| w * d * d).sum();
        Some(Trial { point: (cand, ev), cost, step_size: odf::step_size_m(&from.0, step) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::odf::OdfParams;
    use std::f64::consts::PI;

    /// A section with a road, a cable tray and outliers: the robust fit
    /// recovers the lining, a plain orthogonal fit of all points does not.
    #[test]
    fn clutter_does_not_bias_the_fit() {
        let truth = Ellipse::new(0.05, -0.02, 5.113, 5.168, 0.0).unwrap();
        let mut rng = Rng::new(3);
        let mut pts = Vec::new();
        for _ in 0..6000 {
            let t = rng.uniform(-0.3, PI + 0.3);
            let (p, n) = (truth.point_at(t), truth.normal_at(t));
            let d = rng.gauss(0.0, 0.004);
            pts.push([p[0] + d * n[0], p[1] + d * n[1]]);
        }
        for _ in 0..1500 {
            pts.push([rng.uniform(-4.5, 4.5), -1.6 + rng.gauss(0.0, 0.004)]); // road
        }
        for _ in 0..300 {
            pts.push([-4.8 + rng.uniform(0.0, 0.35), 1.0 + rng.gauss(0.0, 0.004)]);
            // tray
        }
        for _ in 0..30 {
            pts.push([rng.uniform(-5.0, 5.0), rng.uniform(-1.5, 5.0)]); // outliers
        }
        let f = fit(&pts, &RobustParams::default()).unwrap();
        let e = f.ellipse;
        assert!((e.a_m - truth.a_m).abs() < 0.001 && (e.b_m - truth.b_m).abs() < 0.001, "{e:?}");
        assert!((e.x0_m - truth.x0_m).abs() < 0.001 && (e.y0_m - truth.y0_m).abs() < 0.001, "{e:?}");
        assert!(f.n_inliers > 5900 && f.n_inliers < 6100, "{}", f.n_inliers);
        let plain = odf::fit(&pts, None, truth, &OdfParams::default()).unwrap().ellipse;
        assert!(
            (plain.b_m - truth.b_m).abs() > 0.01 || (plain.y0_m - truth.y0_m).abs() > 0.01,
            "clutter should bias a plain fit: {plain:?}"
        );
    }

    #[test]
    fn a_fit_that_does_not_settle_is_an_error() {
        let truth = Ellipse::new(0.3, -0.2, 5.0, 5.2, 0.0).unwrap();
        let mut rng = Rng::new(8);
        let pts: Vec<P2> = (0..2000)
            .map(|_| {
                let p = truth.point_at(rng.uniform(0.0, 2.0 * PI));
                [p[0] + rng.gauss(0.0, 0.01), p[1] + rng.gauss(0.0, 0.01)]
            })
            .collect();
        let e = fit(&pts, &RobustParams { max_rounds: 1, ..Default::default() }).unwrap_err();
        assert!(matches!(e, GeometryError::NoConvergence { iterations: 1, .. }), "{e}");
        assert!(fit(&pts, &RobustParams::default()).is_ok());
    }

    #[test]
    fn a_straight_line_is_degenerate() {
        let pts: Vec<P2> = (0..500).map(|i| [i as f64 * 0.01, 0.5 * i as f64 * 0.01]).collect();
        assert!(fit(&pts, &RobustParams::default()).is_err());
        assert!(matches!(fit(&pts[..10], &RobustParams::default()), Err(GeometryError::TooFewPoints { .. })));
        let mut nan = pts.clone();
        nan[3][1] = f64::NAN;
        assert_eq!(fit(&nan, &RobustParams::default()).unwrap_err(), GeometryError::NonFinite { index: 3 });
    }
}

//! The paper's genetic algorithm (Matlab `ga`, population 800, 200
//! generations), kept as the baseline of the calibration benchmark and for
//! users who want to compare.
//!
//! # Algorithm
//! As Matlab's defaults for bounded problems: uniform initial population in
//! the bounds; rank fitness scaling; stochastic uniform selection; 5 %
//! elite children; 80 % of the rest by scattered crossover, the others by
//! Gaussian mutation whose scale shrinks linearly to zero over the
//! generations, kept inside the bounds. Seeded, so deterministic.

use tunnelrecon_geometry::rng::Rng;

/// Parameters of [`minimize`].
#[derive(Debug, Clone, Copy)]
pub struct GaParams {
    /// population (the paper: 800)
    pub population: usize,
    /// generations (the paper: 200)
    pub generations: usize,
    /// elite fraction (Matlab: 0.05)
    pub elite_fraction: f64,
    /// crossover fraction (Matlab: 0.8)
    pub crossover_fraction: f64,
    /// seed
    pub seed: u64,
}

impl Default for GaParams {
    fn default() -> Self {
        GaParams { population: 800, generations: 200, elite_fraction: 0.05, crossover_fraction: 0.8, seed: 1 }
    }
}

/// Result of [`minimize`].
#[derive(Debug, Clone)]
pub struct GaResult {
    /// best individual
    pub x: Vec<f64>,
    /// its fitness
    pub f: f64,
    /// fitness evaluations
    pub evaluations: usize,
}

/// Minimise `f` over the box `bounds` (one `[lo, hi]` per variable).
pub fn minimize(mut f: impl FnMut(&[f64]) -> f64, bounds: &[[f64; 2]], p: &GaParams) -> GaResult {
    let mut rng = Rng::new(p.seed);
    let dim = bounds.len();
    let n = p.population.max(4);
    let mut pop: Vec<Vec<f64>> = (0..n).map(|_| bounds.iter().map(|b| rng.uniform(b[0], b[1])).collect()).collect();
    let mut fit: Vec<f64> = pop.iter().map(|x| f(x)).collect();
    let mut evals = n;
    let n_elite = ((n as f64 * p.elite_fraction).ceil() as usize).max(1);
    for gen in 0..p.generations {
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| fit[a].total_cmp(&fit[b]));
        // rank scaling: expectation ~ 1/sqrt(rank)
        let w: Vec<f64> = (0..n).map(|r| 1.0 / ((r + 1) as f64).sqrt()).collect();
        let wsum: f64 = w.iter().sum();
        let n_parents = 2 * n;
        // stochastic uniform selection
        let mut parents = Vec::with_capacity(n_parents);
        let step = wsum / n_parents as f64;
        let mut pos = rng.uniform(0.0, step);
        let mut acc = 0.0;
        let mut r = 0;
        for _ in 0..n_parents {
            while acc + w[r] < pos && r + 1 < n {
                acc += w[r];
                r += 1;
            }
            parents.push(order[r]);
            pos += step;
        }
        // shuffle the parents
        for i in (1..parents.len()).rev() {
            let j = rng.below(i + 1);
            parents.swap(i, j);
        }
        let scale = 1.0 - gen as f64 / p.generations as f64;
        let mut next: Vec<Vec<f64>> = order[..n_elite].iter().map(|&i| pop[i].clone()).collect();
        let n_cross = ((n - n_elite) as f64 * p.crossover_fraction).round() as usize;
        let mut pi = 0;
        while next.len() < n {
            let a = &pop[parents[pi % parents.len()]];
            let b = &pop[parents[(pi + 1) % parents.len()]];
            pi += 2;
            let child: Vec<f64> = if next.len() < n_elite + n_cross {
                (0..dim).map(|k| if rng.next_f64() < 0.5 { a[k] } else { b[k] }).collect()
            } else {
                (0..dim)
                    .map(|k| {
                        let span = bounds[k][1] - bounds[k][0];
                        (a[k] + rng.normal() * 0.5 * span * scale).clamp(bounds[k][0], bounds[k][1])
                    })
                    .collect()
            };
            next.push(child);
        }
        pop = next;
        fit = pop.iter().map(|x| f(x)).collect();
        evals += n;
    }
    let best = (0..n).min_by(|&a, &b| fit[a].total_cmp(&fit[b])).unwrap_or(0);
    GaResult { x: pop[best].clone(), f: fit[best], evaluations: evals }
}

/// The paper's calibration: the GA over `(x_s, y_s, theta)` on the paper's
/// fitness (RMSE of the control targets' distances from their pixels' rays
/// on the profile), within the box `bounds` for the sensor.
pub fn ga_calibrate(
    profile: &dyn tunnelrecon_geometry::Profile,
    cam: &crate::Intrinsics,
    targets: &[crate::Target],
    bounds: [[f64; 2]; 2],
    p: &GaParams,
) -> (crate::SensorPose, GaResult) {
    let controls: Vec<&crate::Target> = targets.iter().filter(|t| t.role == crate::TargetRole::Control).collect();
    let fitness = |x: &[f64]| {
        let pose = crate::SensorPose { x_s_m: x[0], y_s_m: x[1], theta_rad: x[2] };
        let s: f64 = controls
            .iter()
            .map(|t| match crate::model::pixel_on_profile(profile, cam, &pose, t.pixel) {
                Ok(h) => (h[0] - t.target_in_sensor[0]).powi(2) + (h[1] - t.target_in_sensor[1]).powi(2),
                Err(_) => 100.0,
            })
            .sum();
        (s / controls.len().max(1) as f64).sqrt()
    };
    let pi = std::f64::consts::PI;
    let r = minimize(fitness, &[bounds[0], bounds[1], [-pi, pi]], p);
    (crate::SensorPose { x_s_m: r.x[0], y_s_m: r.x[1], theta_rad: r.x[2] }, r)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn finds_the_minimum_of_a_bowl() {
        let r = minimize(
            |x| (x[0] - 1.0).powi(2) + (x[1] + 2.0).powi(2),
            &[[-5.0, 5.0], [-5.0, 5.0]],
            &GaParams { population: 200, generations: 60, ..Default::default() },
        );
        assert!((r.x[0] - 1.0).abs() < 0.01 && (r.x[1] + 2.0).abs() < 0.01, "{:?}", r.x);
        assert_eq!(r.evaluations, 200 * 61);
    }
}

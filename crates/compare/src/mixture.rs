//! A 1-D Gaussian mixture by expectation-maximisation, 1 to 3 components
//! chosen by the Bayesian information criterion (the paper describes its
//! M3C2 distances by three components, D1-D3).
//!
//! # Algorithm
//! A. P. Dempster, N. M. Laird, D. B. Rubin, "Maximum likelihood from
//! incomplete data via the EM algorithm", JRSS B 39(1), 1977; G. Schwarz,
//! "Estimating the dimension of a model", Ann. Stat. 6(2), 1978 (BIC =
//! -2 log L + (3k - 1) log n). Deterministic start: the components' means at
//! the quantiles (j + 1/2)/k, equal weights, the overall spread.

use serde::{Deserialize, Serialize};

/// One component.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Component {
    /// weight
    pub weight: f64,
    /// mean
    pub mean: f64,
    /// standard deviation
    pub sigma: f64,
}

/// A fitted mixture.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Mixture {
    /// components, by mean
    pub components: Vec<Component>,
    /// log-likelihood
    pub log_likelihood: f64,
    /// BIC
    pub bic: f64,
}

fn fit_k(x: &[f64], k: usize) -> Mixture {
    let n = x.len() as f64;
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mean = x.iter().sum::<f64>() / n;
    let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt().max(1e-12);
    let mut c: Vec<Component> = (0..k)
        .map(|j| Component {
            weight: 1.0 / k as f64,
            mean: tunnelrecon_geometry::stats::percentile_sorted(&sorted, 100.0 * (j as f64 + 0.5) / k as f64),
            sigma: sd / k as f64,
        })
        .collect();
    let floor = 1e-6 * sd;
    let mut ll = f64::NEG_INFINITY;
    let mut r = vec![0.0; x.len() * k];
    for _ in 0..500 {
        // E step
        let mut new_ll = 0.0;
        for (i, &v) in x.iter().enumerate() {
            let mut tot = 0.0;
            for (j, cj) in c.iter().enumerate() {
                let z = (v - cj.mean) / cj.sigma;
                let p = cj.weight * (-0.5 * z * z).exp() / (cj.sigma * (2.0 * std::f64::consts::PI).sqrt());
                r[i * k + j] = p;
                tot += p;
            }
            let tot = tot.max(1e-300);
            for j in 0..k {
                r[i * k + j] /= tot;
            }
            new_ll += tot.ln();
        }
        // M step
        for (j, cj) in c.iter_mut().enumerate() {
            let nk: f64 = (0..x.len()).map(|i| r[i * k + j]).sum();
            if nk < 1e-9 {
                continue;
            }
            let m = (0..x.len()).map(|i| r[i * k + j] * x[i]).sum::<f64>() / nk;
            let var = (0..x.len()).map(|i| r[i * k + j] * (x[i] - m).powi(2)).sum::<f64>() / nk;
            *cj = Component { weight: nk / n, mean: m, sigma: var.sqrt().max(floor) };
        }
        if (new_ll - ll).abs() < 1e-10 * new_ll.abs().max(1.0) {
            ll = new_ll;
            break;
        }
        ll = new_ll;
    }
    c.sort_by(|a, b| a.mean.total_cmp(&b.mean));
    Mixture { components: c, log_likelihood: ll, bic: -2.0 * ll + (3 * k - 1) as f64 * n.ln() }
}

/// The best mixture of 1 to `max_components` (at most 3) by BIC, over the
/// finite values; `None` for fewer than 10 values.
pub fn fit(values: &[f64], max_components: usize) -> Option<Mixture> {
    let x: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if x.len() < 10 {
        return None;
    }
    (1..=max_components.clamp(1, 3)).map(|k| fit_k(&x, k)).min_by(|a, b| a.bic.total_cmp(&b.bic))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::rng::Rng;

    #[test]
    fn recovers_the_papers_three_components() {
        // the paper's M3C2 description: D1 sigma 0.014 around 0, D2 mu -0.037 sigma 0.011, D3 mu 0.039 sigma 0.014
        let truth = [(0.5, 0.0, 0.014), (0.25, -0.037, 0.011), (0.25, 0.039, 0.014)];
        let mut rng = Rng::new(12);
        let mut x = Vec::new();
        for &(w, m, s) in &truth {
            for _ in 0..(w * 40_000.0) as usize {
                x.push(rng.gauss(m, s));
            }
        }
        let m = fit(&x, 3).unwrap();
        assert_eq!(m.components.len(), 3);
        let want = [truth[1], truth[0], truth[2]];
        for (c, &(w, mu, s)) in m.components.iter().zip(&want) {
            assert!((c.weight - w).abs() < 0.04, "{c:?}");
            assert!((c.mean - mu).abs() < 0.003, "{c:?}");
            assert!((c.sigma - s).abs() < 0.002, "{c:?}");
        }
        // one Gaussian stays one component
        let y: Vec<f64> = (0..5000).map(|_| rng.gauss(0.01, 0.02)).collect();
        let m1 = fit(&y, 3).unwrap();
        assert_eq!(m1.components.len(), 1, "{:?}", m1.components);
        assert!((m1.components[0].mean - 0.01).abs() < 0.001);
    }
}

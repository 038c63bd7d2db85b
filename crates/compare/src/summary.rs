//! Statistics of a set of distances, as the reports show them.

use crate::mixture::{self, Mixture};
use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::stats::percentile_sorted;

/// Summary statistics of the finite distances.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// values with data
    pub n: usize,
    /// values without data (NaN)
    pub n_no_data: usize,
    /// mean (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub mean_m: f64,
    /// standard deviation (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub std_m: f64,
    /// median (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub median_m: f64,
    /// 95th percentile of |d| (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub p95_abs_m: f64,
    /// largest |d| (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub max_abs_m: f64,
    /// histogram: bin edges (m)
    pub histogram_edges_m: Vec<f64>,
    /// histogram: counts
    pub histogram_counts: Vec<u64>,
    /// Gaussian mixture of 1-3 components by BIC
    pub mixture: Option<Mixture>,
}

/// Summarise distances (NaN = no data), with `bins` histogram bins.
pub fn summarize(values: &[f64], bins: usize) -> Summary {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    let n_no_data = values.len() - n;
    if n == 0 {
        return Summary {
            n,
            n_no_data,
            mean_m: f64::NAN,
            std_m: f64::NAN,
            median_m: f64::NAN,
            p95_abs_m: f64::NAN,
            max_abs_m: f64::NAN,
            histogram_edges_m: vec![],
            histogram_counts: vec![],
            mixture: None,
        };
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    let mut abs: Vec<f64> = v.iter().map(|x| x.abs()).collect();
    abs.sort_by(f64::total_cmp);
    v.sort_by(f64::total_cmp);
    let (lo, hi) = (v[0], v[n - 1].max(v[0] + 1e-12));
    let bins = bins.max(1);
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0u64; bins];
    for x in &v {
        counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    // the mixture on at most 20 000 values (every k-th of the sorted values:
    // deterministic, and it keeps the distribution's shape)
    let stride = (n / 20_000).max(1);
    let sample: Vec<f64> = v.iter().step_by(stride).copied().collect();
    Summary {
        n,
        n_no_data,
        mean_m: mean,
        std_m: std,
        median_m: percentile_sorted(&v, 50.0),
        p95_abs_m: percentile_sorted(&abs, 95.0),
        max_abs_m: abs[n - 1],
        histogram_edges_m: (0..=bins).map(|i| lo + i as f64 * w).collect(),
        histogram_counts: counts,
        mixture: mixture::fit(&sample, 3),
    }
}

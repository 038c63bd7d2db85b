//! Order statistics and a Gaussian fit, shared by the reports.

use serde::{Deserialize, Serialize};

/// Percentile `q` in [0, 100] with linear interpolation between order
/// statistics (numpy's default); `None` for an empty slice.
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(percentile_sorted(&v, q))
}

/// Percentile of already sorted, finite values (non-empty).
pub fn percentile_sorted(v: &[f64], q: f64) -> f64 {
    let pos = (q / 100.0).clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Median (`None` for empty input).
pub fn median(values: &[f64]) -> Option<f64> {
    percentile(values, 50.0)
}

/// Median, 25th and 75th percentile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quartiles {
    /// median
    pub median: f64,
    /// 25th percentile
    pub p25: f64,
    /// 75th percentile
    pub p75: f64,
}

impl Quartiles {
    /// Quartiles of the values; `None` for empty input.
    pub fn of(values: &[f64]) -> Option<Self> {
        Some(Quartiles {
            median: percentile(values, 50.0)?,
            p25: percentile(values, 25.0)?,
            p75: percentile(values, 75.0)?,
        })
    }
}

/// Maximum-likelihood Gaussian: mean and (population) standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gaussian {
    /// mean
    pub mean: f64,
    /// standard deviation
    pub sigma: f64,
    /// number of values
    pub n: usize,
}

impl Gaussian {
    /// Fit to the finite values; `None` when there are none.
    pub fn fit(values: &[f64]) -> Option<Self> {
        let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Some(Gaussian { mean, sigma: var.sqrt(), n: v.len() })
    }

    /// Probability density at x.
    pub fn pdf(&self, x: f64) -> f64 {
        let s = self.sigma.max(1e-300);
        (-(x - self.mean).powi(2) / (2.0 * s * s)).exp() / (s * (2.0 * std::f64::consts::PI).sqrt())
    }
}

/// Median absolute deviation scaled to a Gaussian sigma (1.4826 * MAD),
/// by linear-time selection (the values must be finite).
pub fn mad_sigma(values: &[f64]) -> Option<f64> {
    let mut v = values.to_vec();
    let m = select_median(&mut v)?;
    for x in v.iter_mut() {
        *x = (*x - m).abs();
    }
    Some(1.4826 * select_median(&mut v)?)
}

/// Median by selection, reordering `v` (mean of the two middle values for
/// an even count, as [`median`]).
pub fn select_median(v: &mut [f64]) -> Option<f64> {
    let n = v.len();
    if n == 0 {
        return None;
    }
    let (_, hi, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let hi = *hi;
    if n % 2 == 1 {
        return Some(hi);
    }
    let lo = v[..n / 2].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn percentiles_match_numpy_linear() {
        let v = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
        // numpy.percentile(v, [25, 50, 75]) = [1.75, 3.5, 5.25]
        let q = Quartiles::of(&v).unwrap();
        assert_eq!((q.p25, q.median, q.p75), (1.75, 3.5, 5.25));
        assert!(median(&[]).is_none());
        for v in [vec![3.0, 1.0, 2.0], vec![4.0, 1.0, 3.0, 2.0], vec![5.0]] {
            assert_eq!(select_median(&mut v.clone()), median(&v));
        }
        let g = Gaussian::fit(&[1.0, 3.0]).unwrap();
        assert_eq!((g.mean, g.sigma), (2.0, 1.0));
    }
}

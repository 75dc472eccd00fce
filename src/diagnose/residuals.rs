//! Structure tests on a fit's residuals: runs test, Durbin–Watson, lag-1
//! correlation, mean residual by speed.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};

/// Structure tests on a fit's residuals.
#[derive(Debug, Clone, Serialize)]
pub struct ResidualTests {
    /// Wald–Wolfowitz runs test on the residual signs, within each run: z and two-sided p.
    pub runs_test_z: f64,
    pub runs_test_p: f64,
    /// Durbin–Watson statistic (≈ 2 for white residuals) and the two-sided p of
    /// the lag-1 autocorrelation r₁ (r₁·√n ~ N(0, 1) under white residuals).
    pub durbin_watson: f64,
    pub lag1_autocorrelation: f64,
    pub lag1_p: f64,
    /// Mean residual in speed bins of equal count.
    pub bins: Vec<SpeedBin>,
}

#[derive(Debug, Clone, Serialize)]
/// The mean residual in one speed bin.
pub struct SpeedBin {
    pub speed_low: f64,
    pub speed_high: f64,
    pub n: usize,
    pub mean_residual: f64,
}

/// Runs test, Durbin–Watson, lag-1 correlation and the mean residual in `n_bins` speed bins, over all runs.
pub(crate) fn residual_tests(
    residuals: &[Vec<f64>],
    speeds: &[Vec<f64>],
    n_bins: usize,
) -> ResidualTests {
    let normal = Normal::standard();
    let (mut runs_obs, mut runs_mean, mut runs_var) = (0.0, 0.0, 0.0);
    let (mut num, mut den, mut lag_num, mut n_total) = (0.0, 0.0, 0.0, 0usize);
    let pairs_within = residuals
        .iter()
        .map(|r| r.len().saturating_sub(1))
        .sum::<usize>();
    for r in residuals {
        let signs: Vec<bool> = r.iter().filter(|e| **e != 0.0).map(|e| *e > 0.0).collect();
        let n_pos = signs.iter().filter(|s| **s).count() as f64;
        let n_neg = signs.len() as f64 - n_pos;
        let n = n_pos + n_neg;
        if n_pos > 0.0 && n_neg > 0.0 {
            runs_obs += 1.0 + signs.windows(2).filter(|w| w[0] != w[1]).count() as f64;
            runs_mean += 2.0 * n_pos * n_neg / n + 1.0;
            runs_var +=
                2.0 * n_pos * n_neg * (2.0 * n_pos * n_neg - n) / (n * n * (n - 1.0).max(1.0));
        }
        for w in r.windows(2) {
            num += (w[1] - w[0]).powi(2);
            lag_num += w[1] * w[0];
        }
        den += r.iter().map(|e| e * e).sum::<f64>();
        n_total += r.len();
    }
    let runs_test_z = if runs_var > 0.0 {
        (runs_obs - runs_mean) / runs_var.sqrt()
    } else {
        0.0
    };
    let rho = if den > 0.0 { lag_num / den } else { 0.0 };
    let z_rho = rho * (n_total as f64).sqrt();
    let mut pairs: Vec<(f64, f64)> = speeds
        .iter()
        .flatten()
        .copied()
        .zip(residuals.iter().flatten().copied())
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let per = (pairs.len() / n_bins.max(1)).max(1);
    let bins = pairs
        .chunks(per)
        .map(|c| SpeedBin {
            speed_low: c[0].0,
            speed_high: c[c.len() - 1].0,
            n: c.len(),
            mean_residual: c.iter().map(|p| p.1).sum::<f64>() / c.len() as f64,
        })
        .collect();
    // With one observation per run (pendulum counts) there is no sequence to
    // test: the sequence statistics are NaN (null in JSON); the speed bins remain.
    let seq = |x: f64| if pairs_within == 0 { f64::NAN } else { x };
    ResidualTests {
        runs_test_z: seq(runs_test_z),
        runs_test_p: seq(if runs_var > 0.0 {
            2.0 * normal.cdf(-runs_test_z.abs())
        } else {
            1.0
        }),
        durbin_watson: seq(if den > 0.0 { num / den } else { 2.0 }),
        lag1_autocorrelation: seq(rho),
        lag1_p: seq(2.0 * normal.cdf(-z_rho.abs())),
        bins,
    }
}

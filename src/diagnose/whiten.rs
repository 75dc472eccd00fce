//! AR(1) noise: the lag-1 correlation of a fit's residuals and the whitened
//! model whose least squares are those of generalised least squares.

use super::model::*;
use super::Effect;

/// A trace model whose residuals are whitened for AR(1) noise of lag-1
/// correlation `rho` within each run (Prais–Winsten: √(1 − ρ²)·e₀, then
/// e_i − ρ·e_{i−1}), so that least squares, the F-test and the intervals are
/// those of generalised least squares.
pub struct Whitened<'a> {
    pub inner: &'a dyn TraceModel,
    pub rho: f64,
}

/// Prais–Winsten transform in place: √(1 − ρ²)·e₀, then e_i − ρ·e_{i−1}.
/// The one whitening of every diagnosis (trace runs and race-log arcs).
pub(crate) fn whiten_in_place(e: &mut [f64], rho: f64) {
    for i in (1..e.len()).rev() {
        e[i] -= rho * e[i - 1];
    }
    if let Some(first) = e.first_mut() {
        *first *= (1.0 - rho * rho).sqrt();
    }
}

/// Prais–Winsten transform of one run's residuals.
pub(crate) fn whiten(e: &[f64], rho: f64) -> Vec<f64> {
    let mut out = e.to_vec();
    whiten_in_place(&mut out, rho);
    out
}

/// Lag-1 correlation within each group (a run, an arc), pooled, with the
/// estimator's small-sample bias −(1 + 3ρ)/n (n the mean group length, at
/// least 2) added back; unclamped. `None` without a pair of samples.
pub(crate) fn lag1_bias_corrected(groups: &[&[f64]]) -> Option<f64> {
    let (mut num, mut den, mut pairs, mut n) = (0.0, 0.0, 0usize, 0usize);
    for g in groups {
        den += g.iter().map(|e| e * e).sum::<f64>();
        num += g.windows(2).map(|w| w[0] * w[1]).sum::<f64>();
        pairs += g.len().saturating_sub(1);
        n += g.len();
    }
    if pairs == 0 || den <= 0.0 {
        return None;
    }
    let raw = num / den;
    let n_mean = (n as f64 / groups.len() as f64).max(2.0);
    Some(raw + (1.0 + 3.0 * raw) / n_mean)
}

impl TraceModel for Whitened<'_> {
    fn baseline_terms(&self) -> Vec<String> {
        self.inner.baseline_terms()
    }
    fn baseline_start(&self) -> Vec<f64> {
        self.inner.baseline_start()
    }
    fn baseline_scales(&self) -> Vec<f64> {
        self.inner.baseline_scales()
    }
    fn candidates(&self) -> Vec<Candidate> {
        self.inner.candidates()
    }
    fn n_runs(&self) -> usize {
        self.inner.n_runs()
    }
    fn nuisance_start(&self, run: usize) -> Vec<f64> {
        self.inner.nuisance_start(run)
    }
    fn nuisance_scales(&self, run: usize) -> Vec<f64> {
        self.inner.nuisance_scales(run)
    }
    fn run_residuals(
        &self,
        run: usize,
        baseline: &[f64],
        effects: &[(Effect, f64)],
        nuisance: &[f64],
    ) -> Vec<f64> {
        whiten(
            &self.inner.run_residuals(run, baseline, effects, nuisance),
            self.rho,
        )
    }
    fn run_speed(&self, run: usize) -> Vec<f64> {
        self.inner.run_speed(run)
    }
    fn folds(&self, runs: &[usize]) -> Vec<Vec<usize>> {
        self.inner.folds(runs)
    }
}

/// Below this lag-1 correlation the residuals are taken as white.
pub const RHO_MIN: f64 = 0.05;

/// The lag-1 correlation of the noise: the least that the baseline or any
/// single candidate leaves (a missing effect must not pass for correlated
/// noise), with the estimator's small-sample bias −(1 + 3ρ)/n per run added
/// back; clamped to [0, 0.95]. 0 when the runs hold single observations.
pub(crate) fn noise_rho(model: &dyn TraceModel, pool: &[usize]) -> f64 {
    let runs: Vec<usize> = (0..model.n_runs()).collect();
    let best = std::iter::once(vec![])
        .chain(pool.iter().map(|&c| vec![c]))
        .filter_map(|active| {
            let f = fit(model, &active, &runs).ok()?;
            let groups: Vec<&[f64]> = f.residuals.iter().map(|r| r.as_slice()).collect();
            lag1_bias_corrected(&groups)
        })
        .fold(f64::INFINITY, f64::min);
    if best.is_finite() {
        best.clamp(0.0, 0.95)
    } else {
        0.0
    }
}

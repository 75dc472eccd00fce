//! AR(1) noise: the lag-1 correlation of a fit's residuals and the whitened
//! model whose least squares are those of generalised least squares.

use super::model::*;
use super::Effect;

/// A trace model whose residuals are whitened for AR(1) noise of lag-1
/// correlation `rho` within each run (Prais–Winsten: √(1 − ρ²)·e₀, then
/// e_i − ρ·e_{i−1}), with a white share `white` beside it ([`ArWhite`]), so
/// that least squares, the F-test and the intervals are those of
/// generalised least squares.
pub struct Whitened<'a> {
    pub inner: &'a dyn TraceModel,
    pub rho: f64,
    pub white: f64,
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

/// The whitening of AR(1) noise with a white share beside it: Σ_ij =
/// (1 − w)·ρ^|i−j| + w·δ_ij (unit marginal variance), Σ = L·Lᵀ, and
/// e ← √(1 − ρ²)·L⁻¹·e, scaled so that w = 0 is the Prais–Winsten transform
/// exactly ([`whiten_in_place`]). A sensor's AR(1) noise read on a rounding
/// display is such noise (issue 29 item 4).
///
/// L⁻¹·e is computed as the Kalman filter's standardised innovations of the
/// state-space form x_i = ρ·x_{i−1} + η_i (var η = (1 − w)(1 − ρ²)), e_i =
/// x_i + ν_i (var ν = w): the innovations of a Gaussian sequence are its
/// Cholesky whitening (Brockwell & Davis, *Time Series*, §5.2, the
/// innovations algorithm), in O(n) instead of the dense factor's O(n³).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ArWhite {
    n: usize,
    rho: f64,
    white: f64,
}

impl ArWhite {
    /// The factor for `n` samples.
    pub(crate) fn new(n: usize, rho: f64, white: f64) -> ArWhite {
        ArWhite { n, rho, white }
    }

    /// e ← √(1 − ρ²)·L⁻¹·e (its first `n` samples); without a white share,
    /// the Prais–Winsten transform itself ([`whiten_in_place`]).
    pub(crate) fn apply(&self, e: &mut [f64]) {
        let (rho, w) = (self.rho, self.white);
        if w <= 0.0 {
            let n = self.n.min(e.len());
            whiten_in_place(&mut e[..n], rho);
            return;
        }
        let scale = (1.0 - rho * rho).sqrt();
        let q = (1.0 - w) * (1.0 - rho * rho);
        let (mut m, mut p) = (0.0, 1.0 - w);
        for y in e.iter_mut().take(self.n) {
            let f = (p + w).max(1e-300);
            let v = *y - m;
            *y = scale * v / f.sqrt();
            let k = p / f;
            m = rho * (m + k * v);
            p = rho * rho * p * (1.0 - k) + q;
        }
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
        let mut r = self.inner.run_residuals(run, baseline, effects, nuisance);
        ArWhite::new(r.len(), self.rho, self.white).apply(&mut r);
        r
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

/// The noise of a trace diagnosis: (ρ, white share) read through each fit's
/// projection ([`super::trace_noise`]) for the baseline and for each single
/// candidate, the fit whose residuals leave the least lag-1 correlation
/// (1 − w)·ρ taken (a missing effect must not pass for correlated noise).
/// (0, 0) when the runs hold single observations.
pub(crate) fn noise_ar_white(model: &dyn TraceModel, pool: &[usize]) -> (f64, f64) {
    let runs: Vec<usize> = (0..model.n_runs()).collect();
    std::iter::once(vec![])
        .chain(pool.iter().map(|&c| vec![c]))
        .filter_map(|active| {
            let f = fit(model, &active, &runs).ok()?;
            let lens: Vec<usize> = f.residuals.iter().map(Vec::len).collect();
            let design = super::trace_noise::Design::new(&f.jacobian, &lens)?;
            let (r1, r2) = super::trace_noise::lag_correlations(&f.residuals)?;
            Some(design.match_lags(r1, r2))
        })
        .min_by(|a, b| ((1.0 - a.1) * a.0).total_cmp(&((1.0 - b.1) * b.0)))
        .unwrap_or((0.0, 0.0))
}

#[cfg(test)]
mod ar_white_tests {
    use super::*;

    #[test]
    fn without_a_white_share_it_is_prais_winsten_and_with_one_it_whitens() {
        let e: Vec<f64> = (0..12)
            .map(|i| ((i * 7 % 5) as f64 - 2.0) * 0.3 + 0.1 * i as f64)
            .collect();
        let (mut a, mut b) = (e.clone(), e.clone());
        whiten_in_place(&mut a, 0.7);
        ArWhite::new(e.len(), 0.7, 0.0).apply(&mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-12, "{a:?} {b:?}");
        }
        // By hand for n = 2, ρ = 0.5, w = 0.2: Σ = [[1, 0.4], [0.4, 1]],
        // L = [[1, 0], [0.4, √0.84]]; times √0.75: y₀ = √0.75·e₀,
        // y₁ = √0.75·(e₁ − 0.4·e₀)/√0.84.
        let mut v = [1.0, 2.0];
        ArWhite::new(2, 0.5, 0.2).apply(&mut v);
        assert!((v[0] - 0.75f64.sqrt()).abs() < 1e-12);
        assert!((v[1] - 0.75f64.sqrt() * (2.0 - 0.4) / 0.84f64.sqrt()).abs() < 1e-12);
    }
}

//! The diagnosis engine: fit a baseline model to traces, test whether its
//! residuals are structured, try each candidate effect of the vocabulary as a
//! nested extension, name the ones the data demand (or none, or an
//! `undecidable` group), and check the gain on runs the fit did not see.
//!
//! A model is anything that implements [`TraceModel`]: baseline physics
//! parameters shared by all runs, one parameter per active candidate effect,
//! and per-run nuisance parameters (an initial state), with residuals
//! (measured − model) per run. Every fit is an integrated-model fit by
//! Levenberg–Marquardt with covariance (JᵀJ)⁻¹·s².
//!
//! Selection, fixed in advance:
//! 1. AICc falls when the candidate is added,
//! 2. the nested F-test rejects the smaller model at p < 0.001, and
//! 3. its coefficient keeps its sign when any one run is left out (checked
//!    when there are at least three runs, so that each refit still has two).
//!
//! Several passing candidates are resolved by forward selection (add the one
//! that lowers AICc most, then test the others given it). Two candidates that
//! each pass alone but of which, fitted jointly, neither keeps an interval
//! excluding zero — or whose joint fit is singular — are `undecidable`: both
//! are reported as a group and neither is kept. A high correlation alone is
//! not a verdict.

pub mod replay;
pub mod run;
pub mod shooting;
pub mod verdict;

pub use verdict::{
    Detectable, Diagnosis, Effect, FitSummary, FoundEffect, Heldout, NoiseModel, Undecidable,
};

use crate::fit::{aicc, nonlinear_least_squares_scaled, t_quantile, FitError, LEVEL};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};

/// Significance level of the nested F-test.
pub const F_TEST_ALPHA: f64 = 0.001;

/// A candidate effect the model knows how to add.
#[derive(Debug, Clone)]
pub struct Candidate {
    pub effect: Effect,
    /// Unit of the coefficient, as the contract gives it.
    pub unit: &'static str,
    /// Typical magnitude (sets the finite-difference step; the fit starts at 0).
    pub scale: f64,
    /// The largest magnitude the effect can physically have on this rig
    /// (assumed): a fit that walks past it is stopped there (its sum of
    /// squares is undefined beyond), so a candidate cannot creep along a
    /// valley of unphysical values (a 60 m/s wind mimicking a grade).
    pub limit: f64,
}

/// The value of `effect` among the active effects (0 when it is not active).
pub fn effect_value(effects: &[(Effect, f64)], effect: Effect) -> f64 {
    effects
        .iter()
        .filter(|(e, _)| *e == effect)
        .map(|(_, v)| *v)
        .sum()
}

/// A family of trace models: baseline plus candidate extensions.
pub trait TraceModel: Sync {
    fn baseline_terms(&self) -> Vec<String>;
    fn baseline_start(&self) -> Vec<f64>;
    fn baseline_scales(&self) -> Vec<f64>;
    fn candidates(&self) -> Vec<Candidate>;
    fn n_runs(&self) -> usize;
    fn nuisance_start(&self, run: usize) -> Vec<f64>;
    fn nuisance_scales(&self, run: usize) -> Vec<f64>;
    /// Residuals (measured − model) of one run, in the measured unit.
    fn run_residuals(
        &self,
        run: usize,
        baseline: &[f64],
        effects: &[(Effect, f64)],
        nuisance: &[f64],
    ) -> Vec<f64>;
    /// A speed for each observation of the run, for binning the residuals.
    fn run_speed(&self, run: usize) -> Vec<f64>;
}

/// One fitted model.
#[derive(Debug, Clone)]
pub struct ModelFit {
    /// Indices into `candidates()` of the effects included, in order.
    pub active: Vec<usize>,
    pub runs: Vec<usize>,
    /// Baseline parameters followed by one per active effect.
    pub params: Vec<f64>,
    /// Covariance of `params` (the nuisance block left out).
    pub covariance: DMatrix<f64>,
    pub n_baseline: usize,
    pub n_nuisance: usize,
    pub n_obs: usize,
    pub sse: f64,
    pub residuals: Vec<Vec<f64>>,
    pub nuisance: Vec<Vec<f64>>,
}

impl ModelFit {
    /// All fitted parameters, nuisance included.
    pub fn n_params(&self) -> usize {
        self.params.len() + self.n_nuisance
    }
    pub fn dof(&self) -> usize {
        self.n_obs.saturating_sub(self.n_params())
    }
    pub fn rmse(&self) -> f64 {
        (self.sse / self.n_obs as f64).sqrt()
    }
    pub fn aicc(&self) -> f64 {
        aicc(self.sse, self.n_obs, self.n_params())
    }
    pub fn baseline(&self) -> &[f64] {
        &self.params[..self.n_baseline]
    }
    pub fn std_err(&self, i: usize) -> f64 {
        self.covariance[(i, i)].max(0.0).sqrt()
    }
    pub fn ci95(&self, i: usize) -> [f64; 2] {
        let h = t_quantile(self.dof().max(1) as f64, LEVEL) * self.std_err(i);
        [self.params[i] - h, self.params[i] + h]
    }
    pub fn effects(&self, candidates: &[Candidate]) -> Vec<(Effect, f64)> {
        self.active
            .iter()
            .enumerate()
            .map(|(k, &c)| (candidates[c].effect, self.params[self.n_baseline + k]))
            .collect()
    }
    /// Index in `params` of candidate `c`, if active.
    pub fn index_of(&self, c: usize) -> Option<usize> {
        self.active
            .iter()
            .position(|&a| a == c)
            .map(|k| self.n_baseline + k)
    }
}

/// Fit the baseline plus `active` effects on `runs`.
pub fn fit(model: &dyn TraceModel, active: &[usize], runs: &[usize]) -> Result<ModelFit, FitError> {
    fit_inner(model, active, runs, None)
}

/// Fit only the nuisance of one run with the physics held at `physics`
/// (baseline + active effects): how a held-out run is predicted from its start.
pub fn fit_nuisance(
    model: &dyn TraceModel,
    active: &[usize],
    run: usize,
    physics: &[f64],
) -> Result<Vec<f64>, FitError> {
    let cands = model.candidates();
    let nb = model.baseline_start().len();
    let effects: Vec<(Effect, f64)> = active
        .iter()
        .enumerate()
        .map(|(k, &c)| (cands[c].effect, physics[nb + k]))
        .collect();
    let x0 = model.nuisance_start(run);
    if x0.is_empty() {
        return Ok(x0);
    }
    let scales = model.nuisance_scales(run);
    let n = model.run_speed(run).len();
    let f = nonlinear_least_squares_scaled("held-out start", &x0, &scales, n, |b| {
        DVector::from_vec(model.run_residuals(run, &physics[..nb], &effects, b))
    })?;
    Ok(f.params.iter().copied().collect())
}

fn fit_inner(
    model: &dyn TraceModel,
    active: &[usize],
    runs: &[usize],
    start: Option<&[f64]>,
) -> Result<ModelFit, FitError> {
    let cands = model.candidates();
    let nb = model.baseline_start().len();
    let mut x0 = model.baseline_start();
    let mut scales = model.baseline_scales();
    for &c in active {
        x0.push(0.0);
        scales.push(cands[c].scale);
    }
    let n_phys = x0.len();
    if let Some(s) = start {
        let k = s.len().min(n_phys);
        x0[..k].copy_from_slice(&s[..k]);
    }
    let mut offsets = Vec::with_capacity(runs.len());
    let mut lens = Vec::with_capacity(runs.len());
    for &r in runs {
        offsets.push(x0.len());
        let nu = model.nuisance_start(r);
        lens.push(nu.len());
        x0.extend(nu);
        scales.extend(model.nuisance_scales(r));
    }
    let n_obs: usize = runs.iter().map(|&r| model.run_speed(r).len()).sum();
    let split = |b: &[f64]| -> Vec<(Effect, f64)> {
        active
            .iter()
            .enumerate()
            .map(|(k, &c)| (cands[c].effect, b[nb + k]))
            .collect()
    };
    let limits: Vec<f64> = active.iter().map(|&c| cands[c].limit).collect();
    let mut memo: Vec<RunMemo> = runs.iter().map(|_| RunMemo::default()).collect();
    let f = nonlinear_least_squares_scaled("trace fit", &x0, &scales, n_obs, |b| {
        if b[nb..n_phys].iter().zip(&limits).any(|(x, l)| x.abs() > *l) {
            return DVector::from_element(n_obs, f64::NAN);
        }
        let effects = split(b);
        let mut all = Vec::with_capacity(n_obs);
        for (i, &r) in runs.iter().enumerate() {
            let nu = &b[offsets[i]..offsets[i] + lens[i]];
            all.extend_from_slice(memo[i].residuals(&b[..n_phys], nu, || {
                model.run_residuals(r, &b[..nb], &effects, nu)
            }));
        }
        DVector::from_vec(all)
    })?;
    let params: Vec<f64> = f.params.iter().copied().collect();
    let effects = split(&params);
    let mut residuals = Vec::new();
    let mut nuisance = Vec::new();
    for (i, &r) in runs.iter().enumerate() {
        let nu = params[offsets[i]..offsets[i] + lens[i]].to_vec();
        residuals.push(model.run_residuals(r, &params[..nb], &effects, &nu));
        nuisance.push(nu);
    }
    Ok(ModelFit {
        active: active.to_vec(),
        runs: runs.to_vec(),
        covariance: f.covariance.view((0, 0), (n_phys, n_phys)).into_owned(),
        n_nuisance: params.len() - n_phys,
        params: params[..n_phys].to_vec(),
        n_baseline: nb,
        n_obs,
        sse: f.sse(),
        residuals,
        nuisance,
    })
}

/// The two residual vectors of one run used last, keyed by the physics and
/// the run's own nuisance. The fit's Jacobian takes the nuisance columns
/// first (`fit::nonlinear_least_squares_scaled` goes from the last parameter
/// down): a column of another run's nuisance finds this run's centre here, so
/// each run is integrated once per physics parameter and once for its own
/// nuisance, not once per parameter of the whole fit. Exact: a hit returns
/// the very vector a recomputation would give.
#[derive(Default)]
struct RunMemo {
    entries: Vec<(Vec<f64>, Vec<f64>)>,
}

impl RunMemo {
    fn residuals(
        &mut self,
        physics: &[f64],
        nuisance: &[f64],
        compute: impl FnOnce() -> Vec<f64>,
    ) -> &[f64] {
        let key: Vec<f64> = physics.iter().chain(nuisance).copied().collect();
        let same = |k: &[f64]| k.iter().zip(&key).all(|(a, b)| a.to_bits() == b.to_bits());
        match self.entries.iter().position(|(k, _)| same(k)) {
            // Most recently used last.
            Some(i) => {
                let e = self.entries.remove(i);
                self.entries.push(e);
            }
            None => {
                if self.entries.len() == 2 {
                    self.entries.remove(0);
                }
                self.entries.push((key, compute()));
            }
        }
        &self.entries.last().expect("just pushed").1
    }
}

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
pub struct SpeedBin {
    pub speed_low: f64,
    pub speed_high: f64,
    pub n: usize,
    pub mean_residual: f64,
}

pub fn residual_tests(residuals: &[Vec<f64>], speeds: &[Vec<f64>], n_bins: usize) -> ResidualTests {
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

/// p-value of the nested F-test of `small` against `big` (one or more extra parameters).
pub fn nested_f_p(small: &ModelFit, big: &ModelFit) -> f64 {
    let q = big.n_params().saturating_sub(small.n_params()).max(1);
    crate::fit::f_test_p(small.sse, big.sse, q, big.dof().max(1))
}

/// How one candidate fared against a reference model.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    pub effect: Effect,
    pub value: Option<f64>,
    pub ci95: Option<[f64; 2]>,
    pub delta_aicc: Option<f64>,
    pub p_value: Option<f64>,
    pub sign_stable: Option<bool>,
    pub passed: bool,
    /// Why it failed or could not be fitted.
    pub note: String,
}

/// Everything the engine found.
#[derive(Debug, Clone)]
pub struct TraceDiagnosis {
    pub baseline: ModelFit,
    pub baseline_tests: ResidualTests,
    pub trials: Vec<Trial>,
    pub extended: ModelFit,
    pub extended_tests: ResidualTests,
    pub diagnosis: Diagnosis,
}

fn trial(
    model: &dyn TraceModel,
    reference: &ModelFit,
    c: usize,
    cands: &[Candidate],
) -> (Trial, Option<ModelFit>) {
    let mut active = reference.active.clone();
    active.push(c);
    let effect = cands[c].effect;
    let fail = |note: String| Trial {
        effect,
        value: None,
        ci95: None,
        delta_aicc: None,
        p_value: None,
        sign_stable: None,
        passed: false,
        note,
    };
    let big = match fit_inner(model, &active, &reference.runs, Some(&reference.params)) {
        Ok(f) => f,
        Err(e) => {
            return (
                fail(format!("cannot be identified from these data: {e}")),
                None,
            )
        }
    };
    let i = big.index_of(c).expect("active");
    let value = big.params[i];
    let delta = big.aicc() - reference.aicc();
    let p = nested_f_p(reference, &big);
    let sign_stable = if reference.runs.len() >= 3 {
        let stable = reference.runs.iter().all(|&left| {
            let rest: Vec<usize> = reference
                .runs
                .iter()
                .copied()
                .filter(|&r| r != left)
                .collect();
            match fit_inner(model, &active, &rest, Some(&big.params)) {
                Ok(f) => f.params[i].signum() == value.signum(),
                Err(_) => false,
            }
        });
        Some(stable)
    } else {
        None
    };
    let passed = delta < 0.0 && p < F_TEST_ALPHA && sign_stable != Some(false);
    let note = if passed {
        "kept".to_string()
    } else if delta >= 0.0 {
        "AICc does not fall".to_string()
    } else if p >= F_TEST_ALPHA {
        format!("F-test p = {p:.2e} ≥ {F_TEST_ALPHA}")
    } else {
        "its sign flips when a run is left out".to_string()
    };
    (
        Trial {
            effect,
            value: Some(value),
            ci95: Some(big.ci95(i)),
            delta_aicc: Some(delta),
            p_value: Some(p),
            sign_stable,
            passed,
            note,
        },
        Some(big),
    )
}

fn excludes_zero(ci: [f64; 2]) -> bool {
    ci[0] > 0.0 || ci[1] < 0.0
}

/// Leave each run out, fit the rest, predict the held-out run from its own
/// start; pooled RMSE. `None` with fewer than two runs.
pub fn heldout_rmse(
    model: &dyn TraceModel,
    active: &[usize],
    runs: &[usize],
    start: &[f64],
) -> Option<f64> {
    if runs.len() < 2 {
        return None;
    }
    let cands = model.candidates();
    let (mut sse, mut n) = (0.0, 0usize);
    for &left in runs {
        let rest: Vec<usize> = runs.iter().copied().filter(|&r| r != left).collect();
        let f = fit_inner(model, active, &rest, Some(start)).ok()?;
        let nu = fit_nuisance(model, active, left, &f.params).ok()?;
        let effects = f.effects(&cands);
        let r = model.run_residuals(left, f.baseline(), &effects, &nu);
        sse += r.iter().map(|e| e * e).sum::<f64>();
        n += r.len();
    }
    Some((sse / n as f64).sqrt())
}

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
pub fn whiten_in_place(e: &mut [f64], rho: f64) {
    for i in (1..e.len()).rev() {
        e[i] -= rho * e[i - 1];
    }
    if let Some(first) = e.first_mut() {
        *first *= (1.0 - rho * rho).sqrt();
    }
}

/// Prais–Winsten transform of one run's residuals.
pub fn whiten(e: &[f64], rho: f64) -> Vec<f64> {
    let mut out = e.to_vec();
    whiten_in_place(&mut out, rho);
    out
}

/// Lag-1 correlation within each group (a run, an arc), pooled, with the
/// estimator's small-sample bias −(1 + 3ρ)/n (n the mean group length, at
/// least 2) added back; unclamped. `None` without a pair of samples.
pub fn lag1_bias_corrected(groups: &[&[f64]]) -> Option<f64> {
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
}

/// Below this lag-1 correlation the residuals are taken as white.
pub const RHO_MIN: f64 = 0.05;

/// The lag-1 correlation of the noise: the least that the baseline or any
/// single candidate leaves (a missing effect must not pass for correlated
/// noise), with the estimator's small-sample bias −(1 + 3ρ)/n per run added
/// back; clamped to [0, 0.95]. 0 when the runs hold single observations.
pub fn noise_rho(model: &dyn TraceModel, pool: &[usize]) -> f64 {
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

/// Run the whole diagnosis. `allowed` restricts the candidates (indices into
/// `candidates()`); `None` tries every candidate the model offers. The noise
/// is first read ([`noise_rho`]); correlated noise is whitened.
pub fn diagnose(
    model: &dyn TraceModel,
    allowed: Option<&[usize]>,
) -> Result<TraceDiagnosis, FitError> {
    let pool: Vec<usize> = allowed
        .map(|a| a.to_vec())
        .unwrap_or_else(|| (0..model.candidates().len()).collect());
    let rho = noise_rho(model, &pool);
    let mut out = if rho > RHO_MIN {
        diagnose_with(&Whitened { inner: model, rho }, allowed)?
    } else {
        diagnose_with(model, allowed)?
    };
    let rho = if rho > RHO_MIN { rho } else { 0.0 };
    out.diagnosis.noise = Some(crate::diagnose::NoiseModel {
        model: if rho > 0.0 { "ar1" } else { "white" }.into(),
        rho,
    });
    // The smallest size of each candidate not named that this data would
    // have named with 90 % power, given the extended model.
    let whitened = Whitened { inner: model, rho };
    let m: &dyn TraceModel = if rho > 0.0 { &whitened } else { model };
    let cands = model.candidates();
    let runs: Vec<usize> = (0..model.n_runs()).collect();
    let named: Vec<Effect> = out.diagnosis.effects.iter().map(|e| e.effect).collect();
    for &c in &pool {
        if named.contains(&cands[c].effect) || out.extended.active.contains(&c) {
            continue;
        }
        let mut active = out.extended.active.clone();
        active.push(c);
        if let Ok(f) = fit_inner(m, &active, &runs, Some(&out.extended.params)) {
            if let Some(i) = f.index_of(c) {
                let dof = f.dof().max(1) as f64;
                let min = (t_quantile(dof, 1.0 - F_TEST_ALPHA) + 1.2815515655446004) * f.std_err(i);
                out.diagnosis.detectable.push(crate::diagnose::Detectable {
                    effect: cands[c].effect,
                    min_value: min,
                    unit: cands[c].unit.into(),
                });
            }
        }
    }
    Ok(out)
}

fn diagnose_with(
    model: &dyn TraceModel,
    allowed: Option<&[usize]>,
) -> Result<TraceDiagnosis, FitError> {
    let cands = model.candidates();
    let runs: Vec<usize> = (0..model.n_runs()).collect();
    let speeds: Vec<Vec<f64>> = runs.iter().map(|&r| model.run_speed(r)).collect();
    let baseline = fit(model, &[], &runs)?;
    let baseline_tests = residual_tests(&baseline.residuals, &speeds, 5);
    let pool: Vec<usize> = allowed
        .map(|a| a.to_vec())
        .unwrap_or_else(|| (0..cands.len()).collect());

    // Each candidate alone against the baseline (reported as `trials`).
    let first: Vec<(Trial, Option<ModelFit>)> = pool
        .iter()
        .map(|&c| trial(model, &baseline, c, &cands))
        .collect();
    let trials: Vec<Trial> = first.iter().map(|(t, _)| t.clone()).collect();
    let mut first = Some(first);

    // Forward selection. At each step every remaining candidate is tried
    // against the current model; two that each pass but of which neither
    // keeps an interval excluding zero when fitted together (or whose joint
    // fit is singular) are undecidable at that step and neither is taken.
    // The undecidable pairs reported are those of the last step: a pair that
    // only mimicked a stronger effect stops passing once that one is in.
    let mut current = baseline.clone();
    let mut remaining = pool.clone();
    let mut found = Vec::new();
    let mut undecidable: Vec<Undecidable>;
    loop {
        // The first step is against the baseline: its trials are already made.
        let tried: Vec<(usize, (Trial, Option<ModelFit>))> = match first.take() {
            Some(f) => pool.iter().copied().zip(f).collect(),
            None => remaining
                .iter()
                .map(|&c| (c, trial(model, &current, c, &cands)))
                .collect(),
        };
        let passing: Vec<(usize, Trial, ModelFit)> = tried
            .into_iter()
            .filter_map(|(c, tf)| match tf {
                (t, Some(f)) if t.passed => Some((c, t, f)),
                _ => None,
            })
            .collect();
        undecidable = Vec::new();
        let mut blocked: Vec<usize> = Vec::new();
        for (i, (a, _, _)) in passing.iter().enumerate() {
            for (b, _, _) in &passing[i + 1..] {
                let mut active = current.active.clone();
                active.extend([*a, *b]);
                if let Some(why) = inseparable(model, &active, &runs, &current.params, *a, *b) {
                    undecidable.push(Undecidable {
                        effects: vec![cands[*a].effect, cands[*b].effect],
                        why,
                    });
                    blocked.extend([*a, *b]);
                }
            }
        }
        let best = passing
            .into_iter()
            .filter(|(c, _, _)| !blocked.contains(c))
            .min_by(|x, y| x.2.aicc().total_cmp(&y.2.aicc()));
        match best {
            Some((c, t, f)) => {
                found.push(t);
                remaining.retain(|&r| r != c);
                current = f;
            }
            None => break,
        }
    }
    let extended = current;
    let extended_tests = residual_tests(&extended.residuals, &speeds, 5);
    let effects: Vec<FoundEffect> = extended
        .active
        .iter()
        .map(|&c| {
            let i = extended.index_of(c).unwrap();
            let t = found
                .iter()
                .find(|t| t.effect == cands[c].effect)
                .expect("selected");
            FoundEffect {
                effect: cands[c].effect,
                value: extended.params[i],
                unit: cands[c].unit.into(),
                ci95: Some(extended.ci95(i)),
                delta_aicc: t.delta_aicc.unwrap_or(0.0),
                p_value: t.p_value.unwrap_or(1.0),
                from_deg: None,
                from_m: None,
                to_m: None,
            }
        })
        .collect();
    let held_base = heldout_rmse(model, &[], &runs, &baseline.params);
    let held_ext = if extended.active.is_empty() {
        held_base
    } else {
        heldout_rmse(model, &extended.active, &runs, &extended.params)
    };
    let diagnosis = Diagnosis {
        baseline: FitSummary {
            terms: model.baseline_terms(),
            rmse: baseline.rmse(),
            aicc: baseline.aicc(),
        },
        effects,
        undecidable,
        extended: FitSummary {
            terms: model
                .baseline_terms()
                .into_iter()
                .chain(
                    extended
                        .active
                        .iter()
                        .map(|&c| effect_name(cands[c].effect)),
                )
                .collect(),
            rmse: extended.rmse(),
            aicc: extended.aicc(),
        },
        heldout: Heldout {
            baseline_rmse: held_base.unwrap_or(f64::NAN),
            extended_rmse: held_ext.unwrap_or(f64::NAN),
            scheme: if held_base.is_some() {
                "leave one run out; the held-out run is predicted from its own start".into()
            } else {
                "not available: a single run".into()
            },
        },
        detectable: vec![],
        noise: None,
    };
    Ok(TraceDiagnosis {
        baseline,
        baseline_tests,
        trials,
        extended,
        extended_tests,
        diagnosis,
    })
}

/// Why candidates `a` and `b`, fitted together with the rest of `active`,
/// cannot be told apart; `None` when at least one keeps an interval
/// excluding zero.
fn inseparable(
    model: &dyn TraceModel,
    active: &[usize],
    runs: &[usize],
    start: &[f64],
    a: usize,
    b: usize,
) -> Option<String> {
    match fit_inner(model, active, runs, Some(start)) {
        Err(_) => {
            Some("fitted together their effects are indistinguishable (singular joint fit)".into())
        }
        Ok(j) => {
            let (ia, ib) = (j.index_of(a)?, j.index_of(b)?);
            if !excludes_zero(j.ci95(ia)) && !excludes_zero(j.ci95(ib)) {
                let corr = j.covariance[(ia, ib)] / (j.std_err(ia) * j.std_err(ib));
                Some(format!(
                    "each explains the data alone, but fitted together neither interval excludes zero (correlation {corr:.3})"
                ))
            } else {
                None
            }
        }
    }
}

/// The contract's name of an effect.
pub fn effect_name(e: Effect) -> String {
    serde_json::to_value(e)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_test_and_durbin_watson_by_hand() {
        // Alternating signs: the most runs possible, DW near 4, r₁ near −1.
        let r = vec![vec![1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0]];
        let s = vec![vec![0.0; 8]];
        let t = residual_tests(&r, &s, 2);
        // n+ = n− = 4: μ = 2·16/8 + 1 = 5, σ² = 2·16·(32 − 8)/(64·7) = 1.714; R = 8 → z = 2.291.
        assert!((t.runs_test_z - 2.2913).abs() < 1e-3, "{}", t.runs_test_z);
        // DW = Σ(Δe)²/Σe² = 7·4/8 = 3.5.
        assert!((t.durbin_watson - 3.5).abs() < 1e-12);
        // r₁ = Σ e_t e_{t−1}/Σe² = −7/8.
        assert!((t.lag1_autocorrelation + 0.875).abs() < 1e-12);
        assert_eq!(t.bins.len(), 2);
    }
}

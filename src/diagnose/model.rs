//! A trace model (the [`TraceModel`] a rig implements) and its integrated
//! fit: shared physics, active candidates, per-run nuisance parameters.

use super::Effect;
use crate::fit::{aicc, nonlinear_least_squares_scaled, t_quantile, FitError, LEVEL};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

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
pub(crate) fn effect_value(effects: &[(Effect, f64)], effect: Effect) -> f64 {
    effects
        .iter()
        .filter(|(e, _)| *e == effect)
        .map(|(_, v)| *v)
        .sum()
}

/// The three [`TraceModel`] methods of a model of speed traces held in
/// `self.runs`: one run per trace, whose one nuisance is its start value
/// (v₀ or ω₀), scaled by its size.
macro_rules! start_value_nuisance {
    () => {
        fn n_runs(&self) -> usize {
            self.runs.len()
        }
        fn nuisance_start(&self, run: usize) -> Vec<f64> {
            vec![self.runs[run].value[0]]
        }
        fn nuisance_scales(&self, run: usize) -> Vec<f64> {
            vec![self.runs[run].value[0].abs().max(1.0)]
        }
    };
}
pub(crate) use start_value_nuisance;

/// A family of trace models: baseline plus candidate extensions.
pub trait TraceModel: Sync {
    /// Names of the baseline parameters.
    fn baseline_terms(&self) -> Vec<String>;
    /// Starting values of the baseline parameters.
    fn baseline_start(&self) -> Vec<f64>;
    /// Typical sizes of the baseline parameters (for the fit's steps).
    fn baseline_scales(&self) -> Vec<f64>;
    /// The candidate effects this model can add.
    fn candidates(&self) -> Vec<Candidate>;
    /// Number of runs (each with its own nuisance parameters).
    fn n_runs(&self) -> usize;
    /// Starting values of run `run`'s nuisance parameters.
    fn nuisance_start(&self, run: usize) -> Vec<f64>;
    /// Typical sizes of run `run`'s nuisance parameters.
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
    /// The groups of `runs` that the held-out check and the sign-stability
    /// test leave out together: by default each run alone (leave one out).
    fn folds(&self, runs: &[usize]) -> Vec<Vec<usize>> {
        runs.iter().map(|&r| vec![r]).collect()
    }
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
    /// The fit's Jacobian at the estimate, every parameter (nuisance
    /// included), rows in the order of `residuals` (run after run).
    pub jacobian: DMatrix<f64>,
}

impl ModelFit {
    /// All fitted parameters, nuisance included.
    pub fn n_params(&self) -> usize {
        self.params.len() + self.n_nuisance
    }
    /// Residual degrees of freedom, n − p.
    pub fn dof(&self) -> usize {
        self.n_obs.saturating_sub(self.n_params())
    }
    /// Root-mean-square residual.
    pub(crate) fn rmse(&self) -> f64 {
        (self.sse / self.n_obs as f64).sqrt()
    }
    /// The small-sample Akaike criterion of the fit.
    pub(crate) fn aicc(&self) -> f64 {
        aicc(self.sse, self.n_obs, self.n_params())
    }
    /// The baseline parameters (the first of `params`).
    pub fn baseline(&self) -> &[f64] {
        &self.params[..self.n_baseline]
    }
    /// Standard error of parameter `i`.
    pub fn std_err(&self, i: usize) -> f64 {
        self.covariance[(i, i)].max(0.0).sqrt()
    }
    /// Parameter `i` as an estimate with the fit's degrees of freedom.
    pub fn estimate(&self, i: usize) -> crate::fit::Estimate {
        crate::fit::Estimate {
            value: self.params[i],
            std_err: self.std_err(i),
            dof: self.dof() as f64,
        }
    }
    /// 95 % Student-t interval of parameter `i`.
    pub fn ci95(&self, i: usize) -> [f64; 2] {
        let h = t_quantile(self.dof().max(1) as f64, LEVEL) * self.std_err(i);
        [self.params[i] - h, self.params[i] + h]
    }
    /// The active effects with their fitted values.
    pub fn effects(&self, candidates: &[Candidate]) -> Vec<(Effect, f64)> {
        self.active
            .iter()
            .enumerate()
            .map(|(k, &c)| (candidates[c].effect, self.params[self.n_baseline + k]))
            .collect()
    }
    /// Index in `params` of candidate `c`, if active.
    pub(crate) fn index_of(&self, c: usize) -> Option<usize> {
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

/// [`fit`] started from `start` (the physics of a fit nearby).
pub(crate) fn fit_from(
    model: &dyn TraceModel,
    active: &[usize],
    runs: &[usize],
    start: &[f64],
) -> Result<ModelFit, FitError> {
    fit_inner(model, active, runs, Some(start))
}

/// Fit only the nuisance of one run with the physics held at `physics`
/// (baseline + active effects): how a held-out run is predicted from its start.
pub(crate) fn fit_nuisance(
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

pub(super) fn fit_inner(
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
        // The runs are independent: integrated in parallel, joined in order
        // (the same vector as one after the other, bit for bit).
        let parts: Vec<Vec<f64>> = memo
            .par_iter_mut()
            .enumerate()
            .map(|(i, m)| {
                let nu = &b[offsets[i]..offsets[i] + lens[i]];
                m.residuals(&b[..n_phys], nu, || {
                    model.run_residuals(runs[i], &b[..nb], &effects, nu)
                })
                .to_vec()
            })
            .collect();
        let mut all = Vec::with_capacity(n_obs);
        for p in &parts {
            all.extend_from_slice(p);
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
        jacobian: f.jacobian,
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

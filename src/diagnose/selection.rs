//! Selection of the candidates of a trace model: each tried as a nested
//! extension, forward selection, undecidable pairs, the held-out check.

use super::model::*;
use super::residuals::*;
use super::whiten::*;
use super::{effect_name, Effect, F_TEST_ALPHA};
use super::{Diagnosis, FitSummary, FoundEffect, Heldout, Undecidable};
use crate::fit::{t_quantile, FitError};
use serde::Serialize;

/// p-value of the nested F-test of `small` against `big` (one or more extra parameters).
pub(crate) fn nested_f_p(small: &ModelFit, big: &ModelFit) -> f64 {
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
    // The fit stops at the candidate's physical limit (its sum of squares is
    // undefined beyond): a value there is the limit, not the rig's effect.
    let limit = cands[c].limit;
    if value.abs() >= 0.999 * limit {
        return (
            fail(format!(
                "cannot be identified: the fit runs into the limit of {} ({value:.4e} at its limit {limit:e} {})",
                crate::diagnose::effect_name(effect),
                cands[c].unit
            )),
            None,
        );
    }
    let delta = big.aicc() - reference.aicc();
    let p = nested_f_p(reference, &big);
    let sign_stable = if reference.runs.len() >= 3 {
        let stable = model.folds(&reference.runs).iter().all(|left| {
            let rest: Vec<usize> = reference
                .runs
                .iter()
                .copied()
                .filter(|r| !left.contains(r))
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

/// Leave each fold of runs out ([`TraceModel::folds`]: each run alone unless
/// the model groups them), fit the rest, predict each held-out run from its
/// own start; pooled RMSE. `None` with fewer than two runs.
pub(crate) fn heldout_rmse(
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
    for fold in model.folds(runs) {
        let rest: Vec<usize> = runs.iter().copied().filter(|r| !fold.contains(r)).collect();
        let f = fit_inner(model, active, &rest, Some(start)).ok()?;
        let effects = f.effects(&cands);
        for &left in &fold {
            let nu = fit_nuisance(model, active, left, &f.params).ok()?;
            let r = model.run_residuals(left, f.baseline(), &effects, &nu);
            sse += r.iter().map(|e| e * e).sum::<f64>();
            n += r.len();
        }
    }
    Some((sse / n as f64).sqrt())
}

/// Run the whole diagnosis. `allowed` restricts the candidates (indices into
/// `candidates()`); `None` tries every candidate the model offers. The noise
/// is first read ([`noise_ar_white`]: AR(1) with a white share, through the fit's projection); correlated noise is whitened.
pub fn diagnose(
    model: &dyn TraceModel,
    allowed: Option<&[usize]>,
) -> Result<TraceDiagnosis, FitError> {
    let pool: Vec<usize> = allowed
        .map(|a| a.to_vec())
        .unwrap_or_else(|| (0..model.candidates().len()).collect());
    let (rho, white) = noise_ar_white(model, &pool);
    // White where the noise's lag-1 correlation, (1 − w)·ρ, is below RHO_MIN.
    let (rho, white) = if (1.0 - white) * rho > RHO_MIN {
        (rho, white)
    } else {
        (0.0, 0.0)
    };
    let whitened = Whitened {
        inner: model,
        rho,
        white,
    };
    let mut out = if rho > 0.0 {
        diagnose_with(&whitened, allowed)?
    } else {
        diagnose_with(model, allowed)?
    };
    out.diagnosis.noise = Some(crate::diagnose::NoiseModel {
        model: match (rho > 0.0, white > 0.0) {
            (false, _) => "white",
            (true, false) => "ar1",
            (true, true) => "ar1+white",
        }
        .into(),
        rho,
        white_share: (white > 0.0).then_some(white),
    });
    // The smallest size of each candidate not named that this data would
    // have named with 90 % power, given the extended model.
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
        let blocked;
        (undecidable, blocked) = undecidable_pairs(model, &current, &passing, &runs, &cands);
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
    let effects = found_effects(&extended, &found, &cands);
    let diagnosis = verdict(model, &baseline, &extended, effects, undecidable, &cands);
    Ok(TraceDiagnosis {
        baseline,
        baseline_tests,
        trials,
        extended,
        extended_tests,
        diagnosis,
    })
}

/// The pairs of passing candidates that fitted together cannot be told
/// apart, and the candidates they block.
fn undecidable_pairs(
    model: &dyn TraceModel,
    current: &ModelFit,
    passing: &[(usize, Trial, ModelFit)],
    runs: &[usize],
    cands: &[Candidate],
) -> (Vec<Undecidable>, Vec<usize>) {
    let mut undecidable = Vec::new();
    let mut blocked: Vec<usize> = Vec::new();
    for (i, (a, _, _)) in passing.iter().enumerate() {
        for (b, _, _) in &passing[i + 1..] {
            let mut active = current.active.clone();
            active.extend([*a, *b]);
            if let Some(why) = inseparable(model, &active, runs, &current.params, *a, *b) {
                undecidable.push(Undecidable {
                    effects: vec![cands[*a].effect, cands[*b].effect],
                    why,
                });
                blocked.extend([*a, *b]);
            }
        }
    }
    (undecidable, blocked)
}

/// The extended fit's effects, each with the trial that kept it.
fn found_effects(extended: &ModelFit, found: &[Trial], cands: &[Candidate]) -> Vec<FoundEffect> {
    extended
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
        .collect()
}

/// The contract's diagnosis block of a trace model's baseline and extended
/// fits, held out by leaving one run out.
fn verdict(
    model: &dyn TraceModel,
    baseline: &ModelFit,
    extended: &ModelFit,
    effects: Vec<FoundEffect>,
    undecidable: Vec<Undecidable>,
    cands: &[Candidate],
) -> Diagnosis {
    let runs: Vec<usize> = (0..model.n_runs()).collect();
    let held_base = heldout_rmse(model, &[], &runs, &baseline.params);
    let held_ext = if extended.active.is_empty() {
        held_base
    } else {
        heldout_rmse(model, &extended.active, &runs, &extended.params)
    };
    Diagnosis {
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
    }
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

//! The road-load reduction: the noise read, C_rr against CdA judged, η fitted
//! where the logs coast, the trace diagnosis run on the model that can be
//! identified, and the assumed values (mass, air density, and C_rr or η when
//! held) carried into every interval by refitting with each moved by its
//! standard uncertainty, so that the output says which of them cancel in a
//! configuration's difference and which do not.

use super::{
    separability, Held, RoadLoadData, RoadVehicle, Separability, COAST_W, MIN_COAST_SAMPLES,
};
use crate::diagnose::{diagnose, Effect, TraceDiagnosis, TraceModel, Undecidable, Whitened};
use crate::diagnose::{fit, fit_from};
use crate::fit::{welch_satterthwaite, Estimate, FitError};
use crate::render::with_interval;
use serde::Serialize;

/// A value the fit does not determine: where it comes from and its standard uncertainty.
#[derive(Debug, Clone, Serialize)]
pub struct Assumed {
    pub key: &'static str,
    pub value: f64,
    pub std_uncertainty: f64,
    pub source: String,
}

/// What the user (or the sheet) supplies.
#[derive(Debug, Clone)]
pub struct Assumptions {
    pub mass: Assumed,
    /// m_eff − m, kg (part of the mass's assumption).
    pub rotating_kg: f64,
    pub air_density: Assumed,
    /// C_rr used when the runs cannot separate it.
    pub rolling: Assumed,
    /// η used when the logs do not coast enough to fit it.
    pub efficiency: Assumed,
}

/// How much one assumed value moves a result (its standard uncertainty's effect).
#[derive(Debug, Clone, Serialize)]
pub struct Contribution {
    pub key: &'static str,
    /// Standard uncertainty it adds to the first configuration's drag area, m².
    pub drag_area: f64,
    /// The largest it adds to a difference against the first, m² (None with one configuration).
    pub difference: Option<f64>,
    /// Whether it cancels in the differences (adds under a tenth of what it adds to a drag area).
    pub cancels: Option<bool>,
}

/// The whole reduction.
#[derive(Debug, Clone)]
pub struct Reduction {
    /// Whether the intervals are the cluster-robust ones (laps as clusters).
    pub robust_intervals: bool,
    pub separability: Separability,
    pub efficiency_fitted: bool,
    pub efficiency_reason: String,
    pub model: RoadLoadData,
    pub diagnosis: TraceDiagnosis,
    pub rolling: Estimate,
    pub drag_areas: Vec<Estimate>,
    pub efficiency: Estimate,
    /// Drag area of each configuration minus the first's.
    pub differences: Vec<Estimate>,
    pub contributions: Vec<Contribution>,
    pub assumptions: Vec<Assumed>,
}

/// The limits a fitted drive efficiency's interval must lie in, and its
/// largest half-width, for η to count as pinned.
const ETA_PINNED_LO: f64 = 0.3;
const ETA_PINNED_HI: f64 = 1.05;
const ETA_PINNED_HALF_WIDTH: f64 = 0.1;

fn pinned_efficiency(e: &Estimate) -> bool {
    let [lo, hi] = e.ci95();
    lo > ETA_PINNED_LO && hi <= ETA_PINNED_HI && e.half_width() <= ETA_PINNED_HALF_WIDTH
}

/// Reduce the arcs of `data` (its `rolling` and `efficiency` are decided here).
pub fn reduce(data: &RoadLoadData, a: &Assumptions) -> Result<Reduction, FitError> {
    let vehicle = RoadVehicle {
        mass_kg: a.mass.value,
        rotating_kg: a.rotating_kg,
        air_density: a.air_density.value,
    };
    let held = data.with(
        Held::At(a.rolling.value),
        Held::At(a.efficiency.value),
        vehicle,
    );
    if held.arcs.is_empty() {
        return Err(FitError::TooFew {
            what: "road-load fit".into(),
            n: 0,
            p: 1,
            need: 1,
        });
    }
    let mut held = held;
    let rho = crate::diagnose::noise_rho(&held, &[]);
    // Start speeds profiled under the noise the diagnosis will whiten for.
    held.profile_rho = if rho > crate::diagnose::RHO_MIN {
        rho
    } else {
        0.0
    };
    let coasting = held.coasting_samples();
    let (efficiency, efficiency_reason) = if coasting < MIN_COAST_SAMPLES {
        (
            Held::At(a.efficiency.value),
            format!(
                "{coasting} samples coast (below {COAST_W} W; {MIN_COAST_SAMPLES} needed): η held at {} ({})",
                a.efficiency.value, a.efficiency.source
            ),
        )
    } else {
        let trial = held.with(Held::At(a.rolling.value), Held::Free, vehicle);
        let runs: Vec<usize> = (0..trial.n_runs()).collect();
        match fit(&Whitened {
            inner: &trial,
            rho,
            white: 0.0,
        }, &[], &runs) {
            Ok(f) if pinned_efficiency(&f.estimate(trial.eta_index().expect("free"))) => (
                Held::Free,
                format!("{coasting} samples coast: η fitted (the coasting pins the road load absolutely)"),
            ),
            Ok(f) => {
                let e = f.estimate(trial.eta_index().expect("free"));
                (
                    Held::At(a.efficiency.value),
                    format!(
                        "{coasting} samples coast, but η is not pinned ({}): held at {} ({})",
                        with_interval(e.value, Some(e.ci95()), 4),
                        a.efficiency.value,
                        a.efficiency.source
                    ),
                )
            }
            Err(e) => (
                Held::At(a.efficiency.value),
                format!("the fit with η free fails ({e}): held at {}", a.efficiency.value),
            ),
        }
    };
    let e = match reduce_with(&held, a, vehicle, rho, efficiency, efficiency_reason)? {
        Reduced::Done(r) => return Ok(*r),
        Reduced::EfficiencyNotPinned(e) => e,
    };
    // η was pinned by the fit with C_rr held and no effect, but the final
    // model (C_rr free where separable, the effects found) moves it out of
    // its limits: held as where it is not pinned, and said.
    let reason = format!(
        "{coasting} samples coast and pin η with C_rr held, but the final fit gives η {}, outside ({ETA_PINNED_LO}, {ETA_PINNED_HI}] or wider than ±{ETA_PINNED_HALF_WIDTH}: held at {} ({})",
        with_interval(e.value, Some(e.ci95()), 4),
        a.efficiency.value,
        a.efficiency.source
    );
    match reduce_with(&held, a, vehicle, rho, Held::At(a.efficiency.value), reason)? {
        Reduced::Done(r) => Ok(*r),
        Reduced::EfficiencyNotPinned(_) => unreachable!("η is held"),
    }
}

/// What [`reduce_with`] ends in.
enum Reduced {
    Done(Box<Reduction>),
    /// η was fitted, but the final model's estimate is not pinned
    /// ([`pinned_efficiency`]); the reduction stops there (as soon as the
    /// value alone is out of its limits, before the intervals' refits).
    EfficiencyNotPinned(Estimate),
}

/// [`reduce`] with the efficiency decided (`efficiency`, and why).
fn reduce_with(
    held: &RoadLoadData,
    a: &Assumptions,
    vehicle: RoadVehicle,
    rho: f64,
    efficiency: Held,
    efficiency_reason: String,
) -> Result<Reduced, FitError> {
    let sep = separability(
        &held.with(Held::At(a.rolling.value), efficiency, vehicle),
        rho,
    );
    let rolling = if sep.separable {
        Held::Free
    } else {
        Held::At(a.rolling.value)
    };
    let model = held.with(rolling, efficiency, vehicle);
    // Where C_rr (∝ v⁰) and CdA (∝ v²) cannot be told apart, a force ∝ v
    // cannot be told from either: the candidate is undecidable, not tried.
    let out = if sep.separable {
        diagnose(&model, None)?
    } else {
        let mut out = diagnose(&model, Some(&[]))?;
        out.diagnosis.undecidable.push(Undecidable {
            effects: vec![Effect::SpeedLinear],
            why: "the runs cannot separate rolling resistance from drag area, so a resistance rising in proportion to speed cannot be told from either".into(),
        });
        out
    };
    let ext = &out.extended;
    let rho_used = out.diagnosis.noise.as_ref().map_or(0.0, |n| n.rho);
    if let Some(i) = model.eta_index() {
        let e = ext.estimate(i);
        if !(ETA_PINNED_LO..=ETA_PINNED_HI).contains(&e.value) {
            return Ok(Reduced::EfficiencyNotPinned(e));
        }
    }

    // Each assumed value moved by its standard uncertainty, the extended model refitted.
    let mut moved: Vec<(&Assumed, Vec<f64>)> = Vec::new();
    let perturbed = |key: &'static str| -> RoadLoadData {
        let mut v = vehicle;
        let (mut r, mut e) = (rolling, efficiency);
        match key {
            "mass_total" => v.mass_kg += a.mass.std_uncertainty,
            "air_density" => v.air_density += a.air_density.std_uncertainty,
            "rolling_resistance" => r = Held::At(a.rolling.value + a.rolling.std_uncertainty),
            _ => e = Held::At(a.efficiency.value + a.efficiency.std_uncertainty),
        }
        model.with(r, e, v)
    };
    let mut unknowns = vec![&a.mass, &a.air_density];
    if rolling != Held::Free {
        unknowns.push(&a.rolling);
    }
    if efficiency != Held::Free {
        unknowns.push(&a.efficiency);
    }
    let runs: Vec<usize> = (0..model.n_runs()).collect();
    for u in unknowns {
        if u.std_uncertainty <= 0.0 {
            continue;
        }
        let d = perturbed(u.key);
        let f = fit_from(
            &Whitened {
                inner: &d,
                rho: rho_used,
                white: 0.0,
            },
            &ext.active,
            &runs,
            &ext.params,
        )?;
        let delta: Vec<f64> = f
            .params
            .iter()
            .zip(&ext.params)
            .map(|(x, y)| x - y)
            .collect();
        moved.push((u, delta));
    }
    // The fit's own covariance assumes the AR(1) model; on real rides the
    // residuals are more correlated than it can say (ρ at its cap). The
    // cluster jackknife (laps as clusters) holds whatever the correlation
    // within a lap; the wider of the two is used.
    let (cov, dof, robust) = match robust_covariance(&model, rho_used, ext) {
        Some((v, g)) if (0..v.nrows()).all(|i| v[(i, i)].is_finite()) => {
            let wider = (0..v.nrows()).any(|i| v[(i, i)] > ext.covariance[(i, i)]);
            if wider {
                (v, (g - 1) as f64, true)
            } else {
                (ext.covariance.clone(), ext.dof() as f64, false)
            }
        }
        _ => (ext.covariance.clone(), ext.dof() as f64, false),
    };
    let stat = |i: usize| Estimate {
        value: ext.params[i],
        std_err: cov[(i, i)].max(0.0).sqrt(),
        dof,
    };
    let total = |i: usize, stat: Estimate| -> Estimate {
        let mut parts = vec![(stat.std_err, stat.dof)];
        parts.extend(moved.iter().map(|(_, d)| (d[i].abs(), f64::INFINITY)));
        Estimate {
            value: stat.value,
            std_err: parts.iter().map(|(u, _)| u * u).sum::<f64>().sqrt(),
            dof: welch_satterthwaite(&parts),
        }
    };
    let drag_areas: Vec<Estimate> = (0..model.configs)
        .map(|k| {
            let i = model.cda_index(k);
            total(i, stat(i))
        })
        .collect();
    let i0 = model.cda_index(0);
    let differences: Vec<Estimate> = (1..model.configs)
        .map(|k| {
            let i = model.cda_index(k);
            let c = &cov;
            let stat = (c[(i, i)] + c[(i0, i0)] - 2.0 * c[(i, i0)]).max(0.0).sqrt();
            let mut parts = vec![(stat, dof)];
            parts.extend(
                moved
                    .iter()
                    .map(|(_, d)| ((d[i] - d[i0]).abs(), f64::INFINITY)),
            );
            Estimate {
                value: ext.params[i] - ext.params[i0],
                std_err: parts.iter().map(|(u, _)| u * u).sum::<f64>().sqrt(),
                dof: welch_satterthwaite(&parts),
            }
        })
        .collect();
    let contributions = moved
        .iter()
        .map(|(u, d)| {
            let diff = (1..model.configs)
                .map(|k| (d[model.cda_index(k)] - d[i0]).abs())
                .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
            Contribution {
                key: u.key,
                drag_area: d[i0].abs(),
                difference: diff,
                cancels: diff.map(|x| x < 0.1 * d[i0].abs()),
            }
        })
        .collect();
    let assumed_estimate = |x: &Assumed| Estimate {
        value: x.value,
        std_err: x.std_uncertainty,
        dof: f64::INFINITY,
    };
    let rolling_est = match model.crr_index() {
        Some(i) => total(i, stat(i)),
        None => assumed_estimate(&a.rolling),
    };
    let efficiency_est = match model.eta_index() {
        Some(i) => total(i, stat(i)),
        None => assumed_estimate(&a.efficiency),
    };
    let reduction = Reduction {
        robust_intervals: robust,
        separability: sep,
        efficiency_fitted: efficiency == Held::Free,
        efficiency_reason,
        diagnosis: out,
        rolling: rolling_est,
        drag_areas,
        efficiency: efficiency_est,
        differences,
        contributions,
        assumptions: vec![
            a.mass.clone(),
            a.air_density.clone(),
            a.rolling.clone(),
            a.efficiency.clone(),
        ],
        model,
    };
    if reduction.efficiency_fitted && !pinned_efficiency(&reduction.efficiency) {
        return Ok(Reduced::EfficiencyNotPinned(reduction.efficiency));
    }
    Ok(Reduced::Done(Box::new(reduction)))
}

/// Fewest clusters for a cluster-robust covariance.
pub const MIN_CLUSTERS: usize = 5;
/// Most groups the jackknife deletes (clusters dealt into groups beyond).
pub const MAX_JACKKNIFE_GROUPS: usize = 20;

/// The cluster-robust covariance of the extended fit's physics by the
/// delete-a-group jackknife: laps (within a file) are the clusters, an arc
/// alone where there are no laps; at most [`MAX_JACKKNIFE_GROUPS`] groups of
/// clusters (dealt round-robin), each left out in turn and the fit repeated (from
/// the full fit): V = (G − 1)/G·Σ_g (θ₋g − θ̄)(θ₋g − θ̄)ᵀ (the CR3
/// jackknife; Cameron & Miller 2015, it holds whatever the correlation
/// within a lap and, unlike the sandwich, is not biased low with few
/// clusters). With the number of groups G; None below [`MIN_CLUSTERS`].
pub fn robust_covariance(
    model: &RoadLoadData,
    rho: f64,
    ext: &crate::diagnose::ModelFit,
) -> Option<(nalgebra::DMatrix<f64>, usize)> {
    let w = Whitened {
        inner: model,
        rho,
        white: 0.0,
    };
    let n_arcs = model.arcs.len();
    let mut keys: Vec<(usize, usize, usize)> = Vec::new();
    let cluster: Vec<usize> = (0..n_arcs)
        .map(|k| {
            let a = &model.arcs[k];
            let key = if a.lap > 0 {
                (a.file, a.lap, usize::MAX)
            } else {
                (a.file, 0, k)
            };
            keys.iter().position(|x| *x == key).unwrap_or_else(|| {
                keys.push(key);
                keys.len() - 1
            })
        })
        .collect();
    let clusters = keys.len();
    if clusters < MIN_CLUSTERS {
        return None;
    }
    let g = clusters.min(MAX_JACKKNIFE_GROUPS);
    // Clusters dealt round-robin into the groups, so that leaving a group out
    // never leaves a configuration without arcs (refused where it would).
    let group = |c: usize| c % g;
    let p = ext.params.len();
    let mut thetas: Vec<Vec<f64>> = Vec::with_capacity(g);
    for left in 0..g {
        let runs: Vec<usize> = (0..n_arcs).filter(|&k| group(cluster[k]) != left).collect();
        if (0..model.configs).any(|c| !runs.iter().any(|&k| model.arcs[k].config == c)) {
            return None;
        }
        let f = fit_from(&w, &ext.active, &runs, &ext.params).ok()?;
        thetas.push(f.params);
    }
    let mean: Vec<f64> = (0..p)
        .map(|i| thetas.iter().map(|t| t[i]).sum::<f64>() / g as f64)
        .collect();
    let mut v = nalgebra::DMatrix::zeros(p, p);
    for t in &thetas {
        for i in 0..p {
            for j in 0..p {
                v[(i, j)] += (t[i] - mean[i]) * (t[j] - mean[j]);
            }
        }
    }
    Some((v * ((g as f64 - 1.0) / g as f64), g))
}

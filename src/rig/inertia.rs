//! Wheel inertia by the falling mass (report section C.4, appendix 5).
//!
//! A mass m on a string wound at radius r falls S in t from rest:
//! a = 2S/t², α = a/r. On the mass m·g − T = m·a; on the wheel
//! T·r = I·α + τ_f, with τ_f the rig's friction moment (bearings, string).
//!
//! - Report's per-drop formula (τ_f = 0): **I = m·(g/a − 1)·r²**.
//! - Per mass and overall: mean with a Student-t 95 % interval, t_{0.975, n−1}·s/√n.
//!   The report's appendix 5 "confidence interval (95 %)" is 1.96·s/√n: a normal
//!   quantile on 12 drops; the t half-width is 2.201·s/√n, 12 % wider
//!   (0.00304 instead of 0.00271 for 45 g).
//! - Friction-corrected: m·(g − a)·r = I·α + τ_f across all drops, i.e.
//!   a = (m·g·r − τ_f)/(I/r + m·r). The stopwatch time is what is noisy, so the
//!   fit minimises the squared residuals of the drop time
//!   t = √(2S/a(I, τ_f)), not of the torque (which would put the timing error
//!   on both axes). Covariance (JᵀJ)⁻¹·s², t-intervals with n − 2 degrees of freedom.
//!
//! Which value feeds `wheel_inertia`: when the friction moment is significant
//! (its 95 % interval excludes zero) the per-drop formula is biased and the
//! friction-corrected I is used; otherwise the mean of all drops (the report's
//! method, with the right interval), which has the smaller interval because it
//! does not spend a degree of freedom on τ_f.

use crate::fit::{
    aicc, mean, mean_estimate, nonlinear_least_squares, std_dev, t_p_value, t_quantile, Estimate,
    Fit, FitError, LEVEL,
};
use crate::io::measurements::Drop;
use crate::io::rigfile::InertiaRig;
use nalgebra::DVector;
use serde::Serialize;

/// Linear acceleration of a drop from rest, a = 2S/t².
pub(crate) fn acceleration(drop_m: f64, time_s: f64) -> f64 {
    2.0 * drop_m / (time_s * time_s)
}

/// Per-drop inertia with a frictionless rig, I = m(g/a − 1)r².
pub(crate) fn drop_inertia(mass_kg: f64, accel_mps2: f64, radius_m: f64, g_mps2: f64) -> f64 {
    mass_kg * (g_mps2 / accel_mps2 - 1.0) * radius_m * radius_m
}

/// Predicted drop time for inertia I and friction moment τ_f.
pub(crate) fn predicted_time(d: &Drop, inertia: f64, friction_nm: f64, rig: &InertiaRig) -> f64 {
    let r = rig.radius_m;
    let a = (d.mass_kg * rig.g_mps2 * r - friction_nm) / (inertia / r + d.mass_kg * r);
    if a <= 0.0 {
        return f64::INFINITY;
    }
    (2.0 * d.drop_m / a).sqrt()
}

#[derive(Debug, Clone, Serialize)]
/// One drop reduced: its acceleration, torque and inertia.
pub struct DropResult {
    pub line: u64,
    pub mass_kg: f64,
    pub drop_m: f64,
    pub time_s: f64,
    pub position_deg: Option<f64>,
    pub accel_mps2: f64,
    pub alpha_radps2: f64,
    /// String torque m(g − a)r, N m.
    pub torque_nm: f64,
    pub inertia_kgm2: f64,
}

/// Statistics of one group of drops (one mass, or one position).
#[derive(Debug, Clone, Serialize)]
pub struct GroupSummary {
    pub label: String,
    pub n: usize,
    pub mean_kgm2: f64,
    pub sd_kgm2: f64,
    /// t_{0.975,n−1}·s/√n.
    pub t_half_width: f64,
    /// The report's 1.96·s/√n, called a 95 % confidence interval in appendix 5.
    pub report_half_width_1_96: f64,
}

fn group(label: String, values: &[f64]) -> GroupSummary {
    let n = values.len();
    let sd = std_dev(values);
    let se = sd / (n as f64).sqrt();
    GroupSummary {
        label,
        n,
        mean_kgm2: mean(values),
        sd_kgm2: sd,
        t_half_width: if n > 1 {
            t_quantile((n - 1) as f64, LEVEL) * se
        } else {
            0.0
        },
        report_half_width_1_96: 1.96 * se,
    }
}

#[derive(Debug, Clone, Serialize)]
/// The friction-corrected fit against the frictionless one.
pub struct FrictionFit {
    pub inertia_kgm2: Estimate,
    pub friction_nm: Estimate,
    /// Two-sided p-value of τ_f = 0.
    pub friction_p_value: f64,
    pub significant: bool,
    /// RMS of the drop-time residuals, s.
    pub rmse_s: f64,
    pub aicc: f64,
    /// Baseline (τ_f = 0) fit of the same drops.
    pub baseline_inertia_kgm2: Estimate,
    pub baseline_rmse_s: f64,
    pub baseline_aicc: f64,
    /// Leave-one-drop-out RMS prediction error of the drop time, s.
    pub heldout_baseline_rmse_s: f64,
    pub heldout_extended_rmse_s: f64,
}

/// Which estimate was written to `wheel_inertia`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum InertiaChoice {
    /// Mean of the per-drop values (friction not significant).
    DropMean,
    /// Slope of the friction-corrected fit (friction significant).
    FrictionCorrected,
}

#[derive(Debug, Clone, Serialize)]
/// The falling-mass reduction.
pub struct InertiaReduction {
    pub drops: Vec<DropResult>,
    pub by_mass: Vec<GroupSummary>,
    pub by_position: Vec<GroupSummary>,
    /// All drops pooled, Student-t interval.
    pub overall: Estimate,
    /// The report's headline: the mean of the per-mass means.
    pub mean_of_mass_means_kgm2: f64,
    pub fit: FrictionFit,
    pub choice: InertiaChoice,
    pub wheel_inertia: Estimate,
}

fn fit_drops(
    what: &str,
    drops: &[Drop],
    rig: &InertiaRig,
    with_friction: bool,
    start: &[f64],
) -> Result<Fit, FitError> {
    nonlinear_least_squares(what, start, drops.len(), |b| {
        let tau = if with_friction { b[1] } else { 0.0 };
        DVector::from_iterator(
            drops.len(),
            drops
                .iter()
                .map(|d| d.time_s - predicted_time(d, b[0], tau, rig)),
        )
    })
}

/// The drops grouped by mass and by wheel position, each group's mean with its t-interval.
fn groups(results: &[DropResult]) -> (Vec<GroupSummary>, Vec<GroupSummary>) {
    let mut masses: Vec<f64> = results.iter().map(|d| d.mass_kg).collect();
    masses.sort_by(f64::total_cmp);
    masses.dedup();
    let by_mass: Vec<GroupSummary> = masses
        .iter()
        .map(|&m| {
            let v: Vec<f64> = results
                .iter()
                .filter(|d| d.mass_kg == m)
                .map(|d| d.inertia_kgm2)
                .collect();
            group(format!("{} g", m * 1000.0), &v)
        })
        .collect();
    let mut positions: Vec<f64> = results.iter().filter_map(|d| d.position_deg).collect();
    positions.sort_by(f64::total_cmp);
    positions.dedup();
    let by_position: Vec<GroupSummary> = positions
        .iter()
        .map(|&p| {
            let v: Vec<f64> = results
                .iter()
                .filter(|d| d.position_deg == Some(p))
                .map(|d| d.inertia_kgm2)
                .collect();
            group(format!("{p}°"), &v)
        })
        .collect();

    (by_mass, by_position)
}

/// The friction moment's test: its t-test on the extended fit, and both
/// fits' leave-one-drop-out prediction error of the drop time.
fn friction_fit(
    drops: &[Drop],
    rig: &InertiaRig,
    ext: &Fit,
    base: &Fit,
) -> Result<FrictionFit, FitError> {
    let friction = ext.estimate(1);
    let t_stat = if friction.std_err > 0.0 {
        friction.value / friction.std_err
    } else {
        0.0
    };
    let p_value = t_p_value(t_stat, ext.dof as f64);
    let [lo, hi] = friction.ci95();
    let significant = lo > 0.0 || hi < 0.0;

    // Leave one drop out: refit without it, predict its time.
    let mut press_base = 0.0;
    let mut press_ext = 0.0;
    for i in 0..drops.len() {
        let rest: Vec<Drop> = drops
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, d)| d.clone())
            .collect();
        let e = fit_drops("held-out fit", &rest, rig, true, ext.params.as_slice())?;
        let b = fit_drops("held-out fit", &rest, rig, false, base.params.as_slice())?;
        press_ext +=
            (drops[i].time_s - predicted_time(&drops[i], e.params[0], e.params[1], rig)).powi(2);
        press_base += (drops[i].time_s - predicted_time(&drops[i], b.params[0], 0.0, rig)).powi(2);
    }
    let n = drops.len() as f64;

    Ok(FrictionFit {
        inertia_kgm2: ext.estimate(0),
        friction_nm: friction,
        friction_p_value: p_value,
        significant,
        rmse_s: ext.rmse(),
        aicc: ext.aicc(),
        baseline_inertia_kgm2: base.estimate(0),
        baseline_rmse_s: base.rmse(),
        baseline_aicc: aicc(base.sse(), drops.len(), 1),
        heldout_baseline_rmse_s: (press_base / n).sqrt(),
        heldout_extended_rmse_s: (press_ext / n).sqrt(),
    })
}

/// Reduce the drops: per drop, per mass and per position, the friction test, and the inertia kept.
pub fn reduce(drops: &[Drop], rig: &InertiaRig) -> Result<InertiaReduction, FitError> {
    let (r, g) = (rig.radius_m, rig.g_mps2);
    let results: Vec<DropResult> = drops
        .iter()
        .map(|d| {
            let a = acceleration(d.drop_m, d.time_s);
            DropResult {
                line: d.line,
                mass_kg: d.mass_kg,
                drop_m: d.drop_m,
                time_s: d.time_s,
                position_deg: d.position_deg,
                accel_mps2: a,
                alpha_radps2: a / r,
                torque_nm: d.mass_kg * (g - a) * r,
                inertia_kgm2: drop_inertia(d.mass_kg, a, r, g),
            }
        })
        .collect();
    let inertias: Vec<f64> = results.iter().map(|d| d.inertia_kgm2).collect();

    let (by_mass, by_position) = groups(&results);
    let overall = mean_estimate(&inertias);
    let start = [overall.value, 0.0];
    let ext = fit_drops("friction-corrected inertia fit", drops, rig, true, &start)?;
    let base = fit_drops("frictionless inertia fit", drops, rig, false, &start[..1])?;
    let fit = friction_fit(drops, rig, &ext, &base)?;
    let (choice, wheel_inertia) = if fit.significant {
        (InertiaChoice::FrictionCorrected, fit.inertia_kgm2)
    } else {
        (InertiaChoice::DropMean, overall)
    };
    Ok(InertiaReduction {
        mean_of_mass_means_kgm2: mean(&by_mass.iter().map(|g| g.mean_kgm2).collect::<Vec<_>>()),
        drops: results,
        by_mass,
        by_position,
        overall,
        fit,
        choice,
        wheel_inertia,
    })
}

/// The friction test as the contract's diagnosis block: the baseline is the
/// inertia alone, the extension the rig's constant friction moment
/// (`constant-drag`), held out by leaving one drop out.
pub fn diagnosis(red: &InertiaReduction) -> crate::diagnose::Diagnosis {
    use crate::diagnose::{Diagnosis, Effect, FitSummary, FoundEffect, Heldout};
    let f = &red.fit;
    let effects = if f.significant {
        vec![FoundEffect {
            effect: Effect::ConstantDrag,
            value: f.friction_nm.value,
            unit: "N m".into(),
            ci95: Some(f.friction_nm.ci95()),
            delta_aicc: f.aicc - f.baseline_aicc,
            p_value: f.friction_p_value,
            from_deg: None,
            from_m: None,
            to_m: None,
        }]
    } else {
        vec![]
    };
    let baseline = FitSummary {
        terms: vec!["inertia".into()],
        rmse: f.baseline_rmse_s,
        aicc: f.baseline_aicc,
    };
    let (extended, heldout_extended) = if f.significant {
        let e = FitSummary {
            terms: vec!["inertia".into(), "constant-drag".into()],
            rmse: f.rmse_s,
            aicc: f.aicc,
        };
        (e, f.heldout_extended_rmse_s)
    } else {
        (baseline.clone(), f.heldout_baseline_rmse_s)
    };
    Diagnosis {
        baseline,
        effects,
        undecidable: vec![],
        extended,
        heldout: Heldout {
            baseline_rmse: f.heldout_baseline_rmse_s,
            extended_rmse: heldout_extended,
            scheme: "leave one drop out, drop time in s".into(),
        },
        detectable: vec![],
        noise: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn per_drop_formula_by_hand() {
        // Appendix 5, first drop: 45 g, 1 m, 1.81 s: a = 2/1.81² = 0.61048 m/s²,
        // I = 0.045·(9.81/0.61048 − 1)·0.2375² = 0.03825 kg m².
        let a = acceleration(1.0, 1.81);
        assert_relative_eq!(a, 0.610482, max_relative = 1e-5);
        assert_relative_eq!(
            drop_inertia(0.045, a, 0.2375, 9.81),
            0.03825,
            max_relative = 2e-4
        );
    }

    #[test]
    fn predicted_time_inverts_the_formula() {
        let rig = InertiaRig {
            radius_m: 0.2375,
            g_mps2: 9.81,
            note: None,
        };
        let d = Drop {
            mass_kg: 0.1,
            drop_m: 1.1,
            time_s: 0.0,
            position_deg: None,
            line: 0,
        };
        let t = predicted_time(&d, 0.0404, 0.0, &rig);
        let a = acceleration(1.1, t);
        assert_relative_eq!(
            drop_inertia(0.1, a, 0.2375, 9.81),
            0.0404,
            max_relative = 1e-12
        );
        // Friction slows the drop.
        assert!(predicted_time(&d, 0.0404, 0.005, &rig) > t);
    }
}

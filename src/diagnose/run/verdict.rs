//! Step 5 of a run diagnosis: the selected model as the contract's verdict —
//! found effects and sheet extensions, undecidable groups, the smallest
//! effects the log could have named, the fit summaries.

use super::candidates::{direction_deg, family_force, test_add, unit_of, wind_speed, Group};
use super::select::Selected;
use super::{RunTrial, Setup, HILL_MAX_BINS, HILL_MIN_BINS};
use crate::diagnose::shooting::{least_squares, leave_one_lap_out, Linear, LsFit, Term};
use crate::diagnose::F_TEST_ALPHA;
use crate::diagnose::{
    effect_name, Detectable, Diagnosis, Effect, FitSummary, FoundEffect, Heldout, NoiseModel,
    Undecidable,
};
use crate::fit::{aicc, t_quantile, LEVEL};
use crate::sim::race::Car;
use nalgebra::DMatrix;
use serde_json::{json, Value};

/// The named effects, the extensions that carry them, and the undecidable groups.
pub(super) struct Named {
    pub effects: Vec<FoundEffect>,
    pub extensions: Vec<Value>,
    pub undecidable: Vec<Undecidable>,
    /// Selected terms whose final value lies beyond its physical limit: not named.
    pub beyond: Vec<super::CannotShow>,
}

/// Each selected term's estimate and interval from the extended fit.
pub(super) fn named(setup: &Setup, sel: &Selected, input: &str, mean_speed: f64) -> Named {
    let (st, lin, n_bins) = (&sel.st, &sel.lin, setup.n_bins);
    let car = setup.prob.car;
    let xt = lin.model_matrix(&st.terms, n_bins);
    let dof = lin
        .rows()
        .saturating_sub(lin.n_nuisance + xt.ncols())
        .max(1);
    let fin = least_squares(&xt, &lin.rt);
    let s2 = (lin.rt.norm_squared() / dof as f64).max(setup.floor * setup.floor);
    let tq = t_quantile(dof as f64, LEVEL);
    let sheet_eta = car
        .vehicle
        .ext
        .drivetrain
        .unwrap_or(car.vehicle.transmission_efficiency);
    let mut out = Named {
        effects: vec![],
        extensions: vec![],
        undecidable: vec![],
        beyond: vec![],
    };
    let source = json!({"kind": "fitted", "input": input, "method": "diagnose (multiple shooting over every logged sample)"});
    let mut o = 0;
    for (k, t) in st.terms.iter().enumerate() {
        let q = t.n_params();
        let p = &st.theta[o..o + q];
        let cov = term_covariance(fin.as_ref(), lin.odo_cols() + o, q, s2);
        o += q;
        let tr = &sel.chosen[k];
        let (mut value, mut ci) = term_estimate(t, p, &cov, dof, tq);
        // Without the extended fit's covariance (no fit, or a numerically
        // singular one whose variance is not positive) there is no interval,
        // not a zero-width one.
        let known = fin.is_some() && (0..q).all(|i| cov[(i, i)] > 0.0 && cov[(i, i)].is_finite());
        if let Term::Hill { .. } = *t {
            hill(setup, t, value, known.then_some(ci), tr, &source, &mut out);
            continue;
        }
        let mut from_deg = None;
        match *t {
            Term::Wind => from_deg = Some(direction_deg(p[0], p[1])),
            Term::Linear(Effect::Drivetrain, _) => {
                value += sheet_eta;
                ci = [ci[0] + sheet_eta, ci[1] + sheet_eta];
            }
            _ => {}
        }
        let e = t.effect();
        if let Some(why) = crate::diagnose::beyond_run_limit(e, value) {
            out.beyond.push(super::CannotShow { effect: e, why });
            continue;
        }
        let mut x = json!({
            "effect": effect_name(e), "value": value, "unit": unit_of(e), "ci95": known.then_some(ci),
            "source": source
        });
        if let Some(d) = from_deg {
            x["from_deg"] = json!(d);
        }
        match sel.groups.iter().find(|g| g.representative == *t) {
            Some(g) => {
                let names: Vec<String> = g.members.iter().map(|m| effect_name(*m)).collect();
                x["form_undecidable"] = json!(names);
                out.undecidable
                    .push(undecidable(car, g, t, value, ci, mean_speed));
            }
            None => out.effects.push(FoundEffect {
                effect: e,
                value,
                unit: unit_of(e).into(),
                ci95: known.then_some(ci),
                delta_aicc: tr.delta_aicc.unwrap_or(0.0),
                p_value: tr.p_value.unwrap_or(1.0),
                from_deg,
                from_m: None,
                to_m: None,
            }),
        }
        out.extensions.push(x);
    }
    out
}

/// A term's block of the extended fit's covariance, scaled by s² (zero without a fit).
fn term_covariance(fin: Option<&LsFit>, at: usize, q: usize, s2: f64) -> DMatrix<f64> {
    fin.map(|f| f.cov.view((at, at), (q, q)).clone_owned() * s2)
        .unwrap_or_else(|| DMatrix::zeros(q, q))
}

/// A term's value and 95 % interval: |w| by the delta method for the wind,
/// the coefficient ± t·σ otherwise.
fn term_estimate(t: &Term, p: &[f64], cov: &DMatrix<f64>, dof: usize, tq: f64) -> (f64, [f64; 2]) {
    if *t == Term::Wind {
        wind_speed(p[0], p[1], cov, dof)
    } else {
        let h = tq * cov[(0, 0)].max(0.0).sqrt();
        (p[0], [p[0] - h, p[0] + h])
    }
}

/// A closed hill: its rise and its fall, each a grade on a stretch of the lap.
fn hill(
    setup: &Setup,
    t: &Term,
    value: f64,
    ci: Option<[f64; 2]>,
    tr: &RunTrial,
    source: &Value,
    out: &mut Named,
) {
    for (a, b, w) in t.grade_pieces(setup.n_bins, setup.prob.track.lap_m) {
        let v = w * value;
        let c = ci.map(|ci| {
            let c = [w * ci[0], w * ci[1]];
            [c[0].min(c[1]), c[0].max(c[1])]
        });
        if let Some(why) = crate::diagnose::beyond_run_limit(Effect::Grade, v) {
            out.beyond.push(super::CannotShow {
                effect: Effect::Grade,
                why: format!("{why} (from {a:.0} to {b:.0} m)"),
            });
            continue;
        }
        out.effects.push(FoundEffect {
            effect: Effect::Grade,
            value: v,
            unit: "1".into(),
            ci95: c,
            delta_aicc: tr.delta_aicc.unwrap_or(0.0),
            p_value: tr.p_value.unwrap_or(1.0),
            from_deg: None,
            from_m: Some(a),
            to_m: Some(b),
        });
        out.extensions.push(json!({
            "effect": "grade", "value": v, "unit": "1", "ci95": c, "from_m": a, "to_m": b,
            "source": source.clone()
        }));
    }
}

/// An undecidable group, with the combined force its representative carries.
fn undecidable(car: &Car, g: &Group, t: &Term, value: f64, ci: [f64; 2], v: f64) -> Undecidable {
    let f = family_force(car, t, value, v);
    let fl = family_force(car, t, ci[0], v);
    let fh = family_force(car, t, ci[1], v);
    Undecidable {
        effects: g.members.clone(),
        why: format!(
            "over this run's speeds they look alike: {}. The extended model carries their combined force in the form of {}: {:.3} N [{:.3}, {:.3}] at the mean speed {:.1} km/h",
            g.why,
            effect_name(t.effect()),
            f,
            fl.min(fh),
            fl.max(fh),
            v * 3.6
        ),
    }
}

/// z_{0.90}: the power of the smallest detectable effect.
const Z90: f64 = 1.2815515655446004;

/// The smallest effect each candidate not named could have named with 90 %
/// power: (t_{1−α} + z_{0.90})·σ̂ of its estimate beside the extended model.
pub(super) fn detectable(setup: &Setup, sel: &Selected) -> Vec<Detectable> {
    let (st, lin, n_bins) = (&sel.st, &sel.lin, setup.n_bins);
    let mut detectable = Vec::new();
    let cur = lin.model_matrix(&st.terms, n_bins);
    let named: Vec<Effect> = st.terms.iter().map(|t| t.effect()).collect();
    let grouped: Vec<Effect> = sel.groups.iter().flat_map(|g| g.members.clone()).collect();
    let min_of = |t: Term, thr: f64| -> Option<f64> {
        // (No held-out check: only the estimate's error is needed.)
        let test = test_add(lin, &cur, &lin.term_matrix(&[t], n_bins), 0, setup.floor)?;
        let var = if t == Term::Wind {
            0.5 * (test.cov[(0, 0)] + test.cov[(1, 1)])
        } else {
            test.cov[(0, 0)]
        };
        Some((t_quantile(test.dof as f64, 1.0 - thr) + Z90) * var.max(0.0).sqrt())
    };
    for &t in &setup.pool {
        if named.contains(&t.effect()) || grouped.contains(&t.effect()) {
            continue;
        }
        if let Some(m) = min_of(t, F_TEST_ALPHA) {
            detectable.push(Detectable {
                effect: t.effect(),
                min_value: m,
                unit: unit_of(t.effect()).into(),
            });
        }
    }
    if !named.contains(&Effect::Grade) {
        // A 150 m rise and 150 m fall, at every fourth bin: the median.
        let count = n_bins * (HILL_MAX_BINS - HILL_MIN_BINS + 1).pow(2);
        let hill = |from| Term::Hill {
            from,
            up: 6,
            down: 6,
        };
        let mut m: Vec<f64> = (0..n_bins)
            .step_by(4)
            .filter_map(|from| min_of(hill(from), F_TEST_ALPHA / count as f64))
            .collect();
        m.sort_by(f64::total_cmp);
        if let Some(&med) = m.get(m.len() / 2) {
            detectable.push(Detectable {
                effect: Effect::Grade,
                min_value: med,
                unit: "1 (a 150 m rise and fall)".into(),
            });
        }
    }
    detectable
}

/// Speed RMSE, km/h, of a fit's SSE over `rows` samples.
pub(super) fn rmse_kmh(sse: f64, rows: usize) -> f64 {
    (sse / rows as f64).sqrt() * 3.6
}

/// The contract's diagnosis block: baseline and extended fits, held out by lap.
pub(super) fn summary(
    setup: &Setup,
    base: &Linear,
    sel: &Selected,
    named: Named,
    detectable: Vec<Detectable>,
) -> (Diagnosis, Vec<Value>) {
    let (st, lin) = (&sel.st, &sel.lin);
    let xt = lin.model_matrix(&st.terms, setup.n_bins);
    let rows = lin.rows();
    let kmh = |sse: f64| rmse_kmh(sse, rows);
    let base_sse = base.rt.norm_squared();
    let ext_cv = if setup.laps >= 2 {
        leave_one_lap_out(&xt, &lin.rt, &lin.lap).unwrap_or(f64::NAN)
    } else {
        f64::NAN
    };
    let names = |terms: &[Term]| -> Vec<String> {
        std::iter::once("sheet model".to_string())
            .chain(terms.iter().map(|t| effect_name(t.effect())))
            .collect()
    };
    let (rho, white) = (setup.prob.rho, setup.prob.white);
    let diagnosis = Diagnosis {
        baseline: FitSummary {
            terms: names(&[]),
            rmse: kmh(base_sse),
            aicc: aicc(base_sse, rows, base.n_nuisance + base.odo_cols()),
        },
        effects: named.effects,
        undecidable: named.undecidable,
        extended: FitSummary {
            terms: names(&st.terms),
            rmse: kmh(lin.rt.norm_squared()),
            aicc: aicc(lin.rt.norm_squared(), rows, lin.n_nuisance + xt.ncols()),
        },
        heldout: Heldout {
            baseline_rmse: kmh(base_sse),
            extended_rmse: if ext_cv.is_finite() { kmh(ext_cv) } else { f64::NAN },
            scheme: "leave one lap out; logged speed minus the model's after each arc's start speed and switch times are fitted, km/h".into(),
        },
        detectable,
        noise: Some(NoiseModel {
            model: match (rho > 0.0, white > 0.0) {
                (true, true) => "ar1+white",
                (true, false) => "ar1",
                _ => "white",
            }
            .into(),
            rho,
            white_share: (rho > 0.0 && white > 0.0).then_some(white),
        }),
    };
    (diagnosis, named.extensions)
}

//! Steps 3 and 4 of a run diagnosis: forward selection of the candidates,
//! the speed family's undecidable groups, one backward check.

use super::candidates::{
    in_speed_family, join, scan_hill, test_add, test_add_to, wind_speed, Group, Test,
};
use super::{RunTrial, Setup, MAX_ITER, PASSES};
use crate::diagnose::effect_name;
use crate::diagnose::shooting::{least_squares, term_offsets, Linear, State, Term};
use crate::diagnose::F_TEST_ALPHA;
use crate::fit::{aicc, f_test_p, t_quantile, LEVEL};
use nalgebra::{DMatrix, DVector};

/// The model as selected so far.
pub(super) struct Selected {
    pub st: State,
    pub lin: Linear,
    /// The first round's trials, and every candidate that could not be identified.
    pub trials: Vec<RunTrial>,
    /// One per term of `st.terms`, in order.
    pub chosen: Vec<RunTrial>,
    pub groups: Vec<Group>,
}

impl Selected {
    fn refit(&mut self, setup: &Setup, next: State) {
        let (st, lin) = setup.prob.fit(next, MAX_ITER);
        self.st = st;
        self.lin = lin;
    }
}

/// A candidate whose columns are dependent on the model's.
fn unidentifiable(t: Term, thr: f64) -> RunTrial {
    RunTrial {
        effect: t.effect(),
        value: None,
        ci95: None,
        delta_aicc: None,
        p_value: None,
        p_threshold: thr,
        heldout_better: None,
        passed: false,
        note: "cannot be identified from this run (its columns are dependent)".into(),
    }
}

/// A tested candidate's trial: passes when AICc falls, the F-test rejects
/// the smaller model at `thr`, the interval excludes zero and the laps left
/// out are not predicted worse.
fn judged(t: Term, thr: f64, test: &Test) -> RunTrial {
    let (value, ci) = if t == Term::Wind {
        wind_speed(test.values[0], test.values[1], &test.cov, test.dof)
    } else {
        let h = t_quantile(test.dof as f64, LEVEL) * test.cov[(0, 0)].max(0.0).sqrt();
        (test.values[0], [test.values[0] - h, test.values[0] + h])
    };
    let excludes_zero = ci[0] > 0.0 || ci[1] < 0.0;
    // The drivetrain's value here is a change of the sheet's efficiency: its
    // limit is judged on the efficiency itself, in the verdict.
    let beyond = match t {
        Term::Linear(crate::diagnose::Effect::Drivetrain, _) => None,
        _ => crate::diagnose::beyond_run_limit(t.effect(), value),
    };
    let passed = test.delta_aicc < 0.0
        && test.p < thr
        && excludes_zero
        && test.heldout_better != Some(false)
        && beyond.is_none();
    let note = if let Some(why) = beyond {
        why
    } else if passed {
        PASSES.to_string()
    } else if test.delta_aicc >= 0.0 {
        "AICc does not fall".into()
    } else if test.p >= thr {
        format!("F-test p = {:.1e} ≥ {thr:.1e}", test.p)
    } else if !excludes_zero {
        "its interval includes zero".into()
    } else {
        "the laps left out are not predicted better with it".into()
    };
    RunTrial {
        effect: t.effect(),
        value: Some(value),
        ci95: Some(ci),
        delta_aicc: Some(test.delta_aicc),
        p_value: Some(test.p),
        p_threshold: thr,
        heldout_better: test.heldout_better,
        passed,
        note,
    }
}

/// The candidates not yet in the model, each with its threshold; the best
/// closed hill (threshold divided by the hills scanned) while fewer than two are in.
fn candidates(setup: &Setup, sel: &Selected, cur: &DMatrix<f64>) -> Vec<(Term, f64)> {
    let st = &sel.st;
    let mut c: Vec<(Term, f64)> = setup
        .pool
        .iter()
        .copied()
        .filter(|t| !st.terms.contains(t))
        .map(|t| (t, F_TEST_ALPHA))
        .collect();
    let hills = st
        .terms
        .iter()
        .filter(|t| matches!(t, Term::Hill { .. }))
        .count();
    if hills < 2 {
        if let Some((g, count)) = scan_hill(&sel.lin, cur, setup.n_bins, &st.terms) {
            c.push((g, F_TEST_ALPHA / count as f64));
        }
    }
    c
}

/// Forward selection: each round adds the passing candidate that lowers AICc
/// most and refits everything; at most six terms.
pub(super) fn forward(setup: &Setup, st: State, lin: Linear) -> Selected {
    let mut sel = Selected {
        st,
        lin,
        trials: vec![],
        chosen: vec![],
        groups: vec![],
    };
    let mut first_round = true;
    loop {
        let lin = &sel.lin;
        let cur = lin.model_matrix(&sel.st.terms, setup.n_bins);
        let mut round: Vec<(Term, RunTrial, Test)> = Vec::new();
        for (t, thr) in candidates(setup, &sel, &cur) {
            let cols = lin.term_matrix(&[t], setup.n_bins);
            match test_add(lin, &cur, &cols, setup.laps, setup.floor) {
                Some(test) => round.push((t, judged(t, thr, &test), test)),
                None => sel.trials.push(unidentifiable(t, thr)),
            }
        }
        if first_round {
            sel.trials.extend(round.iter().map(|r| r.1.clone()));
            first_round = false;
        }
        let Some(best) = round
            .iter()
            .filter(|r| r.1.passed)
            .min_by(|a, b| a.2.delta_aicc.total_cmp(&b.2.delta_aicc))
        else {
            break;
        };
        let (term, mut tr, test) = (best.0, best.1.clone(), &best.2);
        if in_speed_family(&term) && !sel.st.terms.iter().any(in_speed_family) {
            if let Some(g) = family_group(setup, lin, &cur, &round, term, test) {
                tr.note = "kept as the representative form of an undecidable group".into();
                sel.groups.push(g);
            }
        }
        if tr.note == PASSES {
            tr.note = "kept".into();
        }
        sel.chosen.push(tr);
        let mut next = sel.st.clone();
        next.terms.push(term);
        next.theta.extend(test.values.iter().copied());
        sel.refit(setup, next);
        if sel.st.terms.len() >= 6 {
            break;
        }
    }
    sel
}

/// Within the speed family: the other passing members that `term` added to
/// them does not improve significantly form its undecidable group.
fn family_group(
    setup: &Setup,
    lin: &Linear,
    cur: &DMatrix<f64>,
    round: &[(Term, RunTrial, Test)],
    term: Term,
    test: &Test,
) -> Option<Group> {
    let mut members = vec![term.effect()];
    let mut notes = Vec::new();
    let term_cols = lin.term_matrix(&[term], setup.n_bins);
    for (alt, atr, _) in round
        .iter()
        .filter(|r| r.1.passed && in_speed_family(&r.0) && r.0 != term)
    {
        let with_alt = join(cur, &lin.term_matrix(&[*alt], setup.n_bins));
        let Some(t2) = test_add(lin, &with_alt, &term_cols, setup.laps, setup.floor) else {
            continue;
        };
        if t2.p >= F_TEST_ALPHA {
            members.push(alt.effect());
            notes.push(format!(
                "{} alone explains the run nearly as well (ΔAICc {:+.1} against {:+.1}; adding {} to it: p = {:.1e})",
                effect_name(alt.effect()),
                atr.delta_aicc.unwrap_or(0.0),
                test.delta_aicc,
                effect_name(term.effect()),
                t2.p
            ));
        }
    }
    (members.len() > 1).then(|| Group {
        members,
        representative: term,
        why: notes.join("; "),
    })
}

/// Two or more forces of the speed family can mimic a third (speed-linear
/// plus a negative constant drag for a quadratic drag): if one member alone
/// explains the run with a lower AICc, it replaces them, and the members it
/// cannot rule out form its undecidable group.
pub(super) fn collapse_speed_family(setup: &Setup, sel: &mut Selected) {
    let (st, lin, n_bins) = (&sel.st, &sel.lin, setup.n_bins);
    let fam: Vec<usize> = (0..st.terms.len())
        .filter(|&k| in_speed_family(&st.terms[k]))
        .collect();
    if fam.len() < 2 {
        return;
    }
    let offsets = term_offsets(&st.terms);
    let others: Vec<Term> = st
        .terms
        .iter()
        .copied()
        .filter(|t| !in_speed_family(t))
        .collect();
    let fam_terms: Vec<Term> = fam.iter().map(|&k| st.terms[k]).collect();
    let fam_theta = DVector::from_iterator(fam.len(), fam.iter().map(|&k| st.theta[offsets[k]]));
    // The residual without the family's forces, to first order.
    let r0 = &lin.rt + lin.term_matrix(&fam_terms, n_bins) * &fam_theta;
    let base = lin.model_matrix(&others, n_bins);
    let k_pair = lin.n_nuisance + base.ncols() + fam.len();
    let aicc_pair = aicc(lin.rt.norm_squared(), lin.rows(), k_pair);
    let singles: Vec<(Term, f64, f64)> = setup
        .pool
        .iter()
        .copied()
        .filter(in_speed_family)
        .filter_map(|m| {
            let f = least_squares(&join(&base, &lin.term_matrix(&[m], n_bins)), &r0)?;
            let a = aicc(f.sse, lin.rows(), k_pair - fam.len() + 1);
            Some((m, a, f.beta[base.ncols()]))
        })
        .collect();
    let Some(&(m, a, beta)) = singles.iter().min_by(|x, y| x.1.total_cmp(&y.1)) else {
        return;
    };
    if a >= aicc_pair {
        return;
    }
    let members = members_beside(setup, lin, &base, &r0, m);
    let mut next = without_family(st, &others);
    let kept: Vec<RunTrial> = st
        .terms
        .iter()
        .zip(&sel.chosen)
        .filter(|(t, _)| !in_speed_family(t))
        .map(|(_, tr)| tr.clone())
        .collect();
    let replaced: Vec<String> = fam_terms.iter().map(|t| effect_name(t.effect())).collect();
    next.terms.push(m);
    next.theta.push(beta);
    sel.chosen = kept;
    sel.chosen.push(RunTrial {
        effect: m.effect(),
        value: Some(beta),
        ci95: None,
        delta_aicc: Some(a - aicc_pair),
        p_value: None,
        p_threshold: F_TEST_ALPHA,
        heldout_better: None,
        passed: true,
        note: format!(
            "replaces {} (AICc {:+.1})",
            replaced.join(" + "),
            a - aicc_pair
        ),
    });
    sel.groups.clear();
    if members.len() > 1 {
        sel.groups.push(Group {
            members,
            representative: m,
            why: format!("one force of the family explains the run better than {} together, and the data cannot tell which", replaced.join(" + ")),
        });
    }
    sel.refit(setup, next);
}

/// The members of the speed family that `m` added to them does not improve
/// significantly (against the residual `r0` without the family): `m`'s group.
fn members_beside(
    setup: &Setup,
    lin: &Linear,
    base: &DMatrix<f64>,
    r0: &DVector<f64>,
    m: Term,
) -> Vec<crate::diagnose::Effect> {
    let n_bins = setup.n_bins;
    let m_cols = lin.term_matrix(&[m], n_bins);
    let mut members = vec![m.effect()];
    let family = setup
        .pool
        .iter()
        .copied()
        .filter(|t| in_speed_family(t) && *t != m);
    for alt in family {
        let with_alt = join(base, &lin.term_matrix(&[alt], n_bins));
        if let Some(t2) = test_add_to(lin, r0, &with_alt, &m_cols, setup.laps, setup.floor) {
            if t2.p >= F_TEST_ALPHA {
                members.push(alt.effect());
            }
        }
    }
    members
}

/// The state with only the terms `others` (and their parameters).
fn without_family(st: &State, others: &[Term]) -> State {
    let offsets = term_offsets(&st.terms);
    let mut next = st.clone();
    next.terms = others.to_vec();
    next.theta = others
        .iter()
        .flat_map(|t| {
            let k = st.terms.iter().position(|x| x == t).expect("kept term");
            st.theta[offsets[k]..offsets[k] + t.n_params()].to_vec()
        })
        .collect();
    next
}

/// One backward check: a term that the others have made superfluous goes.
/// At the converged fit the residual is orthogonal to every column, so
/// leaving term k out raises the SSE by the Wald form θ_kᵀ C_kk⁻¹ θ_k
/// (C the unscaled covariance), tested by the same F-test.
pub(super) fn backward_check(setup: &Setup, sel: &mut Selected) {
    let (st, lin) = (&sel.st, &sel.lin);
    if st.terms.len() <= 1 {
        return;
    }
    let full = lin.model_matrix(&st.terms, setup.n_bins);
    let dof = lin
        .rows()
        .saturating_sub(lin.n_nuisance + full.ncols())
        .max(1);
    let sse = lin
        .rt
        .norm_squared()
        .max(dof as f64 * setup.floor * setup.floor);
    let weakest = least_squares(&full, &lin.rt).and_then(|f| {
        let mut o = 0;
        let mut worst: Option<(usize, usize, f64)> = None;
        // Column 0 is the odometer scale, never dropped.
        for (k, t) in st.terms.iter().enumerate() {
            let q = t.n_params();
            let th = DVector::from_column_slice(&st.theta[o..o + q]);
            let at = lin.odo_cols() + o;
            let c = f.cov.view((at, at), (q, q)).clone_owned();
            if let Some(ci) = c.try_inverse() {
                let rise = (th.transpose() * ci * &th)[(0, 0)];
                let p = f_test_p(sse + rise, sse, q, dof);
                if worst.is_none_or(|w| p > w.2) {
                    worst = Some((k, o, p));
                }
            }
            o += q;
        }
        worst
    });
    let Some((k, o, p)) = weakest else { return };
    if p < F_TEST_ALPHA {
        return;
    }
    let mut next = st.clone();
    let np = next.terms[k].n_params();
    next.theta.drain(o..o + np);
    let gone = next.terms.remove(k);
    sel.chosen.remove(k);
    sel.groups.retain(|g| g.representative != gone);
    sel.refit(setup, next);
}

/// With the effects in the model, what is left is noise: its correlation,
/// re-read from the extended fit, sets the final intervals (a missing hill
/// had passed, in part, for correlated noise). The selection stands.
pub(super) fn reread_noise(setup: &mut Setup, sel: &mut Selected) {
    if sel.st.terms.is_empty() {
        return;
    }
    let now = (setup.prob.rho, setup.prob.white);
    let design = sel.lin.model_matrix(&sel.st.terms, setup.n_bins);
    let next = super::noise::as_modelled(super::noise::noise_matching(
        &sel.lin,
        &design,
        &sel.lin.rt,
        now,
    ));
    if (next.0 - now.0).abs() > 0.02 || (next.1 - now.1).abs() > 0.02 {
        (setup.prob.rho, setup.prob.white) = next;
        let st = sel.st.clone();
        sel.refit(setup, st);
    }
}

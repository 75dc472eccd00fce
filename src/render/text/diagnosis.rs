//! Diagnoses as text: a trace rig's (shared by every rig) and a race log's.

use crate::render::{sig, with_interval};
use std::fmt::Write;

/// The diagnosis block as text, for every trace rig.
pub fn diagnosis(out: &crate::diagnose::TraceDiagnosis, unit: &str) -> String {
    let mut s = String::new();
    let d = &out.diagnosis;
    let t = &out.baseline_tests;
    let tests = if [t.runs_test_p, t.durbin_watson, t.lag1_p]
        .iter()
        .all(|x| x.is_finite())
    {
        format!(
            "residual runs test p = {:.2e}, Durbin–Watson {:.2} (lag-1 p = {:.2e})",
            t.runs_test_p, t.durbin_watson, t.lag1_p
        )
    } else {
        // One residual per run (a count per test): no sequence to test.
        "residual runs test and Durbin–Watson not computable (no run has two residuals in sequence)"
            .to_string()
    };
    let _ = writeln!(
        s,
        "  diagnosis: baseline [{}] RMSE {} {unit}, AICc {}; {tests}",
        d.baseline.terms.join(", "),
        sig(d.baseline.rmse, 3),
        delta_aicc(d.baseline.aicc),
    );
    s.push_str(&trials(&out.trials));
    if let Some(n) = &d.noise {
        let model = if n.rho > 0.0 {
            correlated(n, "residuals whitened")
        } else {
            "white".into()
        };
        let _ = writeln!(s, "  noise model: {model}");
    }
    if d.effects.is_empty() && d.undecidable.is_empty() {
        let _ = writeln!(s, "  effects: none — the baseline explains the data");
    }
    if !d.detectable.is_empty() {
        let _ = writeln!(
            s,
            "  not named; these data would have named (90 % power): {}",
            detectable_list(&d.detectable)
        );
    }
    for e in &d.effects {
        let _ = writeln!(
            s,
            "  effect found: {} = {} {}",
            crate::diagnose::effect_name(e.effect),
            with_interval(e.value, e.ci95, 3),
            e.unit
        );
    }
    for u in &d.undecidable {
        let names: Vec<String> = u
            .effects
            .iter()
            .map(|e| crate::diagnose::effect_name(*e))
            .collect();
        let _ = writeln!(s, "  undecidable: {} — {}", names.join(" vs "), u.why);
    }
    let (b, e) = (d.heldout.baseline_rmse, d.heldout.extended_rmse);
    let _ = match (b.is_finite(), e.is_finite()) {
        (true, true) => writeln!(
            s,
            "  held out ({}): baseline RMSE {} , extended {} {unit}",
            d.heldout.scheme,
            sig(b, 3),
            sig(e, 3)
        ),
        (true, false) => writeln!(
            s,
            "  held out ({}): baseline RMSE {} {unit}, extended not computable (a held-out fit of the extended model failed)",
            d.heldout.scheme,
            sig(b, 3)
        ),
        _ => writeln!(s, "  held out ({}): not computable", d.heldout.scheme),
    };
    s
}

/// A ΔAICc as text: `inf` where the extended model has as many parameters
/// as the data have points (AICc's n − k − 1 ≤ 0) is said in words.
fn delta_aicc(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1}")
    } else {
        "not computable (too few points for one more parameter)".into()
    }
}

/// A trace rig's candidates, one line each.
fn trials(trials: &[crate::diagnose::Trial]) -> String {
    let mut s = String::new();
    for tr in trials {
        let _ = writeln!(
            s,
            "    candidate {:<15} {}  ΔAICc {}  F-test p {}  sign stable {}  → {}",
            crate::diagnose::effect_name(tr.effect),
            tr.value
                .map(|v| with_interval(v, tr.ci95, 3))
                .unwrap_or_else(|| "—".into()),
            tr.delta_aicc.map(delta_aicc).unwrap_or_else(|| "—".into()),
            tr.p_value
                .map(|v| format!("{v:.1e}"))
                .unwrap_or_else(|| "—".into()),
            tr.sign_stable
                .map(|b| if b { "yes" } else { "no" })
                .unwrap_or("n/a"),
            tr.note
        );
    }
    s
}

/// The race diagnosis: alignment, warnings, every candidate, the verdict, the gain.
pub fn diagnose_run(
    input: &str,
    track: &str,
    g: &crate::diagnose::Diagnosis,
    d: &crate::details::diagnose::DiagnoseDetails,
) -> String {
    use crate::diagnose::effect_name;
    let mut s = String::new();
    let _ = writeln!(s, "Run diagnosis — {input} on {track}");
    let _ = writeln!(
        s,
        "  read {}",
        d.log.line_for(input, d.replay.energy_wh.is_some())
    );
    let scale = d
        .alignment
        .scale
        .first()
        .map(|x| format!("{:+.2} %", (1.0 / x - 1.0) * 100.0))
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "  {} laps aligned to the track (odometer off by {scale}, fitted); {} logged samples in {} shooting arcs, mean speed {:.1} km/h",
        d.alignment.laps, d.samples, d.arcs, d.mean_speed_kmh
    );
    for w in &d.warnings {
        let _ = writeln!(s, "  warning: {w}");
    }
    for c in &d.cannot_show {
        let _ = writeln!(s, "  cannot show {}: {}", effect_name(c.effect), c.why);
    }
    let _ = writeln!(
        s,
        "  speed residual of the sheet's model: RMSE {:.3} km/h per sample (each arc's start speed and switch times fitted)",
        g.baseline.rmse
    );
    s.push_str(&run_trials(&d.trials));
    if let Some(n) = &g.noise {
        let model = if n.rho > 0.0 {
            correlated(n, "every arc whitened")
        } else {
            "white (the residuals show no lag-1 correlation)".into()
        };
        let _ = writeln!(s, "  noise model: {model}");
    }
    if g.effects.is_empty() && g.undecidable.is_empty() {
        let _ = writeln!(s, "  effects: none — the sheet's model explains the run");
    }
    s.push_str(&run_effects(g));
    s.push_str(&diagnose_gain(g, d));
    s
}

/// The race diagnosis's verdict: what it would have seen, found, and could not tell apart.
fn run_effects(g: &crate::diagnose::Diagnosis) -> String {
    use crate::diagnose::effect_name;
    let mut s = String::new();
    if !g.detectable.is_empty() {
        let _ = writeln!(
            s,
            "  not named; this log would have named (90 % power): {}",
            detectable_list(&g.detectable)
        );
    }
    for e in &g.effects {
        let mut extra = String::new();
        if let Some(deg) = e.from_deg {
            extra = format!(", blowing from {deg:.0}°");
        }
        if let (Some(a), Some(b)) = (e.from_m, e.to_m) {
            extra = format!(" on {a:.0}–{b:.0} m of the lap");
        }
        let _ = writeln!(
            s,
            "  effect found: {} = {} {}{extra}",
            effect_name(e.effect),
            with_interval(e.value, e.ci95, 3),
            e.unit
        );
    }
    for u in &g.undecidable {
        let names: Vec<String> = u
            .effects
            .iter()
            .map(|e| format!("\"{}\"", effect_name(*e)))
            .collect();
        let _ = writeln!(s, "  undecidable: [{}] — {}", names.join(","), u.why);
    }
    s
}

/// The smallest effects the data would have named: `name ≥ size unit, …`.
fn detectable_list(d: &[crate::diagnose::Detectable]) -> String {
    let parts: Vec<String> = d
        .iter()
        .map(|x| {
            let name = crate::diagnose::effect_name(x.effect);
            format!("{name} ≥ {} {}", sig(x.min_value, 2), x.unit)
        })
        .collect();
    parts.join(", ")
}

/// A race diagnosis's candidates, one line each.
fn run_trials(trials: &[crate::diagnose::run::RunTrial]) -> String {
    use crate::diagnose::effect_name;
    let mut s = String::new();
    let or_dash = |x: Option<String>| x.unwrap_or_else(|| "—".into());
    for t in trials {
        let _ = writeln!(
            s,
            "    candidate {:<15} {:>12}  ΔAICc {:>8}  p {:>9} (threshold {:.1e})  → {}",
            effect_name(t.effect),
            or_dash(t.value.map(|v| sig(v, 3))),
            or_dash(t.delta_aicc.map(delta_aicc)),
            or_dash(t.p_value.map(|v| format!("{v:.1e}"))),
            t.p_threshold,
            t.note
        );
    }
    s
}

/// The held-out and replay lines of the race diagnosis.
fn diagnose_gain(
    g: &crate::diagnose::Diagnosis,
    d: &crate::details::diagnose::DiagnoseDetails,
) -> String {
    let mut s = String::new();
    let r = &d.replay;
    let _ = if g.heldout.baseline_rmse.is_finite() && g.heldout.extended_rmse.is_finite() {
        writeln!(
            s,
            "  held out (leave one lap out): speed RMSE {:.3} → {:.3} km/h",
            g.heldout.baseline_rmse, g.heldout.extended_rmse
        )
    } else {
        writeln!(s, "  held out (leave one lap out): not computable")
    };
    let _ = writeln!(
        s,
        "  free replay of every lap from its logged start, fitted switch times: speed RMSE {:.3} → {:.3} km/h",
        r.speed_rmse_kmh.before, r.speed_rmse_kmh.after,
    );
    let (unit, economy) = match &r.km_per_kwh {
        Some(k) => ("km/kWh", k),
        None => ("km/L", &r.km_per_l),
    };
    let measured = economy
        .measured
        .map(|m| format!(", logged {m:.0}"))
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "  {unit} of the replay: {:.0} with the sheet's model, {:.0} with the effects{measured}",
        economy.before, economy.after
    );
    if let Some(e) = &r.energy_wh {
        let _ = writeln!(
            s,
            "  battery energy of the replay: {:.2} Wh with the sheet's model, {:.2} Wh with the effects, {:.2} Wh logged",
            e.before,
            e.after,
            e.measured.unwrap_or(f64::NAN)
        );
    }
    if let Some(race) = &d.race {
        let (before, after) = match &race.km_per_kwh {
            Some(k) => (k.before, k.after),
            None => (race.km_per_l.before, race.km_per_l.after),
        };
        let _ = writeln!(
            s,
            "  {unit} of the race (simulate, band {:.1}–{:.1} km/h as inferred from the log, {} laps): {before:.0} with the sheet's model, {after:.0} with the effects",
            race.band_kmh[0], race.band_kmh[1], race.laps
        );
    }
    s
}

/// A correlated noise model in words: AR(1) and its white share, if any.
fn correlated(n: &crate::diagnose::NoiseModel, whitened: &str) -> String {
    let white = match n.white_share {
        Some(w) if w > 0.0 => format!(" with a white share of {:.0} %", 100.0 * w),
        _ => String::new(),
    };
    format!(
        "AR(1), ρ = {:.2} between consecutive samples{white} (estimated; {whitened})",
        n.rho
    )
}

//! Human-readable output of each reduction.

use super::{sig, with_interval};
use crate::fit::Estimate;
use crate::paper::{paper_value, results};
use crate::rig::cg::CgReduction;
use crate::rig::inertia::{InertiaChoice, InertiaReduction};
use crate::rig::pendulum::PendulumReduction;
use std::fmt::Write;

fn est(e: &Estimate, digits: usize) -> String {
    with_interval(e.value, Some(e.ci95()), digits)
}

fn report_of(key: &str) -> String {
    paper_value(key)
        .map(|r| format!("{} ({})", sig(r.value, 4), r.where_))
        .unwrap_or_else(|| "—".into())
}

pub fn cg(red: &CgReduction, input: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "CG by axle tilt — {input}");
    let _ = writeln!(
        s,
        "  flat:   {} tests, front share φ = {:.5} (sd {:.5}), total {:.2} kg",
        red.flat.n, red.flat.front_share, red.flat.front_share_sd, red.flat.mean_total_kg
    );
    let _ = writeln!(
        s,
        "  raised: {} tests, front share φ* = {:.5} (sd {:.5}), total {:.2} kg, tilt θ = {:.2}°",
        red.raised.n,
        red.raised.front_share,
        red.raised.front_share_sd,
        red.raised.mean_total_kg,
        red.tilt_deg
    );
    let _ = writeln!(
        s,
        "  95 % intervals: linear propagation (GUM), Welch–Satterthwaite t"
    );
    let rows = [
        ("mass_total", "kg", &red.mass_total_kg),
        ("cg_lf", "m", &red.cg_lf_m),
        ("cg_lr", "m", &red.cg_lr_m),
        ("cg_height", "m", &red.cg_height_m),
    ];
    for (k, u, e) in rows {
        let _ = writeln!(s, "  {k:<11} {} {u}   report: {}", est(e, 4), report_of(k));
    }
    let _ = writeln!(
        s,
        "  The report's 223 mm comes from a dimensionally inconsistent formula; h = R + L(φ − φ*)/tanθ gives {} mm.",
        sig(red.cg_height_m.value * 1000.0, 3)
    );
    if let (Some(p), Some(th)) = (red.raise_for_10mm_m, red.tilt_for_10mm_deg) {
        let _ = writeln!(
            s,
            "  To know h to ±10 mm with these scales: raise the front {} mm (tilt {:.1}°) instead of {} mm ({:.1}°).",
            sig(p * 1000.0, 3),
            th,
            sig(red.raise_m * 1000.0, 3),
            red.tilt_deg
        );
    }
    s
}

pub fn pendulum(red: &PendulumReduction, input: &str, key: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Rolling resistance by pendulum — {input}");
    let _ = writeln!(
        s,
        "  K = 4r/h = {:.2}° per unit f_r per period (report: 443.34 for r = 236, h = 122 mm)",
        red.attenuation_factor_deg
    );
    let _ = writeln!(
        s,
        "  test  start→end   periods  time[s]  period[s]  f_r linear   f_r exact   I_cg[kg m²]"
    );
    for t in &red.tests {
        let (fe, ie) = match &t.exact {
            Some(x) => (
                format!("{:.6}", x.rolling_resistance),
                format!("{:.4}", x.inertia_cg_kgm2),
            ),
            None => ("—".into(), "—".into()),
        };
        let _ = writeln!(
            s,
            "  {:<5} {:>4}→{:<4}  {:>7}  {:>7.2}  {:>9.3}  {:>10.6}  {:>10}  {:>10}",
            t.test,
            t.start_deg,
            t.end_deg,
            t.periods,
            t.time_s,
            t.period_s,
            t.rolling_resistance_linear,
            fe,
            ie
        );
        if let Some(why) = &t.exact_error {
            let _ = writeln!(s, "        exact model not solved: {why}");
        }
    }
    if red.protocols.len() > 1 {
        for p in &red.protocols {
            let _ = writeln!(
                s,
                "  protocol {}°→{}°: {} tests, mean f_r {:.6}",
                p.start_deg, p.end_deg, p.n, p.rolling_resistance
            );
        }
    }
    let _ = writeln!(
        s,
        "  {key} (linearised, mean, t-interval): {}",
        est(&red.rolling_resistance, 3)
    );
    if let Some(e) = &red.rolling_resistance_exact {
        let _ = writeln!(
            s,
            "  {key}_exact (Eq. 13 reproducing each count): {}  ({:+.1} % against the linear value)",
            est(e, 3),
            red.linearisation_bias.unwrap_or(0.0) * 100.0
        );
    }
    if let Some(i) = &red.inertia_cg_kgm2 {
        let _ = writeln!(
            s,
            "  pendulum inertia about its CG: {} kg m² ({})",
            est(i, 3),
            if red.inertia_inferred {
                "inferred from the measured periods"
            } else {
                "from the rig file"
            }
        );
    }
    let _ = writeln!(
        s,
        "  report (C.3, appendix 3): dry asphalt {}, lower bar removed {}, wet until stop ≈ 0.0006 (discarded)",
        results::PENDULUM_ASPHALT,
        results::PENDULUM_ASPHALT_LIGHT
    );
    if red.until_stop_tests > 0 {
        let _ = writeln!(
            s,
            "  note: {} test(s) ran until the pendulum stopped; their slow final swings give low f_r (the report discarded such tests)",
            red.until_stop_tests
        );
    }
    s
}

pub fn inertia(red: &InertiaReduction, input: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Wheel inertia by falling mass — {input}");
    let _ = writeln!(
        s,
        "  group     n   mean [kg m²]  sd        95 % t half-width  report-style 1.96·s/√n"
    );
    for g in red.by_mass.iter().chain(red.by_position.iter()) {
        let _ = writeln!(
            s,
            "  {:<8} {:>2}   {:.5}       {:.5}   {:.5}            {:.5}",
            g.label, g.n, g.mean_kgm2, g.sd_kgm2, g.t_half_width, g.report_half_width_1_96
        );
    }
    let _ = writeln!(
        s,
        "  all drops: {} kg m² (t, ν = {})",
        est(&red.overall, 4),
        red.overall.dof
    );
    let _ = writeln!(
        s,
        "  mean of the per-mass means: {:.5} (report: {}); report's 45 g interval ±{} is 1.96·s/√n, the t half-width is ±{:.5}",
        red.mean_of_mass_means_kgm2,
        results::WHEEL_INERTIA_FRONT,
        results::INERTIA_45G_HALF_WIDTH,
        red.by_mass.first().map(|g| g.t_half_width).unwrap_or(f64::NAN)
    );
    let f = &red.fit;
    let _ = writeln!(
        s,
        "  friction-corrected fit m(g−a)r = I·α + τ_f (on drop times): I = {} kg m², τ_f = {} N m, p = {:.3}",
        est(&f.inertia_kgm2, 4),
        est(&f.friction_nm, 3),
        f.friction_p_value
    );
    let _ = writeln!(
        s,
        "  drop-time RMSE: frictionless {:.4} s, with τ_f {:.4} s; held out (leave one drop out): {:.4} s vs {:.4} s",
        f.baseline_rmse_s, f.rmse_s, f.heldout_baseline_rmse_s, f.heldout_extended_rmse_s
    );
    let why = match red.choice {
        InertiaChoice::DropMean => "the friction moment is not significant, so the mean of all drops (narrower interval)",
        InertiaChoice::FrictionCorrected => "the friction moment is significant, so the friction-corrected fit (the per-drop formula is biased)",
    };
    let _ = writeln!(
        s,
        "  wheel_inertia = {} kg m²: {why}",
        est(&red.wheel_inertia, 4)
    );
    s
}

/// The diagnosis block as text, for every trace rig.
pub fn diagnosis(out: &crate::diagnose::TraceDiagnosis, unit: &str) -> String {
    let mut s = String::new();
    let d = &out.diagnosis;
    let t = &out.baseline_tests;
    let _ = writeln!(
        s,
        "  diagnosis: baseline [{}] RMSE {} {unit}, AICc {:.1}; residual runs test p = {:.2e}, Durbin–Watson {:.2} (lag-1 p = {:.2e})",
        d.baseline.terms.join(", "),
        sig(d.baseline.rmse, 3),
        d.baseline.aicc,
        t.runs_test_p,
        t.durbin_watson,
        t.lag1_p
    );
    for tr in &out.trials {
        let _ = writeln!(
            s,
            "    candidate {:<15} {}  ΔAICc {}  F-test p {}  sign stable {}  → {}",
            crate::diagnose::effect_name(tr.effect),
            tr.value
                .map(|v| with_interval(v, tr.ci95, 3))
                .unwrap_or_else(|| "—".into()),
            tr.delta_aicc
                .map(|v| format!("{v:.1}"))
                .unwrap_or_else(|| "—".into()),
            tr.p_value
                .map(|v| format!("{v:.1e}"))
                .unwrap_or_else(|| "—".into()),
            tr.sign_stable
                .map(|b| if b { "yes" } else { "no" })
                .unwrap_or("n/a"),
            tr.note
        );
    }
    if let Some(n) = &d.noise {
        let _ = writeln!(
            s,
            "  noise model: {}",
            if n.rho > 0.0 {
                format!(
                    "AR(1), ρ = {:.2} between consecutive samples (estimated; residuals whitened)",
                    n.rho
                )
            } else {
                "white".into()
            }
        );
    }
    if d.effects.is_empty() && d.undecidable.is_empty() {
        let _ = writeln!(s, "  effects: none — the baseline explains the data");
    }
    if !d.detectable.is_empty() {
        let parts: Vec<String> = d
            .detectable
            .iter()
            .map(|x| {
                format!(
                    "{} ≥ {} {}",
                    crate::diagnose::effect_name(x.effect),
                    sig(x.min_value, 2),
                    x.unit
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "  not named; these data would have named (90 % power): {}",
            parts.join(", ")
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
    let _ = writeln!(
        s,
        "  held out ({}): baseline RMSE {} , extended {} {unit}",
        d.heldout.scheme,
        sig(d.heldout.baseline_rmse, 3),
        sig(d.heldout.extended_rmse, 3)
    );
    s
}

pub fn spindown(
    input: &str,
    d: &crate::commands::spindown::SpindownDetails,
    diag: &crate::diagnose::TraceDiagnosis,
    with_owc: bool,
) -> String {
    let mut s = String::new();
    let mode = if with_owc {
        " with the one-way clutch"
    } else {
        ", free wheel"
    };
    let _ = writeln!(s, "Spin-down{mode} — {input}");
    let _ = writeln!(s, "  wheel inertia I = {} kg m²", est(&d.inertia_kgm2, 4));
    let label = if with_owc {
        "B + M_owc"
    } else {
        "B (bearings)"
    };
    let _ = writeln!(
        s,
        "  method 2 (integrated Newton fit): {label} = {} N m, C = {} N m s²",
        est(&d.method2.constant_nm, 3),
        est(&d.method2.wheel_aero_coefficient, 3)
    );
    let m1 = &d.method1;
    let _ = writeln!(
        s,
        "  method 1 (energy balance, {} windows): {label} = {} N m, C = {} N m s²",
        m1.windows,
        est(&m1.constant_nm, 3),
        est(&m1.wheel_aero_coefficient, 3)
    );
    let list: Vec<String> = m1
        .c_per_run_with_b_given
        .iter()
        .map(|c| sig(*c, 3))
        .collect();
    let _ = writeln!(
        s,
        "  C per run, the report's way (Eq. 1 with B given): {}{}",
        list.join(", "),
        if with_owc {
            ""
        } else {
            "   (report: 1.53e-5, 1.54e-5, 1.57e-5)"
        }
    );
    if let Some(o) = &d.owc {
        let _ = writeln!(
            s,
            "  OWC moment, method 2 (with-OWC B' minus free B from {}): {} N m",
            o.free_from,
            est(&o.method2_nm, 3)
        );
        if let Some(m) = &o.method1_nm {
            let _ = writeln!(
                s,
                "  OWC moment, method 1 (Eq. 2 per run / ∫ω dt, mean): {} N m   report: method 1 {}, method 2 {}",
                est(m, 3),
                o.report.method1,
                o.report.method2
            );
        }
        let _ = writeln!(
            s,
            "  C with the clutch differs from the free wheel's by {:+.1} %",
            o.aero_with_owc_vs_free * 100.0
        );
    }
    if let Some(k) = &d.skf {
        let _ = writeln!(
            s,
            "  SKF estimate 0.5·μ·P·d = 0.5·{}·{} N·{} m = {} N m; measured B is {:.1} times that",
            k.mu,
            sig(k.radial_load_n, 3),
            k.bore_m,
            sig(k.moment_nm, 3),
            k.measured_over_skf
        );
    }
    let _ = writeln!(s, "  energy split per run (J):  kinetic drop   aero   bearing   OWC   speed-linear   duration [s]");
    for r in &d.energy_split {
        let _ = writeln!(
            s,
            "    run {:<4} {:>10.2} {:>9.2} {:>8.3} {:>6.2} {:>10.3} {:>12.1}",
            r.run, r.kinetic_drop_j, r.aero_j, r.bearing_j, r.owc_j, r.speed_linear_j, r.duration_s
        );
    }
    s.push_str(&diagnosis(diag, "rad/s"));
    s
}

pub fn coastdown(
    input: &str,
    d: &crate::commands::coastdown::CoastDetails,
    up: &indexmap::IndexMap<String, crate::sheet::Parameter>,
    provenance: Option<&str>,
    diag: Option<&crate::diagnose::TraceDiagnosis>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Coast-down ({}) — {input}", d.kind);
    let v = &d.vehicle;
    let _ = writeln!(
        s,
        "  m = {} kg, m_eff = {} kg (three wheels' J/r²), A = {} m², ρ = {} kg/m³",
        sig(v.mass_kg, 4),
        sig(v.mass_effective_kg, 4),
        v.frontal_area_m2,
        v.air_density
    );
    let shown = |k: &str| {
        up.get(k)
            .map(|p| with_interval(p.value, p.ci95, 3))
            .unwrap_or_default()
    };
    let _ = writeln!(
        s,
        "  coastdown_rolling_resistance = {}",
        shown("coastdown_rolling_resistance")
    );
    let _ = writeln!(
        s,
        "  coastdown_drag_coefficient   = {}",
        shown("coastdown_drag_coefficient")
    );
    if let Some(sm) = &d.summary {
        let _ = writeln!(
            s,
            "  the report's Bosch formulas on the fastest and slowest rows: C_D = {}, f_r = {} (no rotating inertia; 28.2 should be 28.3)",
            sig(sm.bosch_drag_coefficient, 3),
            sig(sm.bosch_rolling_resistance, 3)
        );
    }
    for pr in d.pairs.iter().flatten() {
        let _ = writeln!(
            s,
            "  pair [\"{}\",\"{}\"]: f_r = {}, C_D = {}",
            pr.runs[0],
            pr.runs[1],
            sig(pr.rolling_resistance, 3),
            sig(pr.drag_coefficient, 3)
        );
    }
    let not_measured = provenance
        .filter(|p| *p != "measured")
        .map(|p| {
            format!(
                " — on {} coast-downs: this compares what a generator was given, not the car",
                p.to_uppercase()
            )
        })
        .unwrap_or_default();
    for c in [&d.components.rolling, &d.components.drag] {
        let _ = writeln!(
            s,
            "  {}: measured {} vs the sheet's components {} ({:+.1} %) → {}{not_measured}",
            c.part,
            sig(c.measured, 3),
            sig(c.components, 3),
            c.difference_percent,
            if c.agrees { "agrees" } else { "DISAGREES" }
        );
    }
    if let Some(o) = diag {
        s.push_str(&diagnosis(o, "m/s"));
    }
    s
}

pub fn simulate(
    r: &crate::sim::race::RaceResult,
    track: &str,
    laps: u32,
    strategy: &crate::sim::race::Strategy,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Race: {laps} laps of {track}, strategy {strategy:?}, standing start"
    );
    let _ = writeln!(
        s,
        "  {:.0} km/L ({:.3} mL of fuel for {:.0} m), mean speed {:.2} km/h, {:.0} s, {} engine starts, engine on {:.0} s, finish at {:.1} km/h",
        r.km_per_l,
        r.fuel_l * 1000.0,
        r.distance_m,
        r.mean_speed_kmh,
        r.time_s,
        r.engine_starts,
        r.engine_on_s,
        r.final_speed_kmh
    );
    let _ = writeln!(
        s,
        "  {}",
        if r.valid {
            "valid: mean speed at least 30 km/h".to_string()
        } else {
            format!("INVALID: {}", r.invalid.clone().unwrap_or_default())
        }
    );
    let e = &r.energy;
    let _ = writeln!(s, "  energy: engine work {:.1} kJ", e.engine_j / 1000.0);
    for (k, v) in &e.losses {
        let _ = writeln!(
            s,
            "    {:<16} {:>9.2} kJ  {:>5.1} %",
            k,
            v / 1000.0,
            v / e.engine_j * 100.0
        );
    }
    let _ = writeln!(
        s,
        "    {:<16} {:>9.2} kJ",
        "kinetic (finish)",
        e.kinetic_final_j / 1000.0
    );
    let _ = writeln!(
        s,
        "    {:<16} {:>9.2} kJ",
        "potential",
        e.potential_j / 1000.0
    );
    let _ = writeln!(
        s,
        "  the balance closes to {:.1e} of the engine work",
        e.closure_error
    );
    s
}

/// The report's strategy-0 table beside the simulator's.
pub fn calibration_table(rows: &[crate::sim::calibrate::Row]) -> String {
    let mut s = String::from("  band     km/L  report    diff   mean km/h  report\n");
    for r in rows {
        let _ = writeln!(
            s,
            "  {:>2}–{:<2} {:>7.0} {:>7.0} {:+6.1} % {:>9.2} {:>7.2}",
            r.on_kmh,
            r.off_kmh,
            r.km_per_l,
            r.km_per_l_report,
            (r.km_per_l / r.km_per_l_report - 1.0) * 100.0,
            r.mean_speed_kmh,
            r.mean_speed_kmh_report
        );
    }
    s
}

/// The race diagnosis: alignment, warnings, every candidate, the verdict, the gain.
pub fn diagnose_run(
    input: &str,
    track: &str,
    g: &crate::diagnose::Diagnosis,
    d: &crate::commands::diagnose::DiagnoseDetails,
) -> String {
    use crate::diagnose::effect_name;
    let mut s = String::new();
    let _ = writeln!(s, "Run diagnosis — {input} on {track}");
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
    let or_dash = |x: Option<String>| x.unwrap_or_else(|| "—".into());
    for t in &d.trials {
        let _ = writeln!(
            s,
            "    candidate {:<15} {:>12}  ΔAICc {:>8}  p {:>9} (threshold {:.1e})  → {}",
            effect_name(t.effect),
            or_dash(t.value.map(|v| sig(v, 3))),
            or_dash(t.delta_aicc.map(|v| format!("{v:.1}"))),
            or_dash(t.p_value.map(|v| format!("{v:.1e}"))),
            t.p_threshold,
            t.note
        );
    }
    if let Some(n) = &g.noise {
        let model = if n.rho > 0.0 {
            format!(
                "AR(1), ρ = {:.2} between consecutive samples (estimated; every arc whitened)",
                n.rho
            )
        } else {
            "white (the residuals show no lag-1 correlation)".into()
        };
        let _ = writeln!(s, "  noise model: {model}");
    }
    if g.effects.is_empty() && g.undecidable.is_empty() {
        let _ = writeln!(s, "  effects: none — the sheet's model explains the run");
    }
    if !g.detectable.is_empty() {
        let parts: Vec<String> = g
            .detectable
            .iter()
            .map(|x| {
                format!(
                    "{} ≥ {} {}",
                    effect_name(x.effect),
                    sig(x.min_value, 2),
                    x.unit
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "  not named; this log would have named (90 % power): {}",
            parts.join(", ")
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
    s.push_str(&diagnose_gain(g, d));
    s
}

/// The held-out and replay lines of the race diagnosis.
fn diagnose_gain(
    g: &crate::diagnose::Diagnosis,
    d: &crate::commands::diagnose::DiagnoseDetails,
) -> String {
    let mut s = String::new();
    let r = &d.replay;
    let _ = writeln!(
        s,
        "  held out (leave one lap out): speed RMSE {:.3} → {:.3} km/h",
        g.heldout.baseline_rmse, g.heldout.extended_rmse
    );
    let _ = writeln!(
        s,
        "  free replay of every lap from its logged start, fitted switch times: speed RMSE {:.3} → {:.3} km/h",
        r.speed_rmse_kmh.before, r.speed_rmse_kmh.after,
    );
    let measured = r
        .km_per_l
        .measured
        .map(|m| format!(", logged {m:.0}"))
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "  km/L of the replay: {:.0} with the sheet's model, {:.0} with the effects{measured}",
        r.km_per_l.before, r.km_per_l.after
    );
    if let Some(race) = &d.race {
        let _ = writeln!(
            s,
            "  km/L of the race (simulate, band {:.1}–{:.1} km/h as inferred from the log, {} laps): {:.0} with the sheet's model, {:.0} with the effects",
            race.band_kmh[0], race.band_kmh[1], race.laps, race.km_per_l.before, race.km_per_l.after
        );
    }
    s
}

pub fn optimize(
    r: &crate::optimize::GridResult,
    rows: &[(String, crate::optimize::Evaluated)],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Grid search: {} races in {:.1} s ({:.0} races/s); admissible = valid with mean speed ≥ {:.1} km/h",
        r.evaluated,
        r.seconds,
        r.evaluated as f64 / r.seconds.max(1e-9),
        30.0 + r.margin_kmh
    );
    let _ = writeln!(s, "  best admissible strategies:\n    strategy                               km/L   mean km/h");
    for e in r.ranking.iter().take(10) {
        let _ = writeln!(
            s,
            "    {:<36} {:>6.0} {:>10.2}",
            strategy_label(&e.strategy),
            e.km_per_l,
            e.mean_speed_kmh
        );
    }
    let best = r.best.as_ref().map(|b| b.km_per_l);
    let _ = writeln!(s, "  comparison on the same model:\n    strategy                               km/L   mean km/h  valid  grid best gains");
    for (l, e) in rows {
        let gain = best
            .map(|b| format!("{:+.1} %", (b / e.km_per_l - 1.0) * 100.0))
            .unwrap_or_else(|| "—".into());
        let _ = writeln!(
            s,
            "    {:<36} {:>6.0} {:>10.2}  {:<5}  {gain}",
            l,
            e.km_per_l,
            e.mean_speed_kmh,
            if e.valid { "yes" } else { "no" }
        );
    }
    s
}

pub fn strategy_label(s: &crate::sim::race::Strategy) -> String {
    use crate::sim::race::Strategy;
    match *s {
        Strategy::Band { on_kmh, off_kmh } => format!("band {on_kmh}–{off_kmh}"),
        Strategy::Finish {
            on_kmh,
            off_kmh,
            finish_m,
        } => format!("finish {on_kmh}–{off_kmh}, {finish_m:.0} m"),
        Strategy::Corner { on_kmh, off_kmh } => format!("corner {on_kmh}–{off_kmh}"),
    }
}

pub fn robustness(
    rows: &[crate::optimize::Robustness],
    rec: Option<&crate::optimize::Robustness>,
) -> String {
    let mut s = String::from(
        "  robustness: the driver 0.5 s late and reading the speed 1 km/h high or low (worst case):\n    strategy                               km/L  worst km/L   loss   worst mean km/h  still valid\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "    {:<36} {:>6.0} {:>10.0} {:>6.1} % {:>12.2}      {}",
            r.label,
            r.km_per_l,
            r.worst_km_per_l,
            r.loss * 100.0,
            r.worst_mean_speed_kmh,
            if r.robust { "yes" } else { "no" }
        );
    }
    match rec {
        Some(r) => {
            let _ = writeln!(s, "  recommended (best worst case that stays valid): {} — {:.0} km/L, {:.0} km/L at worst", r.label, r.km_per_l, r.worst_km_per_l);
        }
        None => s.push_str(
            "  no strategy stays valid in the worst case: widen the margin (--margin-kmh)\n",
        ),
    }
    s
}

pub fn burn_map(
    d: &crate::optimize::dp::DpResult,
    burns: &[crate::optimize::dp::Burn],
    grid_best: Option<&crate::optimize::Evaluated>,
) -> String {
    let mut s = format!(
        "  dynamic programming: {:.0} km/L at {:.2} km/h in the full simulator ({} schedules simulated, {:.2} s; the reduced model's own estimate {:.0})",
        d.full.km_per_l, d.full.mean_speed_kmh, d.evaluated, d.seconds, d.reduced_km_per_l
    );
    if let Some(g) = grid_best {
        let _ = write!(
            s,
            "; {:+.2} % against the best grid strategy ({:.0} km/L)",
            (d.full.km_per_l / g.km_per_l - 1.0) * 100.0,
            g.km_per_l
        );
    }
    s.push_str("\n  burn map (start the engine at, stop at — lap position, m; speeds of the full simulation):\n");
    let mut lap = 0;
    for b in burns {
        if b.lap != lap {
            lap = b.lap;
            let _ = write!(s, "    lap {lap}:");
        }
        let _ = write!(
            s,
            " {:.0}→{:.0} ({:.1}→{:.1} km/h)",
            b.start_m, b.stop_m, b.start_kmh, b.stop_kmh
        );
        if burns
            .iter()
            .rfind(|x| x.lap == lap)
            .is_some_and(|x| std::ptr::eq(x, b))
        {
            s.push('\n');
        }
    }
    s
}

pub fn uncertainty(
    r: &crate::uncertainty::UncertaintyResult,
    strategy: &crate::sim::race::Strategy,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Uncertainty ({}, {} draws in {:.1} s): km/L {:.0} [{:.0}, {:.0}], mean speed {:.2} [{:.2}, {:.2}] km/h; {:.0} % of the draws valid",
        strategy_label(strategy),
        r.draws,
        r.seconds,
        r.km_per_l.value,
        r.km_per_l.ci95[0],
        r.km_per_l.ci95[1],
        r.mean_speed_kmh.value,
        r.mean_speed_kmh.ci95[0],
        r.mean_speed_kmh.ci95[1],
        r.valid_fraction * 100.0
    );
    let _ = writeln!(s, "  shares of the km/L variance (first order; their sum is {:.2} × the Monte Carlo variance):", r.linear_over_mc);
    for sh in r.shares.iter().filter(|x| x.share > 0.001) {
        let _ = writeln!(
            s,
            "    {:<32} {:>6.1} %   ({:+.1} km/L per σ, {})",
            sh.key,
            sh.share * 100.0,
            sh.sensitivity,
            sh.origin
        );
    }
    let _ = writeln!(s, "  which measurement to improve (the km/L interval narrows by, if that source's intervals were halved):");
    for i in r.improve.iter().filter(|x| x.interval_reduction > 0.0005) {
        let _ = writeln!(
            s,
            "    {:<20} {:>5.1} %",
            i.rig,
            i.interval_reduction * 100.0
        );
    }
    s
}

/// The pendulum counts as a model: per protocol, the mean count observed,
/// the Coulomb-only fit's and the extended fit's.
pub fn pendulum_counts_model(
    protocols: &[crate::commands::pendulum::ProtocolCounts],
    speed_linear: bool,
) -> String {
    let mut s =
        String::from("  counts as a model (periods from A0 to A1, linearised energy balance):\n");
    let extended = if speed_linear {
        "Coulomb + speed-linear"
    } else {
        "extended (= baseline)"
    };
    for p in protocols {
        let _ = writeln!(
            s,
            "    {}°→{}°: {:.2} periods observed ({:.2} per degree); Coulomb-only fit {:.2}; {extended} {:.2}",
            p.start_deg,
            p.end_deg,
            p.observed,
            p.observed / (p.start_deg - p.end_deg),
            p.coulomb,
            p.extended
        );
    }
    s
}

/// The two keys a speed-linear pendulum result writes.
pub fn pendulum_written(
    key: &str,
    up: &indexmap::IndexMap<String, crate::sheet::Parameter>,
) -> String {
    let shown = |k: &str| {
        up.get(k)
            .map(|p| with_interval(p.value, p.ci95, 3))
            .unwrap_or_default()
    };
    format!(
        "  written: {key} = f0 = {}, {key}_speed_linear = f1 = {} s/m (Coulomb alone does not fit these counts)\n",
        shown(key),
        shown(&format!("{key}_speed_linear"))
    )
}

/// The head of a pendulum trace fit.
pub fn pendulum_trace(input: &str, tests: usize, f0: &Estimate, inertia: &Estimate) -> String {
    format!(
        "Pendulum trace — {input}\n  exact Eq. 13 fit over {tests} test(s): f0 = {}, I_cg = {} kg m²\n",
        with_interval(f0.value, Some(f0.ci95()), 3),
        with_interval(inertia.value, Some(inertia.ci95()), 3)
    )
}

/// The calibration of `engine_efficiency_peak` on the strategy-0 table.
pub fn calibration(c: &crate::sim::calibrate::Calibration, track: &str) -> String {
    let mut s = format!(
        "Calibration of engine_efficiency_peak on the report's strategy-0 table ({track}):\n"
    );
    let _ = writeln!(s, "  engine_efficiency_peak = {:.6}", c.efficiency_peak);
    s.push_str(&calibration_table(&c.rows));
    let _ = writeln!(
        s,
        "  worst: km/L {:.1} %, mean speed {:.2} km/h",
        c.worst_km_per_l * 100.0,
        c.worst_mean_speed_kmh
    );
    s
}

/// A design change's paired gain.
pub fn whatif(
    w: &crate::uncertainty::WhatIf,
    sets: &[String],
    exts: &[String],
    strategy: &crate::sim::race::Strategy,
) -> String {
    let extensions = if exts.is_empty() {
        String::new()
    } else {
        format!(" + {}", exts.join(", "))
    };
    format!(
        "What if {}{extensions}: {:.0} → {:.0} km/L, gain {:+.2} % [{:+.2}, {:+.2}] % over {} paired draws ({})\n",
        sets.join(", "),
        w.km_per_l_base,
        w.km_per_l,
        w.gain.value * 100.0,
        w.gain.ci95[0] * 100.0,
        w.gain.ci95[1] * 100.0,
        w.draws,
        strategy_label(strategy)
    )
}

/// The design changes ranked by their km/L gain.
pub fn design_changes(ranked: &[(&str, crate::uncertainty::WhatIf)]) -> String {
    let mut t = String::from(
        "  design change                                                        km/L    gain [95 %]\n",
    );
    for (label, w) in ranked {
        let _ = writeln!(
            t,
            "  {:<68} {:>5.0}  {:+.1} % [{:+.1}, {:+.1}]",
            label,
            w.km_per_l,
            w.gain.value * 100.0,
            w.gain.ci95[0] * 100.0,
            w.gain.ci95[1] * 100.0
        );
    }
    t
}

//! The rig reductions as text: each value with its interval beside the
//! paper's, and the trace rigs' diagnosis.

use super::{diagnosis, est, report_of, updated};
use crate::fit::Estimate;
use crate::paper::results;
use crate::render::{sig, with_interval};
use crate::rig::cg::CgReduction;
use crate::rig::inertia::{InertiaChoice, InertiaReduction};
use crate::rig::pendulum::PendulumReduction;
use std::fmt::Write;

/// The CG reduction, each value beside the paper's when the data is the
/// report's own (`paper`).
pub fn cg(red: &CgReduction, input: &str, paper: bool) -> String {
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
        let paper = if paper {
            format!("   report: {}", report_of(k))
        } else {
            String::new()
        };
        let _ = writeln!(s, "  {k:<11} {} {u}{paper}", est(e, 4));
    }
    if paper {
        let _ = writeln!(
            s,
            "  The report's 223 mm comes from a dimensionally inconsistent formula; h = R + L(φ − φ*)/tanθ gives {} mm.",
            sig(red.cg_height_m.value * 1000.0, 3)
        );
    }
    let enough = red
        .raise_for_10mm_m
        .is_some_and(|p| p <= red.raise_m * 1.005);
    if enough {
        let _ = writeln!(
            s,
            "  The {} mm raise already gives h to ±10 mm with these scales.",
            sig(red.raise_m * 1000.0, 3)
        );
    } else if let (Some(p), Some(th)) = (red.raise_for_10mm_m, red.tilt_for_10mm_deg) {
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

/// The pendulum reduction: per test, per protocol, the mean and the exact model's value.
pub fn pendulum(red: &PendulumReduction, input: &str, key: &str, paper: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Rolling resistance by pendulum — {input}");
    let note = if paper {
        " (report: 443.34 for r = 236, h = 122 mm)"
    } else {
        ""
    };
    let _ = writeln!(
        s,
        "  K = 4r/h = {:.2}° per unit f_r per period{note}",
        red.attenuation_factor_deg
    );
    s.push_str(&pendulum_tests(red));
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
    if paper {
        let _ = writeln!(
            s,
            "  report (C.3, appendix 3): dry asphalt {}, lower bar removed {}, wet until stop ≈ 0.0006 (discarded)",
            results::PENDULUM_ASPHALT,
            results::PENDULUM_ASPHALT_LIGHT
        );
    }
    if red.until_stop_tests > 0 {
        let _ = writeln!(
            s,
            "  note: {} test(s) ran until the pendulum stopped; their slow final swings give low f_r (the report discarded such tests)",
            red.until_stop_tests
        );
    }
    s
}

/// One line per pendulum test: the count, the period and both coefficients.
fn pendulum_tests(red: &PendulumReduction) -> String {
    let mut s = String::new();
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
            // Counted periods as counted; a fractional count (a timed trace) to 0.01.
            if t.periods.fract() == 0.0 {
                format!("{}", t.periods)
            } else {
                format!("{:.2}", t.periods)
            },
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
    s
}

/// The pendulum counts as a model: per protocol, the mean count observed,
/// the Coulomb-only fit's and the extended fit's.
pub(crate) fn pendulum_counts_model(
    protocols: &[crate::details::pendulum::ProtocolCounts],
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
pub(crate) fn pendulum_written(
    key: &str,
    up: &indexmap::IndexMap<String, crate::sheet::Parameter>,
) -> String {
    let shown = |k: &str| updated(up, k);
    format!(
        "  written: {key} = f0 = {}, {key}_speed_linear = f1 = {} s/m (Coulomb alone does not fit these counts)\n",
        shown(key),
        shown(&format!("{key}_speed_linear"))
    )
}

/// The head of a pendulum trace fit.
pub(crate) fn pendulum_trace(
    input: &str,
    tests: usize,
    f0: &Estimate,
    inertia: &Estimate,
) -> String {
    format!(
        "Pendulum trace — {input}\n  exact Eq. 13 fit over {tests} test(s): f0 = {}, I_cg = {} kg m²\n",
        with_interval(f0.value, Some(f0.ci95()), 3),
        with_interval(inertia.value, Some(inertia.ci95()), 3)
    )
}

/// The inertia reduction: per mass, the friction test and the value kept.
pub fn inertia(red: &InertiaReduction, input: &str, paper: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Wheel inertia by falling mass — {input}");
    let _ = writeln!(
        s,
        "  group     n   mean [kg m²]  sd        95 % t half-width  report-style 1.96·s/√n"
    );
    for g in red.by_mass.iter().chain(red.by_position.iter()) {
        if g.n < 2 {
            // One drop has no scatter: its sd and intervals are not zero but unknown.
            let _ = writeln!(
                s,
                "  {:<8} {:>2}   {:.5}       not computable (n = 1): one drop has no scatter",
                g.label, g.n, g.mean_kgm2
            );
            continue;
        }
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
    if paper {
        let _ = writeln!(
            s,
            "  mean of the per-mass means: {:.5} (report: {}); report's 45 g interval ±{} is 1.96·s/√n, the t half-width is ±{:.5}",
            red.mean_of_mass_means_kgm2,
            results::WHEEL_INERTIA_FRONT,
            results::INERTIA_45G_HALF_WIDTH,
            red.by_mass.first().map(|g| g.t_half_width).unwrap_or(f64::NAN)
        );
    } else {
        let _ = writeln!(
            s,
            "  mean of the per-mass means: {:.5}",
            red.mean_of_mass_means_kgm2
        );
    }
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

/// The spin-down: both methods, the OWC or SKF comparison, the energy split and the diagnosis.
pub fn spindown(
    input: &str,
    d: &crate::details::spindown::SpindownDetails,
    diag: &crate::diagnose::TraceDiagnosis,
    with_owc: bool,
    paper: bool,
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
        if with_owc || !paper {
            ""
        } else {
            "   (report: 1.53e-5, 1.54e-5, 1.57e-5)"
        }
    );
    s.push_str(&owc_or_skf(d, paper));
    s.push_str(&energy_split_table(&d.energy_split));
    s.push_str(&diagnosis(diag, "rad/s"));
    s
}

/// The OWC moment by both methods, or (free wheel) the SKF comparison.
fn owc_or_skf(d: &crate::details::spindown::SpindownDetails, paper: bool) -> String {
    let mut s = String::new();
    if let Some(o) = &d.owc {
        let _ = writeln!(
            s,
            "  OWC moment, method 2 (with-OWC B' minus free B from {}): {} N m",
            o.free_from,
            est(&o.method2_nm, 3)
        );
        if let Some(m) = &o.method1_nm {
            let report = if paper {
                format!(
                    "   report: method 1 {}, method 2 {}",
                    o.report.method1, o.report.method2
                )
            } else {
                String::new()
            };
            let _ = writeln!(
                s,
                "  OWC moment, method 1 (Eq. 2 per run / ∫ω dt, mean): {} N m{report}",
                est(m, 3)
            );
        }
        let _ = writeln!(
            s,
            "  C with the clutch differs from the free wheel's by {:+.1} %",
            o.aero_with_owc_vs_free * 100.0
        );
    }
    // Without the wheel's mass there is no load, and no SKF estimate to compare with.
    if let Some(k) = d
        .skf
        .as_ref()
        .filter(|k| k.radial_load_n > 0.0 && k.measured_over_skf.is_finite())
    {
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
    s
}

/// The spin-down's energy split, one line per run.
fn energy_split_table(rows: &[crate::rig::spindown::EnergySplit]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "  energy split per run (J):  kinetic drop   aero   bearing   OWC   speed-linear   duration [s]");
    for r in rows {
        let _ = writeln!(
            s,
            "    run {:<4} {:>10.2} {:>9.2} {:>8.3} {:>6.2} {:>10.3} {:>12.1}",
            r.run, r.kinetic_drop_j, r.aero_j, r.bearing_j, r.owc_j, r.speed_linear_j, r.duration_s
        );
    }
    s
}

/// The coast-down: the lumped values, the pairs, the components' verdicts and the diagnosis.
pub fn coastdown(
    input: &str,
    d: &crate::details::coastdown::CoastDetails,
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
    let shown = |k: &str| updated(up, k);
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
        if !sm.has_interval {
            let _ = writeln!(
                s,
                "  no interval: two distinct rows determine the two constants exactly (a row given twice counts once); a third row at another speed gives one"
            );
        }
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
            match c.agrees {
                Some(true) => "agrees",
                Some(false) => "DISAGREES",
                None => "cannot be judged: neither side has an interval",
            }
        );
    }
    if let Some(o) = diag {
        s.push_str(&diagnosis(o, "m/s"));
    }
    s
}

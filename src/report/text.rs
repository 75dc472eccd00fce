//! Human-readable output of each reduction.

use super::{sig, with_interval};
use crate::fit::Estimate;
use crate::reference::{report_value, results};
use crate::rig::cg::CgReduction;
use crate::rig::inertia::{InertiaChoice, InertiaReduction};
use crate::rig::pendulum::PendulumReduction;
use std::fmt::Write;

fn est(e: &Estimate, digits: usize) -> String {
    with_interval(e.value, Some(e.ci95()), digits)
}

fn report_of(key: &str) -> String {
    report_value(key)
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

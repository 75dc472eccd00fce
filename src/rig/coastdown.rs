//! Whole-vehicle coast-down (report section C.2; SAE J1263/J2263).
//!
//! **m_eff·dv/dt = −(f_r·m·g + ½·ρ·C_D·A·v²)**, m_eff = m + Σ J/r² over the
//! three wheels (their rotation is decelerated too).
//!
//! - Two-speed summary (Bosch, as printed in the report): a_i = ΔV/t in
//!   (km/h)/s at the mean speeds V_i in km/h, C_D = 6·M·(a₁ − a₂)/(A·(V₁² − V₂²)),
//!   f_r = 28.2·(a₂V₁² − a₁V₂²)/(1000·(V₁² − V₂²)). Derived: a = 3.6·f_r·g +
//!   ρ·C_D·A·V²/(2·3.6·M), so the 6 is 7.2/ρ with ρ = 1.2 kg/m³ and the 28.2 is
//!   1000/(3.6·g) = 28.3 with g = 9.81 — the printed constant is 0.4 % low, and
//!   both ignore the wheels' rotating inertia. We fit a = α + β·V² by least
//!   squares over all rows (intervals from three rows on) with m_eff.
//! - Traces: v(t) of every run fitted by integrating the law (RK4), one start
//!   speed per run; with `direction`, runs both ways are also paired (the
//!   standards' way) and each pair fitted alone, so wind and grade cancel in
//!   the pair mean. Candidates: `speed-linear` (f_r + f1·v), `wind` (air speed
//!   v + w·direction) and `grade` (m·g·s·direction), the last two only with
//!   `direction`.

use crate::diagnose::Effect;
use crate::diagnose::{Candidate, TraceModel};
use crate::fit::{linear_least_squares, Estimate, FitError};
use crate::io::measurements::TraceRun;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// The car as the coast-down sees it: mass, effective mass, frontal area, air density, g.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CoastVehicle {
    pub mass_kg: f64,
    /// m + Σ J/r².
    pub mass_effective_kg: f64,
    pub frontal_area_m2: f64,
    pub air_density: f64,
    pub g_mps2: f64,
}

impl CoastVehicle {
    /// The vehicle of mass `mass_kg` with `wheels` wheels of inertia `wheel_inertia` and radius `wheel_radius`.
    pub fn new(
        mass_kg: f64,
        wheel_inertia: f64,
        wheel_radius: f64,
        wheels: f64,
        frontal_area_m2: f64,
        air_density: f64,
    ) -> CoastVehicle {
        CoastVehicle {
            mass_kg,
            mass_effective_kg: mass_kg + wheels * wheel_inertia / (wheel_radius * wheel_radius),
            frontal_area_m2,
            air_density,
            g_mps2: crate::units::G_MPS2,
        }
    }
}

/// The report's Bosch formulas, exactly as printed (a in (km/h)/s, V in km/h).
pub(crate) fn bosch(mass_kg: f64, area_m2: f64, a1: f64, v1: f64, a2: f64, v2: f64) -> (f64, f64) {
    let cd = 6.0 * mass_kg * (a1 - a2) / (area_m2 * (v1 * v1 - v2 * v2));
    let fr = 28.2 * (a2 * v1 * v1 - a1 * v2 * v2) / (1000.0 * (v1 * v1 - v2 * v2));
    (cd, fr)
}

/// One row of a two-speed summary.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryRow {
    pub v_start_kmh: f64,
    pub v_stop_kmh: f64,
    pub time_s: f64,
}

#[derive(Debug, Clone, Serialize)]
/// A two-speed summary reduced.
pub struct SummaryReduction {
    pub rows: usize,
    /// Report formulas on the highest- and lowest-speed rows.
    pub bosch_drag_coefficient: f64,
    pub bosch_rolling_resistance: f64,
    /// Least squares with m_eff; interval `None` with only two rows.
    pub drag_coefficient: Estimate,
    pub rolling_resistance: Estimate,
    pub has_interval: bool,
}

/// Reduce a two-speed summary: the report's Bosch formulas and least squares with m_eff.
pub fn reduce_summary(
    rows: &[SummaryRow],
    veh: &CoastVehicle,
) -> Result<SummaryReduction, FitError> {
    if rows.len() < 2 {
        return Err(FitError::TooFew {
            what: "coast-down summary".into(),
            n: rows.len(),
            p: 2,
            need: 2,
        });
    }
    let a: Vec<f64> = rows
        .iter()
        .map(|r| (r.v_start_kmh - r.v_stop_kmh) / r.time_s)
        .collect();
    let v: Vec<f64> = rows
        .iter()
        .map(|r| 0.5 * (r.v_start_kmh + r.v_stop_kmh))
        .collect();
    let hi = (0..rows.len())
        .max_by(|&i, &j| v[i].total_cmp(&v[j]))
        .unwrap_or(0);
    let lo = (0..rows.len())
        .min_by(|&i, &j| v[i].total_cmp(&v[j]))
        .unwrap_or(0);
    let (bcd, bfr) = bosch(veh.mass_kg, veh.frontal_area_m2, a[hi], v[hi], a[lo], v[lo]);
    // a [(km/h)/s] = α + β·V² with α = 3.6·f_r·g·m/m_eff, β = ρ·C_D·A/(2·3.6·m_eff).
    let to_fr = veh.mass_effective_kg / (3.6 * veh.g_mps2 * veh.mass_kg);
    let to_cd = 2.0 * 3.6 * veh.mass_effective_kg / (veh.air_density * veh.frontal_area_m2);
    // Rows pasted again are one measurement: an interval needs a third
    // distinct row (another speed, or a repeat with its own time).
    let distinct = (0..rows.len())
        .filter(|&i| {
            let key = |r: &SummaryRow| [r.v_start_kmh, r.v_stop_kmh, r.time_s].map(f64::to_bits);
            !rows[..i].iter().any(|r| key(r) == key(&rows[i]))
        })
        .count();
    let (alpha, beta, has_interval) = if distinct >= 3 {
        let x = DMatrix::from_fn(rows.len(), 2, |i, j| if j == 0 { 1.0 } else { v[i] * v[i] });
        let f = linear_least_squares("coast-down summary", &x, &DVector::from_vec(a.clone()))?;
        (f.estimate(0), f.estimate(1), true)
    } else {
        let beta = (a[hi] - a[lo]) / (v[hi] * v[hi] - v[lo] * v[lo]);
        let alpha = a[lo] - beta * v[lo] * v[lo];
        let exact = |x| Estimate {
            value: x,
            std_err: 0.0,
            dof: f64::INFINITY,
        };
        (exact(alpha), exact(beta), false)
    };
    let scale = |e: Estimate, k: f64| Estimate {
        value: e.value * k,
        std_err: e.std_err * k,
        dof: e.dof,
    };
    Ok(SummaryReduction {
        rows: rows.len(),
        bosch_drag_coefficient: bcd,
        bosch_rolling_resistance: bfr,
        drag_coefficient: scale(beta, to_cd),
        rolling_resistance: scale(alpha, to_fr),
        has_interval,
    })
}

/// Coast-down traces as a [`TraceModel`]. Baseline parameters: f_r and C_D.
#[derive(Debug, Clone)]
pub struct CoastData {
    pub runs: Vec<TraceRun>,
    pub vehicle: CoastVehicle,
}

/// dv/dt of the coast-down law with the candidate effects.
pub(crate) fn decel(
    v: f64,
    veh: &CoastVehicle,
    f_r: f64,
    cd: f64,
    effects: &[(Effect, f64)],
    direction: f64,
) -> f64 {
    let mut f = f_r;
    let mut air = v;
    let mut grade = 0.0;
    for (e, x) in effects {
        match e {
            Effect::SpeedLinear => f += x * v,
            Effect::Wind => air = v + x * direction,
            Effect::Grade => grade = x * direction,
            _ => {}
        }
    }
    let force = f * veh.mass_kg * veh.g_mps2
        + 0.5 * veh.air_density * cd * veh.frontal_area_m2 * air * air.abs()
        + veh.mass_kg * veh.g_mps2 * grade;
    -force / veh.mass_effective_kg
}

/// Integrate v from (t[0], v₀) to every time of `t` (RK4, 4 sub-steps per interval).
pub(crate) fn integrate(
    t: &[f64],
    v0: f64,
    veh: &CoastVehicle,
    f_r: f64,
    cd: f64,
    effects: &[(Effect, f64)],
    direction: f64,
) -> Vec<f64> {
    crate::fit::integrate_decay(t, v0, 4, |v| decel(v, veh, f_r, cd, effects, direction))
}

impl CoastData {
    fn has_direction(&self) -> bool {
        self.runs.iter().all(|r| r.direction.is_some())
    }
}

impl TraceModel for CoastData {
    fn baseline_terms(&self) -> Vec<String> {
        vec!["rolling".into(), "aero".into()]
    }
    fn baseline_start(&self) -> Vec<f64> {
        vec![0.003, 0.15]
    }
    fn baseline_scales(&self) -> Vec<f64> {
        vec![0.003, 0.15]
    }
    fn candidates(&self) -> Vec<Candidate> {
        let mut c = vec![Candidate {
            effect: Effect::SpeedLinear,
            unit: "s/m",
            scale: 1e-4,
            // f1·v at 15 m/s: fifty times a tyre's f_r
            limit: 0.01,
        }];
        if self.has_direction() {
            c.push(Candidate {
                effect: Effect::Wind,
                unit: "m/s",
                scale: 1.0,
                // 25 m/s (90 km/h): no one coasts in a gale
                limit: 25.0,
            });
            c.push(Candidate {
                effect: Effect::Grade,
                unit: "1",
                scale: 1e-3,
                // 10 %: no test straight is that steep
                limit: 0.1,
            });
        }
        c
    }
    crate::diagnose::start_value_nuisance!();
    fn run_residuals(
        &self,
        run: usize,
        baseline: &[f64],
        effects: &[(Effect, f64)],
        nuisance: &[f64],
    ) -> Vec<f64> {
        let r = &self.runs[run];
        let d = r.direction.unwrap_or(1.0);
        let model = integrate(
            &r.t_s,
            nuisance[0],
            &self.vehicle,
            baseline[0],
            baseline[1],
            effects,
            d,
        );
        r.value.iter().zip(model).map(|(m, p)| m - p).collect()
    }
    fn run_speed(&self, run: usize) -> Vec<f64> {
        self.runs[run].value.clone()
    }
}

/// What the sheet's components predict for the lumped coast-down values.
#[derive(Debug, Clone, Serialize)]
pub struct ComponentPrediction {
    /// Tyres + bearings (3 wheels) + one-way clutch, as a rolling coefficient.
    pub rolling_resistance: f64,
    pub rolling_parts: Vec<(String, f64)>,
    /// Shell + the wheels' rotational aero, as a drag coefficient on A.
    pub drag_coefficient: f64,
    pub drag_parts: Vec<(String, f64)>,
}

/// Inputs: tyre f_r, bearing moment per wheel, OWC moment (coasting), shell C_D,
/// wheel aero coefficient C (moment C·ω²), wheel radius.
pub(crate) fn component_prediction(
    veh: &CoastVehicle,
    tyre: f64,
    bearing_nm: f64,
    owc_nm: f64,
    shell_cd: f64,
    wheel_aero: f64,
    radius_m: f64,
) -> ComponentPrediction {
    let per_force = 1.0 / (radius_m * veh.mass_kg * veh.g_mps2);
    let bearings = WHEELS * bearing_nm * per_force;
    let owc = owc_nm * per_force;
    let wheels_cd = wheels_aero_as_cd(veh, wheel_aero, radius_m);
    ComponentPrediction {
        rolling_resistance: tyre + bearings + owc,
        rolling_parts: vec![
            ("tyres".into(), tyre),
            ("bearings".into(), bearings),
            ("one-way clutch".into(), owc),
        ],
        drag_coefficient: shell_cd + wheels_cd,
        drag_parts: vec![
            ("shell".into(), shell_cd),
            ("wheel rotation".into(), wheels_cd),
        ],
    }
}

/// Vera's wheels: two front, one rear (each with bearings and aero moment).
pub const WHEELS: f64 = 3.0;

/// ΔC_D of the wheels' aero moment coefficient C (each wheel): a moment
/// C·ω² = C·v²/r² resists like a force C·v²/r³ = ½ρ·ΔC_D·A·v², so
/// ΔC_D = 2·wheels·C/(ρ·A·r³).
fn wheels_aero_as_cd(veh: &CoastVehicle, c: f64, radius_m: f64) -> f64 {
    2.0 * WHEELS * c / (veh.air_density * radius_m.powi(3) * veh.frontal_area_m2)
}

/// Standard uncertainties of the components (tyre, bearing, OWC, shell C_D,
/// wheel aero), 0 where the sheet has none.
#[derive(Debug, Clone, Copy, Default)]
pub struct ComponentUncertainty {
    pub tyre: f64,
    pub bearing_nm: f64,
    pub owc_nm: f64,
    pub shell_cd: f64,
    pub wheel_aero: f64,
}

/// Standard uncertainty of the predicted rolling coefficient and drag
/// coefficient: the components' uncertainties through the same sums as
/// [`component_prediction`], independent, in quadrature.
pub(crate) fn prediction_uncertainty(
    veh: &CoastVehicle,
    u: &ComponentUncertainty,
    radius_m: f64,
) -> (f64, f64) {
    let per_force = 1.0 / (radius_m * veh.mass_kg * veh.g_mps2);
    let rolling = u
        .tyre
        .hypot(WHEELS * u.bearing_nm * per_force)
        .hypot(u.owc_nm * per_force);
    let drag = u
        .shell_cd
        .hypot(wheels_aero_as_cd(veh, u.wheel_aero, radius_m));
    (rolling, drag)
}

/// Coverage factor of a component prediction's uncertainty: the components
/// carry standard uncertainties of many dof (or type B), so normal, 95 %.
pub const COMPONENT_COVERAGE: f64 = 1.96;

/// A lumped coast-down value against what the components predict.
#[derive(Debug, Clone, Serialize)]
pub struct Agreement {
    pub part: String,
    pub measured: f64,
    /// `null` where the measurement has no interval (a two-row summary fits exactly).
    pub measured_ci95: Option<[f64; 2]>,
    pub components: f64,
    pub difference_percent: f64,
    /// The difference lies within the combined 95 % half-width: the
    /// measurement's t half-width and 1.96 × the prediction's uncertainty.
    /// Whether the difference is inside the combined interval; `null` where neither side has one.
    pub agrees: Option<bool>,
}

/// Judge `measured` against the components' `predicted` value of standard uncertainty `u_predicted`.
pub(crate) fn agreement(
    part: &str,
    measured: &Estimate,
    predicted: f64,
    u_predicted: f64,
) -> Agreement {
    let diff = measured.value - predicted;
    let half = measured
        .half_width()
        .hypot(COMPONENT_COVERAGE * u_predicted);
    Agreement {
        part: part.into(),
        measured: measured.value,
        measured_ci95: (measured.std_err > 0.0).then(|| measured.ci95()),
        components: predicted,
        difference_percent: diff / predicted * 100.0,
        // Without an interval on either side the difference cannot be judged (`null`).
        agrees: (half > 0.0).then_some(diff.abs() <= half),
    }
}

/// One (+1, −1) pair of runs fitted alone with the baseline (the standards' way).
#[derive(Debug, Clone, Serialize)]
pub struct PairFit {
    pub runs: [String; 2],
    pub rolling_resistance: f64,
    pub drag_coefficient: f64,
}

/// The i-th run one way with the i-th the other way, each pair fitted alone;
/// wind and grade cancel in the pair (SAE J1263). A pair whose fit fails is left out.
pub(crate) fn direction_pairs(model: &CoastData) -> Vec<PairFit> {
    let way = |d: f64| -> Vec<usize> {
        (0..model.runs.len())
            .filter(|&i| model.runs[i].direction == Some(d))
            .collect()
    };
    let (plus, minus) = (way(1.0), way(-1.0));
    plus.iter()
        .zip(&minus)
        .filter_map(|(&a, &b)| {
            let f = crate::diagnose::fit(model, &[], &[a, b]).ok()?;
            Some(PairFit {
                runs: [model.runs[a].run.clone(), model.runs[b].run.clone()],
                rolling_resistance: f.params[0],
                drag_coefficient: f.params[1],
            })
        })
        .collect()
}

/// The pairs' mean values with their t-intervals (from two pairs on).
#[derive(Debug, Clone, Serialize)]
pub struct PairMean {
    pub rolling_resistance: Option<Estimate>,
    pub drag_coefficient: Option<Estimate>,
}

/// The mean of the direction pairs' values (from two pairs on).
pub(crate) fn pair_mean(pairs: &[PairFit]) -> PairMean {
    let mean = |f: fn(&PairFit) -> f64| {
        let v: Vec<f64> = pairs.iter().map(f).collect();
        (v.len() >= 2).then(|| crate::fit::mean_estimate(&v))
    };
    PairMean {
        rolling_resistance: mean(|p| p.rolling_resistance),
        drag_coefficient: mean(|p| p.drag_coefficient),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn bosch_constants_follow_from_rho_1_2_and_g() {
        // Build a and V from known f_r, C_D with M = m_eff and check the inversion.
        let (m, area, fr, cd, rho, g) = (80.6, 0.32, 0.003, 0.12, 1.2, 9.81);
        let a = |v_kmh: f64| {
            let v = v_kmh / 3.6;
            3.6 * (fr * g + 0.5 * rho * cd * area * v * v / m)
        };
        let (c, f) = bosch(m, area, a(48.5), 48.5, a(13.5), 13.5);
        assert_relative_eq!(c, cd, max_relative = 1e-9);
        // The printed 28.2 is 1000/(3.6·9.81) = 28.32 rounded down: f_r 0.4 % low.
        assert_relative_eq!(f, fr * 28.2 / (1000.0 / (3.6 * g)), max_relative = 1e-9);
    }

    #[test]
    fn two_speed_summary_by_hand() {
        // 40 → 36 km/h in 10 s and 12 → 10 km/h in 10 s: a = 0.4 and 0.2 (km/h)/s
        // at V = 38 and 11 km/h. a = α + β·V²: β = 0.2/(1444 − 121) = 1.511716e-4,
        // α = 0.2 − 121β = 0.1817082. With m = m_eff = 100 kg (wheels without
        // inertia), A = 0.5 m², ρ = 1.2, g = 9.81:
        // C_D = β·2·3.6·m_eff/(ρ·A) = 0.1814059, f_r = α·m_eff/(3.6·g·m) = 0.0051452.
        let veh = CoastVehicle {
            g_mps2: 9.81,
            ..CoastVehicle::new(100.0, 0.0, 0.25, 3.0, 0.5, 1.2)
        };
        let rows = [
            SummaryRow {
                v_start_kmh: 40.0,
                v_stop_kmh: 36.0,
                time_s: 10.0,
            },
            SummaryRow {
                v_start_kmh: 12.0,
                v_stop_kmh: 10.0,
                time_s: 10.0,
            },
        ];
        let r = reduce_summary(&rows, &veh).unwrap();
        assert!(!r.has_interval);
        assert_relative_eq!(r.drag_coefficient.value, 0.18140590, max_relative = 1e-6);
        assert_relative_eq!(r.rolling_resistance.value, 0.0051452, max_relative = 1e-4);
        // The same two rows pasted 20 times are still two measurements (fuzz
        // case 7/16944 printed a zero-width interval): the same constants, no interval.
        let pasted: Vec<SummaryRow> = rows.iter().cycle().take(40).cloned().collect();
        let p = reduce_summary(&pasted, &veh).unwrap();
        assert!(!p.has_interval);
        assert_relative_eq!(
            p.drag_coefficient.value,
            r.drag_coefficient.value,
            max_relative = 1e-9
        );
    }

    #[test]
    fn effective_mass_by_hand() {
        // 80.6 + 3·0.0404/0.236² = 80.6 + 2.176 = 82.776 kg.
        let v = CoastVehicle::new(80.6, 0.0404, 0.236, WHEELS, 0.32, 1.2);
        assert_relative_eq!(v.mass_effective_kg, 82.776, max_relative = 1e-4);
    }

    #[test]
    fn wheel_aero_as_drag_area_by_hand() {
        let v = CoastVehicle::new(80.6, 0.0404, 0.236, WHEELS, 0.32, 1.2);
        let p = component_prediction(&v, 0.0019, 0.00053, 0.0034, 0.108, 1.55e-5, 0.236);
        // ΔC_D = 6·1.55e-5/(1.2·0.236³·0.32) = 9.3e-5/(0.005048) = 0.01842.
        assert_relative_eq!(p.drag_coefficient - 0.108, 0.018423, max_relative = 1e-3);
        // Bearings: 3·0.00053/(0.236·80.6·9.81) = 8.52e-6.
        assert_relative_eq!(p.rolling_parts[1].1, 8.52e-6, max_relative = 2e-3);
    }

    #[test]
    fn no_wind_no_grade_matches_closed_form() {
        let veh = CoastVehicle::new(80.6, 0.0404, 0.236, WHEELS, 0.32, 1.2);
        let (fr, cd) = (0.003, 0.12);
        let t: Vec<f64> = (0..60).map(|k| k as f64).collect();
        let v = integrate(&t, 10.0, &veh, fr, cd, &[], 1.0);
        // dv/dt = −(a + b v²): v = √(a/b)·tan(atan(v₀√(b/a)) − √(ab)·t).
        let a = fr * veh.mass_kg * veh.g_mps2 / veh.mass_effective_kg;
        let b = 0.5 * veh.air_density * cd * veh.frontal_area_m2 / veh.mass_effective_kg;
        for (tk, vk) in t.iter().zip(&v) {
            let exact =
                (a / b).sqrt() * ((10.0 * (b / a).sqrt()).atan() - (a * b).sqrt() * tk).tan();
            assert_relative_eq!(*vk, exact, max_relative = 1e-9);
        }
    }

    #[test]
    fn prediction_uncertainty_by_hand() {
        let v = CoastVehicle::new(80.6, 0.0404, 0.236, WHEELS, 0.32, 1.2);
        let u = ComponentUncertainty {
            tyre: 3e-5,
            bearing_nm: 1e-4,
            owc_nm: 0.0,
            shell_cd: 0.004,
            wheel_aero: 1e-6,
        };
        let (ur, ud) = prediction_uncertainty(&v, &u, 0.236);
        // Bearings: 3·1e-4/(0.236·80.6·9.81) = 1.608e-6; ur = √(3e-5² + 1.608e-6²) = 3.0043e-5.
        assert_relative_eq!(ur, 3.0043e-5, max_relative = 1e-4);
        // Wheels: 3·2·1e-6/(1.2·0.236³·0.32) = 1.1887e-3; ud = √(0.004² + 1.1887e-3²) = 4.1729e-3.
        assert_relative_eq!(ud, 4.1729e-3, max_relative = 1e-4);
        let m = Estimate {
            value: 0.0036,
            std_err: 1e-4,
            dof: f64::INFINITY,
        };
        // |0.0036 − 0.0033| = 3e-4 against √((1.96e-4)² + (1.96·1e-4)²) = 2.77e-4: disagrees.
        assert_eq!(agreement("rolling", &m, 0.0033, 1e-4).agrees, Some(false));
        assert_eq!(agreement("rolling", &m, 0.0034, 1e-4).agrees, Some(true));
        // Neither side with an interval (a two-row summary on exact components): not judged.
        let exact = Estimate {
            value: 0.0036,
            std_err: 0.0,
            dof: f64::INFINITY,
        };
        assert_eq!(agreement("rolling", &exact, 0.0036, 0.0).agrees, None);
    }
}

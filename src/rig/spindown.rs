//! Wheel bearing, one-way clutch and wheel aerodynamics by spin-down
//! (report sections C.6 and E.1).
//!
//! A wheel spun up by compressed air coasts down on its bearings:
//!
//! **I·dω/dt = −(B + C·ω²)**, plus the one-way-clutch moment M with the
//! clutch jaws in (report Eq. 3–4). B is the bearings' moment, C·ω² the
//! wheel's aerodynamic moment.
//!
//! - Method 2 (Newton's law): ω(t) itself is fitted by integrating the model
//!   (RK4), one start ω₀ per run; never a numerically differentiated speed.
//!   The report's "quite linear in the high velocity area" is what a
//!   differentiated 1 Hz, 0.1 km/h log does; the diagnosis engine tests for a
//!   real `speed-linear` moment b·ω instead of guessing.
//! - Method 1 (energy balance, Eq. 1–2): over windows of each run,
//!   ½I(ω_a² − ω_b²) = B·∫ω dt + C·∫ω³ dt, linear least squares in (B, C) over
//!   three windows per run (long windows: the integrals smooth the log).
//!   The report's per-run C with B given is shown beside it.
//! - OWC: with the jaws in, the same fit gives B' = B + M; **M = B' − B_free**
//!   (the free result from the sheet or `--free FILE`), u(M)² = u(B')² + u(B)².
//!   Method 1's OWC per run is Eq. 2 divided by ∫ω dt, with C and B of the free wheel.

use crate::diagnose::Effect;
use crate::diagnose::{Candidate, TraceModel};
use crate::fit::{linear_least_squares, mean_estimate, Estimate};
use crate::io::measurements::TraceRun;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// A spin-down data set in ω (rad/s).
#[derive(Debug, Clone)]
pub struct SpinData {
    pub runs: Vec<TraceRun>,
    pub inertia_kgm2: f64,
}

/// Right-hand side dω/dt of the spin-down law.
pub(crate) fn domega_dt(omega: f64, inertia: f64, b: f64, c: f64, linear: f64) -> f64 {
    -(b + c * omega * omega + linear * omega) / inertia
}

/// Integrate ω from (t[0], ω₀) to every time in `t` (RK4, 8 sub-steps per
/// interval). ω stops at 0.
pub(crate) fn integrate(
    t: &[f64],
    omega0: f64,
    inertia: f64,
    b: f64,
    c: f64,
    linear: f64,
) -> Vec<f64> {
    crate::fit::integrate_decay(t, omega0, 8, |w| domega_dt(w, inertia, b, c, linear))
}

impl TraceModel for SpinData {
    fn baseline_terms(&self) -> Vec<String> {
        vec!["constant".into(), "quadratic".into()]
    }
    fn baseline_start(&self) -> Vec<f64> {
        // A rough start from the mean deceleration of the first run: C·ω² dominates.
        let r = &self.runs[0];
        let n = r.t_s.len() - 1;
        let decel = (r.value[0] - r.value[n]) / (r.t_s[n] - r.t_s[0]);
        let w_mean = 0.5 * (r.value[0] + r.value[n]);
        let c = 0.8 * self.inertia_kgm2 * decel / (w_mean * w_mean);
        let b = 0.2 * self.inertia_kgm2 * decel;
        vec![b.max(1e-6), c.max(1e-9)]
    }
    fn baseline_scales(&self) -> Vec<f64> {
        self.baseline_start()
    }
    fn candidates(&self) -> Vec<Candidate> {
        let s = self.baseline_start();
        vec![Candidate {
            effect: Effect::SpeedLinear,
            unit: "N m s",
            scale: s[1] * 30.0,
            // a thousand times its typical size
            limit: s[1] * 30.0 * 1000.0,
        }]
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
        let linear = crate::diagnose::effect_value(effects, Effect::SpeedLinear);
        let model = integrate(
            &r.t_s,
            nuisance[0],
            self.inertia_kgm2,
            baseline[0],
            baseline[1],
            linear,
        );
        r.value.iter().zip(model).map(|(m, p)| m - p).collect()
    }
    fn run_speed(&self, run: usize) -> Vec<f64> {
        self.runs[run].value.clone()
    }
}

/// Trapezoid integrals ∫ω dt and ∫ω³ dt over samples `a..=b` of a run.
fn integrals(r: &TraceRun, a: usize, b: usize) -> (f64, f64) {
    let (mut i1, mut i3) = (0.0, 0.0);
    for k in a..b {
        let dt = r.t_s[k + 1] - r.t_s[k];
        let (w0, w1) = (r.value[k], r.value[k + 1]);
        i1 += 0.5 * dt * (w0 + w1);
        i3 += 0.5 * dt * (w0.powi(3) + w1.powi(3));
    }
    (i1, i3)
}

/// Method 1 result.
#[derive(Debug, Clone, Serialize)]
pub struct EnergyMethod {
    /// Constant moment (B, or B + M with the clutch), N m.
    pub constant_nm: Estimate,
    pub wheel_aero_coefficient: Estimate,
    /// The report's way: C per run with B given (from method 2), Eq. 1.
    pub c_per_run_with_b_given: Vec<f64>,
    pub windows: usize,
}

/// Method 1: least squares in (B, C) over three energy windows per run.
pub(crate) fn energy_method(
    data: &SpinData,
    b_given: f64,
) -> Result<EnergyMethod, crate::fit::FitError> {
    let i = data.inertia_kgm2;
    let mut rows: Vec<(f64, f64, f64)> = Vec::new();
    for r in &data.runs {
        let n = r.t_s.len() - 1;
        let cuts = [0, n / 3, 2 * n / 3, n];
        for w in cuts.windows(2) {
            let (i1, i3) = integrals(r, w[0], w[1]);
            let de = 0.5 * i * (r.value[w[0]].powi(2) - r.value[w[1]].powi(2));
            rows.push((i1, i3, de));
        }
    }
    let x = DMatrix::from_fn(
        rows.len(),
        2,
        |k, j| if j == 0 { rows[k].0 } else { rows[k].1 },
    );
    let y = DVector::from_iterator(rows.len(), rows.iter().map(|r| r.2));
    let f = linear_least_squares("spin-down energy method", &x, &y)?;
    let c_per_run = data
        .runs
        .iter()
        .map(|r| {
            let n = r.t_s.len() - 1;
            let (i1, i3) = integrals(r, 0, n);
            (0.5 * i * (r.value[0].powi(2) - r.value[n].powi(2)) - b_given * i1) / i3
        })
        .collect();
    Ok(EnergyMethod {
        constant_nm: f.estimate(0),
        wheel_aero_coefficient: f.estimate(1),
        c_per_run_with_b_given: c_per_run,
        windows: rows.len(),
    })
}

/// Method 1's OWC moment per run (report Eq. 2 / ∫ω dt) with the free wheel's B and C.
pub(crate) fn energy_owc_per_run(data: &SpinData, b_free: f64, c_free: f64) -> Vec<f64> {
    data.runs
        .iter()
        .map(|r| {
            let n = r.t_s.len() - 1;
            let (i1, i3) = integrals(r, 0, n);
            let de = 0.5 * data.inertia_kgm2 * (r.value[0].powi(2) - r.value[n].powi(2));
            (de - b_free * i1 - c_free * i3) / i1
        })
        .collect()
}

/// Energy split of one run along the fitted trajectory, J.
#[derive(Debug, Clone, Serialize)]
pub struct EnergySplit {
    pub run: String,
    pub kinetic_drop_j: f64,
    pub aero_j: f64,
    pub bearing_j: f64,
    pub owc_j: f64,
    pub speed_linear_j: f64,
    pub duration_s: f64,
}

/// Integrate the fitted model from the run's fitted start over its time span,
/// accumulating each moment's work (fine RK4 on the state (ω, energies)).
pub fn energy_split(
    run: &TraceRun,
    omega0: f64,
    inertia: f64,
    bearing: f64,
    owc: f64,
    c: f64,
    linear: f64,
) -> EnergySplit {
    let t0 = run.t_s[0];
    let t1 = *run.t_s.last().unwrap();
    let n = 4000;
    let h = (t1 - t0) / n as f64;
    let mut w = omega0;
    let (mut aero, mut bear, mut ow, mut lin) = (0.0, 0.0, 0.0, 0.0);
    let f = |w: f64| domega_dt(w, inertia, bearing + owc, c, linear);
    for _ in 0..n {
        // Powers at the RK4 stages, integrated with the same weights as ω.
        let p = |w: f64| (c * w.powi(3), bearing * w, owc * w, linear * w * w);
        let k1 = f(w);
        let w2 = w + 0.5 * h * k1;
        let k2 = f(w2);
        let w3 = w + 0.5 * h * k2;
        let k3 = f(w3);
        let w4 = w + h * k3;
        let k4 = f(w4);
        let (a1, b1, o1, l1) = p(w);
        let (a2, b2, o2, l2) = p(w2);
        let (a3, b3, o3, l3) = p(w3);
        let (a4, b4, o4, l4) = p(w4);
        aero += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        bear += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        ow += h / 6.0 * (o1 + 2.0 * o2 + 2.0 * o3 + o4);
        lin += h / 6.0 * (l1 + 2.0 * l2 + 2.0 * l3 + l4);
        w += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    EnergySplit {
        run: run.run.clone(),
        kinetic_drop_j: 0.5 * inertia * (omega0 * omega0 - w * w),
        aero_j: aero,
        bearing_j: bear,
        owc_j: ow,
        speed_linear_j: lin,
        duration_s: t1 - t0,
    }
}

/// SKF's simplified friction moment of the wheel's bearings, M = 0.5·μ·P·d
/// summed over the bearings: 0.5·μ·d·P_total (report C.5).
pub(crate) fn skf_moment(mu: f64, bore_m: f64, radial_load_n: f64) -> f64 {
    0.5 * mu * radial_load_n * bore_m
}

/// Mean OWC moment by method 1 with its t-interval.
pub(crate) fn owc_energy_estimate(per_run: &[f64]) -> Option<Estimate> {
    (per_run.len() >= 2).then(|| mean_estimate(per_run))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn analytic(t: f64, w0: f64, i: f64, b: f64, c: f64) -> f64 {
        // I dω/dt = −(B + Cω²): ω = √(B/C)·tan(atan(ω₀√(C/B)) − √(BC)·t/I).
        let k = (c / b).sqrt();
        ((w0 * k).atan() - (b * c).sqrt() * t / i).tan() / k
    }

    #[test]
    fn integration_matches_the_closed_form() {
        let t: Vec<f64> = (0..50).map(|k| k as f64).collect();
        let w = integrate(&t, 47.0, 0.0404, 0.00053, 1.54e-5, 0.0);
        for (tk, wk) in t.iter().zip(&w) {
            assert_relative_eq!(
                *wk,
                analytic(*tk, 47.0, 0.0404, 0.00053, 1.54e-5),
                max_relative = 1e-9
            );
        }
    }

    #[test]
    fn energy_split_closes() {
        let run = TraceRun {
            run: "1".into(),
            direction: None,
            t_s: (0..45).map(|k| k as f64).collect(),
            value: vec![0.0; 45],
            lines: vec![],
        };
        let s = energy_split(&run, 47.0, 0.0404, 0.00053, 0.0034, 1.54e-5, 2e-6);
        let losses = s.aero_j + s.bearing_j + s.owc_j + s.speed_linear_j;
        assert_relative_eq!(losses, s.kinetic_drop_j, max_relative = 1e-9);
    }

    #[test]
    fn energy_method_by_hand() {
        // ω = 4, 3, 2, 1 rad/s at t = 0…3 s with I = 2 kg m²: three windows of
        // one second, ∫ω = 3.5, 2.5, 1.5, ∫ω³ (trapezoid) = 45.5, 17.5, 4.5 and
        // ½I(ω_a² − ω_b²) = 7, 5, 3 J. B·∫ω + C·∫ω³ = ΔE holds exactly for
        // B = 2 N m, C = 0 (a steady 1 rad/s² decline is a constant moment I·1).
        // The report's C with B given as 1: (15 − 1·7.5)/67.5 = 0.1111.
        let data = SpinData {
            runs: vec![TraceRun {
                run: "1".into(),
                direction: None,
                t_s: vec![0.0, 1.0, 2.0, 3.0],
                value: vec![4.0, 3.0, 2.0, 1.0],
                lines: vec![],
            }],
            inertia_kgm2: 2.0,
        };
        let m = energy_method(&data, 1.0).unwrap();
        assert_eq!(m.windows, 3);
        assert_relative_eq!(m.constant_nm.value, 2.0, epsilon = 1e-12);
        assert_relative_eq!(m.wheel_aero_coefficient.value, 0.0, epsilon = 1e-12);
        assert_relative_eq!(
            m.c_per_run_with_b_given[0],
            7.5 / 67.5,
            max_relative = 1e-12
        );
    }

    #[test]
    fn skf_by_hand() {
        // 0.5 · 0.0015 · 11.53 N · 0.015 m = 1.297e-4 N m.
        assert_relative_eq!(
            skf_moment(0.0015, 0.015, 1.175 * 9.81),
            1.2968e-4,
            max_relative = 1e-3
        );
    }
}

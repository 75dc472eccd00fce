//! Pendulum traces and multi-amplitude counts, as models for the diagnosis
//! engine (report section C.3; issue "trace rigs").
//!
//! **Traces** (`t_s,angle_deg`, optional `test`): the exact equation of motion
//! (report Eq. 13, see [`super::pendulum`]) integrated across the turning
//! points, fitted for f0 and the pendulum's inertia about its CG, with the
//! start angle and rate of each test as nuisance parameters. Candidate
//! `speed-linear`: f_r = f0 + f1·|r·θ̇|.
//!
//! **Counts from several start amplitudes**: under Coulomb friction alone the
//! amplitude falls by K·f0 per period, so the periods to go from A0 to A1 are
//! n = (A0 − A1)/(K·f0) — proportional to A0 when counted until the stop. A
//! speed-linear part adds a loss per period ΔE = ∮ f1·m·g·r²·θ̇² dt =
//! π·f1·m·g·r²·ω·A², i.e. dA/dn = −(K·f0 + λ·A) with λ = π·f1·r²·ω/h (ω = 2π/T),
//! so n = ln((K·f0 + λ·A0)/(K·f0 + λ·A1))/λ (linearised energy balance).

use super::pendulum::PendulumModel;
use crate::diagnose::Effect;
use crate::diagnose::{Candidate, TraceModel};
use crate::io::measurements::PendulumCount;
use crate::io::rigfile::PendulumRig;
use std::f64::consts::PI;

/// θ̈ of Eq. 13 with f_r = f0 + f1·|r·θ̇| and the direction of motion `s`.
fn accel(m: &PendulumModel, theta: f64, omega: f64, s: f64, f0: f64, f1: f64) -> f64 {
    m.accel(theta, omega, s, f0 + f1 * m.radius_m * omega.abs())
}

/// Integrate Eq. 13 from (t[0], θ₀, θ̇₀) and return θ at every time of `t`.
/// Each turning point is located (Hermite) and the direction flipped there;
/// at a turning point inside the dead band the pendulum stops.
pub fn simulate(
    m: &PendulumModel,
    f0: f64,
    f1: f64,
    theta0: f64,
    omega0: f64,
    t: &[f64],
) -> Vec<f64> {
    let h = m.linear_period_s() / 200.0;
    let mut out = Vec::with_capacity(t.len());
    let (mut tc, mut th, mut w) = (t[0], theta0, omega0);
    let mut s = if omega0 != 0.0 {
        omega0.signum()
    } else {
        -theta0.signum()
    };
    let mut stopped = false;
    let mut next = 0;
    let herm = |x: f64, dt: f64, th0: f64, w0: f64, th1: f64, w1: f64| {
        let (x2, x3) = (x * x, x * x * x);
        (2.0 * x3 - 3.0 * x2 + 1.0) * th0
            + (x3 - 2.0 * x2 + x) * w0 * dt
            + (-2.0 * x3 + 3.0 * x2) * th1
            + (x3 - x2) * w1 * dt
    };
    while next < t.len() {
        if stopped {
            out.push(th);
            next += 1;
            continue;
        }
        if w == 0.0 {
            // At rest: does gravity beat the rolling moment the ground can hold?
            if th.sin().abs() <= f0 * m.radius_m / m.cg_below_axle_m {
                stopped = true;
                continue;
            }
            s = -th.signum();
        }
        let (mut th1, mut w1) =
            super::pendulum::rk4_step(th, w, h, |a, b| accel(m, a, b, s, f0, f1));
        let mut dt = h;
        if s * w1 <= 0.0 && s * w > 0.0 {
            let tau = w / (w - w1);
            th1 = herm(tau, h, th, w, th1, w1);
            w1 = 0.0;
            dt = tau * h;
        }
        while next < t.len() && t[next] <= tc + dt {
            let x = if dt > 0.0 { (t[next] - tc) / dt } else { 1.0 };
            out.push(herm(x, dt, th, w, th1, w1));
            next += 1;
        }
        tc += dt;
        th = th1;
        w = w1;
    }
    out
}

/// One test of a trace, angles in rad.
#[derive(Debug, Clone)]
pub struct AngleRun {
    pub test: String,
    pub t_s: Vec<f64>,
    pub theta_rad: Vec<f64>,
}

/// Pendulum traces as a [`TraceModel`]. Baseline: [f0, I_cg].
#[derive(Debug, Clone)]
pub struct PendulumTraces {
    pub runs: Vec<AngleRun>,
    pub rig: PendulumRig,
    /// Start value for I_cg (from the rig file or the period).
    pub inertia_start: f64,
}

impl PendulumTraces {
    /// The pendulum of the rig with inertia `inertia` about its CG.
    pub fn model(&self, inertia: f64) -> PendulumModel {
        PendulumModel {
            mass_kg: self.rig.mass_kg,
            radius_m: self.rig.wheel_radius_m,
            cg_below_axle_m: self.rig.cg_below_axle_m,
            inertia_cg_kgm2: inertia,
            g_mps2: self.rig.g_mps2,
        }
    }

    /// Start value of I from the zero crossings of the first run.
    pub(crate) fn inertia_from_crossings(runs: &[AngleRun], rig: &PendulumRig) -> Option<f64> {
        Self::inertia_start(runs, rig).ok()
    }

    /// [`Self::inertia_from_crossings`], or why not, blaming the input at
    /// fault: the trace (fewer than three zero crossings), or the rig (a
    /// period its mass, radius and CG depth cannot swing with: I ≤ 0).
    pub(crate) fn inertia_start(runs: &[AngleRun], rig: &PendulumRig) -> Result<f64, StartError> {
        let r = runs.first().ok_or(StartError::TooFewCrossings)?;
        let crossings: Vec<f64> = r
            .t_s
            .windows(2)
            .zip(r.theta_rad.windows(2))
            .filter(|(_, a)| a[0] * a[1] < 0.0)
            .map(|(t, a)| t[0] + (t[1] - t[0]) * a[0] / (a[0] - a[1]))
            .collect();
        if crossings.len() < 3 {
            return Err(StartError::TooFewCrossings);
        }
        let period =
            2.0 * (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        let i = PendulumModel::inertia_from_period(rig, period);
        if i > 0.0 {
            Ok(i)
        } else {
            Err(StartError::NoInertia {
                period_s: period,
                inertia: i,
            })
        }
    }
}

/// Why a pendulum trace's fit cannot start.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum StartError {
    /// The first test crosses zero fewer than three times: no period.
    TooFewCrossings,
    /// The period from the crossings, s, gives I = m·g·h·(T/2π)² − m(r − h)² ≤ 0, kg m².
    NoInertia { period_s: f64, inertia: f64 },
}

impl TraceModel for PendulumTraces {
    fn baseline_terms(&self) -> Vec<String> {
        vec!["coulomb".into(), "inertia".into()]
    }
    fn baseline_start(&self) -> Vec<f64> {
        vec![0.002, self.inertia_start]
    }
    fn baseline_scales(&self) -> Vec<f64> {
        vec![0.002, self.inertia_start]
    }
    fn candidates(&self) -> Vec<Candidate> {
        vec![Candidate {
            effect: Effect::SpeedLinear,
            unit: "s/m",
            scale: 1e-3,
            // f1·v at 1 m/s: forty times a tyre's f_r of 0.0024
            limit: 0.1,
        }]
    }
    fn n_runs(&self) -> usize {
        self.runs.len()
    }
    fn nuisance_start(&self, run: usize) -> Vec<f64> {
        let r = &self.runs[run];
        let n = r.t_s.len().min(3);
        let w = (r.theta_rad[n - 1] - r.theta_rad[0]) / (r.t_s[n - 1] - r.t_s[0]);
        vec![r.theta_rad[0], w]
    }
    fn nuisance_scales(&self, _run: usize) -> Vec<f64> {
        vec![0.1, 0.5]
    }
    fn run_residuals(
        &self,
        run: usize,
        baseline: &[f64],
        effects: &[(Effect, f64)],
        nuisance: &[f64],
    ) -> Vec<f64> {
        let r = &self.runs[run];
        let f1 = crate::diagnose::effect_value(effects, Effect::SpeedLinear);
        let m = self.model(baseline[1].max(1e-6));
        let th = simulate(&m, baseline[0], f1, nuisance[0], nuisance[1], &r.t_s);
        r.theta_rad.iter().zip(th).map(|(a, b)| a - b).collect()
    }
    fn run_speed(&self, run: usize) -> Vec<f64> {
        // Rolling speed r·|θ̇| by central differences, for binning only.
        let r = &self.runs[run];
        let n = r.t_s.len();
        (0..n)
            .map(|k| {
                let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
                self.rig.wheel_radius_m
                    * ((r.theta_rad[b] - r.theta_rad[a]) / (r.t_s[b] - r.t_s[a])).abs()
            })
            .collect()
    }
}

/// Counted tests from several amplitudes as a [`TraceModel`]: each test is a
/// run with one observation, its count of periods. Baseline: [f0].
#[derive(Debug, Clone)]
pub struct PendulumCounts {
    pub tests: Vec<PendulumCount>,
    pub rig: PendulumRig,
}

impl PendulumCounts {
    /// Periods from `a0` to `a1` (rad) under f0 + f1·|rθ̇| at angular frequency ω.
    pub fn periods(&self, a0: f64, a1: f64, f0: f64, f1: f64, omega: f64) -> f64 {
        let (r, h) = (self.rig.wheel_radius_m, self.rig.cg_below_axle_m);
        let k = 4.0 * r / h;
        let lambda = PI * f1 * r * r * omega / h;
        if lambda.abs() < 1e-12 {
            return (a0 - a1) / (k * f0);
        }
        ((k * f0 + lambda * a0) / (k * f0 + lambda * a1)).ln() / lambda
    }

    /// The mean observed count of the tests from `start_deg` to `end_deg` and
    /// the mean the model f0 + f1·|rθ̇| predicts for them (each test at its
    /// own ω = 2π·periods/time).
    pub(crate) fn mean_counts(&self, start_deg: f64, end_deg: f64, f0: f64, f1: f64) -> (f64, f64) {
        let members: Vec<&PendulumCount> = self
            .tests
            .iter()
            .filter(|t| t.start_deg == start_deg && t.end_deg == end_deg)
            .collect();
        let predicted: Vec<f64> = members
            .iter()
            .map(|t| {
                let omega = 2.0 * PI * t.periods / t.time_s;
                self.periods(
                    t.start_deg.to_radians(),
                    t.end_deg.to_radians(),
                    f0,
                    f1,
                    omega,
                )
            })
            .collect();
        let observed: Vec<f64> = members.iter().map(|t| t.periods).collect();
        (crate::fit::mean(&observed), crate::fit::mean(&predicted))
    }
}

impl TraceModel for PendulumCounts {
    fn baseline_terms(&self) -> Vec<String> {
        vec!["coulomb".into()]
    }
    fn baseline_start(&self) -> Vec<f64> {
        let k = super::pendulum::attenuation_factor_deg(
            self.rig.wheel_radius_m,
            self.rig.cg_below_axle_m,
        );
        let f: Vec<f64> = self
            .tests
            .iter()
            .map(|t| {
                super::pendulum::linear_rolling_resistance(t.start_deg, t.end_deg, t.periods, k)
            })
            .collect();
        vec![crate::fit::mean(&f)]
    }
    fn baseline_scales(&self) -> Vec<f64> {
        self.baseline_start()
    }
    fn candidates(&self) -> Vec<Candidate> {
        vec![Candidate {
            effect: Effect::SpeedLinear,
            unit: "s/m",
            scale: 1e-3,
            // f1·v at 1 m/s: forty times a tyre's f_r of 0.0024
            limit: 0.1,
        }]
    }
    fn n_runs(&self) -> usize {
        self.tests.len()
    }
    fn nuisance_start(&self, _run: usize) -> Vec<f64> {
        vec![]
    }
    fn nuisance_scales(&self, _run: usize) -> Vec<f64> {
        vec![]
    }
    fn run_residuals(
        &self,
        run: usize,
        baseline: &[f64],
        effects: &[(Effect, f64)],
        _nuisance: &[f64],
    ) -> Vec<f64> {
        let t = &self.tests[run];
        let f1 = crate::diagnose::effect_value(effects, Effect::SpeedLinear);
        let omega = 2.0 * PI * t.periods / t.time_s;
        vec![
            t.periods
                - self.periods(
                    t.start_deg.to_radians(),
                    t.end_deg.to_radians(),
                    baseline[0],
                    f1,
                    omega,
                ),
        ]
    }
    fn run_speed(&self, run: usize) -> Vec<f64> {
        let t = &self.tests[run];
        // Peak rolling speed at release, r·ω·A0.
        vec![self.rig.wheel_radius_m * 2.0 * PI * t.periods / t.time_s * t.start_deg.to_radians()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn rig() -> PendulumRig {
        PendulumRig {
            wheel_radius_m: 0.236,
            cg_below_axle_m: 0.122,
            mass_kg: 39.45,
            inertia_cg_kgm2: None,
            g_mps2: 9.81,
            note: None,
        }
    }

    #[test]
    fn counts_model_periods_by_hand() {
        // r = 0.2 m, h = 0.1 m: K = 4r/h = 8. f0 = 0.002, f1 = 0.01 s/m, ω = π:
        // λ = π·f1·r²·ω/h = π·0.01·0.04·π/0.1 = 0.0394784; from 0.3 to 0.1 rad,
        // n = ln((0.016 + 0.3λ)/(0.016 + 0.1λ))/λ = ln(0.0278435/0.0199478)/λ = 8.44713.
        // Without f1, n = (0.3 − 0.1)/(K·f0) = 12.5.
        let c = PendulumCounts {
            tests: vec![],
            rig: PendulumRig {
                wheel_radius_m: 0.2,
                cg_below_axle_m: 0.1,
                ..rig()
            },
        };
        assert_relative_eq!(
            c.periods(0.3, 0.1, 0.002, 0.01, std::f64::consts::PI),
            8.447134387,
            max_relative = 1e-9
        );
        assert_relative_eq!(
            c.periods(0.3, 0.1, 0.002, 0.0, std::f64::consts::PI),
            12.5,
            max_relative = 1e-12
        );
    }

    #[test]
    fn simulate_agrees_with_the_half_swing_decay() {
        let m = PendulumModel {
            mass_kg: 39.45,
            radius_m: 0.236,
            cg_below_axle_m: 0.122,
            inertia_cg_kgm2: 0.32,
            g_mps2: 9.81,
        };
        let d = m.decay(0.3, 0.0024, 4);
        // Sample exactly at the decay's turning times: |θ| must equal its amplitudes.
        let th = simulate(&m, 0.0024, 0.0, 0.3, 0.0, &d.times_s);
        for (a, b) in th.iter().zip(&d.amplitudes_rad) {
            assert_relative_eq!(a.abs(), *b, max_relative = 1e-6);
        }
    }

    #[test]
    fn coulomb_counts_are_proportional_to_amplitude() {
        let c = PendulumCounts {
            tests: vec![],
            rig: rig(),
        };
        let n5 = c.periods(5f64.to_radians(), 0.0, 0.0006, 0.0, 8.0);
        let n10 = c.periods(10f64.to_radians(), 0.0, 0.0006, 0.0, 8.0);
        assert_relative_eq!(n10 / n5, 2.0, max_relative = 1e-12);
        // Report Eq. 16: n = A/(443.34·f) in degrees.
        assert_relative_eq!(n10, 10.0 / (443.34 * 0.0006), max_relative = 1e-4);
        // A viscous part makes the count grow less than proportionally.
        let v5 = c.periods(5f64.to_radians(), 0.0, 0.0001, 0.01, 8.0);
        let v10 = c.periods(10f64.to_radians(), 0.0, 0.0001, 0.01, 8.0);
        assert!(v10 / v5 < 1.5);
    }
}

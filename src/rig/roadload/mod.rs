//! The field road-load test: rolling resistance and drag area (and the
//! drive efficiency where the logs coast) from logs whose drive power is
//! measured, by an output-error fit of the speed trace.
//!
//! Energy balance of the vehicle on each arc (no source; Newton's second law
//! times v, with the rotating parts in m_eff and the logged altitude h):
//!
//!   d/dt(½·m_eff·v²) = η·P(t) − (C_rr·m·g + ½·ρ·CdA·v²)·v − m·g·dh/dt
//!
//! integrated from each arc's own start speed (a nuisance, as in the race
//! diagnosis) by RK4 in e = ½·m_eff·v² (no 1/v singularity), P the
//! logged interval mean, dh/dt constant within one. Chung's "virtual elevation"
//! is the same balance solved for h.
//!
//! Only η/m, C_rr and ρ·CdA/m are seen by the speeds; at steady speed
//! η·P/v = C_rr·m·g + ½ρ·CdA·v², so C_rr and CdA separate only through the
//! spread of v² across the arcs, and η only through accelerations and
//! coasting (P = 0 pins the road load absolutely).

use crate::diagnose::fit;
use crate::diagnose::{Candidate, Effect, TraceModel, Whitened};
use crate::fit::{Estimate, FitError};
use serde::Serialize;

pub mod reduce;

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;
/// RK4 steps per sample interval (from the convergence test below).
pub const SUBSTEPS: usize = 1;
/// Each logged power is the mean over the interval that ends at its sample
/// (a power meter's, a current integrator's convention; assumed): the
/// energy between two samples is P_{i+1}·Δt. Linear interpolation between
/// the samples instead biased η and CdA by −12 % on the synthetic rides of
/// `tests/it/roadload.rs` (whose power meter logs interval means).
pub const INTERVAL_MEAN_POWER: bool = true;
/// Gauss–Newton steps of each arc's start speed (the speeds are nearly
/// linear in it; `tests::the_profiled_start_is_converged` checks 2 against 20).
pub const PROFILE_STEPS: usize = 2;
/// Folds of the held-out check and the sign-stability test.
pub const FOLDS: usize = 10;
/// Below this power a sample coasts (W; a power meter reads 0, a motor
/// controller's idle draw is a few W).
pub const COAST_W: f64 = 12.0;
/// Coasting samples needed before η is fitted.
pub const MIN_COAST_SAMPLES: usize = 30;
/// Physical limits of a lumped C_rr and of a drag area (assumed bounds:
/// no road vehicle of this class is outside them).
pub const CRR_MAX: f64 = 0.05;
pub const CDA_MAX_M2: f64 = 3.0;
/// A free parameter counts as identified when its 95 % half-width is at most
/// this fraction of its value (and the interval lies within its limits).
pub const SEPARABLE_REL: f64 = 0.25;

/// What the road sees of the vehicle (all assumed by the user or the sheet).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RoadVehicle {
    pub mass_kg: f64,
    /// m_eff − m: the rotating parts as mass, kg.
    pub rotating_kg: f64,
    pub air_density: f64,
}

/// One arc: measured speeds and powers at the sample times.
#[derive(Debug, Clone, Serialize)]
pub struct RoadArc {
    pub t_s: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub power_w: Vec<f64>,
    /// Logged altitude (None: the road is taken as flat).
    pub altitude_m: Option<Vec<f64>>,
    /// Which configuration's drag area drives it.
    pub config: usize,
    pub file: usize,
    pub lap: usize,
    /// File line of its first sample.
    pub line: usize,
}

/// How C_rr and η enter the fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Held {
    Free,
    At(f64),
}

/// Road-load arcs as a [`TraceModel`]. Baseline parameters, in order: C_rr
/// (when free), one CdA per configuration, η (when free).
#[derive(Debug, Clone)]
pub struct RoadLoadData {
    pub arcs: Vec<RoadArc>,
    pub vehicle: RoadVehicle,
    pub configs: usize,
    pub rolling: Held,
    pub efficiency: Held,
    /// The AR(1) correlation the start speeds are profiled under (0: white).
    pub profile_rho: f64,
}

/// The physics of one evaluation.
#[derive(Debug, Clone, Copy)]
struct Physics {
    crr: f64,
    cda: f64,
    eta: f64,
    f1: f64,
}

impl Physics {
    /// The road load at speed v: F = C_rr·m·g + f1·v·m·g + ½ρ·CdA·v², N.
    fn road_force(self, veh: &RoadVehicle, v: f64) -> f64 {
        let m = veh.mass_kg;
        self.crr * m * G + self.f1 * v * m * G + 0.5 * veh.air_density * self.cda * v * v
    }
    /// Its power's slope d(F·v)/dv = C_rr·m·g + 2·f1·v·m·g + 3·½ρ·CdA·v², W s/m.
    fn road_power_slope(self, veh: &RoadVehicle, v: f64) -> f64 {
        let m = veh.mass_kg;
        self.crr * m * G
            + 2.0 * self.f1 * v * m * G
            + 3.0 * (0.5 * veh.air_density * self.cda) * v * v
    }
}

/// What drives the interval before sample `i`: its length, the power at a
/// fraction of it (the logged interval mean, see [`INTERVAL_MEAN_POWER`]),
/// and the climbing power m·g·Δh/Δt.
fn interval(arc: &RoadArc, veh: &RoadVehicle, i: usize) -> (f64, impl Fn(f64) -> f64, f64) {
    let dt = arc.t_s[i] - arc.t_s[i - 1];
    let (p0, p1) = (arc.power_w[i - 1], arc.power_w[i]);
    let climb = match &arc.altitude_m {
        Some(h) => veh.mass_kg * G * (h[i] - h[i - 1]) / dt,
        None => 0.0,
    };
    let power = move |frac: f64| {
        if INTERVAL_MEAN_POWER {
            p1
        } else {
            p0 + (p1 - p0) * frac
        }
    };
    (dt, power, climb)
}

/// Integrate one arc's speeds from v₀ (see the module's balance).
fn integrate(arc: &RoadArc, v0: f64, veh: &RoadVehicle, p: Physics, substeps: usize) -> Vec<f64> {
    let m_eff = veh.mass_kg + veh.rotating_kg;
    let mut out = Vec::with_capacity(arc.t_s.len());
    let mut e = 0.5 * m_eff * v0 * v0;
    out.push(v0);
    for i in 1..arc.t_s.len() {
        let (dt, power, climb) = interval(arc, veh, i);
        let rate = |e: f64, s: f64| {
            let v = (2.0 * e.max(0.0) / m_eff).sqrt();
            p.eta * power(s) - p.road_force(veh, v) * v - climb
        };
        let h = 1.0 / substeps as f64;
        for s in 0..substeps {
            let s0 = s as f64 * h;
            let k1 = rate(e, s0);
            let k2 = rate(e + 0.5 * h * dt * k1, s0 + 0.5 * h);
            let k3 = rate(e + 0.5 * h * dt * k2, s0 + 0.5 * h);
            let k4 = rate(e + h * dt * k3, s0 + h);
            e = (e + h * dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).max(0.0);
        }
        out.push((2.0 * e / m_eff).sqrt());
    }
    out
}

/// The arc's speeds from v₀ and their sensitivity ∂v/∂v₀, integrated
/// together (the forward sensitivity of e = ½·m_eff·v²: ds/dt = ∂ė/∂e·s,
/// ∂ė/∂e = −d(F·v)/dv / (m_eff·v), s₀ = m_eff·v₀; ∂v/∂v₀ = s/(m_eff·v)).
fn integrate_sensitivity(
    arc: &RoadArc,
    v0: f64,
    veh: &RoadVehicle,
    p: Physics,
) -> (Vec<f64>, Vec<f64>) {
    let m_eff = veh.mass_kg + veh.rotating_kg;
    let speed = |e: f64| (2.0 * e.max(0.0) / m_eff).sqrt();
    let (mut v_out, mut d_out) = (
        Vec::with_capacity(arc.t_s.len()),
        Vec::with_capacity(arc.t_s.len()),
    );
    let (mut e, mut s) = (0.5 * m_eff * v0 * v0, m_eff * v0);
    v_out.push(v0);
    d_out.push(1.0);
    for i in 1..arc.t_s.len() {
        let (dt, power, climb) = interval(arc, veh, i);
        let rate = |e: f64, s: f64, frac: f64| -> (f64, f64) {
            let v = speed(e);
            let de = p.eta * power(frac) - p.road_force(veh, v) * v - climb;
            (de, -p.road_power_slope(veh, v) / (m_eff * v.max(0.1)) * s)
        };
        let h = 1.0 / SUBSTEPS as f64;
        for st in 0..SUBSTEPS {
            let f0 = st as f64 * h;
            let k1 = rate(e, s, f0);
            let k2 = rate(
                e + 0.5 * h * dt * k1.0,
                s + 0.5 * h * dt * k1.1,
                f0 + 0.5 * h,
            );
            let k3 = rate(
                e + 0.5 * h * dt * k2.0,
                s + 0.5 * h * dt * k2.1,
                f0 + 0.5 * h,
            );
            let k4 = rate(e + h * dt * k3.0, s + h * dt * k3.1, f0 + h);
            e = (e + h * dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0)).max(0.0);
            s += h * dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        let v = speed(e);
        v_out.push(v);
        d_out.push(s / (m_eff * v.max(0.1)));
    }
    (v_out, d_out)
}

/// The start speed v₀ of one arc that minimises its (AR(1)-whitened at
/// `rho`) squared speed residuals, by [`PROFILE_STEPS`] Gauss–Newton steps
/// from the measured first speed with the forward sensitivity (the speeds
/// are nearly linear in v₀), and the residuals measured − model there. A
/// fixed number of steps (no tolerance test) keeps the profiled residuals a
/// smooth function of the physics, as the outer fit's finite-difference
/// Jacobian needs.
fn profile_start(arc: &RoadArc, veh: &RoadVehicle, p: Physics, rho: f64) -> (f64, Vec<f64>) {
    profile_start_steps(arc, veh, p, rho, PROFILE_STEPS)
}

fn profile_start_steps(
    arc: &RoadArc,
    veh: &RoadVehicle,
    p: Physics,
    rho: f64,
    steps: usize,
) -> (f64, Vec<f64>) {
    let mut v0 = arc.v_mps[0];
    for _ in 0..steps {
        let (v, dv) = integrate_sensitivity(arc, v0, veh, p);
        let r: Vec<f64> = arc.v_mps.iter().zip(&v).map(|(x, y)| x - y).collect();
        let (w, jw) = (
            crate::diagnose::whiten(&r, rho),
            crate::diagnose::whiten(&dv, rho),
        );
        // r(v₀ + δ) ≈ r − (∂v/∂v₀)·δ: δ = Σ j·r / Σ j².
        let (jtj, jtr) = jw
            .iter()
            .zip(&w)
            .fold((0.0, 0.0), |(a, b), (j, r)| (a + j * j, b + j * r));
        if !(jtj > 0.0 && jtj.is_finite()) {
            break;
        }
        v0 = (v0 + jtr / jtj).max(0.0);
    }
    let v = integrate(arc, v0, veh, p, SUBSTEPS);
    (v0, arc.v_mps.iter().zip(v).map(|(x, y)| x - y).collect())
}

impl RoadLoadData {
    /// One value per baseline parameter, in their order: C_rr's (when
    /// free), each configuration's CdA's, η's (when free).
    fn per_parameter<T>(&self, rolling: T, cda: impl Fn(usize) -> T, efficiency: T) -> Vec<T> {
        let mut v = Vec::new();
        if self.rolling == Held::Free {
            v.push(rolling);
        }
        v.extend((0..self.configs).map(cda));
        if self.efficiency == Held::Free {
            v.push(efficiency);
        }
        v
    }
    /// Index of the first CdA among the baseline parameters.
    fn cda_offset(&self) -> usize {
        usize::from(self.rolling == Held::Free)
    }
    /// Index of each baseline parameter by meaning.
    pub fn crr_index(&self) -> Option<usize> {
        (self.rolling == Held::Free).then_some(0)
    }
    pub fn cda_index(&self, config: usize) -> usize {
        self.cda_offset() + config
    }
    pub fn eta_index(&self) -> Option<usize> {
        (self.efficiency == Held::Free).then_some(self.cda_offset() + self.configs)
    }
    fn physics(&self, baseline: &[f64], config: usize, effects: &[(Effect, f64)]) -> Physics {
        Physics {
            crr: match self.rolling {
                Held::Free => baseline[0],
                Held::At(c) => c,
            },
            cda: baseline[self.cda_index(config)],
            eta: match self.efficiency {
                Held::Free => baseline[self.eta_index().expect("free")],
                Held::At(e) => e,
            },
            f1: crate::diagnose::effect_value(effects, Effect::SpeedLinear),
        }
    }
    /// The arc replayed from its own measured start with these parameters.
    pub fn replay(&self, arc: usize, baseline: &[f64], effects: &[(Effect, f64)]) -> Vec<f64> {
        let a = &self.arcs[arc];
        integrate(
            a,
            a.v_mps[0],
            &self.vehicle,
            self.physics(baseline, a.config, effects),
            SUBSTEPS,
        )
    }
    /// Coasting samples over all arcs (power below [`COAST_W`]).
    pub fn coasting_samples(&self) -> usize {
        self.arcs
            .iter()
            .flat_map(|a| &a.power_w)
            .filter(|p| p.abs() < COAST_W)
            .count()
    }
    /// The same arcs with other assumptions.
    pub fn with(&self, rolling: Held, efficiency: Held, vehicle: RoadVehicle) -> RoadLoadData {
        RoadLoadData {
            rolling,
            efficiency,
            vehicle,
            ..self.clone()
        }
    }
    /// Virtual elevation along one arc (Chung): the altitude the fitted
    /// balance implies, Δh = (η·P_i·Δt − F(v̄)·v̄·Δt − Δ(½·m_eff·v²))/(m·g), from 0.
    pub fn virtual_elevation(
        &self,
        arc: usize,
        baseline: &[f64],
        effects: &[(Effect, f64)],
    ) -> Vec<f64> {
        let a = &self.arcs[arc];
        let p = self.physics(baseline, a.config, effects);
        let veh = &self.vehicle;
        let (m, m_eff) = (veh.mass_kg, veh.mass_kg + veh.rotating_kg);
        let mut h = vec![0.0];
        for i in 1..a.t_s.len() {
            let dt = a.t_s[i] - a.t_s[i - 1];
            let v = 0.5 * (a.v_mps[i] + a.v_mps[i - 1]);
            let work = p.eta * a.power_w[i] * dt
                - p.road_force(veh, v) * v * dt
                - 0.5 * m_eff * (a.v_mps[i].powi(2) - a.v_mps[i - 1].powi(2));
            h.push(h[i - 1] + work / (m * G));
        }
        h
    }
}

impl TraceModel for RoadLoadData {
    fn baseline_terms(&self) -> Vec<String> {
        self.per_parameter(
            "rolling".into(),
            |k| {
                if self.configs == 1 {
                    "drag_area".into()
                } else {
                    format!("drag_area[{k}]")
                }
            },
            "drive_efficiency".into(),
        )
    }
    fn baseline_start(&self) -> Vec<f64> {
        self.per_parameter(0.005, |_| 0.3, 0.9)
    }
    fn baseline_scales(&self) -> Vec<f64> {
        self.per_parameter(0.003, |_| 0.1, 0.05)
    }
    fn candidates(&self) -> Vec<Candidate> {
        vec![Candidate {
            effect: Effect::SpeedLinear,
            unit: "s/m",
            scale: 1e-4,
            // f1·v at 15 m/s: fifty times a tyre's C_rr
            limit: 0.01,
        }]
    }
    fn n_runs(&self) -> usize {
        self.arcs.len()
    }
    /// Each arc's start speed is a nuisance, but profiled out inside
    /// [`TraceModel::run_residuals`] (variable projection) rather than fitted
    /// beside the physics: the physics' Gauss–Newton covariance is the same,
    /// and a fit of 3 parameters instead of 3 + one per arc stays fast on an
    /// hour's log.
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
        let a = &self.arcs[run];
        let p = self.physics(baseline, a.config, effects);
        let (_, r) = profile_start(a, &self.vehicle, p, self.profile_rho);
        r
    }
    fn run_speed(&self, run: usize) -> Vec<f64> {
        self.arcs[run].v_mps.clone()
    }
    /// At most [`FOLDS`] contiguous blocks of arcs (an hour's log has 60
    /// arcs: leaving each out alone would refit the log 60 times per test).
    fn folds(&self, runs: &[usize]) -> Vec<Vec<usize>> {
        let k = FOLDS.min(runs.len()).max(1);
        (0..k)
            .map(|f| runs[f * runs.len() / k..(f + 1) * runs.len() / k].to_vec())
            .collect()
    }
}

/// Whether the free fit pins a parameter: its interval inside (0, limit] and
/// its half-width at most [`SEPARABLE_REL`] of its value.
fn pinned(e: &Estimate, limit: f64) -> bool {
    let [lo, hi] = e.ci95();
    lo > 0.0 && hi <= limit && e.half_width() <= SEPARABLE_REL * e.value.abs()
}

/// The free fit's verdict on C_rr against CdA.
#[derive(Debug, Clone, Serialize)]
pub struct Separability {
    pub separable: bool,
    pub reason: String,
    /// The free fit's C_rr and first drag area, when it could be made.
    pub free_rolling_resistance: Option<Estimate>,
    pub free_drag_area: Option<Estimate>,
    /// Their correlation in the free fit.
    pub correlation: Option<f64>,
    /// The spread of the fitted arcs' mean speeds, m/s.
    pub speed_range_mps: [f64; 2],
}

/// Fit with C_rr free (whitened at `rho`) and judge whether C_rr and CdA separate.
pub fn separability(data: &RoadLoadData, rho: f64) -> Separability {
    let free = data.with(Held::Free, data.efficiency, data.vehicle);
    let means: Vec<f64> = data
        .arcs
        .iter()
        .map(|a| a.v_mps.iter().sum::<f64>() / a.v_mps.len() as f64)
        .collect();
    let speed_range_mps = [
        means.iter().copied().fold(f64::INFINITY, f64::min),
        means.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ];
    let runs: Vec<usize> = (0..free.n_runs()).collect();
    let w = Whitened {
        inner: &free,
        rho,
        white: 0.0,
    };
    let fitted = fit(&w, &[], &runs);
    let f = match fitted {
        Ok(f) => f,
        Err(e) => {
            return Separability {
                separable: false,
                reason: format!("the fit with C_rr free fails ({e})"),
                free_rolling_resistance: None,
                free_drag_area: None,
                correlation: None,
                speed_range_mps,
            }
        }
    };
    // Judged on the wider of the AR(1) model's and the cluster jackknife's
    // intervals, as the reported values are.
    let (c, dof) = match reduce::robust_covariance(&free, rho, &f) {
        Some((v, g)) if (0..v.nrows()).any(|i| v[(i, i)] > f.covariance[(i, i)]) => {
            (v, (g - 1) as f64)
        }
        _ => (f.covariance.clone(), f.dof() as f64),
    };
    let est = |i: usize| Estimate {
        value: f.params[i],
        std_err: c[(i, i)].max(0.0).sqrt(),
        dof,
    };
    let crr = est(0);
    let cdas: Vec<Estimate> = (0..free.configs).map(|k| est(free.cda_index(k))).collect();
    let c = &c;
    let i = free.cda_index(0);
    let corr = c[(0, i)] / (c[(0, 0)] * c[(i, i)]).sqrt();
    let correlation = corr.is_finite().then_some(corr);
    let ok = pinned(&crr, CRR_MAX) && cdas.iter().all(|e| pinned(e, CDA_MAX_M2));
    let [lo, hi] = crr.ci95();
    let reason = if ok {
        format!(
            "the arcs' mean speeds span {:.1}–{:.1} m/s, enough to tell a force that does not depend on speed from one ∝ v²: C_rr {:.4} [{lo:.4}, {hi:.4}]",
            speed_range_mps[0], speed_range_mps[1], crr.value
        )
    } else {
        format!(
            "with C_rr free the fit gives C_rr {:.4} [{lo:.4}, {hi:.4}] and CdA {:.3} [{:.3}, {:.3}] m² (correlation {}): the arcs' mean speeds span only {:.1}–{:.1} m/s, too little to tell a force that does not depend on speed from one ∝ v²",
            crr.value,
            cdas[0].value,
            cdas[0].ci95()[0],
            cdas[0].ci95()[1],
            correlation.map_or("not computable".into(), |r| format!("{r:.3}")),
            speed_range_mps[0],
            speed_range_mps[1]
        )
    };
    Separability {
        separable: ok,
        reason,
        free_rolling_resistance: Some(crr),
        free_drag_area: Some(cdas[0]),
        correlation,
        speed_range_mps,
    }
}

/// The plain fit a spreadsheet would make: per sample, least squares of
/// η·P − m_eff·a·v = C_rr·m·g·v + ½ρ·CdA·v³ with a from centred differences.
/// Returns (C_rr, CdA).
pub fn per_sample_fit(
    data: &RoadLoadData,
    arcs: &[usize],
    eta: f64,
) -> Result<(f64, f64), FitError> {
    let veh = &data.vehicle;
    let m_eff = veh.mass_kg + veh.rotating_kg;
    let (mut rows, mut y) = (Vec::new(), Vec::new());
    for &k in arcs {
        let a = &data.arcs[k];
        for i in 1..a.t_s.len().saturating_sub(1) {
            let acc = (a.v_mps[i + 1] - a.v_mps[i - 1]) / (a.t_s[i + 1] - a.t_s[i - 1]);
            let v = a.v_mps[i];
            rows.push([veh.mass_kg * G * v, 0.5 * veh.air_density * v.powi(3)]);
            y.push(eta * a.power_w[i] - m_eff * acc * v);
        }
    }
    let x = nalgebra::DMatrix::from_fn(rows.len(), 2, |i, j| rows[i][j]);
    let f =
        crate::fit::linear_least_squares("per-sample fit", &x, &nalgebra::DVector::from_vec(y))?;
    Ok((f.params[0], f.params[1]))
}

/// Speed RMSE of the arcs replayed from their measured start speeds with
/// C_rr, a drag area per configuration and η (no extension).
pub fn replay_rmse(data: &RoadLoadData, arcs: &[usize], crr: f64, cda: f64, eta: f64) -> f64 {
    let d = data.with(Held::At(crr), Held::At(eta), data.vehicle);
    let baseline = vec![cda; d.configs];
    let (mut sse, mut n) = (0.0, 0usize);
    for &k in arcs {
        let r = d.replay(k, &baseline, &[]);
        for (m, p) in d.arcs[k].v_mps.iter().zip(r) {
            sse += (m - p).powi(2);
            n += 1;
        }
    }
    (sse / n.max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(power: f64, v0: f64, n: usize) -> RoadArc {
        RoadArc {
            t_s: (0..n).map(|i| i as f64).collect(),
            v_mps: vec![v0; n],
            power_w: vec![power; n],
            altitude_m: None,
            config: 0,
            file: 0,
            lap: 1,
            line: 1,
        }
    }

    const VEH: RoadVehicle = RoadVehicle {
        mass_kg: 80.0,
        rotating_kg: 1.0,
        air_density: 1.2,
    };

    #[test]
    fn the_fits_stops_hold_on_a_real_ride_whose_model_stalls() {
        // The road loop of `../shared/real/` with its logged altitude and the
        // sheet's assumed values, CdA and η free (C_rr held), fitted as
        // `reduce` fits it: the model's speed stalls on the slow climbs
        // (kinetic energy held at 0), so the sum of squares has kinks and
        // the Gauss–Newton steps fail near the optimum; the command's fits
        // of this ride crept up to 200 iterations along their valleys before
        // the pattern move and the damped stop (`fit::STOP_DECREMENT_IN_S2`).
        // The default stops against the converged reference (stop 0: only
        // where no step lowers the sum of squares, or at the cap), in the
        // reference's standard errors. Measured: 36 iterations against 49,
        // 0.003 σ apart.
        use crate::cli::{AltitudeUse, RoadloadArgs};
        let file =
            crate::io::project_dir().join("../shared/real/goldencheetah/compton-challenge-TA.json");
        let args = RoadloadArgs {
            files: vec![file],
            by: None,
            labels: None,
            columns: None,
            mass_kg: Some(80.6),
            rotating_kg: Some(2.18),
            air_density: Some(1.2),
            drive_efficiency: Some(0.8),
            rolling_resistance: Some(0.0019),
            altitude: AltitudeUse::Logged,
            arc_s: 60.0,
        };
        let loaded = crate::commands::roadload::load(&args).unwrap();
        let mut data = RoadLoadData {
            arcs: loaded.arcs,
            vehicle: RoadVehicle {
                mass_kg: 80.6,
                rotating_kg: 2.18,
                air_density: 1.2,
            },
            configs: 1,
            rolling: Held::At(0.0019),
            efficiency: Held::Free,
            profile_rho: 0.0,
        };
        // As `reduce` fits it: whitened at the noise's AR(1) ρ, the start
        // speeds profiled under it.
        let rho = crate::diagnose::noise_rho(&data, &[]);
        data.profile_rho = rho;
        let w = crate::diagnose::Whitened {
            inner: &data,
            rho,
            white: 0.0,
        };
        let n: usize = data.arcs.iter().map(|a| a.t_s.len()).sum();
        let runs: Vec<usize> = (0..data.arcs.len()).collect();
        let residual = |b: &[f64]| {
            nalgebra::DVector::from_iterator(
                n,
                runs.iter().flat_map(|&k| w.run_residuals(k, b, &[], &[])),
            )
        };
        let fit = |stop: f64| {
            crate::fit::levenberg_marquardt(
                "ride",
                &data.baseline_start(),
                &data.baseline_scales(),
                n,
                residual,
                stop,
            )
            .unwrap()
        };
        let (reference, default) = (fit(0.0), fit(crate::fit::STOP_SSE_IN_S2));
        let s2 = reference.sse() / reference.dof as f64;
        let worst = (0..reference.params.len())
            .map(|k| {
                (default.params[k] - reference.params[k]).abs()
                    / reference.covariance[(k, k)].sqrt()
            })
            .fold(0.0f64, f64::max);
        eprintln!(
            "default: {:?} in {} iterations; reference: {:?} in {}; ΔSSE {:.2e} s²; worst {worst:.2e} σ",
            default.params.as_slice(),
            default.iterations,
            reference.params.as_slice(),
            reference.iterations,
            (default.sse() - reference.sse()) / s2
        );
        assert!(worst <= 0.01, "{worst} σ");
    }

    #[test]
    fn steady_speed_by_hand() {
        // At 10 m/s, C_rr 0.004, CdA 0.25, ρ 1.2: F = 0.004·80·9.80665 + 0.6·0.25·100
        // = 3.138 + 15.0 = 18.138 N; P = F·v/η = 181.38/0.97 W holds the speed.
        let f = 0.004 * 80.0 * G + 0.5 * 1.2 * 0.25 * 100.0;
        let p = f * 10.0 / 0.97;
        let a = arc(p, 10.0, 60);
        let v = integrate(
            &a,
            10.0,
            &VEH,
            Physics {
                crr: 0.004,
                cda: 0.25,
                eta: 0.97,
                f1: 0.0,
            },
            SUBSTEPS,
        );
        assert!(v.iter().all(|x| (x - 10.0).abs() < 1e-9), "{:?}", &v[..3]);
    }

    #[test]
    fn coasting_by_hand_and_the_step_is_converged() {
        // Coasting with only rolling resistance: dv/dt = −C_rr·m·g/m_eff, exact.
        let a = arc(0.0, 10.0, 31);
        let v = integrate(
            &a,
            10.0,
            &VEH,
            Physics {
                crr: 0.01,
                cda: 0.0,
                eta: 1.0,
                f1: 0.0,
            },
            SUBSTEPS,
        );
        let want = 10.0 - 0.01 * 80.0 * G / 81.0 * 30.0;
        assert!((v[30] - want).abs() < 1e-6, "{} vs {want}", v[30]);
        // With drag and a varying power, the steps per sample against 64: the
        // error (3e-7 m/s with one) is far below a speed sensor's resolution
        // (0.01 m/s) and the noise of any log; one step per sample is used.
        let (b, p) = varying_arc();
        let fine = integrate(&b, 9.0, &VEH, p, 64);
        let err = |steps: usize| {
            integrate(&b, 9.0, &VEH, p, steps)
                .iter()
                .zip(&fine)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        assert!(err(SUBSTEPS) < 1e-5, "max error {} m/s", err(SUBSTEPS));
        assert!(
            err(2) < err(1) / 8.0,
            "RK4 converges: {} vs {}",
            err(2),
            err(1)
        );
    }

    /// A 60 s arc from 9 m/s under a power swinging 50–450 W, and a car's road load.
    fn varying_arc() -> (RoadArc, Physics) {
        let mut b = arc(0.0, 9.0, 61);
        b.power_w = (0..61)
            .map(|i| 250.0 + 200.0 * ((i as f64) * 0.9).sin())
            .collect();
        let p = Physics {
            crr: 0.004,
            cda: 0.3,
            eta: 0.97,
            f1: 0.0,
        };
        (b, p)
    }

    #[test]
    fn the_profiled_start_is_converged_and_its_sensitivity_right() {
        let (mut b, p) = varying_arc();
        // The "measured" speeds: the model from 9.3 m/s, plus a ripple.
        let truth = integrate(&b, 9.3, &VEH, p, SUBSTEPS);
        b.v_mps = truth
            .iter()
            .enumerate()
            .map(|(i, v)| v + 0.02 * (i as f64 * 2.1).sin())
            .collect();
        for rho in [0.0, 0.9] {
            let (v2, _) = profile_start_steps(&b, &VEH, p, rho, PROFILE_STEPS);
            let (v20, _) = profile_start_steps(&b, &VEH, p, rho, 20);
            assert!((v2 - v20).abs() < 1e-6, "ρ {rho}: {v2} vs {v20}");
            assert!((v20 - 9.3).abs() < 0.02, "{v20}");
        }
        // The forward sensitivity against a central difference.
        let (_, d) = integrate_sensitivity(&b, 9.0, &VEH, p);
        let (hi, lo) = (
            integrate(&b, 9.0 + 1e-5, &VEH, p, SUBSTEPS),
            integrate(&b, 9.0 - 1e-5, &VEH, p, SUBSTEPS),
        );
        for i in [10, 30, 60] {
            let fd = (hi[i] - lo[i]) / 2e-5;
            assert!((d[i] - fd).abs() < 1e-5, "sample {i}: {} vs {fd}", d[i]);
        }
    }

    #[test]
    fn a_climb_costs_its_potential_energy() {
        // Climbing 1 m at 0 power from 10 m/s, no resistance: ½·m_eff·(v0² − v²) = m·g·1.
        let mut a = arc(0.0, 10.0, 11);
        a.altitude_m = Some((0..11).map(|i| i as f64 * 0.1).collect());
        let v = integrate(
            &a,
            10.0,
            &VEH,
            Physics {
                crr: 0.0,
                cda: 0.0,
                eta: 1.0,
                f1: 0.0,
            },
            SUBSTEPS,
        );
        let want = (100.0 - 2.0 * 80.0 * G / 81.0).sqrt();
        assert!((v[10] - want).abs() < 1e-9);
    }

    #[test]
    fn virtual_elevation_of_the_true_model_is_flat() {
        let f = 0.004 * 80.0 * G + 0.5 * 1.2 * 0.25 * 100.0;
        let d = RoadLoadData {
            arcs: vec![arc(f * 10.0 / 0.97, 10.0, 30)],
            vehicle: VEH,
            configs: 1,
            rolling: Held::At(0.004),
            efficiency: Held::At(0.97),
            profile_rho: 0.0,
        };
        let h = d.virtual_elevation(0, &[0.25], &[]);
        assert!(h.iter().all(|x| x.abs() < 1e-9));
        // 10 % more drag area: the virtual road climbs less, 0.6·0.025·100·10/(80·g) per s.
        let h = d.virtual_elevation(0, &[0.275], &[]);
        let slope = -0.5 * 1.2 * 0.025 * 100.0 * 10.0 / (80.0 * G);
        assert!((h[29] - 29.0 * slope).abs() < 1e-9);
    }
}

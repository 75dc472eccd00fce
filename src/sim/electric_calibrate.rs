//! `calibrate --log` for an electric car: the two constants a team cannot
//! measure on a rig, fitted to the battery power its logger records.
//!
//! - `idle_power` from the glides (throttle 0): each glide's mean logged
//!   power (the rise of the `energy_wh` counter over its intervals where it
//!   is logged, else the mean of its samples' `power_w`) after its first
//!   [`GLIDE_SETTLE_S`] (a real controller's current
//!   decays over about 2 s after a release, which this model does not carry),
//!   less the pack's own loss on it; the mean over the glides, with the
//!   Student-t interval of their scatter (n − 1 degrees of freedom).
//! - `controller_efficiency` from the pulses: only the sample intervals with
//!   the drive on at both ends and the same throttle, each pulse's first
//!   interval left out (no switch and no take-up falls inside). Pulse j's
//!   logged energy F_j (the counter's rise where `energy_wh` is logged, else
//!   the trapezoid of `power_w`) against the model's B_j(η)
//!   at the logged speeds and throttles (trapezoid of the model's battery
//!   power, the fitted idle included); η̂ solves ΣB_j(η) = ΣF_j (bisection:
//!   B falls with η). The interval: the ratio estimator's, R = ΣF/ΣB with
//!   var(R) ≈ Σ(F_j − R·B_j)²/((m − 1)·m·B̄²), mapped through the same
//!   equation, and the idle's interval carried by refitting at its ends
//!   (added in quadrature).
//!
//! The logged power is read as V₀·I_b (current × the pack's voltage, as a
//! logger that does not measure the voltage writes it with the nominal one),
//! the model's `power_w`.

use super::electric::Electric;
use super::race::Car;
use crate::io::measurements::{ElectricLog, MAX_LOG_GAP_S};
use serde::Serialize;

/// A glide's first seconds are left out of the idle fit, s (a controller's
/// current decays to idle over about 2 s after a release, in a real log).
pub const GLIDE_SETTLE_S: f64 = 3.0;
/// The efficiency is sought in this range; a fit at its top is refused.
const ETA_RANGE: (f64, f64) = (0.3, 1.0);

/// What `calibrate --log` fits for an electric car.
#[derive(Debug, Clone, Serialize)]
pub struct ElectricCalibration {
    pub idle_power_w: f64,
    pub idle_ci95: [f64; 2],
    pub idle_before_w: f64,
    pub glides: usize,
    pub controller_efficiency: f64,
    pub ci95: [f64; 2],
    pub efficiency_before: f64,
    pub pulses: usize,
    /// Over the pulses' intervals: logged, and the model's at the fit, Wh.
    pub energy_logged_wh: f64,
    pub energy_model_wh: f64,
}

/// The idle from the glides: (value, half-width, glides).
fn idle_fit(car: &Car, log: &ElectricLog) -> Result<(f64, f64, usize), String> {
    let e = car.electric().ok_or("not an electric car")?;
    let (v0, r_b) = (e.battery_voltage_v, e.battery_resistance_ohm);
    let n = log.t_s.len();
    let mut means = Vec::new();
    let mut k = 0;
    while k < n {
        if log.driving(k) {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && !log.driving(k) {
            k += 1;
        }
        let t0 = log.t_s[start];
        let settled = (start..k).filter(|&j| log.t_s[j] - t0 >= GLIDE_SETTLE_S);
        match &log.energy_wh {
            // The counter's rise over the glide's intervals (throttle shut at
            // both ends): a logger that reports each interval's mean power
            // puts part of the next pulse into the glide's last sample.
            Some(e) => {
                let (mut j_sum, mut t_sum) = (0.0, 0.0);
                for a in settled.clone().filter(|&a| a + 1 < k) {
                    let dt = log.t_s[a + 1] - log.t_s[a];
                    if dt <= MAX_LOG_GAP_S {
                        j_sum += (e[a + 1] - e[a]) * crate::units::J_PER_WH;
                        t_sum += dt;
                    }
                }
                if t_sum > 0.0 {
                    means.push(j_sum / t_sum);
                }
            }
            None => {
                let p: Vec<f64> = settled.map(|j| log.power_w[j]).collect();
                if p.len() >= 2 {
                    means.push(p.iter().sum::<f64>() / p.len() as f64);
                }
            }
        }
    }
    let m = means.len();
    if m < 3 {
        return Err(format!("{m} glides longer than {GLIDE_SETTLE_S} s with the throttle at 0: the idle fit needs at least 3"));
    }
    let mean = means.iter().sum::<f64>() / m as f64;
    let sd = crate::fit::std_dev(&means);
    let half = crate::fit::t_quantile(m as f64 - 1.0, 0.95) * sd / (m as f64).sqrt();
    // V₀·I_b = P: the pack's loss R_b·I_b² is not the idle's.
    let idle = |p: f64| p - r_b * (p / v0).powi(2);
    Ok((idle(mean), half, m))
}

/// Each pulse's logged energy and the model's battery power at each of its
/// samples (the pulse's whole intervals, its first left out), J.
struct Pulses {
    logged_j: Vec<f64>,
    /// (pulse, interval length, sample a, sample b) of each interval used.
    intervals: Vec<(usize, f64, usize, usize)>,
}

fn pulses(log: &ElectricLog) -> Pulses {
    let n = log.t_s.len();
    let mut out = Pulses {
        logged_j: vec![],
        intervals: vec![],
    };
    let mut k = 0;
    while k < n {
        if !log.driving(k) {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && log.driving(k) {
            k += 1;
        }
        let j = out.logged_j.len();
        let mut f = 0.0;
        let mut used = false;
        for a in (start + 1)..k.saturating_sub(1) {
            let b = a + 1;
            if log.throttle[a] != log.throttle[b] {
                continue;
            }
            let dt = log.t_s[b] - log.t_s[a];
            if dt > MAX_LOG_GAP_S {
                // A gap in the log (a new session): what the car drew in it is not logged.
                continue;
            }
            f += match &log.energy_wh {
                Some(e) => (e[b] - e[a]) * crate::units::J_PER_WH,
                None => 0.5 * dt * (log.power_w[a] + log.power_w[b]),
            };
            out.intervals.push((j, dt, a, b));
            used = true;
        }
        if used {
            out.logged_j.push(f);
        }
    }
    out
}

/// The model's energy per pulse at efficiency `eta` and idle `idle`, J.
fn model_j(car: &Car, log: &ElectricLog, p: &Pulses, eta: f64, idle: f64) -> Vec<f64> {
    let mut b = vec![0.0; p.logged_j.len()];
    let Some(&e) = car.electric() else {
        return b;
    };
    let power = |k: usize| {
        let drive = Electric {
            controller_efficiency: eta,
            idle_power_w: idle,
            throttle: log.throttle[k],
            ..e
        };
        drive
            .state(car.motor_radps(log.speed_mps[k].max(0.0)), true)
            .battery_w
    };
    for &(j, dt, a, k) in &p.intervals {
        b[j] += 0.5 * dt * (power(a) + power(k));
    }
    b
}

/// The efficiency at which the model's pulses draw `target` J in all.
fn solve_eta(
    car: &Car,
    log: &ElectricLog,
    p: &Pulses,
    idle: f64,
    target: f64,
) -> Result<f64, String> {
    let total = |eta: f64| model_j(car, log, p, eta, idle).iter().sum::<f64>();
    let (mut lo, mut hi) = ETA_RANGE;
    if total(hi) > target {
        return Err(format!(
            "cannot be identified: the fit runs into the limit of controller_efficiency (1): the pulses draw {:.1} Wh, less than a lossless controller would at the logged speeds and throttles ({:.1} Wh); check motor_resistance, motor_torque_constant, motor_current_max and the log's throttle",
            target / 3600.0,
            total(hi) / 3600.0
        ));
    }
    if total(lo) < target {
        return Err(format!(
            "cannot be identified: the fit runs into the limit of controller_efficiency ({}): the pulses draw {:.1} Wh, more than the model at that efficiency ({:.1} Wh); check the sheet's motor and pack keys",
            lo,
            target / 3600.0,
            total(lo) / 3600.0
        ));
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if total(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-10 {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// Fit `idle_power` and `controller_efficiency` to an electric car's log.
pub fn from_electric_log(car: &Car, log: &ElectricLog) -> Result<ElectricCalibration, String> {
    let e = car
        .electric()
        .ok_or("the sheet's car has an engine: an electric log calibrates an electric car")?;
    let (idle, idle_half, glides) = idle_fit(car, log)?;
    let p = pulses(log);
    let m = p.logged_j.len();
    if m < 3 {
        return Err(format!("{m} pulses with two or more whole sample intervals: the efficiency fit needs at least 3"));
    }
    let f_sum: f64 = p.logged_j.iter().sum();
    let eta = solve_eta(car, log, &p, idle, f_sum)?;
    let b = model_j(car, log, &p, eta, idle);
    let b_sum: f64 = b.iter().sum();
    let r = f_sum / b_sum;
    let mf = m as f64;
    let ss: f64 = p
        .logged_j
        .iter()
        .zip(&b)
        .map(|(f, b)| (f - r * b).powi(2))
        .sum();
    let se = (ss / ((mf - 1.0) * mf)).sqrt() / (b_sum / mf);
    let t = crate::fit::t_quantile(mf - 1.0, 0.95);
    // More energy drawn than the model's means a lower efficiency.
    let eta_at = |ratio: f64, idle: f64| solve_eta(car, log, &p, idle, ratio * f_sum);
    let (eta_lo, eta_hi) = (eta_at(1.0 + t * se, idle)?, eta_at(1.0 - t * se, idle)?);
    // The idle's interval, carried by refitting at its ends (in quadrature).
    let d_idle =
        0.5 * (eta_at(1.0, (idle - idle_half).max(0.0))? - eta_at(1.0, idle + idle_half)?).abs();
    let lower = ((eta - eta_lo).powi(2) + d_idle * d_idle).sqrt();
    let upper = ((eta_hi - eta).powi(2) + d_idle * d_idle).sqrt();
    Ok(ElectricCalibration {
        idle_power_w: idle,
        idle_ci95: [(idle - idle_half).max(0.0), idle + idle_half],
        idle_before_w: e.idle_power_w,
        glides,
        controller_efficiency: eta,
        ci95: [eta - lower, (eta + upper).min(1.0)],
        efficiency_before: e.controller_efficiency,
        pulses: m,
        energy_logged_wh: f_sum / 3600.0,
        energy_model_wh: b_sum / 3600.0,
    })
}

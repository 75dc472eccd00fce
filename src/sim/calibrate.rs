//! The one calibrated constant of the engine model: `engine_efficiency_peak`.
//!
//! The report's strategy-0 table (section D.4: seven on/off bands on Lausitz,
//! 7 laps from a standing start) is the only measurement of the whole car and
//! engine together. Fuel is inversely proportional to the efficiency (up to the
//! small fixed fuel per start), so the fit is one-dimensional: the efficiency
//! that makes the mean of ln(km/L_sim / km/L_report) over the seven rows zero,
//! found by the secant method. Mean speeds are not fitted: they follow from the
//! vehicle model and the assumed torque curve.

use super::race::{Car, RaceOptions, Strategy};
use super::track::Track;
use crate::io::measurements::RunLog;
use serde::Serialize;

/// Report section D.4, strategy 0: (on km/h, off km/h, km/L, mean speed km/h).
pub const REPORT_STRATEGY_0: [(f64, f64, f64, f64); 7] = [
    (25.0, 35.0, 1351.0, 29.6),
    (26.0, 36.0, 1300.0, 30.6),
    (27.0, 37.0, 1234.0, 31.6),
    (25.0, 36.0, 1339.0, 30.04),
    (26.0, 37.0, 1269.0, 31.0),
    (25.0, 37.0, 1271.0, 30.5),
    (24.0, 37.0, 1331.0, 29.9),
];

#[derive(Debug, Clone, Serialize)]
/// One row of the strategy-0 table: the report's and the simulator's values.
pub struct Row {
    pub on_kmh: f64,
    pub off_kmh: f64,
    pub km_per_l: f64,
    pub km_per_l_report: f64,
    pub mean_speed_kmh: f64,
    pub mean_speed_kmh_report: f64,
}

#[derive(Debug, Clone, Serialize)]
/// The calibrated engine efficiency and the table it reproduces.
pub struct Calibration {
    pub efficiency_peak: f64,
    pub rows: Vec<Row>,
    /// Largest |km/L − report|/report over the rows.
    pub worst_km_per_l: f64,
    /// Largest |mean speed − report| over the rows, km/h.
    pub worst_mean_speed_kmh: f64,
}

/// Run the seven rows with `car` as it is.
pub fn table(car: &Car, track: &Track, opts: &RaceOptions) -> Vec<Row> {
    REPORT_STRATEGY_0
        .iter()
        .map(|&(on, off, kml, vm)| {
            let r = car.race(
                track,
                &Strategy::Band {
                    on_kmh: on,
                    off_kmh: off,
                },
                opts,
            );
            Row {
                on_kmh: on,
                off_kmh: off,
                km_per_l: r.km_per_l,
                km_per_l_report: kml,
                mean_speed_kmh: r.mean_speed_kmh,
                mean_speed_kmh_report: vm,
            }
        })
        .collect()
}

fn mean_log_ratio(rows: &[Row]) -> f64 {
    rows.iter()
        .map(|r| (r.km_per_l / r.km_per_l_report).ln())
        .sum::<f64>()
        / rows.len() as f64
}

/// The engine of `car`, or why an electric car has no engine efficiency to fit.
fn engine_of(car: &Car) -> Result<&crate::sim::engine::Engine, String> {
    car.engine().ok_or_else(|| {
        "the sheet's car is electric: `engine_efficiency_peak` is an engine's constant (an electric car's are fitted by `calibrate --log` on a log with measured power)".to_string()
    })
}

/// Set the peak efficiency of an engine car (a no-op for an electric one, refused before).
fn set_efficiency(c: &mut Car, eta: f64) {
    if let Some(e) = c.engine_mut() {
        e.efficiency_peak = eta;
    }
}

/// Fit `engine_efficiency_peak`.
pub fn calibrate(car: &Car, track: &Track, opts: &RaceOptions) -> Result<Calibration, String> {
    let eta_sheet = engine_of(car)?.efficiency_peak;
    let mut c = car.clone();
    let f = |eta: f64, c: &mut Car| {
        set_efficiency(c, eta);
        mean_log_ratio(&table(c, track, opts))
    };
    let (mut x0, mut x1) = (eta_sheet, eta_sheet * 1.05);
    let (mut f0, mut f1) = (f(x0, &mut c), f(x1, &mut c));
    for _ in 0..20 {
        if (f1 - f0).abs() < 1e-15 {
            break;
        }
        let x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
        x0 = x1;
        f0 = f1;
        x1 = x2;
        f1 = f(x1, &mut c);
        if f1.abs() < 1e-9 {
            break;
        }
    }
    set_efficiency(&mut c, x1);
    let rows = table(&c, track, opts);
    Ok(Calibration {
        efficiency_peak: x1,
        worst_km_per_l: rows
            .iter()
            .map(|r| (r.km_per_l / r.km_per_l_report - 1.0).abs())
            .fold(0.0, f64::max),
        worst_mean_speed_kmh: rows
            .iter()
            .map(|r| (r.mean_speed_kmh - r.mean_speed_kmh_report).abs())
            .fold(0.0, f64::max),
        rows,
    })
}

/// `engine_efficiency_peak` fitted to a run log's own fuel (`calibrate --log`).
#[derive(Debug, Clone, Serialize)]
pub struct LogCalibration {
    pub efficiency_peak: f64,
    /// 95 % interval: a Student-t interval of the ratio estimator over the
    /// burns (per-burn fuel from the log's `fuel_ml`); with a single weighed
    /// total, the weighing's assumed ±`WEIGHED_ML` alone.
    pub ci95: [f64; 2],
    pub burns: usize,
    pub starts: usize,
    /// Fuel the log says was burnt, and what the sheet's engine burns at the logged speeds, L.
    pub fuel_logged_l: f64,
    pub fuel_model_l: f64,
    /// The sheet's efficiency the model fuel is for.
    pub efficiency_before: f64,
}

/// The assumed 95 % half-width of a weighed fuel total (`--fuel-ml`), mL:
/// a 0.1 g scale on a ~20 mL tank reading twice.
pub const WEIGHED_ML: f64 = 0.3;

/// Fit the engine's peak efficiency to the fuel of a logged run.
///
/// At the logged speeds the engine's power is fixed by its torque curve, so
/// the burn fuel scales as 1/η_peak (fuel rate = P/(η_peak·f(n, load)·LHV·ρ)).
///
/// With the log's cumulative `fuel_ml`: only the sample intervals inside a
/// burn are used (both ends on, the burn's first interval left out, so no
/// switch, no start's fuel and no clutch take-up falls inside), where the
/// logged fuel F_k of burn k is exact and its model fuel B_k at the sheet's
/// η₀ is Simpson's rule on the rate at the logged speeds (the trapezoid on an
/// odd last interval). Then
/// η̂ = η₀·ΣB_k/ΣF_k (a ratio estimator), with the Student-t interval of the
/// ratio from the burns' scatter (n − 1 degrees of freedom). A 1 Hz log of
/// 4–5 s burns cannot tell each burn's length to better than ±0.5 s (±11 %),
/// and the lap repeats the sampling phase, so whole burns would bias the fit.
///
/// With a weighed total (`fuel_total_ml`) there are no per-burn readings:
/// each burn lasts from the midpoint of its switch-on samples to that of its
/// switch-off samples (its take-up integrated at the first sample's speed)
/// and each start adds `start_fuel_l`; the interval adds
/// the weighing's assumed ±[`WEIGHED_ML`] to the burns' length uncertainty
/// (each switch uniform within its sample interval, independent).
pub fn from_log(
    car: &Car,
    log: &RunLog,
    fuel_total_ml: Option<f64>,
) -> Result<LogCalibration, String> {
    let n = log.t_s.len();
    let burns = burns_of(&log.engine);
    if burns.is_empty() {
        return Err("the log has no sample with the engine on: nothing burns fuel".into());
    }
    let eta0 = engine_of(car)?.efficiency_peak;
    let starts = burns.len();
    let start_fuel = car.start_fuel_l();
    // The model's fuel rate at logged sample j, `since_on` after the start.
    let rate = |j: usize, since_on: f64| {
        car.drive_at(log.speed_mps[j].max(0.0), true, since_on)
            .fuel_rate_l_s
    };
    let (ratio, half, model_total) = match (fuel_total_ml, log.fuel_ml.as_ref()) {
        (Some(total_ml), _) => {
            let mid = |j: usize| 0.5 * (log.t_s[j - 1] + log.t_s[j]);
            let mut b_sum = 0.0;
            let mut var_len = 0.0;
            for &(a, b) in &burns {
                let t_on = if a > 0 { mid(a) } else { log.t_s[0] };
                let t_off = if b < n { mid(b) } else { log.t_s[n - 1] };
                // From the switch to the first sample on, the clutch's take-up:
                // the rate rises from 0 over the slip time, much shorter than a
                // sample interval, so it is integrated at the first sample's speed
                // in 20 midpoint steps (a straight trapezoid from 0 counted about
                // 0.1 s of full rate too little per burn: the fit came out 2 % low).
                let first = log.t_s[a].clamp(t_on, t_off);
                let steps = 20;
                let h = (first - t_on) / steps as f64;
                let mut fuel: f64 = (0..steps).map(|k| h * rate(a, (k as f64 + 0.5) * h)).sum();
                // Then the trapezoid on the burn's samples, the rate held to the off switch.
                let mut prev = (first, rate(a, first - t_on));
                for j in (a + 1)..b {
                    let here = (log.t_s[j].clamp(t_on, t_off), rate(j, log.t_s[j] - t_on));
                    fuel += 0.5 * (here.0 - prev.0) * (here.1 + prev.1);
                    prev = here;
                }
                fuel += (t_off - prev.0) * prev.1;
                b_sum += fuel;
                // Two switches, each uniform over a sample interval: var = 2·Δt²/12.
                let dt = (t_off - t_on) / (b - a) as f64;
                var_len += 2.0 * dt * dt / 12.0 * (fuel / (t_off - t_on)).powi(2);
            }
            let f = total_ml / 1000.0 - starts as f64 * start_fuel;
            let half = WEIGHED_ML / 1000.0 + 1.96 * var_len.sqrt();
            (f / b_sum, half / b_sum, b_sum)
        }
        (None, Some(fuel)) => {
            let (mut f_k, mut b_k) = (Vec::new(), Vec::new());
            for &(a, b) in &burns {
                // Intervals [j, j + 1] with both ends on, the first one left out.
                let range = (a + 1)..b.saturating_sub(1).max(a + 1);
                let f: f64 = range
                    .clone()
                    .map(|j| (fuel[j + 1] - fuel[j]) / 1000.0)
                    .sum();
                let samples = range.start..(range.end + 1).min(n);
                let (t, r): (Vec<f64>, Vec<f64>) =
                    samples.map(|j| (log.t_s[j], rate(j, 1e6))).unzip();
                let m = quadrature(&t, &r);
                if m > 0.0 {
                    f_k.push(f);
                    b_k.push(m);
                }
            }
            let count = f_k.len();
            if count < 3 {
                return Err(format!("{count} burns with two or more whole sample intervals: a fuel fit from the log's readings needs at least 3 (or give --fuel-ml)"));
            }
            let (f_sum, b_sum): (f64, f64) = (f_k.iter().sum(), b_k.iter().sum());
            let r = f_sum / b_sum;
            // Ratio estimator: var(R) ≈ Σ(F_k − R·B_k)² / ((m − 1)·m·B̄²).
            let m = count as f64;
            let ss: f64 = f_k.iter().zip(&b_k).map(|(f, b)| (f - r * b).powi(2)).sum();
            let se = (ss / ((m - 1.0) * m)).sqrt() / (b_sum / m);
            (r, crate::fit::t_quantile(m - 1.0, 0.95) * se, f64::NAN)
        }
        (None, None) => {
            return Err(
                "the log has no `fuel_ml` column; give the weighed total with --fuel-ml".into(),
            )
        }
    };
    if !(ratio.is_finite() && ratio > 0.0 && half < ratio) {
        return Err(format!(
            "the logged fuel gives a ratio {ratio:.3} ± {half:.3} to the model's: check fuel_ml, --fuel-ml and engine_start_fuel_l ({starts} starts)"
        ));
    }
    // η = η₀/R: the interval maps through the reciprocal.
    let (fuel_logged_l, fuel_model_l) = match log.fuel_ml.as_ref() {
        _ if fuel_total_ml.is_some() => (
            fuel_total_ml.unwrap_or(0.0) / 1000.0,
            model_total + starts as f64 * start_fuel,
        ),
        Some(f) => {
            let logged = (f[n - 1] - f[0]) / 1000.0;
            (
                logged,
                (logged - starts as f64 * start_fuel) / ratio + starts as f64 * start_fuel,
            )
        }
        None => (f64::NAN, f64::NAN),
    };
    Ok(LogCalibration {
        efficiency_peak: eta0 / ratio,
        ci95: [eta0 / (ratio + half), eta0 / (ratio - half)],
        burns: burns.len(),
        starts,
        fuel_logged_l,
        fuel_model_l,
        efficiency_before: eta0,
    })
}

/// ∫ r dt over samples (t, r): Simpson's rule on each pair of equal
/// intervals, the trapezoid on an odd last one or where the spacing is not
/// equal (a gap). On an exact 1 Hz log the trapezoid alone biased the fuel
/// calibration by −0.065 %, about its interval's own half-width; Simpson's
/// leaves −0.02 % (`calibrate_power` and the test below).
pub(crate) fn quadrature(t: &[f64], r: &[f64]) -> f64 {
    let mut sum = 0.0;
    let mut j = 0;
    while j + 1 < t.len() {
        let equal_pair = j + 2 < t.len()
            && ((t[j + 1] - t[j]) - (t[j + 2] - t[j + 1])).abs() <= 1e-9 * (t[j + 2] - t[j]);
        if equal_pair {
            sum += (t[j + 2] - t[j]) / 6.0 * (r[j] + 4.0 * r[j + 1] + r[j + 2]);
            j += 2;
        } else {
            sum += 0.5 * (t[j + 1] - t[j]) * (r[j] + r[j + 1]);
            j += 1;
        }
    }
    sum
}

/// How long a log's burns spent at each speed, as [`from_log`] weighs
/// them: with per-sample readings, the quadrature weight of each sample it
/// integrates (a burn's samples after its first, Simpson's rule); with a
/// weighed total, each sample on its trapezoid share, the ends out to the
/// midpoints where the switches are taken (the take-up at the first
/// sample's speed, as a full-load second: a small approximation there).
/// Binned by 0.5 km/h, each bin at its time-weighted mean speed:
/// (speed m/s, seconds).
///
/// A sufficient statistic for refitting the log's calibration at another
/// engine shape (issue 29 item 8): the fit is η̂ = η₀·B/F, B the model's
/// fuel over the burns at η₀ and F the logged fuel, and B ∝ 1/η₀, so
/// η̂(shape) ∝ B₁(shape) = Σ_samples w·r₁(v; shape) with r₁ the full-load
/// fuel rate at unit peak efficiency: η̂ moves with the ratio of Σ w·r(v)
/// between two shapes at one peak efficiency ([`fuel_ratio_at_burn_speeds`]).
pub fn burn_time_at_speed(log: &RunLog, weighed: bool) -> Vec<(f64, f64)> {
    let n = log.t_s.len();
    let mut bins: std::collections::BTreeMap<i64, (f64, f64)> = Default::default();
    for (a, b) in burns_of(&log.engine) {
        let weights: Vec<(usize, f64)> = if weighed {
            (a..b)
                .map(|j| {
                    let left = if j > 0 {
                        log.t_s[j] - log.t_s[j - 1]
                    } else {
                        0.0
                    };
                    let right = if j + 1 < n {
                        log.t_s[j + 1] - log.t_s[j]
                    } else {
                        0.0
                    };
                    (j, 0.5 * (left + right))
                })
                .collect()
        } else {
            let end = b.saturating_sub(1).max(a + 1);
            let samples: Vec<usize> = ((a + 1)..(end + 1).min(n)).collect();
            let t: Vec<f64> = samples.iter().map(|&j| log.t_s[j]).collect();
            samples
                .iter()
                .enumerate()
                .map(|(i, &j)| {
                    let unit: Vec<f64> = (0..t.len()).map(|m| (m == i) as u8 as f64).collect();
                    (j, quadrature(&t, &unit))
                })
                .collect()
        };
        for (j, w) in weights {
            let v = log.speed_mps[j].max(0.0);
            let e = bins.entry((v * 3.6 / 0.5).floor() as i64).or_default();
            e.0 += w;
            e.1 += w * v;
        }
    }
    bins.values()
        .filter(|(w, _)| *w > 0.0)
        .map(|&(w, wv)| (wv / w, w))
        .collect()
}

/// Σ w·r(v; `car`) / Σ w·r(v; `base`) over a burn profile (speed m/s,
/// seconds), the two cars' fuel rates at full load after the take-up: how
/// much more fuel `car` burns than `base` at the speeds a log's burns ran.
/// None where either burns nothing there.
pub fn fuel_ratio_at_burn_speeds(profile: &[(f64, f64)], car: &Car, base: &Car) -> Option<f64> {
    let fuel = |c: &Car| -> f64 {
        profile
            .iter()
            .map(|&(v, w)| w * c.drive_at(v, true, 1e6).fuel_rate_l_s)
            .sum()
    };
    let (a, b) = (fuel(car), fuel(base));
    let r = a / b;
    (a > 0.0 && b > 0.0 && r.is_finite()).then_some(r)
}

/// The burns of a log: (first sample on, first sample off after it).
pub(crate) fn burns_of(engine: &[bool]) -> Vec<(usize, usize)> {
    let mut burns = Vec::new();
    let mut k = 0;
    while k < engine.len() {
        if engine[k] {
            let start = k;
            while k < engine.len() && engine[k] {
                k += 1;
            }
            burns.push((start, k));
        }
        k += 1;
    }
    burns
}

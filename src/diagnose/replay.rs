//! What a run diagnosis shows beside its verdict: every lap replayed freely
//! from its logged start with and without the found effects, the fuel the
//! log and the fits burn, and the race under the band the log was driven with.

use super::run::{Alignment, RunDiagnosis};
use super::shooting::{self, Samples};
use crate::io::measurements::RunLog;
use crate::sim::race::{Car, RaceOptions, Strategy};
use crate::sim::track::Track;
use serde::Serialize;

/// Free replay of every lap from its logged start: speed RMSE (km/h) and km/L.
#[derive(Debug, Clone, Serialize)]
pub struct Replay {
    pub speed_rmse_kmh: f64,
    pub per_lap_rmse_kmh: Vec<f64>,
    pub fuel_l: f64,
    pub km_per_l: f64,
    #[serde(skip)]
    pub speed_kmh: Vec<f64>,
}

/// Replay every lap freely from its logged start speed, the engine switched
/// at `switch_times` (per sample index; `None`: the middle of the logged second).
pub fn replay(
    car: &Car,
    track: &Track,
    log: &RunLog,
    al: &Alignment,
    switch_times: Option<&[f64]>,
) -> Replay {
    let n = log.t_s.len();
    let mid: Vec<f64> = (0..n)
        .map(|k| {
            if k == 0 {
                log.t_s[0]
            } else {
                0.5 * (log.t_s[k - 1] + log.t_s[k])
            }
        })
        .collect();
    let tau = switch_times.unwrap_or(&mid);
    let drive = super::run::logged_drive(car, log);
    let s = Samples {
        t: &log.t_s,
        x: &al.x,
        v: &log.speed_mps,
        engine: drive.as_ref().map_or(&log.engine, |d| &d.on),
        lap: &al.lap_of,
        drive_a: drive.as_ref().map(|d| d.current_a.as_slice()),
    };
    let mut sim = vec![0.0; n];
    let (mut fuel, mut per_lap) = (0.0, Vec::new());
    for k in 0..al.starts.len() {
        let a = al.starts[k];
        let b = if k + 1 < al.starts.len() {
            al.starts[k + 1]
        } else {
            n - 1
        };
        if b <= a {
            continue;
        }
        // A gap in time inside the lap restarts the replay from the speed
        // logged after it: what the car did in the gap is not in the log.
        let mut pieces = vec![a];
        pieces.extend(log.gaps.iter().copied().filter(|&g| a < g && g <= b));
        let mut se = 0.0;
        for (j, &p0) in pieces.iter().enumerate() {
            let p1 = pieces.get(j + 1).map_or(b, |&g| g - 1);
            if p1 == p0 {
                // One sample between gaps: the replay starts on it.
                sim[p0] = log.speed_mps[p0] * 3.6;
                continue;
            }
            let since = shooting::since_last_start(&s, p0, tau, Some(log.t_s[0]));
            let shot = shooting::shoot(
                car,
                track,
                &s,
                p0,
                p1,
                al.x[p0],
                log.speed_mps[p0],
                since,
                tau,
                0,
            );
            fuel += shot.fuel_l;
            for (i, vs) in (p0..=p1).zip(&shot.v) {
                sim[i] = vs * 3.6;
                se += (vs * 3.6 - log.speed_mps[i] * 3.6).powi(2);
            }
        }
        per_lap.push((se / (b - a + 1) as f64).sqrt());
    }
    let se: f64 = (0..n)
        .map(|i| (sim[i] - log.speed_mps[i] * 3.6).powi(2))
        .sum();
    Replay {
        speed_rmse_kmh: (se / n as f64).sqrt(),
        per_lap_rmse_kmh: per_lap,
        fuel_l: fuel,
        km_per_l: km_per_l_of(log, al, fuel),
        speed_kmh: sim,
    }
}

/// The band a log was driven with, as the median logged speed at the fitted
/// engine starts and stops, km/h (None without both).
pub(crate) fn inferred_band(log: &RunLog, switch_times: &[f64]) -> Option<(f64, f64)> {
    let (mut on, mut off) = (Vec::new(), Vec::new());
    for k in 1..log.t_s.len() {
        if log.engine[k] != log.engine[k - 1] {
            if k < 3 {
                continue;
            }
            // The speed at the switch, extrapolated from the three samples
            // before it (the trace has a kink at the switch: interpolating
            // across it would cut the corner).
            let (t, v) = (&log.t_s, &log.speed_mps);
            let slope = (v[k - 1] - v[k - 3]) / (t[k - 1] - t[k - 3]);
            let v = (v[k - 1] + slope * (switch_times[k] - t[k - 1])) * 3.6;
            if log.engine[k] {
                on.push(v);
            } else {
                off.push(v);
            }
        }
    }
    let median = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    (!on.is_empty() && !off.is_empty()).then(|| (median(on), median(off)))
}

/// A value with the sheet's model and with the found effects.
#[derive(Debug, Clone, Serialize)]
pub struct BeforeAfter<T> {
    pub before: T,
    pub after: T,
}

/// The same, beside the logged value (when the log has fuel).
#[derive(Debug, Clone, Serialize)]
pub struct BeforeAfterMeasured {
    pub before: f64,
    pub after: f64,
    pub measured: Option<f64>,
}

/// The fuel the log itself records, L, and its km/L over the aligned
/// distance, both between gaps.
pub(crate) fn logged_fuel(log: &RunLog, al: &Alignment) -> Option<(f64, f64)> {
    log.fuel_ml.as_ref().map(|f| {
        let fuel_l = log.rise_between_gaps(f) / 1000.0;
        (fuel_l, log.rise_between_gaps(&al.x) / 1000.0 / fuel_l)
    })
}

/// km/L of the aligned log's distance between gaps on `fuel_l` (0 without fuel).
pub(crate) fn km_per_l_of(log: &RunLog, al: &Alignment, fuel_l: f64) -> f64 {
    let dist_km = log.rise_between_gaps(&al.x) / 1000.0;
    if fuel_l > 0.0 {
        dist_km / fuel_l
    } else {
        0.0
    }
}

/// The race with the band inferred from the log, plain and extended.
#[derive(Debug, Clone, Serialize)]
pub struct RaceComparison {
    pub band_kmh: [f64; 2],
    pub laps: u32,
    /// km/L (null for an electric car).
    pub km_per_l: BeforeAfter<f64>,
    /// An electric car's km/kWh.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<BeforeAfter<f64>>,
    pub note: &'static str,
}

/// `simulate` with the band the log was driven with ([`inferred_band`]), with
/// the sheet's car and the extended one; None without a valid band.
pub(crate) fn race_with_inferred_band(
    car: &Car,
    track: &Track,
    log: &RunLog,
    d: &RunDiagnosis,
) -> Option<RaceComparison> {
    let (on_kmh, off_kmh) = inferred_band(log, &d.switch_times)?;
    let strategy = Strategy::Band { on_kmh, off_kmh };
    strategy.validate().ok()?;
    let laps = d.alignment.laps.max(1) as u32;
    let opts = RaceOptions {
        laps,
        ..Default::default()
    };
    let before = car.race(track, &strategy, &opts);
    let after = d.extended_car.race(track, &strategy, &opts);
    Some(RaceComparison {
        band_kmh: [on_kmh, off_kmh],
        laps,
        km_per_l: BeforeAfter {
            before: before.km_per_l,
            after: after.km_per_l,
        },
        km_per_kwh: before.km_per_kwh.zip(after.km_per_kwh).map(|(b, a)| BeforeAfter {
            before: b,
            after: a,
        }),
        note: "simulate with the band inferred from the log (median logged speed at the fitted starts and stops)",
    })
}

/// Where on the lap the model is wrong, as forces (`diagnose-where.svg`).
#[derive(Debug, Clone)]
pub struct WhereOnTheLap {
    /// Bin width, m.
    pub bin_m: f64,
    /// Per bin with data: (lap position of its centre, m; mean residual
    /// force of the sheet's model, N; its 95 % half-width, N).
    pub residual_n: Vec<(f64, f64, f64)>,
    /// Per bin: (lap position, m; the found effects' extra resisting force
    /// at the logged states there, N): their signature.
    pub signature_n: Vec<(f64, f64)>,
}

/// The sheet's model's residual force along the lap: at each logged sample
/// i (not next to an engine switch, the car moving),
/// F_i = m_eff·(a_model(v_i, x_i) − Δv/Δt), the resisting force the model
/// lacks (a_logged by the centred difference of the logged speeds), and the
/// found effects' own: m_eff·(a_model − a_extended) at the same state.
/// Both are averaged per `bin_m` of lap position over every lap.
pub fn where_on_the_lap(
    car: &Car,
    extended: &Car,
    track: &Track,
    log: &RunLog,
    al: &Alignment,
    bin_m: f64,
) -> WhereOnTheLap {
    let n = log.t_s.len();
    let bins = (track.lap_m / bin_m).ceil().max(1.0) as usize;
    let mut res: Vec<Vec<f64>> = vec![vec![]; bins];
    let mut sig: Vec<(f64, usize)> = vec![(0.0, 0); bins];
    let (mut hint_a, mut hint_b) = (0, 0);
    for i in 1..n.saturating_sub(1) {
        let (e, v) = (log.engine[i], log.speed_mps[i]);
        if log.engine[i - 1] != e || log.engine[i + 1] != e || v < 1.0 {
            continue;
        }
        let x = al.x[i];
        let a_log =
            (log.speed_mps[i + 1] - log.speed_mps[i - 1]) / (log.t_s[i + 1] - log.t_s[i - 1]);
        let plain = car.instant(track, &mut hint_a, x, v, e, 10.0, a_log);
        let ext = extended.instant(track, &mut hint_b, x, v, e, 10.0, a_log);
        let k = ((x.rem_euclid(track.lap_m) / bin_m) as usize).min(bins - 1);
        res[k].push(plain.mass_eff_kg * (plain.accel_mps2 - a_log));
        sig[k].0 += plain.mass_eff_kg * (plain.accel_mps2 - ext.accel_mps2);
        sig[k].1 += 1;
    }
    let centre = |k: usize| (k as f64 + 0.5) * bin_m;
    WhereOnTheLap {
        bin_m,
        residual_n: res
            .iter()
            .enumerate()
            .filter(|(_, r)| r.len() >= 3)
            .map(|(k, r)| {
                let e = crate::fit::mean_estimate(r);
                (centre(k), e.value, e.half_width())
            })
            .collect(),
        signature_n: sig
            .iter()
            .enumerate()
            .filter(|(_, s)| s.1 > 0)
            .map(|(k, s)| (centre(k), s.0 / s.1 as f64))
            .collect(),
    }
}

//! Step 1 of a run diagnosis: each lap's logged distance scaled to the
//! track's lap length (a wheel circumference 1 % off drifts the odometer).

use super::CROSSING_SLACK_M;
use crate::io::measurements::RunLog;
use crate::sim::track::Track;
use serde::Serialize;

/// The lap alignment.
#[derive(Debug, Clone, Serialize)]
pub struct Alignment {
    pub laps: usize,
    /// The odometer scale's bounds from the logged lap changes (track m per logged m).
    pub scale_bounds: [f64; 2],
    /// Logged distance of each complete lap, m.
    pub lap_m_logged: Vec<f64>,
    /// Track lap length over logged lap length, per lap.
    pub scale: Vec<f64>,
    #[serde(skip)]
    pub x: Vec<f64>,
    #[serde(skip)]
    pub lap_of: Vec<usize>,
    #[serde(skip)]
    pub starts: Vec<usize>,
}

/// Align the log to the track: laps, the odometer scale and its bounds, the race position of every sample.
pub(crate) fn align(log: &RunLog, track: &Track) -> Result<Alignment, String> {
    let n = log.t_s.len();
    let d = &log.distance_m;
    let total = d[n - 1] - d[0];
    let starts: Vec<usize> = match &log.lap {
        Some(laps) => std::iter::once(0)
            .chain((1..n).filter(|&i| laps[i] != laps[i - 1]))
            .collect(),
        None => {
            let lm = total / (total / track.lap_m).round().max(1.0);
            std::iter::once(0)
                .chain((1..n).filter(|&i| {
                    ((log.start_m + d[i] - d[0]) / lm).floor()
                        > ((log.start_m + d[i - 1] - d[0]) / lm).floor()
                }))
                .collect()
        }
    };
    // A log that starts off the line (a GPS log's first fix) has a partial first lap.
    let partial_first = log.start_m.abs() > CROSSING_SLACK_M;
    let complete: Vec<f64> = starts
        .windows(2)
        .skip(partial_first as usize)
        .map(|w| d[w[1]] - d[w[0]])
        .collect();
    for (k, l) in complete.iter().enumerate() {
        let off = l / track.lap_m - 1.0;
        if off.abs() > 0.02 {
            return Err(format!(
                "lap {} is {:.0} m by the log, {:+.1} % from the track's {:.0} m{} (more than 2 %): is this the right track?",
                k + 1,
                l,
                off * 100.0,
                track.lap_m,
                track.file.as_ref().map(|f| format!(" ({f})")).unwrap_or_default()
            ));
        }
    }
    let (by_speed, (lo, hi)) = (
        speed_integral_scale(log, total),
        crossing_bounds(log, track, &starts),
    );
    let c = by_speed.clamp(lo, hi);
    let scale: Vec<f64> = vec![c; starts.len()];
    let x: Vec<f64> = d.iter().map(|di| log.start_m + c * (di - d[0])).collect();
    let lap_of: Vec<usize> = x
        .iter()
        .map(|xi| {
            ((xi / track.lap_m).floor().max(0.0) as usize).min(starts.len().saturating_sub(1))
        })
        .collect();
    Ok(Alignment {
        laps: starts.len(),
        scale_bounds: [lo, hi],
        lap_m_logged: complete,
        scale,
        x,
        lap_of,
        starts,
    })
}

/// The odometer scale the speed integral gives: ∫v dt / (d_n − d_0).
fn speed_integral_scale(log: &RunLog, total: f64) -> f64 {
    let n = log.t_s.len();
    let integral: f64 = (1..n)
        .map(|i| 0.5 * (log.speed_mps[i] + log.speed_mps[i - 1]) * (log.t_s[i] - log.t_s[i - 1]))
        .sum();
    if total > 0.0 {
        integral / total
    } else {
        1.0
    }
}

/// The bounds of the one odometer scale c of the whole log (a wheel
/// circumference is one number): x_i = c·(d_i − d_0). Each logged lap change
/// at sample i says the crossing of K laps lies between samples i − 1 and i,
/// so c ∈ [K·L/(d_i − d_0), K·L/(d_{i−1} − d_0)); the intersection over all
/// crossings is narrow (a sample's distance over the race's), and c is taken
/// inside it closest to the speed integral ∫v dt / (d_n − d_0), which alone
/// fixes c when the log has no lap column.
fn crossing_bounds(log: &RunLog, track: &Track, starts: &[usize]) -> (f64, f64) {
    let d = &log.distance_m;
    let by_speed = speed_integral_scale(log, d[d.len() - 1] - d[0]);
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    if log.lap.is_some() {
        for (k, &i) in starts.iter().enumerate().skip(1) {
            // The k-th crossing is k laps less the start's lap position from the first sample.
            let laps_done = k as f64 * track.lap_m - log.start_m;
            // A logged distance may be off by GPS jitter: the crossing is
            // allowed CROSSING_SLACK_M beyond the two samples around it.
            let (da, db) = (
                d[i - 1] - d[0] - CROSSING_SLACK_M,
                d[i] - d[0] + CROSSING_SLACK_M,
            );
            if db > 0.0 {
                lo = lo.max(laps_done / db);
            }
            if da > 0.0 {
                hi = hi.min(laps_done / da);
            }
        }
    }
    // Inconsistent crossings (a lap column that is not the track's): the speed integral.
    // Without lap changes the speed integral fixes c to about ±3e-4
    // (0.2 km/h noise over a race); the fit may move it within that.
    if lo <= hi && hi.is_finite() {
        (lo, hi)
    } else {
        (by_speed * (1.0 - 3e-4), by_speed * (1.0 + 3e-4))
    }
}

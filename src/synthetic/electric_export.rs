//! SYNTHETIC: an electric race log as a real team's logger exports it (the
//! export `../shared/real/README.md` describes; no real one is in the
//! project): no header, the 12 columns of
//! [`super::powerride::QUIRKY_COLUMNS`], ten rows a sample (100 ms apart)
//! repeating each 1 Hz GPS fix, the receive time in radio bursts, the
//! logger's clock in ms, the current in mA at a constant 54.00 V (not
//! measured), the cumulative energy and distance; the log cut into two
//! sessions (clock, energy and distance reset, 300 s between them in the
//! receive time), and GPS stalls (a fix repeated for 2 s while the car
//! moves on).
//!
//! What each row carries: the fix (position on the track's plane from the
//! generator's distance, with a receiver's error; the generator's logged
//! speed), the throttle (the model's where the drive is on: the generator's
//! per-pulse throttle is in the power, which the diagnosis follows), and
//! the interval's mean battery power ΔE/Δt from the generator's cumulative
//! energy, read as a whole number of mA.

use super::gps::{unproject, GpsError};
use super::powerride::iso;
use crate::io::measurements::RunLog;
use crate::sim::track::Track;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The export's constant voltage column, V.
pub const EXPORT_VOLTAGE_V: f64 = 54.0;
/// Rows the logger writes per 1 Hz sample.
const ROWS_PER_SAMPLE: usize = 10;

/// What the export holds, to compare with the reader's summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportQuirks {
    pub rows: usize,
    pub sessions: usize,
    pub stalls: usize,
}

/// The generator's `log` (1 Hz, with `power_w` and `energy_wh`) on `track`
/// (which has a plane and an origin) as the logger exports it: a new
/// session from sample `split_at` (`None`: one session), a 2 s GPS stall
/// every `stall_every` samples (0: none), the drive's throttle
/// `throttle_pct`, the receiver error `gps`, seeded.
pub fn logger_export(
    log: &RunLog,
    track: &Track,
    gps: &GpsError,
    split_at: Option<usize>,
    stall_every: usize,
    throttle_pct: f64,
    seed: u64,
) -> (String, ExportQuirks) {
    let origin = track
        .plane
        .as_ref()
        .and_then(|p| p.origin)
        .expect("a track built from GPS");
    let energy = log.energy_wh.as_ref().expect("an electric log's energy");
    let power = log.power_w.as_ref().expect("an electric log's power");
    let err = gps.draw(&log.t_s, seed);
    let xy: Vec<[f64; 2]> = log
        .distance_m
        .iter()
        .zip(&err)
        .map(|(&d, e)| {
            let p = track
                .plane_point(d + log.start_m)
                .expect("a track with a plane");
            [p[0] + e[0], p[1] + e[1]]
        })
        .collect();
    let fixes = unproject(&xy, origin);
    let mut rng = StdRng::seed_from_u64(seed ^ 0xe1_e7);
    let n = log.t_s.len();
    let mut q = ExportQuirks {
        rows: 0,
        sessions: 1,
        stalls: 0,
    };
    let mut out = String::new();
    let mut pending: Vec<String> = Vec::new();
    let mut receive = 1_684_000_000.0; // 2023-05-13
    let (mut t0, mut e0, mut d0) = (log.t_s[0], energy[0], log.distance_m[0]);
    // The fix each sample's rows show: a stall at k repeats fix k − 1 over
    // samples k and k + 1 (3 s of one fix, 2 s of it past its own second).
    let mut shown: Vec<usize> = (0..n).collect();
    if stall_every > 0 {
        for k in (stall_every.max(2)..n.saturating_sub(2)).step_by(stall_every) {
            let near_split = split_at.is_some_and(|s| k + 1 >= s && k <= s + 1);
            if !near_split {
                shown[k] = k - 1;
                shown[k + 1] = k - 1;
                q.stalls += 1;
            }
        }
    }
    for k in 0..n {
        if split_at == Some(k) && k > 0 {
            for row in pending.drain(..) {
                out.push_str(&row.replace("{T}", &iso(receive)));
            }
            receive += 300.0;
            (t0, e0, d0) = (log.t_s[k], energy[k], log.distance_m[k]);
            q.sessions += 1;
        }
        let f = shown[k];
        let (dt, p_mean) = if k + 1 < n {
            let dt = log.t_s[k + 1] - log.t_s[k];
            (
                dt,
                ((energy[k + 1] - energy[k]) * crate::units::J_PER_WH / dt).max(0.0),
            )
        } else {
            (1.0, power[k])
        };
        let current_ma = (p_mean / EXPORT_VOLTAGE_V * 1000.0).round();
        let p_row = current_ma / 1000.0 * EXPORT_VOLTAGE_V;
        let throttle = if log.engine[k] { throttle_pct } else { 0.0 };
        for r in 0..ROWS_PER_SAMPLE {
            let u = r as f64 / ROWS_PER_SAMPLE as f64;
            let clock_ms = ((log.t_s[k] + u * dt - t0) * 1000.0 + 300.0).round();
            let e_wh = energy[k] + u * (energy[k.min(n - 2) + 1] - energy[k.min(n - 2)]) - e0;
            let d_km = (log.distance_m[k] - d0) / 1000.0;
            pending.push(format!(
                "{{T}},{:.7},{:.7},{:.2},1,{throttle:.0},{current_ma:.0},54.00,{p_row:.1},{:.4},{d_km:.4},{clock_ms:.0}\n",
                fixes[f][0],
                fixes[f][1],
                log.speed_mps[f] * 3.6,
                e_wh.max(0.0),
            ));
            q.rows += 1;
            if rng.gen_bool(0.25) || pending.len() >= 20 {
                for row in pending.drain(..) {
                    out.push_str(&row.replace("{T}", &iso(receive)));
                }
            }
            receive += 0.1;
        }
    }
    for row in pending.drain(..) {
        out.push_str(&row.replace("{T}", &iso(receive)));
    }
    (out, q)
}

//! An electric car's logger export as the electric run log `diagnose` and
//! `calibrate --log` read (issue 26): any log [`super::PowerLog::read`]
//! reads (a headerless CSV named by `--columns`, TCX, GoldenCheetah JSON,
//! GPX with power), its quirks already handled there (repeated rows
//! collapsed, sessions split where the clock or the counters reset, GPS
//! stalls marked), turned into one [`ElectricLog`] on the track:
//!
//! - **Time**: each session's clock from its first sample, the sessions
//!   one after the other with [`SESSION_JOIN_S`] between them (longer than
//!   `MAX_LOG_GAP_S`, so no arc spans two sessions).
//! - **Energy**: a sample's `power_w` is the mean of the rows collapsed
//!   into it, that is the mean power over the interval to the next sample,
//!   so the cumulative energy E_{k+1} = E_k + P_k·(t_{k+1} − t_k) gives
//!   every interval's energy as logged (the diagnosis's ΔE/Δt), including
//!   the intervals of samples left out (stale GPS fixes). The logger's own
//!   counter resets at sessions; this one does not.
//! - **Position**: the GPS fixes map-matched onto a track built from GPS
//!   (`gpslog::matching`), as for an engine car's GPS export; without
//!   positions, the logger's distance joined across its resets (at stops
//!   and sessions), from the line (assumed, and said).
//! - Left out, and counted: stale fixes (their speed is not current),
//!   samples without a speed, power or throttle, and samples whose time
//!   does not advance (receive times in bursts, no logger clock).

use super::{PowerLog, Sample};
use crate::gpslog::matching::map_match;
use crate::gpslog::read::GpsExport;
use crate::io::measurements::ElectricLog;
use crate::sim::track::Track;
use anyhow::{bail, Result};
use std::path::Path;

/// The time put between two sessions of one export, s: any gap over
/// `MAX_LOG_GAP_S` splits the log; the real gap (minutes) is not known
/// from the logger's clock, which resets.
pub const SESSION_JOIN_S: f64 = 600.0;

/// A drop in the logger's cumulative distance larger than this is a reset
/// (a stop or a new session), not GPS noise, m.
const DISTANCE_RESET_M: f64 = 1.0;

/// The export as an electric run log, with what a reader must know, one line each.
pub fn electric_log(p: &PowerLog, track: &Track) -> Result<(ElectricLog, Vec<String>)> {
    let input = &p.input;
    let s = &p.samples;
    if s.iter().all(|x| x.power_w.is_none()) {
        bail!("{input}: no drive power in the log (power_w, or current_a/current_ma with voltage_v): an electric car's log is diagnosed against its logged battery power");
    }
    if s.iter().all(|x| x.throttle_pct.is_none()) {
        bail!("{input}: no throttle in the log (throttle_pct): the diagnosis needs to know where the drive was on");
    }
    if let Some(x) = s.iter().find(|x| x.power_w.is_some_and(|w| w < 0.0)) {
        bail!(
            "{input}, line {}: a battery power of {:.1} W; expected at least 0 (the model has no regeneration)",
            x.line,
            x.power_w.unwrap_or(0.0)
        );
    }
    let energy = cumulative_energy_wh(s);
    let times = joined_times(s);
    let usable = |x: &Sample| {
        !x.stale && x.speed_mps.is_some() && x.power_w.is_some() && x.throttle_pct.is_some()
    };
    let mut kept: Vec<usize> = Vec::with_capacity(s.len());
    let mut not_advancing = 0usize;
    for k in 0..s.len() {
        if !usable(&s[k]) {
            continue;
        }
        if kept.last().is_some_and(|&j| times[k] <= times[j]) {
            not_advancing += 1;
            continue;
        }
        kept.push(k);
    }
    let left_out = s.len() - kept.len();
    let mut notes = vec![p.summary.line(input)];
    if left_out > 0 {
        notes.push(format!(
            "{left_out} of {} samples left out: {} stale GPS fixes (a stall: their speed is not current), {} without a speed, power or throttle, {not_advancing} whose time does not advance; the energy of their intervals is kept",
            s.len(),
            kept_count(s, |x| x.stale),
            kept_count(s, |x| !x.stale && !usable(x)),
        ));
    }
    let (chosen, distance, start_m, note) = lap_position(p, &kept, &times, track)?;
    notes.push(note);
    if chosen.len() < 60 {
        bail!(
            "{input}: {} usable samples; a diagnosis or calibration needs at least 60 (a minute at 1 Hz)",
            chosen.len()
        );
    }
    let lap_of = |d: f64| ((d + start_m) / track.lap_m).floor().max(0.0) as u32 + 1;
    let log = ElectricLog {
        t_s: chosen.iter().map(|&k| times[k]).collect(),
        distance_m: distance.clone(),
        speed_mps: chosen
            .iter()
            .map(|&k| s[k].speed_mps.unwrap_or(0.0))
            .collect(),
        throttle: chosen
            .iter()
            .map(|&k| s[k].throttle_pct.unwrap_or(0.0) / 100.0)
            .collect(),
        power_w: chosen
            .iter()
            .map(|&k| s[k].power_w.unwrap_or(0.0))
            .collect(),
        energy_wh: Some(chosen.iter().map(|&k| energy[k]).collect()),
        lap: Some(distance.iter().map(|&d| lap_of(d)).collect()),
        start_m,
    };
    Ok((log, notes))
}

/// Each kept sample's lap position: the GPS fixes map-matched onto `track`
/// (one built from GPS), else the logger's distance joined across its
/// resets from the line. (samples chosen, distance from the first, the
/// first's lap position, what was done in one line).
fn lap_position(
    p: &PowerLog,
    kept: &[usize],
    times: &[f64],
    track: &Track,
) -> Result<(Vec<usize>, Vec<f64>, f64, String)> {
    let (input, s) = (&p.input, &p.samples);
    let positions = kept
        .iter()
        .all(|&k| s[k].lat_deg.is_some() && s[k].lon_deg.is_some());
    let distances = kept.iter().all(|&k| s[k].distance_m.is_some());
    if positions && (track.plane.is_some() || !distances) {
        let g = GpsExport {
            file: input.clone(),
            format: "logger export",
            t_s: kept.iter().map(|&k| times[k]).collect(),
            lat_lon_deg: kept
                .iter()
                .map(|&k| [s[k].lat_deg.unwrap_or(0.0), s[k].lon_deg.unwrap_or(0.0)])
                .collect(),
            speed_mps: Some(
                kept.iter()
                    .map(|&k| s[k].speed_mps.unwrap_or(0.0))
                    .collect(),
            ),
            engine: None,
            fuel_ml: None,
            line: kept.iter().map(|&k| s[k].line as u64).collect(),
        };
        let m = map_match(&g, track)?;
        let rms =
            (m.offset_m.iter().map(|d| d * d).sum::<f64>() / m.offset_m.len().max(1) as f64).sqrt();
        let note = format!(
            "lap position from GPS: {} of {} fixes matched onto the track `{}` ({:.1} m rms from its centre line), {} isolated fixes off it left out",
            m.kept.len(),
            kept.len(),
            track.name,
            rms,
            m.dropped
        );
        let start = m.distance_m.first().copied().unwrap_or(0.0);
        let chosen: Vec<usize> = m.kept.iter().map(|&j| kept[j]).collect();
        let d: Vec<f64> = m.distance_m.iter().map(|d| d - start).collect();
        Ok((chosen, d, start, note))
    } else if distances {
        let note = format!(
            "lap position from the logger's distance, joined across its resets, from the line (assumed: the log has no GPS positions{}); a log that starts elsewhere puts every grade and curve in the wrong place",
            if positions { "" } else { " on every sample" }
        );
        let raw: Vec<f64> = kept
            .iter()
            .map(|&k| s[k].distance_m.unwrap_or(0.0))
            .collect();
        Ok((kept.to_vec(), joined_distance(&raw), 0.0, note))
    } else {
        bail!("{input}: no position in the log: it needs GPS fixes (lat_deg, lon_deg) and a track built from GPS by `vera-rig track`, or a cumulative distance (distance_m or distance_km)");
    }
}

/// The tidy electric run log's columns (INTERFACE.md), which
/// `measurements::read_electric_log` reads as they are.
const TIDY: [&str; 7] = [
    "t_s",
    "distance_m",
    "speed_kmh",
    "throttle_pct",
    "power_w",
    "lap",
    "energy_wh",
];

/// Whether a log is the tidy electric run log: its header (or `columns`)
/// names `t_s`, `distance_m`, `speed_kmh`, `throttle_pct` and `power_w`, and
/// nothing a logger export has instead (`clock_ms`, `current_ma`, …).
pub fn is_tidy(path: &Path, text: &str, columns: Option<&[String]>) -> bool {
    if super::read::format_of(path, text) != super::read::Format::Csv {
        return false;
    }
    let names: Vec<String> = match columns {
        Some(c) => c.to_vec(),
        None => text
            .lines()
            .map(str::trim)
            .find(|l| !l.is_empty() && !l.starts_with('#'))
            .unwrap_or("")
            .split(',')
            .map(|n| n.trim().to_string())
            .collect(),
    };
    TIDY[..5].iter().all(|n| names.iter().any(|m| m == n))
        && names
            .iter()
            .all(|n| n.starts_with('-') || TIDY.contains(&n.as_str()))
}

/// Read an electric car's log for `diagnose` and `calibrate --log`: the
/// tidy electric run log as it is (no notes), a logger's export through
/// [`PowerLog::read`] and [`electric_log`] on the track `track()` gives.
pub fn read_electric_run(
    path: &Path,
    columns: Option<&[String]>,
    track: impl FnOnce() -> Result<Track>,
) -> Result<(ElectricLog, Vec<String>)> {
    let text = crate::io::read_text(path)?;
    if is_tidy(path, &text, columns) {
        let file = path.display().to_string();
        let log = crate::io::measurements::parse_electric_text(&file, &text, columns)?;
        return Ok((log, vec![]));
    }
    let p = PowerLog::read(path, columns, ARC_S)?;
    electric_log(&p, &track()?)
}

/// The arcs `PowerLog` cuts are `roadload`'s; the diagnosis cuts its own.
const ARC_S: f64 = 60.0;

fn kept_count(s: &[Sample], f: impl Fn(&Sample) -> bool) -> usize {
    s.iter().filter(|x| f(x)).count()
}

/// Each sample's time on one clock: a session's from its first sample,
/// the sessions [`SESSION_JOIN_S`] apart.
fn joined_times(s: &[Sample]) -> Vec<f64> {
    let mut out = Vec::with_capacity(s.len());
    let (mut offset, mut first) = (0.0, s.first().map_or(0.0, |x| x.t_s));
    for k in 0..s.len() {
        if k > 0 && s[k].session != s[k - 1].session {
            offset = out[k - 1] + SESSION_JOIN_S;
            first = s[k].t_s;
        }
        out.push(s[k].t_s - first + offset);
    }
    out
}

/// The energy drawn up to each sample, Wh: E_{k+1} = E_k + P_k·Δt within a
/// session (P_k the mean power of sample k's rows, over its interval), no
/// energy across a session's break.
fn cumulative_energy_wh(s: &[Sample]) -> Vec<f64> {
    let mut e = vec![0.0; s.len()];
    for k in 1..s.len() {
        let (a, b) = (&s[k - 1], &s[k]);
        let step = if a.session == b.session {
            a.power_w.unwrap_or(0.0) * (b.t_s - a.t_s).max(0.0)
        } else {
            0.0
        };
        e[k] = e[k - 1] + step / crate::units::J_PER_WH;
    }
    e
}

/// A cumulative distance that resets (at stops, at sessions) joined into
/// one that never decreases.
fn joined_distance(raw: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(raw.len());
    let mut offset = 0.0;
    for k in 0..raw.len() {
        if k > 0 && raw[k] < raw[k - 1] - DISTANCE_RESET_M {
            offset += raw[k - 1];
        }
        let d = raw[k] + offset;
        out.push(out.last().map_or(d, |&p: &f64| p.max(d)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, session: usize, power: f64) -> Sample {
        Sample {
            line: 1,
            t_s: t,
            speed_mps: Some(8.0),
            power_w: Some(power),
            altitude_m: None,
            lat_deg: None,
            lon_deg: None,
            distance_m: None,
            throttle_pct: Some(0.0),
            lap: 0,
            session,
            stale: false,
        }
    }

    #[test]
    fn sessions_follow_one_another_and_the_energy_sums_each_interval() {
        // Two sessions, the second's clock reset to 0.3 s: by hand,
        // times 10, 11, 12.5 → 0, 1, 2.5; then 2.5 + 600 + (0.3 − 0.3), + 1.
        let s = vec![
            sample(10.0, 0, 100.0),
            sample(11.0, 0, 200.0),
            sample(12.5, 0, 50.0),
            sample(0.3, 1, 36.0),
            sample(1.3, 1, 36.0),
        ];
        let t = joined_times(&s);
        assert_eq!(t, vec![0.0, 1.0, 2.5, 602.5, 603.5]);
        // 100 W × 1 s + 200 W × 1.5 s = 400 J; nothing across the break; 36 J after.
        let e = cumulative_energy_wh(&s);
        let j = |wh: f64| wh * 3600.0;
        assert!((j(e[2]) - 400.0).abs() < 1e-9 && (j(e[3]) - 400.0).abs() < 1e-9);
        assert!((j(e[4]) - 436.0).abs() < 1e-9, "{e:?}");
    }

    #[test]
    fn a_distance_that_resets_is_joined() {
        let d = joined_distance(&[0.0, 5.0, 10.0, 0.0, 4.0, 9.8, 9.5, 0.2]);
        // Reset after 10 m (offset 10), GPS noise 9.8 → 9.5 held, reset after 9.5 (offset 19.5).
        assert_eq!(d, vec![0.0, 5.0, 10.0, 10.0, 14.0, 19.8, 19.8, 19.8]);
    }
}

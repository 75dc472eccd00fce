//! From a file's raw rows to samples and arcs: the logger's clock preferred
//! to a receive time (bursts said), repeated rows collapsed so that one GPS
//! fix or one power reading is one sample, sessions split where the clock or
//! the energy counter resets or a gap is long, stops and GPS stalls found,
//! laps kept; arcs are the stretches a fit may integrate over, and never
//! span a session, a lap, a gap, a stop or a stall.

use super::read::RawRow;
use super::{Arc, PowerLog, ReadSummary, Sample};
use crate::trackmaker::project_about;
use anyhow::{bail, Result};

/// Below this speed the vehicle stands (m/s, 1.8 km/h; assumed).
pub const STOP_MPS: f64 = 0.5;
/// A gap longer than this ends a session (s): minutes between sessions, seconds at stops.
pub const SESSION_GAP_S: f64 = 60.0;
/// A clock that falls back to below this value has been reset (a new session), s.
pub const CLOCK_RESET_BELOW_S: f64 = 120.0;
/// Rows closer than this median interval come from a logger faster than its sensors (s).
pub const HIGH_RATE_S: f64 = 0.5;
/// A fix repeated for longer than this while moving is a GPS stall (s).
pub const STALL_S: f64 = 1.5;
/// An arc needs this many samples to be fitted.
pub const MIN_ARC_SAMPLES: usize = 10;

/// The clean log of one file; `arc_s` is the longest arc (longer stretches are cut evenly).
pub fn clean(
    input: &str,
    format: super::read::Format,
    rows: Vec<RawRow>,
    arc_s: f64,
) -> Result<PowerLog> {
    let has_clock = rows.iter().all(|r| r.clock_s.is_some());
    let has_receive = rows.iter().all(|r| r.receive_s.is_some());
    let clock_name = if has_clock {
        "the logger's clock"
    } else if has_receive {
        "the receive time (the file has no logger clock)"
    } else {
        bail!("{input}: every row needs a time: a column t_s or clock_ms (the logger's clock) or time_iso (a receive time); line {} has none", rows.iter().find(|r| r.clock_s.is_none() && r.receive_s.is_none()).map_or(1, |r| r.line));
    };
    let time = |r: &RawRow| {
        if has_clock {
            r.clock_s.unwrap()
        } else {
            r.receive_s.unwrap()
        }
    };
    let bursts = if has_receive {
        receive_bursts(&rows)
    } else {
        0
    };

    // Sessions: the clock or the energy counter resets, or a long gap.
    let mut session_of = vec![0usize; rows.len()];
    let mut session = 0usize;
    for i in 1..rows.len() {
        let (a, b) = (&rows[i - 1], &rows[i]);
        let dt = time(b) - time(a);
        let energy_reset = matches!((a.energy_wh, b.energy_wh), (Some(x), Some(y)) if y < x - 1e-9);
        if dt < 0.0 {
            if time(b) < CLOCK_RESET_BELOW_S || energy_reset {
                session += 1;
            } else {
                bail!(
                    "{input}, line {}: the clock goes backwards within a session ({:.3} s after {:.3} s on line {}); a clock that resets starts below {CLOCK_RESET_BELOW_S} s",
                    b.line,
                    time(b),
                    time(a),
                    a.line
                );
            }
        } else if dt > SESSION_GAP_S || energy_reset {
            session += 1;
        }
        session_of[i] = session;
    }

    let intervals: Vec<f64> = (1..rows.len())
        .filter(|&i| session_of[i] == session_of[i - 1])
        .map(|i| time(&rows[i]) - time(&rows[i - 1]))
        .filter(|d| *d > 0.0)
        .collect();
    let median_dt = median(&intervals).unwrap_or(1.0);
    let high_rate = median_dt < HIGH_RATE_S;

    // Collapse repeated rows into samples.
    // A fix is its speed and position; the odometer stands in for the
    // position only where there is none (it may advance between fixes).
    let fix = |r: &RawRow| {
        let place = match (r.lat_deg, r.lon_deg) {
            (Some(a), Some(b)) => (Some(a), Some(b)),
            _ => (r.distance_m, None),
        };
        (r.speed_mps, place)
    };
    let mut groups: Vec<(usize, usize, bool)> = Vec::new(); // first row, rows, stale
    let mut i = 0;
    while i < rows.len() {
        let mut j = i + 1;
        let mut stale = false;
        while j < rows.len() && session_of[j] == session_of[i] {
            let dt = time(&rows[j]) - time(&rows[i]);
            let same = if high_rate {
                fix(&rows[j]) == fix(&rows[i])
            } else {
                dt == 0.0
            };
            if !same {
                break;
            }
            if high_rate && dt >= STALL_S {
                // The fix has not changed for a stall's time: what follows is stale.
                stale = rows[i].speed_mps.unwrap_or(0.0) >= STOP_MPS;
                break;
            }
            j += 1;
        }
        groups.push((i, j - i, false));
        if stale {
            // Rows repeating the fix past the stall time form stale samples.
            let k = j;
            let mut m = k;
            while m < rows.len() && session_of[m] == session_of[i] && fix(&rows[m]) == fix(&rows[i])
            {
                m += 1;
            }
            groups.push((k, m - k, true));
            j = m;
        }
        i = j;
    }
    let repeated_dropped = rows.len() - groups.len();
    let mut stalls = 0usize;
    let mut samples = Vec::with_capacity(groups.len());
    for &(first, n, stale) in &groups {
        let g = &rows[first..first + n];
        let r = &g[0];
        let powers: Vec<f64> = g.iter().filter_map(row_power).collect();
        stalls += usize::from(stale);
        samples.push(Sample {
            line: r.line,
            t_s: time(r),
            speed_mps: r.speed_mps,
            power_w: (!powers.is_empty()).then(|| powers.iter().sum::<f64>() / powers.len() as f64),
            altitude_m: r.altitude_m,
            lat_deg: r.lat_deg,
            lon_deg: r.lon_deg,
            distance_m: r.distance_m,
            throttle_pct: r.throttle_pct,
            lap: r.lap,
            session: session_of[first],
            stale,
        });
    }
    fill_speed(&mut samples);
    let sample_dt: Vec<f64> = samples
        .windows(2)
        .filter(|w| w[0].session == w[1].session)
        .map(|w| w[1].t_s - w[0].t_s)
        .collect();
    let gap_limit = (3.0 * median(&sample_dt).unwrap_or(1.0)).max(2.5);
    let gaps = samples
        .windows(2)
        .filter(|w| w[0].session == w[1].session && w[1].t_s - w[0].t_s > gap_limit)
        .count();
    let moving = |s: &Sample| s.speed_mps.is_some_and(|v| v >= STOP_MPS);
    let stops = (0..samples.len())
        .filter(|&k| {
            !moving(&samples[k])
                && (k == 0
                    || moving(&samples[k - 1])
                    || samples[k - 1].session != samples[k].session)
        })
        .count();
    let mut laps: Vec<usize> = samples.iter().map(|s| s.lap).filter(|&l| l > 0).collect();
    laps.sort_unstable();
    laps.dedup();

    // Arcs: moving, fresh, powered samples within one session and lap, no gap.
    let mut arcs = Vec::new();
    let mut start: Option<usize> = None;
    let usable = |s: &Sample| moving(s) && !s.stale && s.power_w.is_some();
    for k in 0..=samples.len() {
        let continues = k < samples.len()
            && usable(&samples[k])
            && start.is_some_and(|s0| {
                let p = &samples[k - 1];
                let q = &samples[k];
                p.session == q.session
                    && p.lap == q.lap
                    && q.t_s - p.t_s <= gap_limit
                    && q.t_s > p.t_s
                    && k > s0
            });
        if !continues {
            if let Some(s0) = start.take() {
                push_arcs(&mut arcs, &samples, s0, k, arc_s);
            }
            if k < samples.len() && usable(&samples[k]) {
                start = Some(k);
            }
        }
    }
    let summary = ReadSummary {
        format: format.name(),
        rows: rows.len(),
        repeated_dropped,
        samples: samples.len(),
        sessions: session + 1,
        gaps,
        gap_limit_s: gap_limit,
        stops,
        stalls,
        laps: laps.len(),
        clock: clock_name,
        receive_bursts: bursts,
        arcs: arcs.len(),
        arc_seconds: arcs
            .iter()
            .map(|a: &Arc| samples[a.end - 1].t_s - samples[a.start].t_s)
            .sum(),
        with_power: samples.iter().filter(|s| s.power_w.is_some()).count(),
    };
    Ok(PowerLog {
        input: input.to_string(),
        samples,
        arcs,
        summary,
    })
}

/// The drive power of one row: `power_w`, else current × voltage.
fn row_power(r: &RawRow) -> Option<f64> {
    r.power_w.or(match (r.current_a, r.voltage_v) {
        (Some(i), Some(u)) => Some(i * u),
        _ => None,
    })
}

/// Cut the stretch `[s0, end)` into arcs of at most `arc_s` seconds, evenly,
/// each of at least [`MIN_ARC_SAMPLES`].
fn push_arcs(arcs: &mut Vec<Arc>, samples: &[Sample], s0: usize, end: usize, arc_s: f64) {
    if end - s0 < MIN_ARC_SAMPLES {
        return;
    }
    let span = samples[end - 1].t_s - samples[s0].t_s;
    let pieces = ((span / arc_s).ceil() as usize).clamp(1, (end - s0) / MIN_ARC_SAMPLES);
    let n = end - s0;
    for p in 0..pieces {
        let a = s0 + p * n / pieces;
        let b = s0 + (p + 1) * n / pieces;
        arcs.push(Arc {
            start: a,
            end: b,
            lap: samples[a].lap,
            session: samples[a].session,
        });
    }
}

/// Rows whose receive time follows the previous one's by under 20 ms: radio bursts.
fn receive_bursts(rows: &[RawRow]) -> usize {
    rows.windows(2)
        .filter(|w| match (w[0].receive_s, w[1].receive_s) {
            (Some(a), Some(b)) => (b - a).abs() < 0.02,
            _ => false,
        })
        .count()
}

/// Speed where the file has none: from the cumulative distance, else from
/// the positions (centred differences within a session; a counter that
/// resets is a break).
fn fill_speed(samples: &mut [Sample]) {
    if samples.iter().all(|s| s.speed_mps.is_some()) {
        return;
    }
    let n = samples.len();
    let mut speeds = vec![None; n];
    for k in 0..n {
        if samples[k].speed_mps.is_some() {
            continue;
        }
        let a = if k > 0 && samples[k - 1].session == samples[k].session {
            k - 1
        } else {
            k
        };
        let b = if k + 1 < n && samples[k + 1].session == samples[k].session {
            k + 1
        } else {
            k
        };
        let dt = samples[b].t_s - samples[a].t_s;
        if a == b || dt <= 0.0 {
            continue;
        }
        let (p, q) = (&samples[a], &samples[b]);
        let ds = match (
            p.distance_m,
            q.distance_m,
            p.lat_deg,
            p.lon_deg,
            q.lat_deg,
            q.lon_deg,
        ) {
            (Some(x), Some(y), ..) if y >= x => Some(y - x),
            (_, _, Some(la), Some(lo), Some(lb), Some(lob)) => {
                Some(plane_distance_m([la, lo], [lb, lob]))
            }
            _ => None,
        };
        speeds[k] = ds.map(|d| d / dt);
    }
    for (s, v) in samples.iter_mut().zip(speeds) {
        if s.speed_mps.is_none() {
            s.speed_mps = v;
        }
    }
}

fn median(x: &[f64]) -> Option<f64> {
    if x.is_empty() {
        return None;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// The distance between two fixes a second apart, m: the equirectangular
/// projection about the first ([`project_about`]), exact to 1e-6 over metres.
fn plane_distance_m(a: [f64; 2], b: [f64; 2]) -> f64 {
    let p = project_about(&[a, b], a);
    (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1])
}

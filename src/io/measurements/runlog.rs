//! A race's run log: time, distance, speed, engine, optional lap and fuel.

use super::super::{InputError, Table};
use crate::ranges::*;

/// A run log (`t_s,distance_m,speed_kmh,engine`, optional `lap`, `fuel_ml`),
/// with the rows that had to be excluded, counted.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunLog {
    pub t_s: Vec<f64>,
    pub distance_m: Vec<f64>,
    pub speed_mps: Vec<f64>,
    pub engine: Vec<bool>,
    pub lap: Option<Vec<u32>>,
    pub fuel_ml: Option<Vec<f64>>,
    /// An electric log's battery power at each sample, W (V₀·I_b as the
    /// logger reads it): the drive input of the diagnosis's arcs.
    pub power_w: Option<Vec<f64>>,
    /// The cumulative battery energy an electric log reads, Wh, where it is
    /// logged: each interval's energy exactly, whatever the power did inside it.
    pub energy_wh: Option<Vec<f64>>,
    /// Rows left out as GPS speed spikes (a jump above `MAX_LOG_ACCEL_MPS2`).
    pub spikes_excluded: usize,
    /// Gaps in time longer than `MAX_LOG_GAP_S`; no segment spans one.
    pub gaps: Vec<usize>,
    /// The lap position of the first sample, m (0 for an odometer log, which
    /// starts on the line; a GPS log's first fix, map-matched).
    pub start_m: f64,
}

/// A speed change faster than this between samples is a GPS dropout, not the car, m/s².
pub const MAX_LOG_ACCEL_MPS2: f64 = 3.0;
/// A time gap longer than this splits the log, s.
pub const MAX_LOG_GAP_S: f64 = 3.0;

/// One row of a run log as read: time, distance, speed (m/s), engine (0/1), lap, fuel.
struct Logged {
    time: f64,
    d: f64,
    v: f64,
    e: f64,
    lap: Option<u32>,
    fuel: Option<f64>,
}

/// A log row's time and distance, each in its range, the time later and the
/// distance not shorter than the previous row's (`prev`).
pub(super) fn time_and_distance(
    t: &Table,
    r: &super::super::Row,
    (c_t, c_d): (usize, usize),
    prev: (Option<f64>, Option<f64>),
) -> Result<(f64, f64), InputError> {
    let time = t.within(r, c_t, &TIMESTAMP_S)?;
    if let Some(prev) = prev.0 {
        if time <= prev {
            return Err(t.bad_value(
                r,
                c_t,
                &format!("a time later than the previous row ({prev} s): times must increase"),
            ));
        }
    }
    let d = t.within(r, c_d, &TRACK_DISTANCE_M)?;
    if let Some(prev) = prev.1 {
        if d < prev {
            return Err(t.bad_value(r, c_d, &format!("a distance of at least the previous row's ({prev} m): distance never decreases")));
        }
    }
    Ok((time, d))
}

/// Read one row, each value in its range; time increasing, distance and fuel
/// never decreasing against the rows kept so far.
fn logged(
    t: &Table,
    r: &super::super::Row,
    (c_t, c_d, c_v, c_e): (usize, usize, usize, usize),
    (c_lap, c_fuel): (Option<usize>, Option<usize>),
    log: &RunLog,
) -> Result<Logged, InputError> {
    let (time, d) = time_and_distance(
        t,
        r,
        (c_t, c_d),
        (log.t_s.last().copied(), log.distance_m.last().copied()),
    )?;
    let v = t.within(r, c_v, &SPEED_KMH)? / 3.6;
    let e = t.number_where(r, c_e, "0 (engine off) or 1 (engine on)", |v| {
        v == 0.0 || v == 1.0
    })?;
    let lap = match c_lap {
        Some(c) => Some(t.number_where(r, c, "a lap number of at least 1", |v| {
            v >= 1.0 && v.fract() == 0.0
        })? as u32),
        None => None,
    };
    let fuel = match c_fuel {
        Some(c) => {
            let f = t.within(r, c, &FUEL_ML)?;
            if let Some(&prev) = log.fuel_ml.as_ref().and_then(|x| x.last()) {
                if f < prev {
                    return Err(t.bad_value(
                        r,
                        c,
                        &format!("a cumulative fuel of at least the previous row's ({prev} mL): the logger's fuel never decreases"),
                    ));
                }
            }
            Some(f)
        }
        None => None,
    };
    Ok(Logged {
        time,
        d,
        v,
        e,
        lap,
        fuel,
    })
}

/// What reading a run log did, for the one summary line every command that
/// reads a log prints (and `details.log`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunLogSummary {
    pub samples: usize,
    pub spikes_excluded: usize,
    pub gaps: usize,
    pub gap_limit_s: f64,
    pub stops: usize,
    pub laps: usize,
    pub engine_on_s: f64,
}

impl RunLogSummary {
    /// The one line.
    pub fn line(&self, input: &str) -> String {
        self.line_for(input, false)
    }

    /// The one line of an engine car's log, or of an electric car's (whose
    /// `engine_on_s` is the time its throttle was open: "drive on").
    pub fn line_for(&self, input: &str, electric: bool) -> String {
        format!(
            "{input}: {} samples, {} speed spikes left out, {} gaps over {} s (no segment spans one), {} stops, {} laps, {} on {:.0} s",
            self.samples,
            self.spikes_excluded,
            self.gaps,
            self.gap_limit_s,
            self.stops,
            self.laps,
            if electric { "drive" } else { "engine" },
            self.engine_on_s
        )
    }
}

impl RunLog {
    /// What reading it did (stops: runs of samples below 0.5 m/s).
    pub fn summary(&self) -> RunLogSummary {
        let stopped: Vec<bool> = self.speed_mps.iter().map(|v| *v < 0.5).collect();
        let stops = (0..stopped.len())
            .filter(|&k| stopped[k] && (k == 0 || !stopped[k - 1]))
            .count();
        let mut laps: Vec<u32> = self.lap.clone().unwrap_or_default();
        laps.dedup();
        let engine_on_s = self
            .t_s
            .windows(2)
            .zip(&self.engine)
            .filter(|(_, on)| **on)
            .map(|(w, _)| w[1] - w[0])
            .sum();
        RunLogSummary {
            samples: self.t_s.len(),
            spikes_excluded: self.spikes_excluded,
            gaps: self.gaps.len(),
            gap_limit_s: MAX_LOG_GAP_S,
            stops,
            laps: laps.len(),
            engine_on_s,
        }
    }

    /// An electric log's energy over its sample intervals, Wh, gaps left out
    /// (no arc of the diagnosis spans one): each interval's rise of the
    /// cumulative `energy_wh` where it is logged (exact, whatever the power did
    /// inside), else the trapezoid of `power_w`. None without power.
    pub fn energy_between_gaps_wh(&self) -> Option<f64> {
        let p = self.power_w.as_ref()?;
        if let Some(e) = &self.energy_wh {
            return Some(self.rise_between_gaps(e));
        }
        let j = (1..self.t_s.len())
            .filter(|k| !self.gaps.contains(k))
            .map(|k| 0.5 * (p[k - 1] + p[k]) * (self.t_s[k] - self.t_s[k - 1]))
            .sum::<f64>();
        Some(j / crate::units::J_PER_WH)
    }

    /// The rise of a per-sample quantity `y` (a cumulative fuel or energy, a
    /// distance) over the log's sample intervals, gaps in time left out (the
    /// model spans none; without gaps, y's last less its first).
    pub fn rise_between_gaps(&self, y: &[f64]) -> f64 {
        (1..y.len())
            .filter(|k| !self.gaps.contains(k))
            .map(|k| y[k] - y[k - 1])
            .sum()
    }

    /// A log with no samples yet; `lap` and `fuel` say which optional
    /// columns it holds, `start_m` is its first sample's lap position.
    pub fn empty(lap: bool, fuel: bool, start_m: f64) -> RunLog {
        RunLog {
            t_s: vec![],
            distance_m: vec![],
            speed_mps: vec![],
            engine: vec![],
            lap: lap.then(Vec::new),
            fuel_ml: fuel.then(Vec::new),
            power_w: None,
            energy_wh: None,
            spikes_excluded: 0,
            gaps: vec![],
            start_m,
        }
    }

    /// Add one sample, unless it is a GPS speed spike (a speed change above
    /// [`MAX_LOG_ACCEL_MPS2`] from the last sample kept, which is left out and
    /// counted); a time gap above [`MAX_LOG_GAP_S`] is recorded. Whether the
    /// sample was kept.
    pub fn push_sample(
        &mut self,
        time: f64,
        d: f64,
        v: f64,
        engine: bool,
        lap: Option<u32>,
        fuel: Option<f64>,
    ) -> bool {
        if let (Some(&t0), Some(&v0)) = (self.t_s.last(), self.speed_mps.last()) {
            if (v - v0).abs() / (time - t0) > MAX_LOG_ACCEL_MPS2 && time - t0 <= MAX_LOG_GAP_S {
                self.spikes_excluded += 1;
                return false;
            }
            if time - t0 > MAX_LOG_GAP_S {
                self.gaps.push(self.t_s.len());
            }
        }
        self.t_s.push(time);
        self.distance_m.push(d);
        self.speed_mps.push(v);
        self.engine.push(engine);
        if let (Some(l), Some(x)) = (self.lap.as_mut(), lap) {
            l.push(x);
        }
        if let (Some(f), Some(x)) = (self.fuel_ml.as_mut(), fuel) {
            f.push(x);
        }
        true
    }
}

/// The columns an odometer run log has (INTERFACE.md, "run log"); a GPS
/// export is read by `crate::gpslog::read_race_log`, which reads both.
pub const RUN_LOG_COLUMNS: &str = "t_s,distance_m,speed_kmh,engine";

/// Read a run log; rows that are GPS speed spikes are left out and counted,
/// time gaps recorded.
pub fn parse_run_log(t: &Table) -> Result<RunLog, InputError> {
    const COLS: &str = "t_s,distance_m,speed_kmh,engine (optional lap, fuel_ml)";
    let (c_t, c_d, c_v, c_e) = (
        t.column("t_s", COLS)?,
        t.column("distance_m", COLS)?,
        t.column("speed_kmh", COLS)?,
        t.column("engine", COLS)?,
    );
    let (c_lap, c_fuel) = (t.optional_column("lap"), t.optional_column("fuel_ml"));
    let mut log = RunLog::empty(c_lap.is_some(), c_fuel.is_some(), 0.0);
    for r in &t.rows {
        let Logged {
            time,
            d,
            v,
            e,
            lap,
            fuel,
        } = logged(t, r, (c_t, c_d, c_v, c_e), (c_lap, c_fuel), &log)?;
        log.push_sample(time, d, v, e == 1.0, lap, fuel);
    }
    if log.t_s.len() < 60 {
        return Err(t.too_few(format!(
            "{} usable rows; a run diagnosis needs at least 60 (a minute at 1 Hz)",
            log.t_s.len()
        )));
    }
    Ok(log)
}

//! Speed traces (spin-down, coast-down), the coast-down summary and the
//! pendulum's angle trace.

use super::super::{InputError, Table};
use crate::ranges::*;
use std::path::Path;

/// What a speed trace's values are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum SpeedUnit {
    /// `speed_kmh`, stored in m/s.
    Kmh,
    /// `speed_mps`.
    Mps,
    /// `omega_radps` (spin-down only).
    RadPerS,
}

/// One run of a speed trace (spin-down or coast-down).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TraceRun {
    pub run: String,
    /// +1 / −1 along the road (coast-down), if the file has `direction`.
    pub direction: Option<f64>,
    pub t_s: Vec<f64>,
    /// Speed in m/s, or ω in rad/s for `omega_radps`.
    pub value: Vec<f64>,
    #[serde(skip)]
    pub lines: Vec<u64>,
}

/// A speed trace file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpeedTrace {
    pub unit: SpeedUnit,
    pub runs: Vec<TraceRun>,
    pub has_direction: bool,
}

/// Largest rise between consecutive samples accepted as measurement noise
/// during a coast or spin-down, m/s (0.5 km/h: five steps of a bicycle
/// computer's 0.1 km/h display). A larger rise means the wheel was still
/// driven, or runs are mixed up.
pub const MAX_RISE_MPS: f64 = 0.5 / 3.6;

/// The same for ω traces, rad/s (0.5 km/h on a 0.236 m wheel is 0.59 rad/s).
pub const MAX_RISE_RADPS: f64 = 0.6;

/// Fewest samples per run: a run must constrain its start and the deceleration law.
pub const MIN_SAMPLES_PER_RUN: usize = 5;

/// The speed column, its unit and its factor to SI.
fn speed_column(
    t: &Table,
    allow_omega: bool,
    expected: &str,
) -> Result<(usize, SpeedUnit, f64), InputError> {
    if let Some(c) = t.optional_column("speed_kmh") {
        Ok((c, SpeedUnit::Kmh, 1.0 / 3.6))
    } else if let Some(c) = t.optional_column("speed_mps") {
        Ok((c, SpeedUnit::Mps, 1.0))
    } else if let (true, Some(c)) = (allow_omega, t.optional_column("omega_radps")) {
        Ok((c, SpeedUnit::RadPerS, 1.0))
    } else {
        Err(t.column("speed_kmh", expected).unwrap_err())
    }
}

/// The speed range in the file's own unit (a wheel of 1 cm at 300 km/h for ω).
fn speed_range(unit: SpeedUnit) -> Range {
    match unit {
        SpeedUnit::Kmh => SPEED_KMH,
        SpeedUnit::Mps => Range {
            unit: "m/s",
            hi: SPEED_KMH.hi / 3.6,
            ..SPEED_KMH
        },
        SpeedUnit::RadPerS => Range {
            what: "a wheel speed",
            unit: "rad/s",
            lo: 0.0,
            hi: 10_000.0,
        },
    }
}

/// One sample of a run as read: time, speed in SI, direction, and the factor from the file's unit.
struct Sample {
    time: f64,
    v: f64,
    dir: Option<f64>,
    scale: f64,
}

/// A sample must keep its run's direction, come later than the run's last
/// and not rise by more than a logger's jitter during the coast.
fn check_sample(
    t: &Table,
    r: &super::super::Row,
    run: &TraceRun,
    x: &Sample,
    (c_t, c_v, c_dir): (usize, usize, Option<usize>),
    unit: SpeedUnit,
) -> Result<(), InputError> {
    let (time, v, dir, scale) = (x.time, x.v, x.dir, x.scale);
    if let (Some(c), Some(d0)) = (c_dir, run.direction) {
        if dir != Some(d0) {
            return Err(t.bad_value(
                r,
                c,
                &format!("the same direction for all of run `{}` ({d0:+})", run.run),
            ));
        }
    }
    if let Some(&prev) = run.t_s.last() {
        if time <= prev {
            return Err(t.bad_value(
                r,
                c_t,
                &format!("a time later than the previous sample of run `{}` ({prev} s): times must increase", run.run),
            ));
        }
    }
    if let Some(&prev) = run.value.last() {
        let max_rise = if unit == SpeedUnit::RadPerS {
            MAX_RISE_RADPS
        } else {
            MAX_RISE_MPS
        };
        if v - prev > max_rise {
            return Err(t.bad_value(
                r,
                c_v,
                &format!(
                    "a falling speed: run `{}` rises from {} to {} during the coast (more than 0.5 km/h between samples)",
                    run.run,
                    prev / scale,
                    v / scale
                ),
            ));
        }
    }
    Ok(())
}

/// Read a spin-down or coast-down trace: `run,t_s` and one of `speed_kmh`,
/// `speed_mps` or (if `allow_omega`) `omega_radps`; optional `direction`.
pub fn read_speed_trace(path: &Path, allow_omega: bool) -> Result<SpeedTrace, InputError> {
    let expected = if allow_omega {
        "run,t_s,speed_kmh (or omega_radps)"
    } else {
        "run,t_s,speed_kmh (or speed_mps), optional direction"
    };
    let t = Table::read(path, expected)?;
    parse_speed_trace(&t, allow_omega, expected)
}

/// A speed trace from a read table; `expected` names the columns in errors.
pub fn parse_speed_trace(
    t: &Table,
    allow_omega: bool,
    expected: &str,
) -> Result<SpeedTrace, InputError> {
    let c_run = t.column("run", expected)?;
    let c_t = t.column("t_s", expected)?;
    let (c_v, unit, scale) = speed_column(t, allow_omega, expected)?;
    let c_dir = t.optional_column("direction");
    let top = speed_range(unit);
    let mut runs: Vec<TraceRun> = Vec::new();
    for r in &t.rows {
        let id = r.cells[c_run].clone();
        let time = t.within(r, c_t, &TIMESTAMP_S)?;
        let v = t.number_where(r, c_v, &top.expected(), |v| top.contains(v))? * scale;
        let dir = match c_dir {
            Some(c) => {
                Some(t.number_where(r, c, "a direction of +1 or -1", |d| d == 1.0 || d == -1.0)?)
            }
            None => None,
        };
        let idx = match runs.iter().position(|x| x.run == id) {
            Some(i) => i,
            None => {
                runs.push(TraceRun {
                    run: id,
                    direction: dir,
                    t_s: vec![],
                    value: vec![],
                    lines: vec![],
                });
                runs.len() - 1
            }
        };
        let run = &mut runs[idx];
        let sample = Sample {
            time,
            v,
            dir,
            scale,
        };
        check_sample(t, r, run, &sample, (c_t, c_v, c_dir), unit)?;
        run.t_s.push(time);
        run.value.push(v);
        run.lines.push(r.line);
    }
    if runs.is_empty() {
        return Err(t.too_few("no data rows; expected at least one run"));
    }
    for run in &runs {
        if run.t_s.len() < MIN_SAMPLES_PER_RUN {
            return Err(t.too_few(format!(
                "run `{}` has {} samples; at least {MIN_SAMPLES_PER_RUN} are needed",
                run.run,
                run.t_s.len()
            )));
        }
    }
    Ok(SpeedTrace {
        unit,
        runs,
        has_direction: c_dir.is_some(),
    })
}

/// Is this CSV a two-speed coast-down summary (it has `v_start_kmh`)?
pub(crate) fn is_coastdown_summary(t: &Table) -> bool {
    t.optional_column("v_start_kmh").is_some()
}

const SUMMARY_COLUMNS: &str = "v_start_kmh,v_stop_kmh,time_s";

/// Rows of a coast-down summary: start and stop speed (km/h) and time (s).
pub fn parse_coastdown_summary(t: &Table) -> Result<Vec<(f64, f64, f64)>, InputError> {
    let c_a = t.column("v_start_kmh", SUMMARY_COLUMNS)?;
    let c_b = t.column("v_stop_kmh", SUMMARY_COLUMNS)?;
    let c_t = t.column("time_s", SUMMARY_COLUMNS)?;
    let mut out = Vec::new();
    for r in &t.rows {
        let a = t.number_where(
            r,
            c_a,
            &format!("a start speed above 0 and at most {} km/h", SPEED_KMH.hi),
            |v| v > 0.0 && v <= SPEED_KMH.hi,
        )?;
        let b = t.number_where(
            r,
            c_b,
            &format!(
                "a stop speed of at least 0 and below v_start_kmh ({a}): the car must slow down"
            ),
            |v| (0.0..a).contains(&v),
        )?;
        let time = t.within(r, c_t, &RIG_TIME_S)?;
        out.push((a, b, time));
    }
    let mut means: Vec<f64> = out.iter().map(|(a, b, _)| 0.5 * (a + b)).collect();
    means.sort_by(f64::total_cmp);
    means.dedup();
    if means.len() < 2 {
        return Err(t.too_few("the two-speed method needs at least two rows at different speeds"));
    }
    Ok(out)
}

/// Is this CSV a pendulum trace (it has `angle_deg`)?
pub(crate) fn is_pendulum_trace(t: &Table) -> bool {
    t.optional_column("angle_deg").is_some()
}

/// Fewest samples per pendulum trace test: several swings at any sensible rate.
pub const MIN_TRACE_SAMPLES: usize = 20;

/// One test of a pendulum trace: (test, times in s, angles in rad).
pub type AngleTest = (String, Vec<f64>, Vec<f64>);

/// Pendulum trace: `t_s,angle_deg`, optional `test`.
pub fn parse_angle_trace(t: &Table) -> Result<Vec<AngleTest>, InputError> {
    const COLS: &str = "t_s,angle_deg (optional test)";
    let c_t = t.column("t_s", COLS)?;
    let c_a = t.column("angle_deg", COLS)?;
    let c_test = t.optional_column("test");
    let mut runs: Vec<AngleTest> = Vec::new();
    for r in &t.rows {
        let id = c_test
            .map(|c| r.cells[c].clone())
            .unwrap_or_else(|| "1".into());
        let time = t.within(r, c_t, &TIMESTAMP_S)?;
        let a = t.number_where(r, c_a, "an angle in degrees between -90 and 90", |v| {
            v.abs() < 90.0
        })?;
        let i = match runs.iter().position(|x| x.0 == id) {
            Some(i) => i,
            None => {
                runs.push((id, vec![], vec![]));
                runs.len() - 1
            }
        };
        if let Some(&prev) = runs[i].1.last() {
            if time <= prev {
                return Err(t.bad_value(r, c_t, &format!("a time later than the previous sample of test `{}` ({prev} s): times must increase", runs[i].0)));
            }
        }
        runs[i].1.push(time);
        runs[i].2.push(a.to_radians());
    }
    if runs.is_empty() {
        return Err(t.too_few("no data rows; expected at least one test"));
    }
    for (id, ts, _) in &runs {
        if ts.len() < MIN_TRACE_SAMPLES {
            return Err(t.too_few(format!(
                "test `{id}` has {} samples; at least {MIN_TRACE_SAMPLES} are needed",
                ts.len()
            )));
        }
    }
    Ok(runs)
}

/// Most samples per run a trace fit uses. Longer runs (a 1 kHz logger) are
/// averaged in consecutive blocks down to this: the block means of t and v
/// lie on the integrated curve to second order in the block length, and the
/// fits' cost and memory stay bounded.
pub const MAX_FIT_SAMPLES: usize = 2000;

/// Average a run down to at most `max` samples (unchanged if shorter).
pub(crate) fn decimate(run: &TraceRun, max: usize) -> TraceRun {
    let n = run.t_s.len();
    if n <= max {
        return run.clone();
    }
    let k = n.div_ceil(max);
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    TraceRun {
        run: run.run.clone(),
        direction: run.direction,
        t_s: run.t_s.chunks(k).map(mean).collect(),
        value: run.value.chunks(k).map(mean).collect(),
        lines: run.lines.chunks(k).map(|c| c[0]).collect(),
    }
}

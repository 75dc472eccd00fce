//! Typed readers for the measurement files of the static rigs
//! (formats in `../shared/INTERFACE.md`, "Measurement files").

use super::ranges::*;
use super::{InputError, Table};
use std::path::Path;

/// Which way the car stood on the scales.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Condition {
    Flat,
    Raised,
}

/// One weighing of the CG rig: the three scale readings in kg.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CgTest {
    pub test: String,
    pub condition: Condition,
    pub front_left_kg: f64,
    pub front_right_kg: f64,
    pub rear_kg: f64,
    /// Line in the file, for messages.
    #[serde(skip)]
    pub line: u64,
}

const CG_COLUMNS: &str = "test,condition,front_left_kg,front_right_kg,rear_kg";

pub fn read_cg(path: &Path) -> Result<Vec<CgTest>, InputError> {
    let t = Table::read(path, CG_COLUMNS)?;
    parse_cg(&t)
}

pub fn parse_cg(t: &Table) -> Result<Vec<CgTest>, InputError> {
    let c_test = t.column("test", CG_COLUMNS)?;
    let c_cond = t.column("condition", CG_COLUMNS)?;
    let c_fl = t.column("front_left_kg", CG_COLUMNS)?;
    let c_fr = t.column("front_right_kg", CG_COLUMNS)?;
    let c_r = t.column("rear_kg", CG_COLUMNS)?;
    let mut out = Vec::with_capacity(t.rows.len());
    for r in &t.rows {
        let condition = match r.cells[c_cond].to_ascii_lowercase().as_str() {
            "flat" => Condition::Flat,
            "raised" => Condition::Raised,
            _ => return Err(t.bad_value(r, c_cond, "`flat` or `raised`")),
        };
        out.push(CgTest {
            test: r.cells[c_test].clone(),
            condition,
            front_left_kg: t.within(r, c_fl, &AXLE_LOAD_KG)?,
            front_right_kg: t.within(r, c_fr, &AXLE_LOAD_KG)?,
            rear_kg: t.within(r, c_r, &AXLE_LOAD_KG)?,
            line: r.line,
        });
    }
    for cond in [Condition::Flat, Condition::Raised] {
        let n = out.iter().filter(|x| x.condition == cond).count();
        if n < 2 {
            return Err(t.too_few(format!(
                "{n} `{}` test(s); the CG reduction needs at least 2 flat and 2 raised tests to estimate the test-to-test scatter",
                match cond { Condition::Flat => "flat", Condition::Raised => "raised" }
            )));
        }
    }
    Ok(out)
}

/// One pendulum test counted by eye: amplitude from `start_deg` to `end_deg`
/// in `periods` full periods taking `time_s`. `end_deg` 0 = until it stopped.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PendulumCount {
    pub test: String,
    pub start_deg: f64,
    pub end_deg: f64,
    pub periods: f64,
    pub time_s: f64,
    #[serde(skip)]
    pub line: u64,
}

const PENDULUM_COLUMNS: &str = "test,start_deg,end_deg,periods,time_s";

pub fn read_pendulum_counts(path: &Path) -> Result<Vec<PendulumCount>, InputError> {
    let t = Table::read(path, PENDULUM_COLUMNS)?;
    parse_pendulum_counts(&t)
}

pub fn parse_pendulum_counts(t: &Table) -> Result<Vec<PendulumCount>, InputError> {
    let c_test = t.optional_column("test");
    let c_start = t.column("start_deg", PENDULUM_COLUMNS)?;
    let c_end = t.column("end_deg", PENDULUM_COLUMNS)?;
    let c_n = t.column("periods", PENDULUM_COLUMNS)?;
    let c_t = t.column("time_s", PENDULUM_COLUMNS)?;
    let mut out = Vec::new();
    for (i, r) in t.rows.iter().enumerate() {
        let start_deg = t.number_where(
            r,
            c_start,
            "a start amplitude in degrees, above 0 and at most 90",
            |v| v > 0.0 && v <= 90.0,
        )?;
        let end_deg = t.number_where(
            r,
            c_end,
            "an end amplitude in degrees, at least 0 (0 = until it stopped) and below start_deg",
            |v| (0.0..start_deg).contains(&v),
        )?;
        out.push(PendulumCount {
            test: c_test
                .map(|c| r.cells[c].clone())
                .unwrap_or_else(|| (i + 1).to_string()),
            start_deg,
            end_deg,
            periods: t.within(r, c_n, &PERIODS)?,
            time_s: t.within(r, c_t, &RIG_TIME_S)?,
            line: r.line,
        });
    }
    if out.len() < 2 {
        return Err(t.too_few(format!(
            "{} test(s); the pendulum reduction needs at least 2 for a Student-t interval",
            out.len()
        )));
    }
    Ok(out)
}

/// One falling-mass drop of the inertia rig.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Drop {
    pub mass_kg: f64,
    pub drop_m: f64,
    pub time_s: f64,
    pub position_deg: Option<f64>,
    #[serde(skip)]
    pub line: u64,
}

const INERTIA_COLUMNS: &str = "mass_kg,drop_m,time_s (optional position_deg)";

/// Read the drops; `g_mps2` is needed to reject a drop faster than free fall.
pub fn read_inertia(path: &Path, g_mps2: f64) -> Result<Vec<Drop>, InputError> {
    let t = Table::read(path, INERTIA_COLUMNS)?;
    parse_inertia(&t, g_mps2)
}

pub fn parse_inertia(t: &Table, g_mps2: f64) -> Result<Vec<Drop>, InputError> {
    let c_m = t.column("mass_kg", INERTIA_COLUMNS)?;
    let c_s = t.column("drop_m", INERTIA_COLUMNS)?;
    let c_t = t.column("time_s", INERTIA_COLUMNS)?;
    let c_p = t.optional_column("position_deg");
    let mut out = Vec::new();
    for r in &t.rows {
        let mass_kg = t.within(r, c_m, &DROP_MASS_KG)?;
        let drop_m = t.within(r, c_s, &RIG_LENGTH_M)?;
        let free_fall_s = (2.0 * drop_m / g_mps2).sqrt();
        let time_s = t.number_where(
            r,
            c_t,
            &format!(
                "a drop time in seconds longer than free fall over {drop_m} m ({free_fall_s:.3} s)"
            ),
            |v| v > free_fall_s,
        )?;
        let position_deg = match c_p {
            Some(c) if !r.cells[c].is_empty() => Some(t.number(r, c, "an angle in degrees")?),
            _ => None,
        };
        out.push(Drop {
            mass_kg,
            drop_m,
            time_s,
            position_deg,
            line: r.line,
        });
    }
    if out.len() < 3 {
        return Err(t.too_few(format!(
            "{} drop(s); the inertia reduction needs at least 3 (two parameters and an interval)",
            out.len()
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        Table::parse("t.csv", text, "").unwrap()
    }

    #[test]
    fn cg_condition_must_be_flat_or_raised() {
        let t = table("test,condition,front_left_kg,front_right_kg,rear_kg\n1,tilted,24,24,25\n");
        let e = parse_cg(&t).unwrap_err().to_string();
        assert!(
            e.contains("line 2, column 2 (`condition`)") && e.contains("`flat` or `raised`"),
            "{e}"
        );
    }

    #[test]
    fn cg_negative_mass_rejected() {
        let t = table("test,condition,front_left_kg,front_right_kg,rear_kg\n1,flat,-24,24,25\n");
        let e = parse_cg(&t).unwrap_err().to_string();
        assert!(
            e.contains("column 3 (`front_left_kg`)") && e.contains("between 0.001 and 1000"),
            "{e}"
        );
    }

    #[test]
    fn cg_needs_two_of_each() {
        let t = table(
            "test,condition,front_left_kg,front_right_kg,rear_kg\n1,flat,24,24,25\n2,flat,24,24,25\n3,raised,24,24,25\n",
        );
        let e = parse_cg(&t).unwrap_err().to_string();
        assert!(e.contains("1 `raised`"), "{e}");
    }

    #[test]
    fn columns_in_any_order_extra_ignored() {
        let t = table("time_s,junk,periods,end_deg,start_deg\n8.4,x,9,10,20\n7.9,y,9,10,20\n");
        let p = parse_pendulum_counts(&t).unwrap();
        assert_eq!(p[0].periods, 9.0);
        assert_eq!(p[1].time_s, 7.9);
        assert_eq!(p[0].test, "1");
    }

    #[test]
    fn pendulum_end_above_start_rejected() {
        let t = table("start_deg,end_deg,periods,time_s\n10,20,9,8\n10,5,9,8\n");
        let e = parse_pendulum_counts(&t).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("end_deg"), "{e}");
    }

    #[test]
    fn inertia_faster_than_free_fall_rejected() {
        let t = table("mass_kg,drop_m,time_s\n0.045,1,0.3\n");
        let e = parse_inertia(&t, 9.81).unwrap_err().to_string();
        assert!(e.contains("free fall") && e.contains("column 3"), "{e}");
    }

    #[test]
    fn inertia_negative_time_rejected() {
        let t = table("mass_kg,drop_m,time_s\n0.045,1,-1.8\n");
        assert!(parse_inertia(&t, 9.81).is_err());
    }
}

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

pub fn parse_speed_trace(
    t: &Table,
    allow_omega: bool,
    expected: &str,
) -> Result<SpeedTrace, InputError> {
    let c_run = t.column("run", expected)?;
    let c_t = t.column("t_s", expected)?;
    let (c_v, unit, scale) = if let Some(c) = t.optional_column("speed_kmh") {
        (c, SpeedUnit::Kmh, 1.0 / 3.6)
    } else if let Some(c) = t.optional_column("speed_mps") {
        (c, SpeedUnit::Mps, 1.0)
    } else if let (true, Some(c)) = (allow_omega, t.optional_column("omega_radps")) {
        (c, SpeedUnit::RadPerS, 1.0)
    } else {
        return Err(t.column("speed_kmh", expected).unwrap_err());
    };
    let c_dir = t.optional_column("direction");
    // The speed range in the file's own unit (a wheel of 1 cm at 300 km/h for ω).
    let top = match unit {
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
    };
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
pub fn is_coastdown_summary(t: &Table) -> bool {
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
pub fn is_pendulum_trace(t: &Table) -> bool {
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
    /// Rows left out as GPS speed spikes (a jump above `MAX_LOG_ACCEL_MPS2`).
    pub spikes_excluded: usize,
    /// Gaps in time longer than `MAX_LOG_GAP_S`; no segment spans one.
    pub gaps: Vec<usize>,
}

/// A speed change faster than this between samples is a GPS dropout, not the car, m/s².
pub const MAX_LOG_ACCEL_MPS2: f64 = 3.0;
/// A time gap longer than this splits the log, s.
pub const MAX_LOG_GAP_S: f64 = 3.0;

pub fn parse_run_log(t: &Table) -> Result<RunLog, InputError> {
    const COLS: &str = "t_s,distance_m,speed_kmh,engine (optional lap, fuel_ml)";
    let (c_t, c_d, c_v, c_e) = (
        t.column("t_s", COLS)?,
        t.column("distance_m", COLS)?,
        t.column("speed_kmh", COLS)?,
        t.column("engine", COLS)?,
    );
    let (c_lap, c_fuel) = (t.optional_column("lap"), t.optional_column("fuel_ml"));
    let mut log = RunLog {
        t_s: vec![],
        distance_m: vec![],
        speed_mps: vec![],
        engine: vec![],
        lap: c_lap.map(|_| vec![]),
        fuel_ml: c_fuel.map(|_| vec![]),
        spikes_excluded: 0,
        gaps: vec![],
    };
    for r in &t.rows {
        let time = t.within(r, c_t, &TIMESTAMP_S)?;
        if let Some(&prev) = log.t_s.last() {
            if time <= prev {
                return Err(t.bad_value(
                    r,
                    c_t,
                    &format!("a time later than the previous row ({prev} s): times must increase"),
                ));
            }
        }
        let d = t.within(r, c_d, &TRACK_DISTANCE_M)?;
        if let Some(&prev) = log.distance_m.last() {
            if d < prev {
                return Err(t.bad_value(r, c_d, &format!("a distance of at least the previous row's ({prev} m): distance never decreases")));
            }
        }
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
        // A GPS dropout shows as a speed spike: leave the row out and count it.
        if let (Some(&t0), Some(&v0)) = (log.t_s.last(), log.speed_mps.last()) {
            if (v - v0).abs() / (time - t0) > MAX_LOG_ACCEL_MPS2 && time - t0 <= MAX_LOG_GAP_S {
                log.spikes_excluded += 1;
                continue;
            }
            if time - t0 > MAX_LOG_GAP_S {
                log.gaps.push(log.t_s.len());
            }
        }
        log.t_s.push(time);
        log.distance_m.push(d);
        log.speed_mps.push(v);
        log.engine.push(e == 1.0);
        if let (Some(l), Some(x)) = (log.lap.as_mut(), lap) {
            l.push(x);
        }
        if let (Some(f), Some(x)) = (log.fuel_ml.as_mut(), fuel) {
            f.push(x);
        }
    }
    if log.t_s.len() < 60 {
        return Err(t.too_few(format!(
            "{} usable rows; a run diagnosis needs at least 60 (a minute at 1 Hz)",
            log.t_s.len()
        )));
    }
    Ok(log)
}

/// Most samples per run a trace fit uses. Longer runs (a 1 kHz logger) are
/// averaged in consecutive blocks down to this: the block means of t and v
/// lie on the integrated curve to second order in the block length, and the
/// fits' cost and memory stay bounded.
pub const MAX_FIT_SAMPLES: usize = 2000;

/// Average a run down to at most `max` samples (unchanged if shorter).
pub fn decimate(run: &TraceRun, max: usize) -> TraceRun {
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

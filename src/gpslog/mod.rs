//! Race logs from a GPS logger (issue 16): a GPS export (GPX, or CSV
//! `t_s,lat_deg,lon_deg` with optional `speed_kmh`, `altitude_m`, `engine`,
//! `fuel_ml`) becomes the run log every diagnosis reads. Fixes are
//! map-matched onto the track's plane ([`matching`]); the speed is the
//! logged one or the matched distance's centred difference; without an
//! `engine` column the burns are inferred from the acceleration ([`engine`]).

pub mod engine;
pub mod matching;
pub mod read;

use crate::io::measurements::{self, RunLog};
use crate::io::InputError;
use crate::sim::race::Car;
use crate::sim::track::Track;
use serde::Serialize;
use std::path::Path;

/// How a GPS export became the run log (`diagnose --json`: `details.gps`).
#[derive(Debug, Clone, Serialize)]
pub struct GpsSummary {
    pub format: &'static str,
    pub fixes: usize,
    /// Fixes matched onto the lap.
    pub matched: usize,
    /// Isolated fixes off the track, left out.
    pub off_track_dropped: usize,
    /// The matched fixes' distance from the centre line, m.
    pub offset_rms_m: f64,
    pub offset_max_m: f64,
    pub width_m: f64,
    pub width_assumed: bool,
    /// The first fix's lap position, m.
    pub start_m: f64,
    pub laps: u32,
    /// `logged` or `positions` (the matched distance's centred difference).
    pub speed: &'static str,
    /// `logged` or `inferred` (from the acceleration).
    pub engine: &'static str,
    /// Burns found, where the engine was inferred.
    pub burns_inferred: Option<usize>,
    /// The inferred switch times' standard error, s.
    pub switch_sigma_s: Option<f64>,
}

/// A run log as read, with how a GPS export was turned into it.
#[derive(Debug, Clone)]
pub struct RaceLog {
    pub log: RunLog,
    pub gps: Option<GpsSummary>,
}

/// Half the window of the centred difference that gives the speed from
/// matched positions when the export has none, s. Chosen by the diagnosis
/// it feeds, not by the speed's own error: ±3 s has the least rms error
/// against the true speed (0.71 km/h against 1.14 at ±1 s) but smears each
/// burn's kink, which the diagnosis then names as effects on every clean
/// log; ±1 s names none (the study:
/// `tests/it/gps_log.rs::the_speed_window_is_chosen_by_the_diagnosis`).
pub const SPEED_HALF_WINDOW_S: f64 = 1.0;

/// Read a run log: an odometer log (`t_s,distance_m,speed_kmh,engine`) as
/// it is, a GPS export matched onto the track `track()` gives (read only then).
pub fn read_race_log(
    path: &Path,
    columns: Option<&[String]>,
    car: &Car,
    track: impl FnOnce() -> Result<Track, InputError>,
) -> Result<RaceLog, InputError> {
    let text = crate::io::read_text(path)?;
    let file = path.display().to_string();
    if !read::is_gps_export(&file, &text, columns) {
        let t = crate::io::Table::parse_with_header(
            &file,
            &text,
            measurements::RUN_LOG_COLUMNS,
            columns,
        )?;
        return Ok(RaceLog {
            log: measurements::parse_run_log(&t)?,
            gps: None,
        });
    }
    let export = read::parse_gps_export_with(&file, &text, columns)?;
    from_export(&export, car, &track()?)
}

/// The columns a run log's `--columns` may name (a CSV without a header, in
/// order; `-` skips one): those of the odometer log and of a GPS export.
pub const RUN_LOG_COLUMN_NAMES: [&str; 9] = [
    "t_s",
    "distance_m",
    "speed_kmh",
    "engine",
    "lap",
    "fuel_ml",
    "lat_deg",
    "lon_deg",
    "altitude_m",
];

/// A run log's `--columns` list checked: known names (an engine car's run
/// log's, or an electric car's logger's, [`crate::powerlog::read`]), none
/// twice; `-` becomes a name no reader asks for. Which names a log of the
/// sheet's car may have is [`engine_log_columns`]' to say.
pub fn run_log_columns(list: &str) -> Result<Vec<String>, String> {
    let mut out: Vec<String> = Vec::new();
    for (i, n) in list.split(',').map(str::trim).enumerate() {
        if n == "-" {
            out.push(format!("-{i}"));
        } else if !RUN_LOG_COLUMN_NAMES.contains(&n) && !crate::powerlog::read::is_column(n) {
            return Err(format!(
                "--columns: `{n}` is not a run-log column; a run log names {} (or - to skip one); an electric car's log also {}",
                RUN_LOG_COLUMN_NAMES.join(", "),
                crate::powerlog::read::accepted_columns()
            ));
        } else if out.iter().any(|o| o == n) {
            return Err(format!("--columns: `{n}` is named twice"));
        } else {
            out.push(n.to_string());
        }
    }
    Ok(out)
}

/// An engine car's run log names only [`RUN_LOG_COLUMN_NAMES`]: an
/// electric logger's columns are refused with the reason.
pub fn engine_log_columns(columns: &[String]) -> Result<(), String> {
    match columns
        .iter()
        .find(|n| !n.starts_with('-') && !RUN_LOG_COLUMN_NAMES.contains(&n.as_str()))
    {
        Some(n) => Err(format!(
            "--columns: `{n}` is an electric car's logger column, but the sheet describes an engine car (an engine car's run log names {}); a log with measured power is read by `vera-rig roadload`, or by `diagnose` and `calibrate --log` with an electric sheet (`\"powertrain\": \"electric\"`)",
            RUN_LOG_COLUMN_NAMES.join(", ")
        )),
        None => Ok(()),
    }
}

/// A GPS export as a run log on `track`.
pub fn from_export(g: &read::GpsExport, car: &Car, track: &Track) -> Result<RaceLog, InputError> {
    from_export_with(g, car, track, SPEED_HALF_WINDOW_S)
}

/// [`from_export`] with the speed from positions over ±`half_window_s` (the study's form).
pub fn from_export_with(
    g: &read::GpsExport,
    car: &Car,
    track: &Track,
    half_window_s: f64,
) -> Result<RaceLog, InputError> {
    let m = matching::map_match(g, track)?;
    let n = m.kept.len();
    let too_few = |what: String| InputError::TooFew {
        file: g.file.clone(),
        what,
    };
    if n < 60 {
        return Err(too_few(format!(
            "{n} fixes matched onto the track; a run diagnosis needs at least 60 (a minute at 1 Hz)"
        )));
    }
    let t: Vec<f64> = m.kept.iter().map(|&j| g.t_s[j]).collect();
    let (speed, speed_from) = match &g.speed_mps {
        Some(v) => (m.kept.iter().map(|&j| v[j]).collect(), "logged"),
        None => (centred_speed(&t, &m.raw_m, half_window_s), "positions"),
    };
    let (engine, inferred) = match &g.engine {
        Some(e) => (m.kept.iter().map(|&j| e[j]).collect(), None),
        None => {
            let inf = engine::infer_engine(car, track, &t, &m.distance_m, &speed);
            (inf.engine.clone(), Some(inf))
        }
    };
    let start = m.distance_m[0];
    let lap: Vec<u32> = m
        .distance_m
        .iter()
        .map(|d| ((d / track.lap_m).floor() + 1.0).max(1.0) as u32)
        .collect();
    let mut log = RunLog::empty(true, g.fuel_ml.is_some(), start);
    for i in 0..n {
        let fuel = g.fuel_ml.as_ref().map(|f| f[m.kept[i]]);
        log.push_sample(
            t[i],
            m.distance_m[i] - start,
            speed[i],
            engine[i],
            Some(lap[i]),
            fuel,
        );
    }
    if log.t_s.len() < 60 {
        return Err(too_few(format!(
            "{} usable fixes; a run diagnosis needs at least 60 (a minute at 1 Hz)",
            log.t_s.len()
        )));
    }
    let rms = (m.offset_m.iter().map(|d| d * d).sum::<f64>() / n as f64).sqrt();
    let plane = track.plane.as_ref().expect("matched onto a plane");
    let gps = GpsSummary {
        format: g.format,
        fixes: g.t_s.len(),
        matched: n,
        off_track_dropped: m.dropped,
        offset_rms_m: rms,
        offset_max_m: m.offset_m.iter().copied().fold(0.0, f64::max),
        width_m: plane.width_m,
        width_assumed: !plane.width_given,
        start_m: start,
        laps: *lap.last().unwrap_or(&1),
        speed: speed_from,
        engine: if inferred.is_some() {
            "inferred"
        } else {
            "logged"
        },
        burns_inferred: inferred.as_ref().map(|i| i.burns),
        switch_sigma_s: inferred.as_ref().map(|i| i.switch_sigma_s),
    };
    Ok(RaceLog {
        log,
        gps: Some(gps),
    })
}

/// Speed from positions: the centred difference over ±`half_window_s`
/// (at least one sample; one-sided at the ends), never negative.
pub fn centred_speed(t: &[f64], x: &[f64], half_window_s: f64) -> Vec<f64> {
    let n = t.len();
    let period = (t[n - 1] - t[0]) / (n - 1).max(1) as f64;
    let h = ((half_window_s / period).round() as usize).max(1);
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(h), (i + h).min(n - 1));
            ((x[b] - x[a]) / (t[b] - t[a])).max(0.0)
        })
        .collect()
}

impl GpsSummary {
    /// What a reader of the diagnosis must know about this log, one line each.
    pub fn notes(&self) -> Vec<String> {
        let mut w = vec![format!(
            "GPS log ({}): {} of {} fixes matched onto the track, {:.1} m rms from its centre line (at most {:.1} m; width {:.0} m{}), {} laps from lap position {:.0} m",
            self.format,
            self.matched,
            self.fixes,
            self.offset_rms_m,
            self.offset_max_m,
            self.width_m,
            if self.width_assumed { ", assumed" } else { "" },
            self.laps,
            self.start_m
        )];
        if self.off_track_dropped > 0 {
            w.push(format!(
                "{} isolated GPS fixes further than the track's width from its centre line were left out",
                self.off_track_dropped
            ));
        }
        if self.speed == "positions" {
            w.push(format!(
                "no logged speed: speed from the matched positions (centred difference over ±{SPEED_HALF_WINDOW_S} s), noisier than a logger's Doppler speed, and correlated over the window"
            ));
        }
        if let (Some(b), Some(s)) = (self.burns_inferred, self.switch_sigma_s) {
            w.push(format!(
                "no engine column: engine on/off inferred from the acceleration, {b} burns found with the sheet's engine force; each switch time is estimated to about ±{s:.2} s (1σ) from the speed change across it, not logged (what that costs: README, \"Race logs from GPS\")"
            ));
        }
        w
    }
}

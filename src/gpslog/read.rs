//! Reading a GPS logger's export: CSV `t_s,lat_deg,lon_deg` (optional
//! `speed_kmh`, `altitude_m`, `engine`, `fuel_ml`) or GPX track points
//! with their times (and GPX 1.0's `<speed>`, m/s), through the `gpx` crate.

use crate::io::{InputError, Table};
use crate::ranges::{FUEL_ML, SPEED_KMH, TIMESTAMP_S};
use crate::trackmaker::read::{gpx_track_points, is_gpx, named_gpx};

/// One GPS export as read: a fix per row, times increasing.
#[derive(Debug, Clone)]
pub struct GpsExport {
    pub file: String,
    /// `CSV` or `GPX`.
    pub format: &'static str,
    /// Seconds from the first fix.
    pub t_s: Vec<f64>,
    pub lat_lon_deg: Vec<[f64; 2]>,
    /// Logged speed (Doppler), m/s, where the export has it.
    pub speed_mps: Option<Vec<f64>>,
    pub engine: Option<Vec<bool>>,
    pub fuel_ml: Option<Vec<f64>>,
    /// The file line of each fix (for errors that name a stretch).
    pub line: Vec<u64>,
}

/// The columns a GPS export has.
pub const GPS_COLUMNS: &str =
    "t_s,lat_deg,lon_deg (optional speed_kmh, altitude_m, engine, fuel_ml)";

/// Whether a run log file is a GPS export: GPX by name or content, or a
/// CSV whose header names `lat_deg` and no `distance_m`.
pub fn is_gps_export(file_name: &str, text: &str, columns: Option<&[String]>) -> bool {
    if is_gpx(named_gpx(file_name), text) {
        return true;
    }
    let header = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .unwrap_or("");
    let names: Vec<&str> = match columns {
        Some(c) => c.iter().map(String::as_str).collect(),
        None => header.split(',').map(str::trim).collect(),
    };
    names.contains(&"lat_deg") && !names.contains(&"distance_m")
}

/// Parse a GPS export (GPX when it opens as XML or is named `.gpx`).
pub fn parse_gps_export(file: &str, text: &str) -> Result<GpsExport, InputError> {
    parse_gps_export_with(file, text, None)
}

/// [`parse_gps_export`] of a CSV without a header, its columns named by `columns`.
pub fn parse_gps_export_with(
    file: &str,
    text: &str,
    columns: Option<&[String]>,
) -> Result<GpsExport, InputError> {
    if columns.is_none() && is_gpx(named_gpx(file), text) {
        read_gpx(file, text)
    } else {
        read_csv(file, text, columns)
    }
}

fn read_csv(file: &str, text: &str, columns: Option<&[String]>) -> Result<GpsExport, InputError> {
    let t = Table::parse_with_header(file, text, GPS_COLUMNS, columns)?;
    let (c_t, c_lat, c_lon) = (
        t.column("t_s", GPS_COLUMNS)?,
        t.column("lat_deg", GPS_COLUMNS)?,
        t.column("lon_deg", GPS_COLUMNS)?,
    );
    let (c_v, c_e, c_f) = (
        t.optional_column("speed_kmh"),
        t.optional_column("engine"),
        t.optional_column("fuel_ml"),
    );
    let mut g = GpsExport {
        file: file.into(),
        format: "CSV",
        t_s: vec![],
        lat_lon_deg: vec![],
        speed_mps: c_v.map(|_| vec![]),
        engine: c_e.map(|_| vec![]),
        fuel_ml: c_f.map(|_| vec![]),
        line: vec![],
    };
    for r in &t.rows {
        let time = t.within(r, c_t, &TIMESTAMP_S)?;
        if let Some(&prev) = g.t_s.last() {
            if time <= prev {
                return Err(t.bad_value(
                    r,
                    c_t,
                    &format!("a time later than the previous row ({prev} s): times must increase"),
                ));
            }
        }
        let lat = t.number_where(
            r,
            c_lat,
            "a latitude in degrees, −90 to 90 (metres? a log in metres along the lap is t_s,distance_m,speed_kmh,engine)",
            |v| v.abs() <= 90.0,
        )?;
        let lon = t.number_where(
            r,
            c_lon,
            "a longitude in degrees, −180 to 180 (metres? a log in metres along the lap is t_s,distance_m,speed_kmh,engine)",
            |v| v.abs() <= 180.0,
        )?;
        g.t_s.push(time);
        g.lat_lon_deg.push([lat, lon]);
        g.line.push(r.line);
        if let (Some(c), Some(v)) = (c_v, g.speed_mps.as_mut()) {
            v.push(t.within(r, c, &SPEED_KMH)? / 3.6);
        }
        if let (Some(c), Some(e)) = (c_e, g.engine.as_mut()) {
            let x = t.number_where(r, c, "0 (engine off) or 1 (engine on)", |v| {
                v == 0.0 || v == 1.0
            })?;
            e.push(x == 1.0);
        }
        if let (Some(c), Some(f)) = (c_f, g.fuel_ml.as_mut()) {
            let x = t.within(r, c, &FUEL_ML)?;
            if f.last().is_some_and(|&prev| x < prev) {
                return Err(t.bad_value(
                    r,
                    c,
                    "a cumulative fuel of at least the previous row's: the logger's fuel never decreases",
                ));
            }
            f.push(x);
        }
    }
    Ok(g)
}

fn read_gpx(file: &str, text: &str) -> Result<GpsExport, InputError> {
    let bad = |what: String| InputError::TooFew {
        file: file.into(),
        what,
    };
    let points = gpx_track_points(file, text, "the run")?;
    let mut out = GpsExport {
        file: file.into(),
        format: "GPX",
        t_s: vec![],
        lat_lon_deg: vec![],
        speed_mps: points.iter().all(|w| w.speed.is_some()).then(Vec::new),
        engine: None,
        fuel_ml: None,
        line: vec![],
    };
    let mut t0 = None;
    for (k, w) in points.iter().enumerate() {
        let Some(time) = w.time else {
            return Err(bad(format!(
                "track point {} has no <time>: a run log needs the time of every fix",
                k + 1
            )));
        };
        let nanos = time::OffsetDateTime::from(time).unix_timestamp_nanos();
        let t0 = *t0.get_or_insert(nanos);
        let t = (nanos - t0) as f64 * 1e-9;
        if let Some(&prev) = out.t_s.last() {
            if t <= prev {
                return Err(bad(format!(
                    "track point {} is not later than the one before ({:.3} s after the first, the one before {prev:.3} s): times must increase",
                    k + 1,
                    t
                )));
            }
        }
        let p = w.point();
        if !(p.y().abs() <= 90.0 && p.x().abs() <= 180.0) {
            return Err(bad(format!(
                "track point {}: lat {}, lon {} are not degrees",
                k + 1,
                p.y(),
                p.x()
            )));
        }
        out.t_s.push(t);
        out.lat_lon_deg.push([p.y(), p.x()]);
        out.line.push(k as u64 + 1);
        if let (Some(v), Some(s)) = (out.speed_mps.as_mut(), w.speed) {
            if !(0.0..=300.0 / 3.6).contains(&s) {
                return Err(bad(format!(
                    "track point {}: speed {s} m/s; expected 0 to 83 m/s",
                    k + 1
                )));
            }
            v.push(s);
        }
    }
    Ok(out)
}

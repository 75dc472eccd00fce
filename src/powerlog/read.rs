//! Raw rows of a log with measured drive power, as each format writes them:
//! CSV (with a header of contract names, or without one and `--columns`),
//! Garmin TCX (`ns3:Watts`, `ns3:Speed`), GoldenCheetah's JSON
//! (`RIDE.SAMPLES`, `RIDE.INTERVALS`) and GPX with a `<power>` extension.
//! Every value goes through a physical range before it is kept; nothing is
//! cleaned here (see [`super::clean`]).

use crate::io::{read_text, InputError};
use anyhow::{bail, Context, Result};

/// One row as the file has it, every quantity in SI (or its named unit).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawRow {
    /// Where it stands in the file: the line (CSV, XML) or the sample number (JSON).
    pub line: usize,
    /// The logger's own clock, s (`t_s`, `clock_ms`, TCX/GPX `<time>`, JSON `SECS`).
    pub clock_s: Option<f64>,
    /// A receive time written by another machine (`time_iso`), s since 1970.
    pub receive_s: Option<f64>,
    pub speed_mps: Option<f64>,
    pub power_w: Option<f64>,
    pub current_a: Option<f64>,
    pub voltage_v: Option<f64>,
    pub energy_wh: Option<f64>,
    pub distance_m: Option<f64>,
    pub altitude_m: Option<f64>,
    pub lat_deg: Option<f64>,
    pub lon_deg: Option<f64>,
    pub throttle_pct: Option<f64>,
    /// The lap (lap-button segment, interval) the row belongs to, from 1; 0: none.
    pub lap: usize,
}

/// The formats read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    Csv,
    Tcx,
    #[serde(rename = "goldencheetah-json")]
    GoldenCheetahJson,
    Gpx,
}

impl Format {
    /// How the summary names it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Csv => "CSV",
            Format::Tcx => "Garmin TCX",
            Format::GoldenCheetahJson => "GoldenCheetah JSON",
            Format::Gpx => "GPX",
        }
    }
}

/// A column a CSV may name: the contract's name, what it fills, the factor to SI.
struct ColumnKind {
    name: &'static str,
    what: &'static str,
    lo: f64,
    hi: f64,
}

/// Every column name accepted (units in the names), with its physical range.
const COLUMNS: [ColumnKind; 17] = [
    col("t_s", "the logger's clock in s", -1e9, 1e10),
    col("clock_ms", "the logger's clock in ms", -1e12, 1e13),
    col("time_iso", "a receive time (ISO 8601)", f64::NAN, f64::NAN),
    col("speed_kmh", "a speed in km/h", 0.0, 300.0),
    col("speed_mps", "a speed in m/s", 0.0, 84.0),
    col("power_w", "a drive power in W", -1e5, 1e5),
    col("current_a", "a current in A", -2000.0, 2000.0),
    col("current_ma", "a current in mA", -2e6, 2e6),
    col("voltage_v", "a voltage in V", 0.0, 1500.0),
    col("energy_wh", "a cumulative energy in Wh", -1e6, 1e6),
    col("distance_m", "a cumulative distance in m", -1.0, 1e7),
    col("distance_km", "a cumulative distance in km", -0.001, 1e4),
    col("altitude_m", "an altitude in m", -500.0, 9000.0),
    col("lat_deg", "a latitude in degrees", -90.0, 90.0),
    col("lon_deg", "a longitude in degrees", -180.0, 180.0),
    col("throttle_pct", "a throttle in %", 0.0, 100.0),
    col("lap", "a lap number", 0.0, 1e5),
];

const fn col(name: &'static str, what: &'static str, lo: f64, hi: f64) -> ColumnKind {
    ColumnKind { name, what, lo, hi }
}

/// Whether `name` is a column this reader knows.
pub fn is_column(name: &str) -> bool {
    COLUMNS.iter().any(|c| c.name == name)
}

/// The accepted column names, for messages.
pub fn accepted_columns() -> String {
    let mut names: Vec<&str> = COLUMNS.iter().map(|c| c.name).collect();
    names.push("- (skip)");
    names.join(", ")
}

/// A `--columns` list checked against the accepted names.
pub fn parse_columns(list: &str) -> Result<Vec<String>> {
    let names: Vec<String> = list.split(',').map(|s| s.trim().to_string()).collect();
    for n in &names {
        if n != "-" && !COLUMNS.iter().any(|c| c.name == n) {
            bail!(
                "--columns: `{n}` is not a column vera-rig knows; accepted: {}",
                accepted_columns()
            );
        }
    }
    for (i, n) in names.iter().enumerate() {
        if n != "-" && names[..i].contains(n) {
            bail!("--columns: `{n}` is named twice");
        }
    }
    Ok(names)
}

/// Which format a file is, from its name and first bytes.
pub fn format_of(path: &std::path::Path, text: &str) -> Format {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let head: String = text
        .trim_start_matches('\u{feff}')
        .trim_start()
        .chars()
        .take(400)
        .collect();
    match ext.as_str() {
        "tcx" => Format::Tcx,
        "gpx" => Format::Gpx,
        "json" => Format::GoldenCheetahJson,
        _ if head.starts_with('<') && head.contains("TrainingCenterDatabase") => Format::Tcx,
        _ if head.starts_with('<') => Format::Gpx,
        _ if head.starts_with('{') => Format::GoldenCheetahJson,
        _ => Format::Csv,
    }
}

/// Read a log's rows in its own format; `columns` names a header-less CSV's columns.
pub fn read_rows(
    path: &std::path::Path,
    columns: Option<&[String]>,
) -> Result<(Format, Vec<RawRow>)> {
    let file = path.display().to_string();
    let text = read_text(path)?;
    let format = format_of(path, &text);
    if columns.is_some() && format != Format::Csv {
        bail!(
            "{file}: --columns names the columns of a CSV without a header; this file is {}",
            format.name()
        );
    }
    let rows = match format {
        Format::Csv => csv_rows(&file, &text, columns)?,
        Format::Tcx => xml_rows(&file, &text, Format::Tcx)?,
        Format::Gpx => xml_rows(&file, &text, Format::Gpx)?,
        Format::GoldenCheetahJson => json_rows(&file, &text)?,
    };
    if rows.is_empty() {
        bail!("{file}: no samples (expected rows of time, speed and power)");
    }
    Ok((format, rows))
}

fn set(row: &mut RawRow, name: &str, v: f64) {
    match name {
        "t_s" => row.clock_s = Some(v),
        "clock_ms" => row.clock_s = Some(v / 1000.0),
        "speed_kmh" => row.speed_mps = Some(v / 3.6),
        "speed_mps" => row.speed_mps = Some(v),
        "power_w" => row.power_w = Some(v),
        "current_a" => row.current_a = Some(v),
        "current_ma" => row.current_a = Some(v / 1000.0),
        "voltage_v" => row.voltage_v = Some(v),
        "energy_wh" => row.energy_wh = Some(v),
        "distance_m" => row.distance_m = Some(v),
        "distance_km" => row.distance_m = Some(v * 1000.0),
        "altitude_m" => row.altitude_m = Some(v),
        "lat_deg" => row.lat_deg = Some(v),
        "lon_deg" => row.lon_deg = Some(v),
        "throttle_pct" => row.throttle_pct = Some(v),
        "lap" => row.lap = v as usize,
        _ => {}
    }
}

/// A cell checked against its column's range.
fn value_of(file: &str, line: usize, colno: usize, name: &str, cell: &str) -> Result<f64> {
    let kind = COLUMNS
        .iter()
        .find(|c| c.name == name)
        .expect("known column");
    let bad = || InputError::BadValue {
        file: file.into(),
        line: line as u64,
        col: colno,
        column: name.into(),
        cell: format!("`{cell}`"),
        expected: format!("{} between {} and {}", kind.what, kind.lo, kind.hi),
    };
    let v: f64 = cell.trim().parse().map_err(|_| bad())?;
    if !(v.is_finite() && kind.lo <= v && v <= kind.hi) {
        return Err(bad().into());
    }
    if name == "lap" && v.fract() != 0.0 {
        return Err(bad().into());
    }
    Ok(v)
}

fn csv_rows(file: &str, text: &str, columns: Option<&[String]>) -> Result<Vec<RawRow>> {
    let mut lines = text
        .trim_start_matches('\u{feff}')
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let names: Vec<String> = match columns {
        Some(c) => c.to_vec(),
        None => {
            let Some((line, header)) = lines.next() else {
                return Ok(vec![]);
            };
            let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
            if !names.iter().any(|n| COLUMNS.iter().any(|c| c.name == n)) {
                bail!(
                    "{file}, line {line}: the first row `{}` names no column vera-rig knows. No header row? Name the columns in order with --columns (accepted: {})",
                    header.chars().take(80).collect::<String>(),
                    accepted_columns()
                );
            }
            // A header's columns that vera-rig does not know are skipped, as `-` is.
            names
        }
    };
    let mut rows = Vec::new();
    for (line, l) in lines {
        let cells: Vec<&str> = l.split(',').collect();
        if cells.len() != names.len() {
            bail!(
                "{file}, line {line}: the row has {} cells but {} columns are named ({}); a truncated row, or a column list that does not match the file",
                cells.len(),
                names.len(),
                if columns.is_some() { "--columns" } else { "the header" }
            );
        }
        let mut row = RawRow {
            line,
            ..Default::default()
        };
        for (k, (name, cell)) in names.iter().zip(&cells).enumerate() {
            if cell.trim().is_empty() || name == "-" || !COLUMNS.iter().any(|c| c.name == name) {
                continue;
            }
            if name == "time_iso" {
                row.receive_s = Some(parse_iso(cell.trim()).with_context(|| {
                    format!("{file}, line {line}, column {} (`time_iso`)", k + 1)
                })?);
                continue;
            }
            let v = value_of(file, line, k + 1, name, cell)?;
            set(&mut row, name, v);
        }
        rows.push(row);
    }
    Ok(rows)
}

/// Seconds since 1970 of an ISO 8601 time `YYYY-MM-DD[T ]HH:MM:SS[.fff][Z|±HH:MM]`
/// (no zone: read as UTC). Days from the civil date by Hinnant's algorithm.
pub fn parse_iso(s: &str) -> Result<f64> {
    let bad =
        || anyhow::anyhow!("`{s}` is not a time; expected ISO 8601, e.g. 2023-05-12T10:11:12.345Z");
    let b = s.as_bytes();
    if b.len() < 19
        || b[4] != b'-'
        || b[7] != b'-'
        || !(b[10] == b'T' || b[10] == b' ')
        || b[13] != b':'
        || b[16] != b':'
    {
        return Err(bad());
    }
    let num = |r: std::ops::Range<usize>| -> Result<i64> {
        s.get(r).and_then(|x| x.parse::<i64>().ok()).ok_or_else(bad)
    };
    let (y, mo, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
    let (h, mi) = (num(11..13)?, num(14..16)?);
    let mut rest = &s[17..];
    let sec_end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(rest.len());
    let sec: f64 = rest[..sec_end].parse().map_err(|_| bad())?;
    rest = &rest[sec_end..];
    let offset_s = match rest {
        "" | "Z" | "z" => 0.0,
        z if (z.starts_with('+') || z.starts_with('-')) && z.len() == 6 && &z[3..4] == ":" => {
            let sign = if z.starts_with('-') { -1.0 } else { 1.0 };
            let zh: f64 = z[1..3].parse().map_err(|_| bad())?;
            let zm: f64 = z[4..6].parse().map_err(|_| bad())?;
            sign * (zh * 3600.0 + zm * 60.0)
        }
        _ => return Err(bad()),
    };
    if !(1..=12).contains(&mo)
        || !(1..=31).contains(&d)
        || h > 23
        || mi > 59
        || !(0.0..61.0).contains(&sec)
    {
        return Err(bad());
    }
    let yy = if mo <= 2 { y - 1 } else { y };
    let era = yy.div_euclid(400);
    let yoe = yy - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146097 + doe - 719468;
    Ok(days as f64 * 86400.0 + (h * 3600 + mi * 60) as f64 + sec - offset_s)
}

/// The text of the first descendant of `node` whose local name is `name`.
fn child_text<'a>(node: roxmltree::Node<'a, 'a>, name: &str) -> Option<&'a str> {
    node.descendants()
        .find(|n| n.is_element() && n.tag_name().name().eq_ignore_ascii_case(name))
        .and_then(|n| n.text())
        .map(str::trim)
}

fn xml_rows(file: &str, text: &str, format: Format) -> Result<Vec<RawRow>> {
    let opts = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: 20_000_000,
    };
    let doc = roxmltree::Document::parse_with_options(text, opts).map_err(|e| {
        let p = e.pos();
        anyhow::anyhow!(
            "{file}, line {}, column {}: not readable as {} ({e})",
            p.row,
            p.col,
            format.name()
        )
    })?;
    let point_tag = if format == Format::Tcx {
        "Trackpoint"
    } else {
        "trkpt"
    };
    let lap_tag = if format == Format::Tcx {
        "Lap"
    } else {
        "trkseg"
    };
    let mut rows = Vec::new();
    let mut lap = 0usize;
    for node in doc.descendants().filter(|n| n.is_element()) {
        let tag = node.tag_name().name();
        if tag == lap_tag {
            lap += 1;
            continue;
        }
        if tag != point_tag {
            continue;
        }
        let line = doc.text_pos_at(node.range().start).row as usize;
        let number = |name: &str,
                      what: &str,
                      lo: f64,
                      hi: f64,
                      v: Option<&str>|
         -> Result<Option<f64>> {
            let Some(s) = v else { return Ok(None) };
            match s.parse::<f64>() {
                Ok(x) if x.is_finite() && lo <= x && x <= hi => Ok(Some(x)),
                _ => bail!("{file}, line {line}: <{name}> `{s}` is not allowed; expected {what} between {lo} and {hi}"),
            }
        };
        let mut row = RawRow {
            line,
            lap,
            ..Default::default()
        };
        if let Some(t) = child_text(node, "Time") {
            row.clock_s =
                Some(parse_iso(t).with_context(|| format!("{file}, line {line}: <Time>"))?);
        }
        if format == Format::Tcx {
            row.altitude_m = number(
                "AltitudeMeters",
                "an altitude in m",
                -500.0,
                9000.0,
                child_text(node, "AltitudeMeters"),
            )?;
            row.distance_m = number(
                "DistanceMeters",
                "a distance in m",
                -1.0,
                1e7,
                child_text(node, "DistanceMeters"),
            )?;
            row.lat_deg = number(
                "LatitudeDegrees",
                "a latitude",
                -90.0,
                90.0,
                child_text(node, "LatitudeDegrees"),
            )?;
            row.lon_deg = number(
                "LongitudeDegrees",
                "a longitude",
                -180.0,
                180.0,
                child_text(node, "LongitudeDegrees"),
            )?;
        } else {
            let attr = |a: &str| node.attribute(a).map(str::trim);
            row.lat_deg = number("trkpt lat", "a latitude", -90.0, 90.0, attr("lat"))?;
            row.lon_deg = number("trkpt lon", "a longitude", -180.0, 180.0, attr("lon"))?;
            row.altitude_m = number(
                "ele",
                "an altitude in m",
                -500.0,
                9000.0,
                child_text(node, "ele"),
            )?;
        }
        row.speed_mps = number(
            "Speed",
            "a speed in m/s",
            0.0,
            84.0,
            child_text(node, "Speed"),
        )?;
        let watts = child_text(node, "Watts").or_else(|| child_text(node, "power"));
        row.power_w = number("Watts", "a power in W", -1e5, 1e5, watts)?;
        rows.push(row);
    }
    if rows.is_empty() {
        bail!(
            "{file}: no <{point_tag}> in the file (expected a {} with samples)",
            format.name()
        );
    }
    Ok(rows)
}

fn json_rows(file: &str, text: &str) -> Result<Vec<RawRow>> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| InputError::Json {
        file: file.into(),
        line: e.line(),
        column: e.column(),
        msg: e.to_string(),
    })?;
    let ride = v.get("RIDE").context(format!(
        "{file}: no `RIDE` object (expected GoldenCheetah's JSON)"
    ))?;
    let samples = ride
        .get("SAMPLES")
        .and_then(|s| s.as_array())
        .context(format!("{file}: `RIDE.SAMPLES` is missing or not a list"))?;
    let mut intervals = Vec::new();
    if let Some(list) = ride.get("INTERVALS").and_then(|s| s.as_array()) {
        for (k, i) in list.iter().enumerate() {
            let (Some(a), Some(b)) = (
                i.get("START").and_then(|x| x.as_f64()),
                i.get("STOP").and_then(|x| x.as_f64()),
            ) else {
                bail!("{file}: `RIDE.INTERVALS[{k}]` needs numbers START and STOP (s)");
            };
            intervals.push((a, b));
        }
    }
    let mut rows = Vec::new();
    for (k, s) in samples.iter().enumerate() {
        let field = |name: &str, lo: f64, hi: f64| -> Result<Option<f64>> {
            match s.get(name) {
                None | Some(serde_json::Value::Null) => Ok(None),
                Some(x) => match x.as_f64() {
                    Some(f) if f.is_finite() && lo <= f && f <= hi => Ok(Some(f)),
                    _ => bail!("{file}: RIDE.SAMPLES[{k}].{name} = {x} is not allowed; expected a number between {lo} and {hi}"),
                },
            }
        };
        let secs = field("SECS", -1e9, 1e10)?;
        let lat = field("LAT", -90.0, 90.0)?;
        let lon = field("LON", -180.0, 180.0)?;
        // GoldenCheetah writes 0, 0 for "no fix".
        let fix = matches!((lat, lon), (Some(a), Some(b)) if a != 0.0 || b != 0.0);
        let lap = secs
            .and_then(|t| intervals.iter().position(|&(a, b)| a <= t && t < b))
            .map_or(0, |i| i + 1);
        rows.push(RawRow {
            line: k + 1,
            clock_s: secs,
            speed_mps: field("KPH", 0.0, 300.0)?.map(|x| x / 3.6),
            power_w: field("WATTS", -1e5, 1e5)?,
            distance_m: field("KM", -0.001, 1e4)?.map(|x| x * 1000.0),
            altitude_m: field("ALT", -500.0, 9000.0)?,
            lat_deg: lat.filter(|_| fix),
            lon_deg: lon.filter(|_| fix),
            lap,
            ..Default::default()
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_times_by_hand() {
        // 1970-01-02T00:00:00Z is 86400 s; 2000-03-01 is day 11017.
        assert_eq!(parse_iso("1970-01-02T00:00:00Z").unwrap(), 86400.0);
        assert_eq!(
            parse_iso("2000-03-01 00:00:01").unwrap(),
            11017.0 * 86400.0 + 1.0
        );
        let a = parse_iso("2017-08-26T11:16:16.000Z").unwrap();
        let b = parse_iso("2017-08-26T13:16:16.5+02:00").unwrap();
        assert!((b - a - 0.5).abs() < 1e-9);
        assert!(parse_iso("2017-13-26T11:16:16Z").is_err());
        assert!(parse_iso("yesterday").is_err());
    }

    #[test]
    fn a_column_list_names_what_it_does_not_know() {
        let e = parse_columns("t_s,speed_kmh,watts")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`watts`") && e.contains("power_w"), "{e}");
        assert!(parse_columns("t_s,-,-,power_w").is_ok());
        assert!(parse_columns("t_s,t_s").is_err());
    }
}

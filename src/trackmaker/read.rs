//! The traces `vera-rig track` reads: a centre line (CSV `x_m,y_m[,altitude_m]`,
//! the header possibly a `#` comment line, as the TUM racetrack-database
//! writes it), a GPS trace as CSV (`lat_deg,lon_deg[,altitude_m][,t_s]`) or
//! GPX (its track points, with `gpx`, the georust crate).

use crate::io::{InputError, Table};
use std::path::Path;

/// A trace in the local plane.
#[derive(Debug, Clone)]
pub struct Trace {
    pub file: String,
    /// `centre line` or `GPS trace`.
    pub kind: &'static str,
    /// Points, m (x east, y north for GPS).
    pub points: Vec<[f64; 2]>,
    /// Altitude per point, m, where the file has one.
    pub altitude: Option<Vec<f64>>,
    /// A GPS trace's projection origin (latitude, longitude in degrees).
    pub origin: Option<[f64; 2]>,
}

const CENTRE_COLUMNS: &str =
    "x_m,y_m[,altitude_m] (a centre line) or lat_deg,lon_deg[,altitude_m][,t_s] (a GPS trace)";

/// Read a trace: GPX by its extension or its `<gpx` root, else CSV (its
/// columns named by `columns` where it has no header).
pub fn read_trace(path: &Path, columns: Option<&[String]>) -> Result<Trace, InputError> {
    let file = path.display().to_string();
    let text = crate::io::read_text(path)?;
    match columns {
        Some(c) => read_csv(&file, &text, Some(c)),
        None => parse_trace(&file, &text, named_gpx(&file)),
    }
}

/// Whether a file name ends in `.gpx` (any case).
pub(crate) fn named_gpx(file: &str) -> bool {
    Path::new(file)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gpx"))
}

/// Whether a file is GPX: named so (`gpx_name`), or its text opens as XML
/// or with the `<gpx` root.
pub(crate) fn is_gpx(gpx_name: bool, text: &str) -> bool {
    let head = text.trim_start();
    gpx_name || head.starts_with("<?xml") || head.starts_with("<gpx")
}

/// A trace from its text: GPX when `gpx_name` or when the text opens as XML, else CSV.
pub fn parse_trace(file: &str, text: &str, gpx_name: bool) -> Result<Trace, InputError> {
    let head: String = text.trim_start().chars().take(400).collect();
    let other = if head.contains("TrainingCenterDatabase") {
        Some("a Garmin TCX file")
    } else if head.starts_with('{') {
        Some("a JSON file (a GoldenCheetah ride?)")
    } else {
        None
    };
    if let Some(format) = other {
        return Err(InputError::TooFew {
            file: file.into(),
            what: format!(
                "{format}: `track` reads GPX or CSV ({CENTRE_COLUMNS}); export the lap as GPX (`roadload` reads this format)"
            ),
        });
    }
    if is_gpx(gpx_name, text) {
        read_gpx(file, text)
    } else {
        read_csv(file, &uncomment_header(text), None)
    }
}

/// The TUM racetrack-database writes its header as a comment
/// (`# x_m,y_m,w_tr_right_m,w_tr_left_m`): when no uncommented line names a
/// column, the last comment line before the data that holds `x_m` or
/// `lat_deg` is the header.
fn uncomment_header(text: &str) -> String {
    let first_data = text
        .lines()
        .find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let has_header = first_data.is_some_and(|l| l.chars().any(|c| c.is_ascii_alphabetic()));
    if has_header {
        return text.to_string();
    }
    let mut out = String::with_capacity(text.len());
    let mut done = false;
    for line in text.lines() {
        let t = line.trim_start();
        if !done && t.starts_with('#') && (t.contains("x_m") || t.contains("lat_deg")) {
            out.push_str(t.trim_start_matches('#').trim());
            done = true;
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    out
}

fn read_csv(file: &str, text: &str, columns: Option<&[String]>) -> Result<Trace, InputError> {
    let t = Table::parse_with_header(file, text, CENTRE_COLUMNS, columns)?;
    let altitude_col = t.optional_column("altitude_m");
    let (kind, a, b) = match (t.optional_column("x_m"), t.optional_column("lat_deg")) {
        (Some(x), _) => ("centre line", x, t.column("y_m", CENTRE_COLUMNS)?),
        (None, Some(lat)) => ("GPS trace", lat, t.column("lon_deg", CENTRE_COLUMNS)?),
        (None, None) => return Err(t.column("x_m", CENTRE_COLUMNS).unwrap_err()),
    };
    let mut raw = Vec::with_capacity(t.rows.len());
    let mut alt = Vec::new();
    for r in &t.rows {
        let (u, v) = if kind == "GPS trace" {
            (
                t.number_where(
                    r,
                    a,
                    "a latitude in degrees, −90 to 90 (metres? use x_m,y_m)",
                    |v| v.abs() <= 90.0,
                )?,
                t.number_where(
                    r,
                    b,
                    "a longitude in degrees, −180 to 180 (metres? use x_m,y_m)",
                    |v| v.abs() <= 180.0,
                )?,
            )
        } else {
            (t.number(r, a, "metres")?, t.number(r, b, "metres")?)
        };
        raw.push([u, v]);
        if let Some(c) = altitude_col {
            alt.push(t.within(r, c, &crate::ranges::ALTITUDE_M)?);
        }
    }
    let origin = (kind == "GPS trace").then(|| super::projection_origin(&raw));
    let points = match origin {
        Some(o) => super::project_about(&raw, o),
        None => raw,
    };
    Ok(Trace {
        file: file.into(),
        kind,
        points,
        altitude: altitude_col.map(|_| alt),
        origin,
    })
}

/// The deepest nesting of XML elements a GPX file may have.
const MAX_XML_DEPTH: usize = 32;

/// The depth of the deepest element of `doc` (the root element 1), in one pass.
fn xml_depth(doc: &roxmltree::Document) -> usize {
    let mut deepest = 0;
    let mut stack = vec![(doc.root(), 0usize)];
    while let Some((node, d)) = stack.pop() {
        deepest = deepest.max(d);
        stack.extend(
            node.children()
                .filter(|c| c.is_element())
                .map(|c| (c, d + 1)),
        );
    }
    deepest
}

/// The track points of a GPX file (every `<trkpt>` of every `<trk><trkseg>`,
/// in order), or why there are none; `what` names what the file should hold.
pub(crate) fn gpx_track_points(
    file: &str,
    text: &str,
    what: &str,
) -> Result<Vec<gpx::Waypoint>, InputError> {
    let bad = |what: String| InputError::TooFew {
        file: file.into(),
        what,
    };
    // roxmltree first: its errors say where (line:column), and a nesting far
    // deeper than GPX's few levels is refused before the GPX reader, whose
    // time grows with the square of the depth (issue 31 items 2 and 9).
    let doc =
        roxmltree::Document::parse(text).map_err(|e| bad(format!("not well-formed XML: {e}")))?;
    let depth = xml_depth(&doc);
    if depth > MAX_XML_DEPTH {
        return Err(bad(format!(
            "XML nested {depth} levels deep; a GPX file has about 5 (gpx, trk, trkseg, trkpt, ele), at most {MAX_XML_DEPTH} accepted"
        )));
    }
    let g =
        gpx::read(text.as_bytes()).map_err(|e| bad(format!("not a readable GPX file ({e})")))?;
    let points: Vec<gpx::Waypoint> = g
        .tracks
        .into_iter()
        .flat_map(|t| t.segments)
        .flat_map(|s| s.points)
        .collect();
    if points.is_empty() {
        return Err(bad(format!(
            "the GPX file has no track points (<trkpt> inside <trk><trkseg>); export {what} as a track, not as waypoints or a route"
        )));
    }
    Ok(points)
}

fn read_gpx(file: &str, text: &str) -> Result<Trace, InputError> {
    let points = gpx_track_points(file, text, "the lap")?;
    // Every value read from GPX goes through the ranges CSV cells do (a NaN
    // or 1e309 <ele> once reached the altitude figure and panicked there).
    let alt = crate::ranges::ALTITUDE_M;
    for (k, w) in points.iter().enumerate() {
        let p = w.point();
        let bad = |what: String| InputError::TooFew {
            file: file.into(),
            what: format!("track point {} (of <trk><trkseg>): {what}", k + 1),
        };
        if !(p.y().is_finite() && p.y().abs() <= 90.0 && p.x().is_finite() && p.x().abs() <= 180.0)
        {
            return Err(bad(format!(
                "lat {} lon {} is not a position; expected a latitude between -90 and 90 and a longitude between -180 and 180",
                p.y(),
                p.x()
            )));
        }
        if let Some(e) = w.elevation {
            if !alt.contains(e) {
                return Err(bad(format!(
                    "<ele> {e} is not allowed; expected {}",
                    alt.expected()
                )));
            }
        }
    }
    let lat_lon: Vec<[f64; 2]> = points
        .iter()
        .map(|w| {
            let p = w.point();
            [p.y(), p.x()]
        })
        .collect();
    let altitude = points
        .iter()
        .all(|w| w.elevation.is_some())
        .then(|| points.iter().map(|w| w.elevation.unwrap_or(0.0)).collect());
    let origin = super::projection_origin(&lat_lon);
    Ok(Trace {
        file: file.into(),
        kind: "GPS trace",
        points: super::project_about(&lat_lon, origin),
        altitude,
        origin: Some(origin),
    })
}

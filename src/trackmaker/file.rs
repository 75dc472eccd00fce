//! A track file from a centre line or a GPS lap, as `vera-rig track` writes
//! it: the options checked, the trace read and built ([`super::build`]), the
//! altitude (the trace's, a survey's or flat), the header and the rows, and
//! the text read back as every command will read it (a track its own reader
//! refuses is never made). The command adds the figures and the text.

use super::{read::read_trace, BuildOptions, Built};
use crate::io::{InputError, Table};
use anyhow::{bail, Result};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What the command was asked.
#[derive(Debug, Clone)]
pub struct TrackSpec {
    pub file: PathBuf,
    pub out: Option<PathBuf>,
    pub smooth_m: f64,
    pub step_m: f64,
    pub straight_m: f64,
    /// A surveyed profile (`distance_m,altitude_m`) to use instead of the trace's altitude.
    pub altitude: Option<PathBuf>,
    /// A line for the header (the trace's origin, what it lacks).
    pub note: Option<String>,
    /// A header-less CSV trace's columns, in order.
    pub columns: Option<Vec<String>>,
}

/// A track file made, not yet written.
#[derive(Debug, Clone)]
pub struct TrackFile {
    pub built: Built,
    /// What the trace was (`centre line` or `GPS trace`).
    pub kind: &'static str,
    pub input: String,
    pub out: PathBuf,
    pub altitude: Vec<f64>,
    /// Where the altitude came from.
    pub altitude_note: String,
    /// Metres climbed over the lap (the sum of the rises).
    pub climb_m: f64,
    /// The file's text.
    pub csv: String,
    /// The text read back.
    pub track: crate::sim::track::Track,
}

/// A survey's altitude at each station, its distance scaled to the built lap.
fn survey_altitude(path: &Path, b: &Built) -> Result<(Vec<f64>, f64), InputError> {
    const COLS: &str = "distance_m,altitude_m";
    let t = Table::read(path, COLS)?;
    let (cd, ca) = (t.column("distance_m", COLS)?, t.column("altitude_m", COLS)?);
    let mut rows: Vec<(f64, f64)> = Vec::new();
    for r in &t.rows {
        let row = (
            t.within(r, cd, &crate::ranges::TRACK_DISTANCE_M)?,
            t.within(r, ca, &crate::ranges::ALTITUDE_M)?,
        );
        // The survey's own grade, as a track's rows are held to it.
        if let Some(&(d0, z0)) = rows.last() {
            let grade = (row.1 - z0) / (row.0 - d0);
            if row.0 > d0 && grade.abs() > crate::ranges::TRACK_GRADE_MAX {
                return Err(InputError::Rule {
                    file: t.file.clone(),
                    line: r.line as usize,
                    msg: format!(
                        "altitude {} m after {z0} m at distance {} m: a grade of {:+.0} % from the row before; expected at most {:.0} % (is the altitude mistyped?)",
                        row.1,
                        row.0,
                        grade * 100.0,
                        crate::ranges::TRACK_GRADE_MAX * 100.0
                    ),
                });
            }
        }
        rows.push(row);
    }
    if rows.len() < 2 || rows.windows(2).any(|w| w[1].0 <= w[0].0) {
        return Err(t.too_few("at least two rows with increasing distance_m"));
    }
    let survey_lap = rows.last().map_or(1.0, |r| r.0);
    let scale = survey_lap / b.lap_m;
    let at = |s: f64| {
        let x = (s * scale).clamp(rows[0].0, survey_lap);
        let k = rows.partition_point(|r| r.0 <= x).clamp(1, rows.len() - 1);
        let (a, c) = (rows[k - 1], rows[k]);
        a.1 + (x - a.0) / (c.0 - a.0) * (c.1 - a.1)
    };
    Ok((
        (0..b.xy.len()).map(|i| at(i as f64 * b.step_m)).collect(),
        scale,
    ))
}

/// The track file: a row every station, the last closing the lap.
fn track_csv(b: &Built, altitude: &[f64], header: &str, straight_m: f64) -> String {
    let mut s = crate::io::comment_lines(header);
    s.push_str("distance_m,altitude_m,radius_m,bank_deg,x_m,y_m");
    if b.curvature_se.is_some() {
        s.push_str(",curvature_se");
    }
    s.push('\n');
    let n = altitude.len();
    for i in 0..=n {
        let k = i % n;
        let _ = write!(
            s,
            "{:.2},{:.3},{:.1},0,{:.2},{:.2}",
            if i == n { b.lap_m } else { i as f64 * b.step_m },
            altitude[k],
            b.radius_m(k, straight_m),
            b.xy[k][0],
            b.xy[k][1]
        );
        if let Some(se) = &b.curvature_se {
            let _ = write!(s, ",{:.3e}", se[k]);
        }
        s.push('\n');
    }
    s
}

/// Make the track file `spec` asks for.
pub fn make_track_file(spec: &TrackSpec) -> Result<TrackFile> {
    // A note is a comment: none of its lines may read as a directive of the track file.
    if let Some(note) = &spec.note {
        for line in note.lines() {
            let bare = line.trim().trim_start_matches('#').trim();
            if let Some(key) = ["rules:", "origin:"].iter().find(|k| bare.starts_with(**k)) {
                bail!(
                    "--note: the line `{}` would be read as the track file's `# {key}` directive; reword it (e.g. `note: {}`)",
                    line.trim(),
                    bare
                );
            }
        }
    }
    if !(0.5..=50.0).contains(&spec.step_m) {
        bail!(
            "--step {}: expected a row spacing between 0.5 and 50 m",
            spec.step_m
        );
    }
    if !(0.0..=500.0).contains(&spec.smooth_m) {
        bail!(
            "--smooth {}: expected a smoothing length between 0 and 500 m",
            spec.smooth_m
        );
    }
    if !(10.0..=1e6).contains(&spec.straight_m) {
        bail!(
            "--straight-m {}: expected a radius between 10 m and 1000 km",
            spec.straight_m
        );
    }
    let trace = read_trace(&spec.file, spec.columns.as_deref())?;
    let input = spec.file.display().to_string();
    let o = BuildOptions {
        step_m: spec.step_m,
        smooth_m: spec.smooth_m,
        straight_m: spec.straight_m,
    };
    let b = super::build(&trace.points, trace.altitude.as_deref(), &o, &input)?;
    let (altitude, altitude_note) = match (&spec.altitude, &b.altitude) {
        (Some(p), _) => {
            let (a, scale) = survey_altitude(p, &b)?;
            let note = format!(
                "survey {} (its distance scaled by {:.4} to this lap)",
                p.display(),
                scale
            );
            (a, note)
        }
        (None, Some(a)) => (
            a.clone(),
            format!(
                "the trace's, smoothed over {:.0} m (GPS altitude is noisy: prefer a survey, --altitude FILE)",
                spec.smooth_m
            ),
        ),
        (None, None) => (vec![0.0; b.xy.len()], "none in the trace: flat (altitude 0)".into()),
    };
    let climb_m: f64 = (0..altitude.len())
        .map(|i| (altitude[(i + 1) % altitude.len()] - altitude[i]).max(0.0))
        .sum();
    let out = spec.out.clone().unwrap_or_else(|| {
        let stem = spec
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "track".into());
        PathBuf::from(format!("data/tracks/{stem}.csv"))
    });
    let header = format!(
        "BUILT by `vera-rig track {input}` from a {kind}: lap {lap:.1} m, rows every {step:.3} m, smoothed over {smooth:.0} m\n\
         (periodic Whittaker smoother), signed radius from the smoothed heading (+ left; 0 where above {straight:.0} m).\n\
         Altitude: {altitude_note}. Banking 0 everywhere: the trace has none.\n\
         radius_m of a row holds from that row to the next. The last row closes the lap.\n\
         x_m, y_m: the station in the trace's plane, for matching a GPS log onto the lap.{origin}{se}{note}",
        se = if b.curvature_se.is_some() {
            format!("\ncurvature_se: the standard error of the station's curvature (1/m) from the scatter of the trace's {} laps", b.laps)
        } else {
            String::new()
        },
        origin = trace
            .origin
            .map(|o| format!("\nThey are metres east and north of this origin (equirectangular projection):\norigin: lat_deg={:.7}, lon_deg={:.7}", o[0], o[1]))
            .unwrap_or_default(),
        note = spec.note.as_ref().map(|n| format!("\n{n}")).unwrap_or_default(),
        kind = trace.kind,
        lap = b.lap_m,
        step = b.step_m,
        smooth = spec.smooth_m,
        straight = spec.straight_m,
    );
    let csv = track_csv(&b, &altitude, &header, spec.straight_m);
    // Read back as every command will read it: a track that its own reader
    // refuses (a radius below 1 m, an altitude out of range) is not written.
    let track = crate::io::parse_track(&out, &csv).map_err(|e| {
        // A survey squeezed onto a shorter lap steepens by its scale.
        let survey = spec
            .altitude
            .as_ref()
            .map(|p| {
                format!(
                    " (its altitude from the survey {}, {altitude_note})",
                    p.display()
                )
            })
            .unwrap_or_default();
        anyhow::anyhow!(
            "the track built from {input}{survey} would not be readable, so it is not written: {e}"
        )
    })?;
    Ok(TrackFile {
        built: b,
        kind: trace.kind,
        input,
        out,
        altitude,
        altitude_note,
        climb_m,
        csv,
        track,
    })
}

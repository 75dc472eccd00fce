//! `vera-rig track FILE [--out PATH] [--smooth M] [--step M] [--altitude FILE]`:
//! the contract's track file from a centre line or a GPS lap
//! (`crate::trackmaker`), with the lap's figures: length, total heading
//! change, tightest radius, climb.

use super::context::display;
use super::Output;
use crate::render::plot::Figure;
pub use crate::trackmaker::file::TrackSpec;
use crate::trackmaker::file::{make_track_file, TrackFile};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// `track --json`.
#[derive(Debug, Serialize)]
pub struct TrackResult {
    pub command: &'static str,
    pub input: String,
    pub kind: &'static str,
    pub out: String,
    pub lap_m: f64,
    pub step_m: f64,
    pub smooth_m: f64,
    pub points: usize,
    pub turn_deg: f64,
    pub tightest_radius_m: f64,
    /// Metres climbed over the lap (the sum of the rises).
    pub climb_m: f64,
    /// Where the altitude came from: `survey FILE`, `trace (smoothed)` or `none (flat)`.
    pub altitude: String,
}

/// Build the track file, with its figures and text.
pub fn run(spec: &TrackSpec) -> Result<Output> {
    let f = make_track_file(spec)?;
    let TrackFile {
        built: b,
        kind,
        input,
        out,
        altitude,
        altitude_note,
        climb_m,
        csv,
        ..
    } = f;
    let result = TrackResult {
        command: "track",
        input: input.clone(),
        kind,
        out: display(&out),
        lap_m: b.lap_m,
        step_m: b.step_m,
        smooth_m: spec.smooth_m,
        points: b.points_in,
        turn_deg: b.turn_deg,
        tightest_radius_m: b.tightest_radius_m(),
        climb_m,
        altitude: altitude_note.clone(),
    };
    let text = format!(
        "Track from {input} ({kind}, {points} points on the lap): {lap:.1} m per lap, heading {turn:+.1}° over the lap,\n  tightest radius {tight:.1} m, climb {climb:.2} m per lap; rows every {step:.2} m, smoothed over {smooth:.0} m\n  altitude: {altitude_note}; banking 0\n  written to {out} (check it with `vera-rig simulate --track {out}`)\n",
        kind = kind,
        points = b.points_in,
        lap = b.lap_m,
        turn = b.turn_deg,
        tight = result.tightest_radius_m,
        climb = climb_m,
        step = b.step_m,
        smooth = spec.smooth_m,
        out = display(&out),
    );
    let figures = vec![
        (
            "track-map.svg".to_string(),
            Figure::TrackMap {
                xy: b.xy.clone(),
                curvature: b.curvature.clone(),
            },
        ),
        (
            "track-altitude.svg".to_string(),
            Figure::TrackAltitude {
                step_m: b.step_m,
                altitude: altitude.clone(),
            },
        ),
    ];
    let mut output = Output::new(&result, text)?.with_figures(figures);
    // A bare name is a file here, not in the reports directory.
    let written = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => out.clone(),
        _ => Path::new(".").join(&out),
    };
    output.files.push((written.display().to_string(), csv));
    Ok(output)
}

//! A built track (`vera-rig track`): the lap drawn in the plane, coloured by
//! curvature, and its altitude profile.

use super::{canvas, range, Frame, PlotResult};
use plotters::prelude::*;
use std::path::Path;

/// The colour of curvature `k` on a scale from 0 (blue, straight) to
/// `k_max` (red, the tightest turn).
fn curvature_colour(k: f64, k_max: f64) -> RGBColor {
    let u = if k_max > 0.0 {
        (k.abs() / k_max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mix = |a: u8, b: u8| (a as f64 + u * (b as f64 - a as f64)).round() as u8;
    RGBColor(mix(31, 214), mix(119, 39), mix(180, 40))
}

/// The lap in the plane at equal scale on both axes, each station coloured
/// by its curvature, the start marked.
pub(crate) fn track_map(xy: &[[f64; 2]], curvature: &[f64], path: &Path) -> PlotResult {
    let root = canvas(path, (800, 800))?;
    let (x0, x1) = range(xy.iter().map(|p| p[0]), 0.05);
    let (y0, y1) = range(xy.iter().map(|p| p[1]), 0.05);
    // Equal scale: both axes span the larger extent.
    let half = 0.5 * (x1 - x0).max(y1 - y0);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let k_max = curvature.iter().fold(0.0f64, |m, k| m.max(k.abs()));
    let caption = format!(
        "The lap, coloured by curvature: blue straight → red the tightest (R = {:.0} m); ● the start",
        1.0 / k_max
    );
    let mut chart =
        Frame::FIGURE
            .font(15)
            .on(&root, caption, cx - half..cx + half, cy - half..cy + half)?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .draw()?;
    let n = xy.len();
    for i in 0..n {
        let (a, b) = (xy[i], xy[(i + 1) % n]);
        chart.draw_series(LineSeries::new(
            [(a[0], a[1]), (b[0], b[1])],
            curvature_colour(curvature[i], k_max).stroke_width(4),
        ))?;
    }
    if let Some(s) = xy.first() {
        chart.draw_series([Circle::new((s[0], s[1]), 6, BLACK.filled())])?;
    }
    Ok(root.present()?)
}

/// Altitude against lap distance.
pub(crate) fn track_altitude(step_m: f64, altitude: &[f64], path: &Path) -> PlotResult {
    let root = canvas(path, (900, 400))?;
    let pts: Vec<(f64, f64)> = altitude
        .iter()
        .enumerate()
        .map(|(i, a)| (i as f64 * step_m, *a))
        .collect();
    let (x0, x1) = range(pts.iter().map(|p| p.0), 0.01);
    let (y0, y1) = range(pts.iter().map(|p| p.1), 0.1);
    let mut chart = Frame::FIGURE
        .font(16)
        .on(&root, "Altitude along the lap", x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("lap distance [m]")
        .y_desc("altitude [m]")
        .draw()?;
    chart.draw_series(LineSeries::new(pts, super::PALETTE[0].stroke_width(2)))?;
    Ok(root.present()?)
}

/// The lap as points every `step` m: the track's plane where it has one,
/// else its heading integrated (midpoint rule) from (0, 0) heading +x, the
/// gap between its end and its start (a typed track whose radii do not
/// quite close) spread linearly along the lap so that the drawing closes.
pub fn lap_points(track: &crate::sim::track::Track, step: f64) -> Vec<(f64, [f64; 2])> {
    let n = (track.lap_m / step).ceil().max(2.0) as usize;
    let h = track.lap_m / n as f64;
    if track.plane.is_some() {
        return (0..=n)
            .filter_map(|k| {
                let d = (k as f64 * h).min(track.lap_m);
                Some((d, track.plane_point(d)?))
            })
            .collect();
    }
    let mut out = integrated_heading(track, n);
    let gap = out[n].1;
    for (k, (_, q)) in out.iter_mut().enumerate() {
        let u = k as f64 / n as f64;
        *q = [q[0] - u * gap[0], q[1] - u * gap[1]];
    }
    out
}

/// The lap from its heading in `n` equal steps (midpoint rule), from (0, 0),
/// not closed: n + 1 points (distance, point).
fn integrated_heading(track: &crate::sim::track::Track, n: usize) -> Vec<(f64, [f64; 2])> {
    let h = track.lap_m / n as f64;
    let mut p = [0.0, 0.0];
    let mut out = vec![(0.0, p)];
    let mut hint = 0;
    for k in 0..n {
        let mid = track.at((k as f64 + 0.5) * h, hint);
        hint = mid.segment;
        p = [
            p[0] + h * mid.heading_rad.cos(),
            p[1] + h * mid.heading_rad.sin(),
        ];
        out.push(((k + 1) as f64 * h, p));
    }
    out
}

/// How far the lap drawn from a typed track's heading (5 m steps) ends from
/// its start, m (0 for a track in a plane).
pub fn closure_gap_m(track: &crate::sim::track::Track) -> f64 {
    if track.plane.is_some() {
        return 0.0;
    }
    let n = (track.lap_m / 5.0).ceil().max(2.0) as usize;
    let end = integrated_heading(track, n)[n].1;
    end[0].hypot(end[1])
}

/// Per station of `points`: the race's mean speed there (km/h) and the
/// fraction of its distance there with the engine on. Each sample interval
/// of the history counts at its midpoint's station, weighted by its length;
/// a station no midpoint fell in takes the one before.
fn speed_and_burn(
    points: &[(f64, [f64; 2])],
    lap_m: f64,
    history: &[crate::sim::race::Sample],
) -> Vec<(f64, f64)> {
    let n = points.len().saturating_sub(1).max(1);
    // (Σ length·speed, Σ length with the engine on, Σ length) per station.
    let mut sum = vec![(0.0, 0.0, 0.0); n];
    for w in history.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let mid = 0.5 * (a.distance_m + b.distance_m);
        let k = ((mid.rem_euclid(lap_m) / lap_m * n as f64) as usize).min(n - 1);
        let len = (b.distance_m - a.distance_m).max(0.0);
        sum[k].0 += len * 0.5 * (a.speed_kmh + b.speed_kmh);
        sum[k].1 += if a.engine { len } else { 0.0 };
        sum[k].2 += len;
    }
    let mut out: Vec<(f64, f64)> = sum
        .iter()
        .map(|s| {
            if s.2 > 0.0 {
                (s.0 / s.2, s.1 / s.2)
            } else {
                (f64::NAN, 0.0)
            }
        })
        .collect();
    for k in 0..2 * n {
        let (here, before) = (k % n, (k + n - 1) % n);
        if !out[here].0.is_finite() {
            out[here] = out[before];
        }
    }
    out
}

/// The lap's points every 5 m with their lap position: the plane (or the
/// heading's integral), or, `unrolled`, altitude against lap position.
fn map_points(track: &crate::sim::track::Track, unrolled: bool) -> Vec<(f64, [f64; 2])> {
    if !unrolled {
        return lap_points(track, 5.0);
    }
    let mut hint = 0;
    (0..=(track.lap_m / 5.0).ceil() as usize)
        .map(|k| {
            let d = (k as f64 * 5.0).min(track.lap_m);
            let p = track.at(d.min(track.lap_m - 1e-9), hint);
            hint = p.segment;
            (d, [d, p.altitude_m])
        })
        .collect()
}

/// The colour scale of the mean speeds, whole km/h ((0, 1) without any).
fn speed_scale(stats: &[(f64, f64)]) -> (f64, f64) {
    let (lo, hi) = stats
        .iter()
        .map(|s| s.0)
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo.is_finite() {
        (lo.floor(), hi.ceil())
    } else {
        (0.0, 1.0)
    }
}

/// What the map is drawn from, for its corner note.
fn drawn_from(track: &crate::sim::track::Track, unrolled: bool) -> String {
    if unrolled {
        "the track file has no curve radii: the lap unrolled".to_string()
    } else if track.plane.is_some() {
        "drawn from the track's plane".to_string()
    } else {
        format!(
            "drawn from the track's heading; its {:.0} m gap at the start spread over the lap",
            closure_gap_m(track)
        )
    }
}

/// The lap on a map, coloured by the race's mean speed at each place (a
/// colour bar in km/h), the stretches where the engine runs on most passes
/// drawn under a wide dark band; the start marked.
pub(crate) fn race_map(
    track: &crate::sim::track::Track,
    history: &[crate::sim::race::Sample],
    title: &str,
    path: &Path,
) -> PlotResult {
    // A typed track that turns less than half a circle (Nogaro's survey has
    // no radii) has no shape to draw: its lap is unrolled, altitude against
    // lap position, on axes of their own scales.
    let d = &track.distance_m;
    let turn: f64 = (0..d.len() - 1)
        .map(|i| (d[i + 1] - d[i]) * track.curvature(i))
        .sum();
    let unrolled = track.plane.is_none() && turn.abs() < std::f64::consts::PI;
    let (size, split) = if unrolled {
        ((1100, 500), 970)
    } else {
        ((900, 760), 770)
    };
    let root = canvas(path, size)?;
    let (map_area, bar_area) = root.split_horizontally(split);
    let points = map_points(track, unrolled);
    let stats = speed_and_burn(&points, track.lap_m, history);
    let (x0, x1) = range(points.iter().map(|p| p.1[0]), 0.02);
    let (y0, y1) = range(points.iter().map(|p| p.1[1]), 0.1);
    // A map at equal scale: both axes span the larger extent.
    let half = 0.5 * (x1 - x0).max(y1 - y0) * 1.04;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (xr, yr) = if unrolled {
        (x0..x1, y0..y1)
    } else {
        (cx - half..cx + half, cy - half..cy + half)
    };
    let (v_lo, v_hi) = speed_scale(&stats);
    let drawn_from = drawn_from(track, unrolled);
    let caption = format!("{title}: mean speed; grey under it: engine on (darker: more passes)");
    let mut chart = Frame::FIGURE
        .font(17)
        .on(&map_area, caption, xr.clone(), yr.clone())?;
    let (x_desc, y_desc) = if unrolled {
        ("lap position [m]", "altitude [m]")
    } else {
        ("x [m]", "y [m]")
    };
    chart
        .configure_mesh()
        .max_light_lines(0)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()?;
    let seg = |k: usize| {
        let (a, b) = (points[k].1, points[k + 1].1);
        [(a[0], a[1]), (b[0], b[1])]
    };
    let n = stats.len();
    // The engine's share, in steps of a fifth, each run of stations of one
    // step drawn as one line (no seams between segments).
    let level = |k: usize| (stats[k].1 * 5.0).round() as u8;
    let mut k = 0;
    while k < n {
        let l = level(k);
        let start = k;
        while k < n && level(k) == l {
            k += 1;
        }
        if l > 0 {
            let grey = 200 - 35 * l.min(5);
            let line: Vec<(f64, f64)> = (start..=k.min(n))
                .map(|i| (points[i].1[0], points[i].1[1]))
                .collect();
            chart.draw_series(LineSeries::new(
                line,
                RGBColor(grey, grey, grey).stroke_width(16),
            ))?;
        }
    }
    for (k, st) in stats.iter().enumerate() {
        let u = (st.0 - v_lo) / (v_hi - v_lo).max(1e-9);
        chart.draw_series(LineSeries::new(seg(k), super::viridis(u).stroke_width(6)))?;
    }
    let s = points[0].1;
    chart.draw_series([Circle::new((s[0], s[1]), 7, RED.filled())])?;
    let corner = (
        xr.start + 0.02 * (xr.end - xr.start),
        yr.start + 0.04 * (yr.end - yr.start),
    );
    chart.draw_series([Text::new(
        format!("● start · {drawn_from}"),
        corner,
        ("sans-serif", 13),
    )])?;
    super::colour_bar(&bar_area, v_lo, v_hi, "mean speed [km/h]", super::viridis)?;
    Ok(root.present()?)
}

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

//! The race diagnosis's figures: the measured speed beside the free
//! replays, and the residual against lap position.

use super::{canvas, legend, range, Frame, PlotResult, PALETTE};
use plotters::prelude::*;
use std::path::Path;

/// Run diagnosis: measured speed against aligned distance, with the free
/// replays of the sheet's model and of the extended one.
pub(crate) fn diagnose_speed(
    log: &crate::io::measurements::RunLog,
    al: &crate::diagnose::run::Alignment,
    before: &crate::diagnose::replay::Replay,
    after: &crate::diagnose::replay::Replay,
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (1100, 500))?;
    let x_max = al.x.last().copied().unwrap_or(1.0) / 1000.0;
    let (y0, y1) = range(log.speed_mps.iter().map(|v| v * 3.6), 0.05);
    let mut chart = Frame::FIGURE.font(16).on(
        &root,
        "Measured speed and free replays (each lap from its logged start, logged engine schedule)",
        0f64..x_max,
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("aligned distance [km]")
        .y_desc("km/h")
        .draw()?;
    let series: [(&str, Vec<f64>, RGBColor); 3] = [
        (
            "measured",
            log.speed_mps.iter().map(|v| v * 3.6).collect(),
            BLACK,
        ),
        ("sheet's model", before.speed_kmh.clone(), PALETTE[0]),
        (
            "with the found effects",
            after.speed_kmh.clone(),
            PALETTE[3],
        ),
    ];
    for (name, ys, color) in series {
        chart
            .draw_series(LineSeries::new(
                al.x.iter().zip(&ys).map(|(x, y)| (x / 1000.0, *y)),
                color.stroke_width(1),
            ))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(root.present()?)
}

/// Run diagnosis: the residual force of the sheet's model against lap position.
pub(crate) fn diagnose_residual(pts: &[(f64, f64)], path: &Path) -> PlotResult {
    let root = canvas(path, (900, 450))?;
    let (x0, x1) = range(pts.iter().map(|p| p.0), 0.02);
    let (y0, y1) = range(pts.iter().map(|p| p.1).chain([0.0]), 0.1);
    let mut chart = Frame::FIGURE.font(16).on(
        &root,
        "Logged minus modelled speed of the sheet's model, by lap position (mean per 100 m)",
        x0..x1,
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("lap position [m]")
        .y_desc("speed residual [km/h]")
        .draw()?;
    chart.draw_series(LineSeries::new(pts.iter().copied(), RED.stroke_width(2)))?;
    chart.draw_series(pts.iter().map(|p| Circle::new(*p, 3, RED.filled())))?;
    chart.draw_series(LineSeries::new(
        [(x0, 0.0), (x1, 0.0)],
        BLACK.stroke_width(1),
    ))?;
    Ok(root.present()?)
}

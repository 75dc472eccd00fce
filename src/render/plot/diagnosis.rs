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

/// Run diagnosis lap by lap: per lap (up to 12), the measured speed and the
/// two free replays against lap position, each panel with its laps' rms.
pub(crate) fn diagnose_laps(
    log: &crate::io::measurements::RunLog,
    al: &crate::diagnose::run::Alignment,
    before: &crate::diagnose::replay::Replay,
    after: &crate::diagnose::replay::Replay,
    lap_m: f64,
    path: &Path,
) -> PlotResult {
    let laps = al.laps.clamp(1, 12);
    let cols = laps.min(4);
    let rows = laps.div_ceil(cols);
    let root = canvas(path, (1300, 60 + 300 * rows as u32))?;
    let root = root.titled(
        "Lap by lap: measured speed (black), the sheet's model (blue), with the found effects (red); free replays",
        ("sans-serif", 18),
    )?;
    let panels = root.split_evenly((rows, cols));
    let (y0, y1) = range(
        log.speed_mps.iter().map(|v| v * 3.6).filter(|v| *v > 3.0),
        0.05,
    );
    for (lap, area) in panels.iter().enumerate().take(laps) {
        let idx: Vec<usize> = (0..log.t_s.len())
            .filter(|&i| al.lap_of[i] == lap)
            .collect();
        let rms = |r: &crate::diagnose::replay::Replay| r.per_lap_rmse_kmh.get(lap).copied();
        let caption = match (rms(before), rms(after)) {
            (Some(b), Some(a)) => format!("lap {}: rms {b:.2} → {a:.2} km/h", lap + 1),
            _ => format!("lap {}", lap + 1),
        };
        let mut chart = Frame::PANEL
            .font(14)
            .y_area(50)
            .on(area, caption, 0f64..lap_m, y0..y1)?;
        chart
            .configure_mesh()
            .x_labels(4)
            .y_labels(5)
            .x_desc("lap position [m]")
            .y_desc("speed [km/h]")
            .draw()?;
        let series: [(&[f64], f64, RGBColor); 3] = [
            (&log.speed_mps, 3.6, BLACK),
            (&before.speed_kmh, 1.0, PALETTE[0]),
            (&after.speed_kmh, 1.0, PALETTE[3]),
        ];
        for (ys, scale, colour) in series {
            chart.draw_series(LineSeries::new(
                idx.iter()
                    .filter(|&&i| i < ys.len())
                    .map(|&i| (al.x[i] - lap as f64 * lap_m, ys[i] * scale)),
                colour.stroke_width(1),
            ))?;
        }
    }
    Ok(root.present()?)
}

/// Run diagnosis: where on the lap the sheet's model misses force (binned
/// means ± 95 %), with the found effects' own force drawn over it.
pub(crate) fn diagnose_where(
    w: &crate::diagnose::replay::WhereOnTheLap,
    effects: &str,
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (1000, 480))?;
    let (x0, x1) = range(w.residual_n.iter().map(|p| p.0), 0.02);
    let (y0, y1) = range(
        w.residual_n
            .iter()
            .flat_map(|p| [p.1 - p.2, p.1 + p.2])
            .chain(w.signature_n.iter().map(|p| p.1))
            .chain([0.0]),
        0.08,
    );
    let caption = format!(
        "Where the sheet's model misses force: residual per {:.0} m of lap (± 95 %) and {effects}",
        w.bin_m
    );
    let mut chart = Frame::FIGURE.font(15).on(&root, caption, x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("lap position [m]")
        .y_desc("missing resisting force [N]")
        .draw()?;
    chart.draw_series(LineSeries::new(
        [(x0, 0.0), (x1, 0.0)],
        BLACK.stroke_width(1),
    ))?;
    let c = PALETTE[0];
    let cap = 0.004 * (x1 - x0);
    for &(x, m, h) in &w.residual_n {
        chart.draw_series([
            PathElement::new([(x, m - h), (x, m + h)], c.mix(0.7).stroke_width(1)),
            PathElement::new(
                [(x - cap, m - h), (x + cap, m - h)],
                c.mix(0.7).stroke_width(1),
            ),
            PathElement::new(
                [(x - cap, m + h), (x + cap, m + h)],
                c.mix(0.7).stroke_width(1),
            ),
        ])?;
    }
    chart
        .draw_series(
            w.residual_n
                .iter()
                .map(|p| Circle::new((p.0, p.1), 3, c.filled())),
        )?
        .label("logged: m_eff·(a_model − Δv/Δt), mean per bin")
        .legend(move |(x, y)| Circle::new((x + 7, y), 3, c.filled()));
    chart
        .draw_series(LineSeries::new(
            w.signature_n.iter().copied(),
            RED.stroke_width(2),
        ))?
        .label(format!("{effects}: the extended model's extra force"))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], RED.stroke_width(2)));
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(root.present()?)
}

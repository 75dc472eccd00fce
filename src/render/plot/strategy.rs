//! The strategy search's figures: the (on, off) grid, the DP schedule's
//! speed beside the best band's, and the uncertainty's tornado.

use super::{canvas, legend, range, Frame, PlotResult, PALETTE};
use plotters::prelude::*;
use std::path::Path;

/// Grid search: km/L over the (on, off) plane for the plain bands; runs below
/// 30 km/h mean speed are grey, the best admissible run is marked.
pub(crate) fn optimize_grid(
    bands: &[crate::optimize::Evaluated],
    best: Option<&crate::optimize::Evaluated>,
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (900, 650))?;
    let on: Vec<f64> = bands.iter().map(|b| b.strategy.band().0).collect();
    let off: Vec<f64> = bands.iter().map(|b| b.strategy.band().1).collect();
    let (x0, x1) = range(on.iter().copied(), 0.03);
    let (y0, y1) = range(off.iter().copied(), 0.03);
    let valid: Vec<f64> = bands
        .iter()
        .filter(|b| b.valid)
        .map(|b| b.km_per_l)
        .collect();
    let (k0, k1) = valid
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let mut chart = Frame::FIGURE.font(16).on(
        &root,
        "km/L over the (on, off) plane, band strategy (grey: mean speed below 30 km/h)",
        x0..x1,
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("engine on below [km/h]")
        .y_desc("engine off above [km/h]")
        .draw()?;
    let half = 0.25;
    chart.draw_series(bands.iter().map(|b| {
        let (x, y) = b.strategy.band();
        let color = if !b.valid {
            RGBColor(210, 210, 210)
        } else {
            let t = if k1 > k0 {
                (b.km_per_l - k0) / (k1 - k0)
            } else {
                1.0
            };
            RGBColor(
                (255.0 * (1.0 - t)) as u8,
                (180.0 * t + 40.0) as u8,
                (120.0 * t) as u8,
            )
        };
        Rectangle::new([(x - half, y - half), (x + half, y + half)], color.filled())
    }))?;
    if let Some(b) = best {
        let (x, y) = b.strategy.band();
        chart
            .draw_series([Circle::new((x, y), 8, BLACK.stroke_width(2))])?
            .label(format!(
                "best admissible: {} ({:.0} km/L, {:.2} km/h)",
                crate::render::text::strategy_label(&b.strategy),
                b.km_per_l,
                b.mean_speed_kmh
            ))
            .legend(|(x, y)| Circle::new((x + 7, y), 6, BLACK.stroke_width(2)));
        legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    }
    let _ = (k0, k1);
    Ok(root.present()?)
}

/// Dynamic programming: the optimal schedule's speed against distance beside the best band's.
pub(crate) fn dp_speed(
    dp: &crate::sim::race::RaceResult,
    band: &crate::sim::race::RaceResult,
    band_label: &str,
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (1100, 450))?;
    let x_max = dp.distance_m.max(band.distance_m) / 1000.0;
    let (y0, y1) = range(
        dp.history
            .iter()
            .chain(band.history.iter())
            .map(|h| h.speed_kmh)
            .filter(|v| *v > 5.0),
        0.05,
    );
    let mut chart = Frame::FIGURE.font(16).on(
        &root,
        "Speed: the optimal on/off schedule (dynamic programming) beside the best grid strategy",
        0f64..x_max,
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("distance [km]")
        .y_desc("km/h")
        .draw()?;
    for (name, r, color) in [
        (
            format!("dp: {:.0} km/L, {:.2} km/h", dp.km_per_l, dp.mean_speed_kmh),
            dp,
            PALETTE[3],
        ),
        (
            format!(
                "{band_label}: {:.0} km/L, {:.2} km/h",
                band.km_per_l, band.mean_speed_kmh
            ),
            band,
            PALETTE[0],
        ),
    ] {
        chart
            .draw_series(LineSeries::new(
                r.history
                    .iter()
                    .map(|h| (h.distance_m / 1000.0, h.speed_kmh)),
                color.stroke_width(1),
            ))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(root.present()?)
}

/// Tornado chart: each parameter's share of the km/L variance.
pub(crate) fn tornado(shares: &[crate::uncertainty::Share], path: &Path) -> PlotResult {
    let shown: Vec<&crate::uncertainty::Share> =
        shares.iter().filter(|s| s.share > 0.001).take(15).collect();
    let n = shown.len().max(1);
    let root = canvas(path, (900, 120 + 30 * n as u32))?;
    let top = shown.iter().map(|s| s.share).fold(0.0, f64::max).max(1e-9) * 1.1;
    let mut chart = Frame::FIGURE.font(18).y_area(220).on(
        &root,
        "Share of the km/L variance per parameter",
        0f64..top * 100.0,
        -0.5f64..(n as f64 - 0.5),
    )?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(n)
        .y_label_formatter(&|v| {
            let k = v.round();
            if (v - k).abs() < 0.05 && k >= 0.0 {
                shown
                    .get(n - 1 - k as usize)
                    .map(|s| s.key.clone())
                    .unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_desc("% of the variance")
        .draw()?;
    chart.draw_series(shown.iter().enumerate().map(|(i, s)| {
        let y = (n - 1 - i) as f64;
        Rectangle::new(
            [(0.0, y - 0.35), (s.share * 100.0, y + 0.35)],
            PALETTE[0].filled(),
        )
    }))?;
    Ok(root.present()?)
}

//! The strategy search's figures: the (on, off) grid, the DP schedule's
//! speed beside the best band's, and the uncertainty's tornado.

use super::{canvas, legend, range, Frame, PlotResult, PALETTE};
use plotters::prelude::*;
use std::path::Path;

/// The finish distance of a strategy, m (0 for a plain band).
fn finish_of(s: &crate::sim::race::Strategy) -> f64 {
    match *s {
        crate::sim::race::Strategy::Finish { finish_m, .. } => finish_m,
        _ => 0.0,
    }
}

/// Grid search: km/L over the (on, off) plane, one panel per finish
/// distance (0: the plain band), on one viridis scale with its colour bar.
/// Cells below the admissible mean speed are grey (dark: below the rule,
/// light: within the margin); the admissible region's edge is drawn as a
/// black line; the best admissible cell is ringed, and named above the panels.
pub(crate) fn optimize_grid(
    bands: &[crate::optimize::Evaluated],
    best: Option<&crate::optimize::Evaluated>,
    path: &Path,
) -> PlotResult {
    let mut finishes: Vec<f64> = bands.iter().map(|b| finish_of(&b.strategy)).collect();
    finishes.sort_by(f64::total_cmp);
    finishes.dedup();
    let cols = finishes.len().clamp(1, 3);
    let rows = finishes.len().div_ceil(cols).max(1);
    let root = canvas(path, (1250, 120 + 420 * rows as u32))?;
    let unit = bands.first().map_or("km/L", |b| b.unit());
    let title = match best {
        Some(b) => format!(
            "{unit} of each strategy on the grid; best admissible (ringed): {}, {:.0} {unit} at {:.2} km/h",
            crate::render::text::strategy_label(&b.strategy),
            b.economy,
            b.mean_speed_kmh
        ),
        None => format!("{unit} of each strategy on the grid (none admissible)"),
    };
    let root = root.titled(&title, ("sans-serif", 19))?;
    let (body, bar) = root.split_horizontally(1110);
    let panels = body.split_evenly((rows, cols));
    let on: Vec<f64> = bands.iter().map(|b| b.strategy.band().0).collect();
    let off: Vec<f64> = bands.iter().map(|b| b.strategy.band().1).collect();
    let step = grid_step(&on);
    let half = 0.5 * step;
    let (x0, x1) = range(on.iter().copied(), 0.0);
    let (y0, y1) = range(off.iter().copied(), 0.0);
    let (x0, x1, y0, y1) = (x0 - half, x1 + half, y0 - half, y1 + half);
    let (k0, k1) = admissible_scale(bands);
    for (f, area) in finishes.iter().zip(panels.iter()) {
        let cells: Vec<&crate::optimize::Evaluated> = bands
            .iter()
            .filter(|b| finish_of(&b.strategy) == *f)
            .collect();
        let caption = if *f == 0.0 {
            "band: no finish rule".to_string()
        } else {
            format!("finish: no start in the last {f:.0} m")
        };
        let mut chart = Frame::PANEL.font(15).on(area, caption, x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("engine on below [km/h]")
            .y_desc("engine off above [km/h]")
            .draw()?;
        chart.draw_series(cells.iter().map(|b| {
            let (x, y) = b.strategy.band();
            let colour = if b.admissible {
                super::viridis((b.economy - k0) / (k1 - k0))
            } else if b.valid {
                RGBColor(215, 215, 215)
            } else {
                RGBColor(165, 165, 165)
            };
            Rectangle::new(
                [(x - half, y - half), (x + half, y + half)],
                colour.filled(),
            )
        }))?;
        // The admissible region's edge: every cell side between an admissible
        // cell and one that is not (or no cell).
        let admissible = |x: f64, y: f64| {
            cells.iter().any(|b| {
                let (u, v) = b.strategy.band();
                b.admissible && (u - x).abs() < 1e-6 && (v - y).abs() < 1e-6
            })
        };
        for b in cells.iter().filter(|b| b.admissible) {
            let (x, y) = b.strategy.band();
            for (dx, dy) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                if admissible(x + dx * step, y + dy * step) {
                    continue;
                }
                let side = if dx != 0.0 {
                    [(x + dx * half, y - half), (x + dx * half, y + half)]
                } else {
                    [(x - half, y + dy * half), (x + half, y + dy * half)]
                };
                chart.draw_series([PathElement::new(side, BLACK.stroke_width(2))])?;
            }
        }
        if let Some(b) = best.filter(|b| finish_of(&b.strategy) == *f) {
            let (x, y) = b.strategy.band();
            chart.draw_series([Circle::new((x, y), 9, RED.stroke_width(3))])?;
        }
    }
    grid_key(&bar, (k0, k1), unit)?;
    Ok(root.present()?)
}

/// The grid's step: the least spacing of its distinct on speeds (1 with one).
fn grid_step(on: &[f64]) -> f64 {
    let mut distinct = on.to_vec();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let step = distinct
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if step.is_finite() {
        step
    } else {
        1.0
    }
}

/// The colour scale of the admissible cells' economy ((0, 1) without any).
fn admissible_scale(bands: &[crate::optimize::Evaluated]) -> (f64, f64) {
    let (k0, k1) = bands
        .iter()
        .filter(|b| b.admissible)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), b| {
            (a.min(b.economy), c.max(b.economy))
        });
    if k0.is_finite() {
        (k0, k1.max(k0 + 1.0))
    } else {
        (0.0, 1.0)
    }
}

/// The grid's colour bar and its key for the cells that are not admissible.
fn grid_key(bar: &super::Area, (k0, k1): (f64, f64), unit: &str) -> PlotResult {
    let (bar, key) = bar.split_vertically(bar.dim_in_pixel().1 - 70);
    super::colour_bar(
        &bar,
        k0,
        k1,
        &format!("{unit} (admissible cells)"),
        super::viridis,
    )?;
    for (i, (grey, text)) in [(215u8, "within the margin"), (165u8, "below the rule")]
        .iter()
        .enumerate()
    {
        let y = 10 + 28 * i as i32;
        key.draw(&Rectangle::new(
            [(8, y), (26, y + 18)],
            RGBColor(*grey, *grey, *grey).filled(),
        ))?;
        key.draw(&Text::new(*text, (30, y + 3), ("sans-serif", 12)))?;
    }
    Ok(())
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
            format!(
                "dp: {:.0} {}, {:.2} km/h",
                dp.economy(),
                dp.economy_unit(),
                dp.mean_speed_kmh
            ),
            dp,
            PALETTE[3],
        ),
        (
            format!(
                "{band_label}: {:.0} {}, {:.2} km/h",
                band.economy(),
                band.economy_unit(),
                band.mean_speed_kmh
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

/// Tornado chart: each parameter's share of the economy's variance (`unit`: km/L or km/kWh).
pub(crate) fn tornado(shares: &[crate::uncertainty::Share], unit: &str, path: &Path) -> PlotResult {
    let shown: Vec<&crate::uncertainty::Share> =
        shares.iter().filter(|s| s.share > 0.001).take(15).collect();
    let n = shown.len().max(1);
    let root = canvas(path, (900, 120 + 30 * n as u32))?;
    let top = shown.iter().map(|s| s.share).fold(0.0, f64::max).max(1e-9) * 1.1;
    let mut chart = Frame::FIGURE.font(18).y_area(220).on(
        &root,
        format!("Share of the {unit} variance per parameter"),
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
        .x_desc(format!("share of the {unit} variance [%]"))
        .y_desc("sheet key (its uncertainty drawn)")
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

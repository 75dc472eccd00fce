//! SVG plots (plotters): what a team wants to see of each reduction.

use crate::rig::inertia::InertiaReduction;
use crate::rig::pendulum::PendulumReduction;
use plotters::prelude::*;
use std::path::Path;

type PlotResult = Result<(), String>;

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> String + '_ {
    move |e| format!("{}: cannot draw the plot: {e}", path.display())
}

fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let span = (hi - lo).max(hi.abs() * 1e-3).max(1e-12);
    (lo - pad * span, hi + pad * span)
}

/// Pendulum: f_r per test (linear and exact) with the mean and its 95 % interval.
pub fn pendulum(red: &PendulumReduction, title: &str, path: &Path) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let mean = red.rolling_resistance;
    let [lo, hi] = mean.ci95();
    let ys = red
        .tests
        .iter()
        .map(|t| t.rolling_resistance_linear)
        .chain(
            red.tests
                .iter()
                .filter_map(|t| t.exact.as_ref().map(|x| x.rolling_resistance)),
        )
        .chain([lo, hi]);
    let (y0, y1) = range(ys, 0.15);
    let n = red.tests.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.5f64..(n as f64 + 0.5), y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("test")
        .x_labels(n.min(20))
        .x_label_formatter(&|v| {
            let i = v.round() as usize;
            if (v - i as f64).abs() < 1e-6 && i >= 1 && i <= red.tests.len() {
                red.tests[i - 1].test.clone()
            } else {
                String::new()
            }
        })
        .y_desc("rolling resistance f_r")
        .y_label_formatter(&|v| format!("{v:.5}"))
        .draw()
        .map_err(&e)?;
    let band = RGBColor(70, 130, 180);
    chart
        .draw_series([Rectangle::new(
            [(0.5, lo), (n as f64 + 0.5, hi)],
            band.mix(0.15).filled(),
        )])
        .map_err(&e)?
        .label(format!(
            "mean ± 95 % (t): {:.5} [{lo:.5}, {hi:.5}]",
            mean.value
        ))
        .legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 15, y + 5)], band.mix(0.3).filled())
        });
    chart
        .draw_series(LineSeries::new(
            [(0.5, mean.value), (n as f64 + 0.5, mean.value)],
            band.stroke_width(2),
        ))
        .map_err(&e)?;
    chart
        .draw_series(red.tests.iter().enumerate().map(|(i, t)| {
            Circle::new(
                ((i + 1) as f64, t.rolling_resistance_linear),
                5,
                BLACK.filled(),
            )
        }))
        .map_err(&e)?
        .label("per test, linearised (Eq. 16)")
        .legend(|(x, y)| Circle::new((x + 7, y), 5, BLACK.filled()));
    chart
        .draw_series(red.tests.iter().enumerate().filter_map(|(i, t)| {
            t.exact.as_ref().map(|x| {
                TriangleMarker::new(((i + 1) as f64, x.rolling_resistance), 6, RED.filled())
            })
        }))
        .map_err(&e)?
        .label("per test, exact equation of motion (Eq. 13)")
        .legend(|(x, y)| TriangleMarker::new((x + 7, y), 6, RED.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Inertia: per drop, grouped by mass, with each group's mean and t-interval.
pub fn inertia_drops(red: &InertiaReduction, path: &Path) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let n = red.drops.len();
    let (y0, y1) = range(
        red.drops.iter().map(|d| d.inertia_kgm2).chain(
            red.by_mass
                .iter()
                .flat_map(|g| [g.mean_kgm2 - g.t_half_width, g.mean_kgm2 + g.t_half_width]),
        ),
        0.1,
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Wheel inertia per drop, by falling mass (95 % t-intervals)",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0f64..(n as f64 + 1.0), y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("drop (file order)")
        .y_desc("I = m(g/a − 1)r²  [kg m²]")
        .y_label_formatter(&|v| format!("{v:.4}"))
        .draw()
        .map_err(&e)?;
    let mut start = 0usize;
    for (gi, g) in red.by_mass.iter().enumerate() {
        let color = PALETTE[gi % PALETTE.len()];
        let members: Vec<(usize, f64)> = red
            .drops
            .iter()
            .enumerate()
            .filter(|(_, d)| format!("{} g", d.mass_kg * 1000.0) == g.label)
            .map(|(i, d)| (i + 1, d.inertia_kgm2))
            .collect();
        let first = members.first().map(|m| m.0).unwrap_or(start + 1) as f64;
        let last = members.last().map(|m| m.0).unwrap_or(start + 1) as f64;
        start = last as usize;
        chart
            .draw_series(
                members
                    .iter()
                    .map(|&(i, v)| Circle::new((i as f64, v), 4, color.filled())),
            )
            .map_err(&e)?
            .label(format!(
                "{}: {:.5} ± {:.5} (t), report's 1.96·s/√n ± {:.5}",
                g.label, g.mean_kgm2, g.t_half_width, g.report_half_width_1_96
            ))
            .legend(move |(x, y)| Circle::new((x + 7, y), 4, color.filled()));
        chart
            .draw_series([Rectangle::new(
                [
                    (first - 0.4, g.mean_kgm2 - g.t_half_width),
                    (last + 0.4, g.mean_kgm2 + g.t_half_width),
                ],
                color.mix(0.15).filled(),
            )])
            .map_err(&e)?;
        chart
            .draw_series(LineSeries::new(
                [(first - 0.4, g.mean_kgm2), (last + 0.4, g.mean_kgm2)],
                color.stroke_width(2),
            ))
            .map_err(&e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// Inertia: string torque against angular acceleration with the fitted line
/// m(g − a)r = I·α + τ_f.
pub fn inertia_torque(red: &InertiaReduction, path: &Path) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (x0, x1) = range(red.drops.iter().map(|d| d.alpha_radps2).chain([0.0]), 0.05);
    let (y0, y1) = range(
        red.drops
            .iter()
            .map(|d| d.torque_nm)
            .chain([red.fit.friction_nm.value.min(0.0)]),
        0.05,
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Falling-mass rig: torque against angular acceleration",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("α = a/r  [rad/s²]")
        .y_desc("m(g − a)r  [N m]")
        .draw()
        .map_err(&e)?;
    chart
        .draw_series(
            red.drops
                .iter()
                .map(|d| Circle::new((d.alpha_radps2, d.torque_nm), 4, BLACK.filled())),
        )
        .map_err(&e)?
        .label("drops")
        .legend(|(x, y)| Circle::new((x + 7, y), 4, BLACK.filled()));
    let (i, tau) = (red.fit.inertia_kgm2, red.fit.friction_nm);
    chart
        .draw_series(LineSeries::new(
            [
                (x0.max(0.0), tau.value + i.value * x0.max(0.0)),
                (x1, tau.value + i.value * x1),
            ],
            RED.stroke_width(2),
        ))
        .map_err(&e)?
        .label(format!(
            "fit: I = {:.5} [{:.5}, {:.5}] kg m², τ_f = {:.5} [{:.5}, {:.5}] N m",
            i.value,
            i.ci95()[0],
            i.ci95()[1],
            tau.value,
            tau.ci95()[0],
            tau.ci95()[1]
        ))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

//! The report's five simulation figures (section D.1, "Presentation of the results").

use super::plots::PALETTE;
use crate::sim::race::RaceResult;
use plotters::prelude::*;
use std::path::Path;

type PlotResult = Result<(), String>;

fn e<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> String + '_ {
    move |x| format!("{}: cannot draw the plot: {x}", path.display())
}

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Lines of y against distance (km) in one panel.
fn panel(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    x_max: f64,
    series: &[(&str, Vec<(f64, f64)>)],
    err: &dyn Fn(String) -> String,
) -> PlotResult {
    let (y0, y1) = span(
        series
            .iter()
            .flat_map(|(_, s)| s.iter().map(|p| p.1))
            .chain([0.0]),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..x_max, y0..y1)
        .map_err(|x| err(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("distance [km]")
        .y_desc(y_label)
        .draw()
        .map_err(|x| err(x.to_string()))?;
    for (k, (name, pts)) in series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(1)))
            .map_err(|x| err(x.to_string()))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|x| err(x.to_string()))
}

/// The five figures' file names, in the order they are written.
pub const FIGURES: [&str; 5] = [
    "sim-speed.svg",
    "sim-fuel.svg",
    "sim-moments.svg",
    "sim-aero.svg",
    "sim-losses.svg",
];

/// Write the five figures into `dir`; returns the files written.
pub fn figures(r: &RaceResult, dir: &Path) -> Result<Vec<std::path::PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|x| format!("{}: {x}", dir.display()))?;
    let h = &r.history;
    let x_max = r.distance_m / 1000.0;
    let km = |s: &crate::sim::race::Sample| s.distance_m / 1000.0;
    let mut written = Vec::new();
    let wheels = ["front left", "front right", "rear"];

    // 1. Speed and running mean speed.
    let p1 = dir.join("sim-speed.svg");
    {
        let err = e(&p1);
        let root = SVGBackend::new(&p1, (1000, 450)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let speed: Vec<(f64, f64)> = h.iter().map(|s| (km(s), s.speed_kmh)).collect();
        let mean: Vec<(f64, f64)> = h
            .iter()
            .filter(|s| s.t_s > 0.0)
            .map(|s| (km(s), s.distance_m / s.t_s * 3.6))
            .collect();
        let limit = vec![(0.0, 30.0), (x_max, 30.0)];
        let f = |x: String| format!("{}: cannot draw the plot: {x}", p1.display());
        panel(
            &root,
            &format!(
                "Speed: {:.0} km/L at {:.2} km/h mean",
                r.km_per_l, r.mean_speed_kmh
            ),
            "km/h",
            x_max,
            &[
                ("speed", speed),
                ("mean speed", mean),
                ("30 km/h rule", limit),
            ],
            &f,
        )?;
        root.present().map_err(&err)?;
    }
    written.push(p1.clone());

    // 2. Fuel.
    let p2 = dir.join("sim-fuel.svg");
    {
        let err = e(&p2);
        let root = SVGBackend::new(&p2, (1000, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let parts = root.split_evenly((2, 1));
        let f = |x: String| format!("{}: cannot draw the plot: {x}", p2.display());
        panel(
            &parts[0],
            "Instantaneous fuel consumption",
            "mL/s",
            x_max,
            &[(
                "fuel rate",
                h.iter().map(|s| (km(s), s.fuel_rate_ml_s)).collect(),
            )],
            &f,
        )?;
        panel(
            &parts[1],
            &format!("Cumulative fuel: {:.2} mL", r.fuel_l * 1000.0),
            "mL",
            x_max,
            &[("fuel", h.iter().map(|s| (km(s), s.fuel_ml)).collect())],
            &f,
        )?;
        root.present().map_err(&err)?;
    }
    written.push(p2.clone());

    // 3. Resistance moments per wheel.
    let p3 = dir.join("sim-moments.svg");
    {
        let err = e(&p3);
        let root = SVGBackend::new(&p3, (1000, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let parts = root.split_evenly((3, 1));
        let f = |x: String| format!("{}: cannot draw the plot: {x}", p3.display());
        let roll: Vec<(&str, Vec<(f64, f64)>)> = (0..3)
            .map(|i| {
                (
                    wheels[i],
                    h.iter().map(|s| (km(s), s.roll_moment_nm[i])).collect(),
                )
            })
            .collect();
        panel(
            &parts[0],
            "Tyre rolling resistance moment per wheel",
            "N m",
            x_max,
            &roll,
            &f,
        )?;
        let bear: Vec<(&str, Vec<(f64, f64)>)> = (0..3)
            .map(|i| {
                (
                    wheels[i],
                    h.iter().map(|s| (km(s), s.bearing_moment_nm[i])).collect(),
                )
            })
            .collect();
        panel(
            &parts[1],
            "Bearing friction moment per wheel",
            "N m",
            x_max,
            &bear,
            &f,
        )?;
        panel(
            &parts[2],
            "One-way clutch moment (rear, coasting)",
            "N m",
            x_max,
            &[(
                "one-way clutch",
                h.iter().map(|s| (km(s), s.owc_moment_nm)).collect(),
            )],
            &f,
        )?;
        root.present().map_err(&err)?;
    }
    written.push(p3.clone());

    // 4. Shell and wheel aerodynamics.
    let p4 = dir.join("sim-aero.svg");
    {
        let err = e(&p4);
        let root = SVGBackend::new(&p4, (1000, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let parts = root.split_evenly((2, 1));
        let f = |x: String| format!("{}: cannot draw the plot: {x}", p4.display());
        panel(
            &parts[0],
            "Shell aerodynamic drag",
            "N",
            x_max,
            &[("shell", h.iter().map(|s| (km(s), s.shell_aero_n)).collect())],
            &f,
        )?;
        let wa: Vec<(&str, Vec<(f64, f64)>)> = (0..3)
            .map(|i| {
                (
                    wheels[i],
                    h.iter()
                        .map(|s| (km(s), s.wheel_aero_moment_nm[i]))
                        .collect(),
                )
            })
            .collect();
        panel(
            &parts[1],
            "Wheel rotational aerodynamic moment",
            "N m",
            x_max,
            &wa,
            &f,
        )?;
        root.present().map_err(&err)?;
    }
    written.push(p4.clone());

    // 5. Loss bars.
    let p5 = dir.join("sim-losses.svg");
    {
        let err = e(&p5);
        let root = SVGBackend::new(&p5, (1000, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let mut bars: Vec<(String, f64)> = vec![("engine".into(), r.energy.engine_j / 1000.0)];
        bars.extend(r.energy.losses.iter().map(|(k, v)| (k.clone(), v / 1000.0)));
        bars.push(("kinetic (finish)".into(), r.energy.kinetic_final_j / 1000.0));
        let n = bars.len();
        let top = bars.iter().map(|b| b.1).fold(0.0, f64::max) * 1.1;
        let bottom = bars.iter().map(|b| b.1).fold(0.0, f64::min) * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Where the engine's work goes over the race (kJ)",
                ("sans-serif", 18),
            )
            .margin(15)
            .x_label_area_size(60)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), bottom..top.max(1e-9))
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|v| {
                let k = v.round();
                if (v - k).abs() < 0.05 && k >= 0.0 {
                    bars.get(k as usize)
                        .map(|b| b.0.clone())
                        .unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc("kJ")
            .draw()
            .map_err(&err)?;
        chart
            .draw_series(bars.iter().enumerate().map(|(k, b)| {
                let c = if k == 0 { PALETTE[0] } else { PALETTE[3] };
                Rectangle::new([(k as f64 - 0.35, 0.0), (k as f64 + 0.35, b.1)], c.filled())
            }))
            .map_err(&err)?;
        root.present().map_err(&err)?;
    }
    written.push(p5);
    Ok(written)
}

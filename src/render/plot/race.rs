//! The report's five simulation figures (section D.1, "Presentation of the results").

use super::{canvas, legend, Area, Frame, PlotError, PlotResult, PALETTE};
use crate::sim::race::{RaceResult, Sample};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Named lines of (distance km, y).
type Lines<'n> = Vec<(&'n str, Vec<(f64, f64)>)>;

/// Lines of y against distance (km) in one panel.
fn panel(area: &Area, title: &str, y_label: &str, x_max: f64, series: &Lines) -> PlotResult {
    let ys = series.iter().flat_map(|(_, s)| s.iter().map(|p| p.1));
    let (y0, y1) = span(ys.chain([0.0]));
    let mut chart = Frame::PANEL.on(area, title, 0f64..x_max, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("distance [km]")
        .y_desc(y_label)
        .draw()?;
    for (k, (name, pts)) in series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(1)))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// The five figures' file names, in the order they are written.
pub const FIGURES: [&str; 5] = [
    "sim-speed.svg",
    "sim-fuel.svg",
    "sim-moments.svg",
    "sim-aero.svg",
    "sim-losses.svg",
];

const WHEELS: [&str; 3] = ["front left", "front right", "rear"];

fn km(s: &Sample) -> f64 {
    s.distance_m / 1000.0
}

/// One quantity of the history against distance.
fn line(r: &RaceResult, y: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    r.history.iter().map(|s| (km(s), y(s))).collect()
}

/// One line per wheel of a per-wheel quantity.
fn per_wheel(r: &RaceResult, y: impl Fn(&Sample) -> [f64; 3]) -> Lines<'static> {
    (0..3).map(|i| (WHEELS[i], line(r, |s| y(s)[i]))).collect()
}

/// Write the five figures into `dir`; returns the files written.
pub fn figures(r: &RaceResult, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|x| PlotError(format!("{}: {x}", dir.display())))?;
    let draws: [fn(&RaceResult, &Path) -> PlotResult; 5] = [speed, fuel, moments, aero, losses];
    let mut written = Vec::new();
    for (name, draw) in FIGURES.iter().zip(draws) {
        let p = dir.join(name);
        draw(r, &p).map_err(|e| e.at(&p))?;
        written.push(p);
    }
    Ok(written)
}

/// 1. Speed and running mean speed.
fn speed(r: &RaceResult, path: &Path) -> PlotResult {
    let root = canvas(path, (1000, 450))?;
    let x_max = r.distance_m / 1000.0;
    let mean: Vec<(f64, f64)> = r
        .history
        .iter()
        .filter(|s| s.t_s > 0.0)
        .map(|s| (km(s), s.distance_m / s.t_s * 3.6))
        .collect();
    let title = format!(
        "Speed: {:.0} km/L at {:.2} km/h mean",
        r.km_per_l, r.mean_speed_kmh
    );
    let lines = vec![
        ("speed", line(r, |s| s.speed_kmh)),
        ("mean speed", mean),
        (
            "mean-speed rule",
            vec![(0.0, r.min_mean_kmh), (x_max, r.min_mean_kmh)],
        ),
    ];
    panel(&root, &title, "km/h", x_max, &lines)?;
    Ok(root.present()?)
}

/// 2. Fuel rate and cumulative fuel.
fn fuel(r: &RaceResult, path: &Path) -> PlotResult {
    let root = canvas(path, (1000, 600))?;
    let parts = root.split_evenly((2, 1));
    let x_max = r.distance_m / 1000.0;
    let rate = vec![("fuel rate", line(r, |s| s.fuel_rate_ml_s))];
    panel(
        &parts[0],
        "Instantaneous fuel consumption",
        "mL/s",
        x_max,
        &rate,
    )?;
    let title = format!("Cumulative fuel: {:.2} mL", r.fuel_l * 1000.0);
    let total = vec![("fuel", line(r, |s| s.fuel_ml))];
    panel(&parts[1], &title, "mL", x_max, &total)?;
    Ok(root.present()?)
}

/// 3. Resistance moments per wheel.
fn moments(r: &RaceResult, path: &Path) -> PlotResult {
    let root = canvas(path, (1000, 800))?;
    let parts = root.split_evenly((3, 1));
    let x_max = r.distance_m / 1000.0;
    let roll = per_wheel(r, |s| s.roll_moment_nm);
    panel(
        &parts[0],
        "Tyre rolling resistance moment per wheel",
        "N m",
        x_max,
        &roll,
    )?;
    let bearing = per_wheel(r, |s| s.bearing_moment_nm);
    panel(
        &parts[1],
        "Bearing friction moment per wheel",
        "N m",
        x_max,
        &bearing,
    )?;
    let owc = vec![("one-way clutch", line(r, |s| s.owc_moment_nm))];
    panel(
        &parts[2],
        "One-way clutch moment (rear, coasting)",
        "N m",
        x_max,
        &owc,
    )?;
    Ok(root.present()?)
}

/// 4. Shell and wheel aerodynamics.
fn aero(r: &RaceResult, path: &Path) -> PlotResult {
    let root = canvas(path, (1000, 600))?;
    let parts = root.split_evenly((2, 1));
    let x_max = r.distance_m / 1000.0;
    let shell = vec![("shell", line(r, |s| s.shell_aero_n))];
    panel(&parts[0], "Shell aerodynamic drag", "N", x_max, &shell)?;
    let wheels = per_wheel(r, |s| s.wheel_aero_moment_nm);
    panel(
        &parts[1],
        "Wheel rotational aerodynamic moment",
        "N m",
        x_max,
        &wheels,
    )?;
    Ok(root.present()?)
}

/// 5. Where the engine's work goes, as bars.
fn losses(r: &RaceResult, path: &Path) -> PlotResult {
    let root = canvas(path, (1000, 500))?;
    let mut bars: Vec<(String, f64)> = vec![("engine".into(), r.energy.engine_j / 1000.0)];
    bars.extend(r.energy.losses.iter().map(|(k, v)| (k.clone(), v / 1000.0)));
    bars.push(("kinetic (finish)".into(), r.energy.kinetic_final_j / 1000.0));
    let n = bars.len();
    let top = bars.iter().map(|b| b.1).fold(0.0, f64::max) * 1.1;
    let bottom = bars.iter().map(|b| b.1).fold(0.0, f64::min) * 1.1;
    let title = "Where the engine's work goes over the race (kJ)";
    let x = -0.5f64..(n as f64 - 0.5);
    let mut chart = Frame::FIGURE
        .font(18)
        .x_area(60)
        .on(&root, title, x, bottom..top.max(1e-9))?;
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
        .draw()?;
    chart.draw_series(bars.iter().enumerate().map(|(k, b)| {
        let c = if k == 0 { PALETTE[0] } else { PALETTE[3] };
        Rectangle::new([(k as f64 - 0.35, 0.0), (k as f64 + 0.35, b.1)], c.filled())
    }))?;
    Ok(root.present()?)
}

//! The report's five simulation figures (section D.1, "Presentation of the results").

use super::{canvas, legend, Area, Frame, PlotError, PlotResult, PALETTE};
use crate::sim::race::{RaceResult, Sample};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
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

/// The race figures' file names, in the order they are written: the
/// report's five, the energy flow and the lap map.
pub const FIGURES: [&str; 7] = [
    "sim-speed.svg",
    "sim-fuel.svg",
    "sim-moments.svg",
    "sim-aero.svg",
    "sim-losses.svg",
    "sim-energy-flow.svg",
    "sim-track-map.svg",
];

/// A race with what its figures need besides: the track it ran on, the
/// fuel's energy per litre (J/L: heating value × density), the directory.
#[derive(Debug, Clone)]
pub struct RaceFigures {
    pub race: RaceResult,
    pub track: crate::sim::track::Track,
    pub fuel_j_per_l: f64,
    pub dir: PathBuf,
}

impl RaceFigures {
    /// The figures of `race` by `car` on `track`, into `dir`.
    pub fn new(
        race: RaceResult,
        car: &crate::sim::race::Car,
        track: &crate::sim::track::Track,
        dir: &Path,
    ) -> RaceFigures {
        RaceFigures {
            race,
            track: track.clone(),
            fuel_j_per_l: fuel_j_per_l(car),
            dir: dir.to_path_buf(),
        }
    }
}

/// The energy of a litre of the car's fuel, J: heating value (J/kg) × density (kg/m³) / 1000.
pub fn fuel_j_per_l(car: &crate::sim::race::Car) -> f64 {
    car.engine()
        .map_or(f64::NAN, |e| e.fuel_heating_value * e.fuel_density / 1000.0)
}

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

/// Write the race figures into their directory; returns the files written.
pub fn figures(f: &RaceFigures) -> Result<Vec<PathBuf>, PlotError> {
    let (r, dir) = (&f.race, f.dir.as_path());
    std::fs::create_dir_all(dir).map_err(|x| PlotError(format!("{}: {x}", dir.display())))?;
    let draws: [fn(&RaceResult, &Path) -> PlotResult; 5] = [speed, fuel, moments, aero, losses];
    let mut written = Vec::new();
    // Each figure through a temporary file and a rename (never half a figure).
    let io = |x: std::io::Error| PlotError(x.to_string());
    for (name, draw) in FIGURES.iter().zip(draws) {
        let p = dir.join(name);
        crate::io::replace_via_temp(&p, io, |tmp| draw(r, tmp)).map_err(|e| e.at(&p))?;
        written.push(p);
    }
    let p = dir.join(FIGURES[5]);
    crate::io::replace_via_temp(&p, io, |tmp| {
        energy_flow(&[("The race".into(), r.clone())], f.fuel_j_per_l, tmp)
    })
    .map_err(|e| e.at(&p))?;
    written.push(p);
    let p = dir.join(FIGURES[6]);
    let title = format!("The lap of {}", f.track.name);
    crate::io::replace_via_temp(&p, io, |tmp| {
        super::track::race_map(&f.track, &r.history, &title, tmp)
    })
    .map_err(|e| e.at(&p))?;
    written.push(p);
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
    let title = match r.km_per_kwh {
        Some(k) => format!("Speed: {k:.0} km/kWh at {:.2} km/h mean", r.mean_speed_kmh),
        None => format!(
            "Speed: {:.0} km/L at {:.2} km/h mean",
            r.km_per_l, r.mean_speed_kmh
        ),
    };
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
    if let Some(wh) = r.energy_wh {
        // An electric car: the battery's power and energy in place of the fuel's.
        let rate = vec![("battery power", line(r, |s| s.power_w))];
        panel(&parts[0], "Power drawn from the battery", "W", x_max, &rate)?;
        let title = format!("Energy drawn from the battery: {wh:.2} Wh");
        let total = vec![("energy", line(r, |s| s.energy_wh))];
        panel(&parts[1], &title, "Wh", x_max, &total)?;
        return Ok(root.present()?);
    }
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
        .y_desc("energy [kJ]")
        .draw()?;
    chart.draw_series(bars.iter().enumerate().map(|(k, b)| {
        let c = if k == 0 { PALETTE[0] } else { PALETTE[3] };
        Rectangle::new([(k as f64 - 0.35, 0.0), (k as f64 + 0.35, b.1)], c.filled())
    }))?;
    Ok(root.present()?)
}

/// One stage of the energy flow: its name, its parts (name, J), and which
/// part feeds the next stage.
struct Stage {
    name: &'static str,
    parts: Vec<(String, f64)>,
    feeds: usize,
}

/// What a race's energy flow starts from: the fuel's energy (engine car) or
/// the energy drawn from the battery (electric car), J, with its caption's words.
fn flow_source(r: &RaceResult, fuel_j_per_l: f64) -> (f64, String, &'static str) {
    match (r.energy.battery_j, r.energy_wh, r.km_per_kwh) {
        (Some(j), Some(wh), Some(k)) => (
            j,
            format!(
                "the battery's {:.0} kJ ({wh:.2} Wh, {k:.0} km/kWh)",
                j / 1000.0
            ),
            "of the battery's",
        ),
        _ => {
            let j = r.fuel_l * fuel_j_per_l;
            (
                j,
                format!(
                    "the fuel's {:.0} kJ ({:.1} mL, {:.0} km/L)",
                    j / 1000.0,
                    r.fuel_l * 1000.0,
                    r.km_per_l
                ),
                "of fuel",
            )
        }
    }
}

/// An electric car's losses between the pack and the motor shaft.
const ELECTRIC_LOSSES: [&str; 5] = [
    "battery",
    "controller",
    "motor_copper",
    "motor_friction",
    "idle",
];

/// The race's energy from fuel to road in three stages: the fuel's energy
/// (engine loss + engine work), the engine work (transmission, slip,
/// clutch + at the wheels), and the energy at the wheels (every road loss,
/// the kinetic energy at the finish, the potential energy gained).
fn stages(r: &RaceResult, fuel_j_per_l: f64) -> [Stage; 3] {
    let e = &r.energy;
    let loss = |k: &str| e.losses.get(k).copied().unwrap_or(0.0);
    let electric = e.battery_j.is_some();
    let driveline: &[&str] = if electric {
        &["transmission", "slip"]
    } else {
        &["transmission", "slip", "clutch"]
    };
    let (source_j, _, _) = flow_source(r, fuel_j_per_l);
    // Engine work, or the motor's shaft work: the source less its own losses.
    let shaft_j = if electric {
        source_j - ELECTRIC_LOSSES.iter().map(|k| loss(k)).sum::<f64>()
    } else {
        e.engine_j
    };
    let wheels = shaft_j - driveline.iter().map(|k| loss(k)).sum::<f64>();
    let mut road: Vec<(String, f64)> = e
        .losses
        .iter()
        .filter(|(k, _)| !driveline.contains(&k.as_str()) && !ELECTRIC_LOSSES.contains(&k.as_str()))
        .map(|(k, v)| (k.replace('_', " "), *v))
        .collect();
    road.push(("kinetic at the finish".into(), e.kinetic_final_j));
    road.push(("potential gained".into(), e.potential_j));
    let mut drive: Vec<(String, f64)> =
        driveline.iter().map(|k| (k.to_string(), loss(k))).collect();
    drive.push(("at the wheels".into(), wheels));
    let first = if electric {
        let mut parts: Vec<(String, f64)> = ELECTRIC_LOSSES
            .iter()
            .map(|k| (k.replace('_', " "), loss(k)))
            .collect();
        parts.push(("motor shaft work".into(), shaft_j));
        Stage {
            name: "battery",
            feeds: parts.len() - 1,
            parts,
        }
    } else {
        Stage {
            name: "fuel",
            parts: vec![
                (
                    "engine loss (heat, exhaust, starts)".into(),
                    source_j - e.engine_j,
                ),
                ("engine work".into(), e.engine_j),
            ],
            feeds: 1,
        }
    };
    [
        first,
        Stage {
            name: if electric {
                "shaft work"
            } else {
                "engine work"
            },
            feeds: drive.len() - 1,
            parts: drive,
        },
        Stage {
            name: "at the wheels",
            parts: road,
            feeds: usize::MAX,
        },
    ]
}

/// The energy flow of each race (label, race) side by side: per race, three
/// stacked bars, each stage spread to the full width with a band from the
/// part of the stage above that feeds it, every part labelled with kJ and %
/// of the fuel; parts too narrow to label are listed under the bar.
pub(crate) fn energy_flow(
    races: &[(String, RaceResult)],
    fuel_j_per_l: f64,
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (1200, 560 * races.len().max(1) as u32))?;
    let panels = root.split_evenly((races.len().max(1), 1));
    for ((label, r), area) in races.iter().zip(panels.iter()) {
        flow_panel(area, label, r, fuel_j_per_l)?;
    }
    Ok(root.present()?)
}

fn flow_panel(area: &Area, label: &str, r: &RaceResult, fuel_j_per_l: f64) -> PlotResult {
    let (fuel_j, source, of_source) = flow_source(r, fuel_j_per_l);
    let st = stages(r, fuel_j_per_l);
    let caption = format!("{label}: where {source} go; each bar spreads the part above it");
    // Stage k's bar spans y in [top(k) − 0.5, top(k)], the first at the top.
    let top = |k: usize| 3.0 - 1.1 * k as f64;
    let mut chart =
        Frame::FIGURE
            .font(17)
            .y_area(110)
            .on(area, caption, 0f64..100.0, -0.45f64..3.15)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .y_labels(0)
        .x_desc("share of the stage's energy [%]")
        .y_desc("stage")
        .draw()?;
    for (k, stage) in st.iter().enumerate() {
        let total: f64 = stage
            .parts
            .iter()
            .map(|p| p.1.max(0.0))
            .sum::<f64>()
            .max(1e-9);
        let (y0, y1) = (top(k) - 0.5, top(k));
        let mut x = 0.0;
        let mut small = vec![];
        for (i, (name, j)) in stage.parts.iter().enumerate() {
            let w = 100.0 * j.max(0.0) / total;
            let colour = if i == stage.feeds {
                PALETTE[0]
            } else {
                PALETTE[(i + 1 + k) % PALETTE.len()]
            };
            chart.draw_series([Rectangle::new(
                [(x, y0), (x + w, y1)],
                colour.mix(0.85).filled(),
            )])?;
            chart.draw_series([Rectangle::new(
                [(x, y0), (x + w, y1)],
                WHITE.stroke_width(1),
            )])?;
            // −0.0 would read as a loss of nothing with a sign.
            let (kj, pct) = (
                (j / 1000.0 * 10.0).round() / 10.0 + 0.0,
                (100.0 * j / fuel_j.max(1e-9) * 10.0).round() / 10.0 + 0.0,
            );
            let text = format!("■ {name}: {kj:.1} kJ, {pct:.1} % {of_source}");
            if w >= 16.0 {
                let short = format!("{kj:.1} kJ ({pct:.1} %)");
                chart.draw_series([
                    Text::new(
                        name.clone(),
                        (x + 0.8, y1 - 0.14),
                        ("sans-serif", 14).into_font().color(&WHITE),
                    ),
                    Text::new(
                        short,
                        (x + 0.8, y1 - 0.32),
                        ("sans-serif", 13).into_font().color(&WHITE),
                    ),
                ])?;
            } else if j.abs() > 0.0 {
                small.push((text, colour));
            }
            if i == stage.feeds {
                // The band from this part to the full width of the next stage.
                chart.draw_series([Polygon::new(
                    vec![(x, y0), (x + w, y0), (100.0, top(k + 1)), (0.0, top(k + 1))],
                    PALETTE[0].mix(0.15).filled(),
                )])?;
            }
            x += w;
        }
        // The stage's name left of its bar, in the label area.
        let (px, py) = chart.backend_coord(&(0.0, y1 - 0.25));
        let (bx, by) = area.get_base_pixel();
        area.draw(&Text::new(
            stage.name.to_string(),
            (px - bx - 8, py - by),
            TextStyle::from(("sans-serif", 15).into_font())
                .pos(Pos::new(HPos::Right, VPos::Center)),
        ))?;
        // The parts too narrow to label, three to a row, each in its colour.
        for (i, (text, colour)) in small.iter().enumerate() {
            let (row, col) = (i / 3, i % 3);
            chart.draw_series([Text::new(
                text.clone(),
                (33.0 * col as f64, y0 - 0.08 - 0.13 * row as f64),
                ("sans-serif", 13).into_font().color(colour),
            )])?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_energy_flow_stages_add_up_from_fuel_to_road() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let sheet = crate::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
        let car = crate::sim::car_from_sheet(&sheet, "sheet").unwrap();
        let track = crate::io::read_track(&root.join("data/tracks/lausitz.csv")).unwrap();
        let opts = crate::sim::race::RaceOptions {
            laps: 1,
            ..Default::default()
        };
        let r = car.race(
            &track,
            &crate::sim::race::Strategy::Band {
                on_kmh: 26.0,
                off_kmh: 36.0,
            },
            &opts,
        );
        let per_l = fuel_j_per_l(&car);
        let [fuel, engine, road] = stages(&r, per_l);
        let sum = |s: &Stage| s.parts.iter().map(|p| p.1).sum::<f64>();
        // Stage 1 is the fuel's energy, 32.0 MJ/L × the litres burnt.
        assert!((sum(&fuel) / (r.fuel_l * 43.0e6 * 0.745) - 1.0).abs() < 1e-12);
        // Stage 2 is the engine work; stage 3 what reached the wheels, which
        // the road losses, the kinetic and the potential energy account for
        // to the ledger's closure.
        assert!((sum(&engine) / r.energy.engine_j - 1.0).abs() < 1e-12);
        let wheels = engine.parts.last().unwrap().1;
        assert!(
            ((sum(&road) - wheels) / r.energy.engine_j).abs() < 1e-6,
            "{} vs {wheels}",
            sum(&road)
        );
        assert!(fuel.parts[0].1 > 0.0 && wheels > 0.0 && wheels < r.energy.engine_j);
    }
}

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

pub const PALETTE: [RGBColor; 6] = [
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

/// Spin-down: measured ω(t) per run with the method-2 fit (integrated from
/// each run's fitted start) and the method-1 parameters integrated the same way.
pub fn spindown_omega(
    data: &crate::rig::spindown::SpinData,
    diag: &crate::diagnose::TraceDiagnosis,
    method1: (f64, f64),
    path: &Path,
) -> PlotResult {
    use crate::rig::spindown::integrate;
    let e = err(path);
    let root = SVGBackend::new(path, (900, 550)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let t_max = data
        .runs
        .iter()
        .map(|r| *r.t_s.last().unwrap())
        .fold(0.0, f64::max);
    let (w0, w1) = range(data.runs.iter().flat_map(|r| r.value.iter().copied()), 0.05);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Spin-down: ω(t), measured and fitted (method 2 solid, method 1 dashed)",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..t_max * 1.02, w0..w1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("ω [rad/s]")
        .draw()
        .map_err(&e)?;
    let ext = &diag.extended;
    let linear = ext.index_of(0).map(|i| ext.params[i]).unwrap_or(0.0);
    for (k, r) in data.runs.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let t0 = r.t_s[0];
        chart
            .draw_series(
                r.t_s
                    .iter()
                    .zip(&r.value)
                    .map(|(t, w)| Circle::new((t - t0, *w), 3, color.filled())),
            )
            .map_err(&e)?
            .label(format!("run {}", r.run))
            .legend(move |(x, y)| Circle::new((x + 7, y), 3, color.filled()));
        let fine: Vec<f64> = (0..=200)
            .map(|i| t0 + (r.t_s.last().unwrap() - t0) * i as f64 / 200.0)
            .collect();
        let w_fit = integrate(
            &fine,
            ext.nuisance[k][0],
            data.inertia_kgm2,
            ext.params[0],
            ext.params[1],
            linear,
        );
        chart
            .draw_series(LineSeries::new(
                fine.iter().zip(&w_fit).map(|(t, w)| (t - t0, *w)),
                color.stroke_width(2),
            ))
            .map_err(&e)?;
        let w_m1 = integrate(
            &fine,
            ext.nuisance[k][0],
            data.inertia_kgm2,
            method1.0,
            method1.1,
            0.0,
        );
        chart
            .draw_series(DashedLineSeries::new(
                fine.iter().zip(&w_m1).map(|(t, w)| (t - t0, *w)),
                6,
                4,
                color.mix(0.6).stroke_width(1),
            ))
            .map_err(&e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// Spin-down: resisting moment I·dω/dt against ω (report figure 16). The
/// points are finite differences of the log, for looking only; the curve is
/// the fitted law, which was fitted to ω(t) itself.
pub fn spindown_moment(
    data: &crate::rig::spindown::SpinData,
    diag: &crate::diagnose::TraceDiagnosis,
    path: &Path,
) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (900, 550)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let i = data.inertia_kgm2;
    let mut pts = Vec::new();
    for r in &data.runs {
        for k in 1..r.t_s.len() {
            let dt = r.t_s[k] - r.t_s[k - 1];
            pts.push((
                0.5 * (r.value[k] + r.value[k - 1]),
                -i * (r.value[k] - r.value[k - 1]) / dt,
            ));
        }
    }
    let ext = &diag.extended;
    let linear = ext.index_of(0).map(|j| ext.params[j]).unwrap_or(0.0);
    let (b, c) = (ext.params[0], ext.params[1]);
    let (x0, x1) = range(pts.iter().map(|p| p.0), 0.05);
    let (y0, y1) = range(pts.iter().map(|p| p.1).chain([0.0]), 0.05);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Resisting moment I·dω/dt against ω (points: differenced log; line: fitted law)",
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("ω [rad/s]")
        .y_desc("moment [N m]")
        .draw()
        .map_err(&e)?;
    chart
        .draw_series(
            pts.iter()
                .map(|p| Circle::new(*p, 2, BLACK.mix(0.5).filled())),
        )
        .map_err(&e)?
        .label("−I·Δω/Δt per sample pair")
        .legend(|(x, y)| Circle::new((x + 7, y), 3, BLACK.filled()));
    chart
        .draw_series(LineSeries::new(
            (0..=100).map(|k| {
                let w = x0 + (x1 - x0) * k as f64 / 100.0;
                (w, b + c * w * w + linear * w)
            }),
            RED.stroke_width(2),
        ))
        .map_err(&e)?
        .label(format!(
            "B + C·ω²{}: B = {b:.3e} N m, C = {c:.3e} N m s²",
            if linear != 0.0 { " + b·ω" } else { "" }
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

/// Spin-down: energy split per run (report figures 14–15), stacked bars in J.
pub fn energy_bars(splits: &[crate::rig::spindown::EnergySplit], path: &Path) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let top = splits.iter().map(|s| s.kinetic_drop_j).fold(0.0, f64::max) * 1.15;
    let n = splits.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Where the wheel's kinetic energy goes, per run",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), 0f64..top.max(1e-9))
        .map_err(&e)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc("run")
        .y_desc("energy [J]")
        .x_labels(n)
        .x_label_formatter(&|v| {
            let k = v.round();
            if (v - k).abs() < 0.05 && k >= 0.0 {
                splits
                    .get(k as usize)
                    .map(|s| s.run.clone())
                    .unwrap_or_default()
            } else {
                String::new()
            }
        })
        .draw()
        .map_err(&e)?;
    type Part = (
        &'static str,
        RGBColor,
        fn(&crate::rig::spindown::EnergySplit) -> f64,
    );
    let parts: [Part; 4] = [
        ("wheel aero C·ω²", PALETTE[0], |s| s.aero_j),
        ("bearings B", PALETTE[1], |s| s.bearing_j),
        ("one-way clutch", PALETTE[2], |s| s.owc_j),
        ("speed-linear b·ω", PALETTE[3], |s| s.speed_linear_j),
    ];
    for (label, color, get) in parts {
        if splits.iter().all(|s| get(s) == 0.0) {
            continue;
        }
        chart
            .draw_series(splits.iter().enumerate().map(|(k, s)| {
                let below: f64 = parts
                    .iter()
                    .take_while(|p| p.0 != label)
                    .map(|p| (p.2)(s))
                    .sum();
                Rectangle::new(
                    [(k as f64 - 0.3, below), (k as f64 + 0.3, below + get(s))],
                    color.filled(),
                )
            }))
            .map_err(&e)?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// Residuals of the baseline and the extended fit, against time and against speed.
pub fn residuals(
    diag: &crate::diagnose::TraceDiagnosis,
    times: &[Vec<f64>],
    speeds: &[Vec<f64>],
    y_label: &str,
    speed_label: &str,
    path: &Path,
) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let panels = root.split_evenly((2, 2));
    let sets = [
        ("baseline", &diag.baseline.residuals),
        ("extended", &diag.extended.residuals),
    ];
    let (y0, y1) = range(
        sets.iter().flat_map(|(_, r)| r.iter().flatten().copied()),
        0.05,
    );
    for (row, (name, res)) in sets.iter().enumerate() {
        for (col, (xs, xl)) in [(times, "t [s] from run start"), (speeds, speed_label)]
            .iter()
            .enumerate()
        {
            let panel = &panels[row * 2 + col];
            let (x0, x1) = if col == 0 {
                (
                    0.0,
                    xs.iter()
                        .map(|t| t.last().unwrap() - t[0])
                        .fold(0.0, f64::max)
                        .max(1e-9),
                )
            } else {
                range(xs.iter().flatten().copied(), 0.02)
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{name} residuals"), ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(&e)?;
            chart
                .configure_mesh()
                .x_desc(*xl)
                .y_desc(y_label)
                .draw()
                .map_err(&e)?;
            for (k, (r, x)) in res.iter().zip(xs.iter()).enumerate() {
                let color = PALETTE[k % PALETTE.len()];
                let off = if col == 0 { x[0] } else { 0.0 };
                chart
                    .draw_series(
                        x.iter()
                            .zip(r)
                            .map(|(xv, rv)| Circle::new((xv - off, *rv), 2, color.filled())),
                    )
                    .map_err(&e)?;
            }
            chart
                .draw_series(LineSeries::new(
                    [(x0, 0.0), (x1, 0.0)],
                    BLACK.stroke_width(1),
                ))
                .map_err(&e)?;
        }
    }
    root.present().map_err(&e)
}

/// Coast-down: resisting force against speed for each direction — points
/// from the differenced log (for looking only), lines from the fitted law.
pub fn coastdown_force(
    model: &crate::rig::coastdown::CoastData,
    out: &crate::diagnose::TraceDiagnosis,
    path: &Path,
) -> PlotResult {
    use crate::diagnose::TraceModel;
    use crate::rig::coastdown::decel;
    let e = err(path);
    let root = SVGBackend::new(path, (900, 550)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let veh = &model.vehicle;
    let mut pts: Vec<(f64, f64, f64)> = Vec::new();
    for r in &model.runs {
        let d = r.direction.unwrap_or(1.0);
        for k in 1..r.t_s.len() {
            let dt = r.t_s[k] - r.t_s[k - 1];
            pts.push((
                0.5 * (r.value[k] + r.value[k - 1]),
                -veh.mass_effective_kg * (r.value[k] - r.value[k - 1]) / dt,
                d,
            ));
        }
    }
    let (x0, x1) = range(pts.iter().map(|p| p.0), 0.05);
    let (y0, y1) = range(pts.iter().map(|p| p.1).chain([0.0]), 0.05);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Coast-down: resisting force against speed, by direction",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("v [m/s]")
        .y_desc("force [N]")
        .draw()
        .map_err(&e)?;
    let cands = model.candidates();
    let ext = &out.extended;
    let effects = ext.effects(&cands);
    for (dir, color, name) in [
        (1.0, PALETTE[0], "direction +1"),
        (-1.0, PALETTE[3], "direction −1"),
    ] {
        if !pts.iter().any(|p| p.2 == dir) && dir < 0.0 {
            continue;
        }
        chart
            .draw_series(
                pts.iter()
                    .filter(|p| p.2 == dir)
                    .map(|p| Circle::new((p.0, p.1), 2, color.mix(0.5).filled())),
            )
            .map_err(&e)?
            .label(format!("{name}: −m_eff·Δv/Δt"))
            .legend(move |(x, y)| Circle::new((x + 7, y), 3, color.filled()));
        chart
            .draw_series(LineSeries::new(
                (0..=100).map(|k| {
                    let v = x0 + (x1 - x0) * k as f64 / 100.0;
                    (
                        v,
                        -veh.mass_effective_kg
                            * decel(v, veh, ext.params[0], ext.params[1], &effects, dir),
                    )
                }),
                color.stroke_width(2),
            ))
            .map_err(&e)?
            .label(format!("{name}: fitted law"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// Run diagnosis: measured speed against aligned distance, with the free
/// replays of the sheet's model and of the extended one.
pub fn diagnose_speed(
    log: &crate::io::measurements::RunLog,
    al: &crate::diagnose::run::Alignment,
    before: &crate::diagnose::replay::Replay,
    after: &crate::diagnose::replay::Replay,
    path: &Path,
) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (1100, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let x_max = al.x.last().copied().unwrap_or(1.0) / 1000.0;
    let (y0, y1) = range(log.speed_mps.iter().map(|v| v * 3.6), 0.05);
    let mut chart = ChartBuilder::on(&root)
        .caption("Measured speed and free replays (each lap from its logged start, logged engine schedule)", ("sans-serif", 16))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..x_max, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("aligned distance [km]")
        .y_desc("km/h")
        .draw()
        .map_err(&e)?;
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
            ))
            .map_err(&e)?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// Run diagnosis: the residual force of the sheet's model against lap position.
pub fn diagnose_residual(pts: &[(f64, f64)], path: &Path) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (900, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (x0, x1) = range(pts.iter().map(|p| p.0), 0.02);
    let (y0, y1) = range(pts.iter().map(|p| p.1).chain([0.0]), 0.1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Logged minus modelled speed of the sheet's model, by lap position (mean per 100 m)",
            ("sans-serif", 16),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("lap position [m]")
        .y_desc("speed residual [km/h]")
        .draw()
        .map_err(&e)?;
    chart
        .draw_series(LineSeries::new(pts.iter().copied(), RED.stroke_width(2)))
        .map_err(&e)?;
    chart
        .draw_series(pts.iter().map(|p| Circle::new(*p, 3, RED.filled())))
        .map_err(&e)?;
    chart
        .draw_series(LineSeries::new(
            [(x0, 0.0), (x1, 0.0)],
            BLACK.stroke_width(1),
        ))
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// Grid search: km/L over the (on, off) plane for the plain bands; runs below
/// 30 km/h mean speed are grey, the best admissible run is marked.
pub fn optimize_grid(
    bands: &[crate::optimize::Evaluated],
    best: Option<&crate::optimize::Evaluated>,
    path: &Path,
) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (900, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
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
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "km/L over the (on, off) plane, band strategy (grey: mean speed below 30 km/h)",
            ("sans-serif", 16),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("engine on below [km/h]")
        .y_desc("engine off above [km/h]")
        .draw()
        .map_err(&e)?;
    let half = 0.25;
    chart
        .draw_series(bands.iter().map(|b| {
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
        }))
        .map_err(&e)?;
    if let Some(b) = best {
        let (x, y) = b.strategy.band();
        chart
            .draw_series([Circle::new((x, y), 8, BLACK.stroke_width(2))])
            .map_err(&e)?
            .label(format!(
                "best admissible: {} ({:.0} km/L, {:.2} km/h)",
                crate::render::text::strategy_label(&b.strategy),
                b.km_per_l,
                b.mean_speed_kmh
            ))
            .legend(|(x, y)| Circle::new((x + 7, y), 6, BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(&e)?;
    }
    let _ = (k0, k1);
    root.present().map_err(&e)
}

/// Dynamic programming: the optimal schedule's speed against distance beside the best band's.
pub fn dp_speed(
    dp: &crate::sim::race::RaceResult,
    band: &crate::sim::race::RaceResult,
    band_label: &str,
    path: &Path,
) -> PlotResult {
    let e = err(path);
    let root = SVGBackend::new(path, (1100, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let x_max = dp.distance_m.max(band.distance_m) / 1000.0;
    let (y0, y1) = range(
        dp.history
            .iter()
            .chain(band.history.iter())
            .map(|h| h.speed_kmh)
            .filter(|v| *v > 5.0),
        0.05,
    );
    let mut chart = ChartBuilder::on(&root)
        .caption("Speed: the optimal on/off schedule (dynamic programming) beside the best grid strategy", ("sans-serif", 16))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..x_max, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("distance [km]")
        .y_desc("km/h")
        .draw()
        .map_err(&e)?;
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
            ))
            .map_err(&e)?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// Tornado chart: each parameter's share of the km/L variance.
pub fn tornado(shares: &[crate::uncertainty::Share], path: &Path) -> PlotResult {
    let e = err(path);
    let shown: Vec<&crate::uncertainty::Share> =
        shares.iter().filter(|s| s.share > 0.001).take(15).collect();
    let n = shown.len().max(1);
    let root = SVGBackend::new(path, (900, 120 + 30 * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let top = shown.iter().map(|s| s.share).fold(0.0, f64::max).max(1e-9) * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Share of the km/L variance per parameter",
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(220)
        .build_cartesian_2d(0f64..top * 100.0, -0.5f64..(n as f64 - 0.5))
        .map_err(&e)?;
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
        .draw()
        .map_err(&e)?;
    chart
        .draw_series(shown.iter().enumerate().map(|(i, s)| {
            let y = (n - 1 - i) as f64;
            Rectangle::new(
                [(0.0, y - 0.35), (s.share * 100.0, y + 0.35)],
                PALETTE[0].filled(),
            )
        }))
        .map_err(&e)?;
    root.present().map_err(&e)
}

//! SVG plots (plotters): what a team wants to see of each reduction.

use super::{canvas, legend, range, Frame, PlotResult, PALETTE};
use crate::rig::inertia::InertiaReduction;
use crate::rig::pendulum::PendulumReduction;
use plotters::prelude::*;
use std::path::Path;

/// One bin of points: mean x, mean y, the 95 % half-width of the mean y.
type Bin = (f64, f64, f64);

/// Points (x, y) in bins of `width` along x: each bin with at least three
/// points as (mean x, mean y, the 95 % half-width of the mean y: Student's
/// t on the bin's own scatter).
fn binned(points: &[(f64, f64)], width: f64) -> Vec<(f64, f64, f64)> {
    let mut bins: std::collections::BTreeMap<i64, Vec<(f64, f64)>> = Default::default();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            bins.entry((x / width).floor() as i64)
                .or_default()
                .push((x, y));
        }
    }
    bins.values()
        .filter(|b| b.len() >= 3)
        .map(|b| {
            let xs: Vec<f64> = b.iter().map(|p| p.0).collect();
            let ys: Vec<f64> = b.iter().map(|p| p.1).collect();
            let e = crate::fit::mean_estimate(&ys);
            (crate::fit::mean(&xs), e.value, e.half_width())
        })
        .collect()
}

/// The fitted law `law(params, x)` and its 95 % band at x: the parameters'
/// covariance through the law's gradient (central differences),
/// half-width 1.96·√(gᵀCg).
fn law_band(
    fit: &crate::diagnose::ModelFit,
    law: &dyn Fn(&[f64], f64) -> f64,
    x: f64,
) -> (f64, f64) {
    let p = &fit.params;
    let mid = law(p, x);
    let n = p.len().min(fit.covariance.nrows());
    let g: Vec<f64> = (0..n)
        .map(|i| {
            let h = 1e-6 * p[i].abs().max(1e-9);
            let (mut up, mut dn) = (p.clone(), p.clone());
            up[i] += h;
            dn[i] -= h;
            (law(&up, x) - law(&dn, x)) / (2.0 * h)
        })
        .collect();
    let mut var = 0.0;
    for i in 0..n {
        for j in 0..n {
            var += g[i] * fit.covariance[(i, j)] * g[j];
        }
    }
    (mid, 1.96 * var.max(0.0).sqrt())
}

/// Binned means with their error bars, then the law with its band, in `colour`.
#[allow(clippy::too_many_arguments)]
fn binned_over_law(
    chart: &mut super::XY<'_, '_>,
    bins: &[(f64, f64, f64)],
    fit: &crate::diagnose::ModelFit,
    law: &dyn Fn(&[f64], f64) -> f64,
    (x0, x1): (f64, f64),
    colour: RGBColor,
    bin_label: &str,
    law_label: &str,
) -> PlotResult {
    let xs: Vec<f64> = (0..=100)
        .map(|k| x0 + (x1 - x0) * k as f64 / 100.0)
        .collect();
    let band: Vec<(f64, f64, f64)> = xs
        .iter()
        .map(|&x| {
            let (m, h) = law_band(fit, law, x);
            (x, m - h, m + h)
        })
        .collect();
    let mut outline: Vec<(f64, f64)> = band.iter().map(|b| (b.0, b.2)).collect();
    outline.extend(band.iter().rev().map(|b| (b.0, b.1)));
    chart.draw_series([Polygon::new(outline, colour.mix(0.2).filled())])?;
    chart
        .draw_series(LineSeries::new(
            band.iter().map(|b| (b.0, 0.5 * (b.1 + b.2))),
            colour.stroke_width(2),
        ))?
        .label(law_label.to_string())
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], colour.stroke_width(2)));
    // Each bin's 95 % interval of its mean: a vertical bar with caps 1 % of the x span wide.
    let cap = 0.01 * (x1 - x0);
    for &(x, y, h) in bins {
        chart.draw_series([
            PathElement::new([(x, y - h), (x, y + h)], colour.stroke_width(1)),
            PathElement::new([(x - cap, y - h), (x + cap, y - h)], colour.stroke_width(1)),
            PathElement::new([(x - cap, y + h), (x + cap, y + h)], colour.stroke_width(1)),
        ])?;
    }
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label(bin_label.to_string())
        .legend(move |(x, y)| Circle::new((x + 7, y), 3, colour.filled()));
    chart.draw_series(
        bins.iter()
            .map(|&(x, y, _)| Circle::new((x, y), 3, colour.filled())),
    )?;
    Ok(())
}

/// Pendulum: f_r per test (linear and exact) with the mean and its 95 % interval.
pub fn pendulum(red: &PendulumReduction, title: &str, path: &Path) -> PlotResult {
    let root = canvas(path, (800, 500))?;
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
    let mut chart = Frame::FIGURE
        .y_area(80)
        .on(&root, title, 0.5f64..(n as f64 + 0.5), y0..y1)?;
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
        .draw()?;
    let band = RGBColor(70, 130, 180);
    chart
        .draw_series([Rectangle::new(
            [(0.5, lo), (n as f64 + 0.5, hi)],
            band.mix(0.15).filled(),
        )])?
        .label(format!(
            "mean ± 95 % (t): {:.5} [{lo:.5}, {hi:.5}]",
            mean.value
        ))
        .legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 15, y + 5)], band.mix(0.3).filled())
        });
    chart.draw_series(LineSeries::new(
        [(0.5, mean.value), (n as f64 + 0.5, mean.value)],
        band.stroke_width(2),
    ))?;
    chart
        .draw_series(red.tests.iter().enumerate().map(|(i, t)| {
            Circle::new(
                ((i + 1) as f64, t.rolling_resistance_linear),
                5,
                BLACK.filled(),
            )
        }))?
        .label("per test, linearised (Eq. 16)")
        .legend(|(x, y)| Circle::new((x + 7, y), 5, BLACK.filled()));
    chart
        .draw_series(red.tests.iter().enumerate().filter_map(|(i, t)| {
            t.exact.as_ref().map(|x| {
                TriangleMarker::new(((i + 1) as f64, x.rolling_resistance), 6, RED.filled())
            })
        }))?
        .label("per test, exact equation of motion (Eq. 13)")
        .legend(|(x, y)| TriangleMarker::new((x + 7, y), 6, RED.filled()));
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(root.present()?)
}

/// Inertia: per drop, grouped by mass, with each group's mean and t-interval.
pub(crate) fn inertia_drops(red: &InertiaReduction, path: &Path) -> PlotResult {
    let root = canvas(path, (900, 500))?;
    let n = red.drops.len();
    let (y0, y1) = range(
        red.drops.iter().map(|d| d.inertia_kgm2).chain(
            red.by_mass
                .iter()
                .flat_map(|g| [g.mean_kgm2 - g.t_half_width, g.mean_kgm2 + g.t_half_width]),
        ),
        0.1,
    );
    let mut chart = Frame::FIGURE.y_area(80).on(
        &root,
        "Wheel inertia per drop, by falling mass (95 % t-intervals)",
        0f64..(n as f64 + 1.0),
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("drop (file order)")
        .y_desc("I = m(g/a − 1)r²  [kg m²]")
        .y_label_formatter(&|v| format!("{v:.4}"))
        .draw()?;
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
            )?
            .label(format!(
                "{}: {:.5} ± {:.5} (t), report's 1.96·s/√n ± {:.5}",
                g.label, g.mean_kgm2, g.t_half_width, g.report_half_width_1_96
            ))
            .legend(move |(x, y)| Circle::new((x + 7, y), 4, color.filled()));
        chart.draw_series([Rectangle::new(
            [
                (first - 0.4, g.mean_kgm2 - g.t_half_width),
                (last + 0.4, g.mean_kgm2 + g.t_half_width),
            ],
            color.mix(0.15).filled(),
        )])?;
        chart.draw_series(LineSeries::new(
            [(first - 0.4, g.mean_kgm2), (last + 0.4, g.mean_kgm2)],
            color.stroke_width(2),
        ))?;
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    Ok(root.present()?)
}

/// Inertia: string torque against angular acceleration with the fitted line
/// m(g − a)r = I·α + τ_f.
pub(crate) fn inertia_torque(red: &InertiaReduction, path: &Path) -> PlotResult {
    let root = canvas(path, (800, 500))?;
    let (x0, x1) = range(red.drops.iter().map(|d| d.alpha_radps2).chain([0.0]), 0.05);
    let (y0, y1) = range(
        red.drops
            .iter()
            .map(|d| d.torque_nm)
            .chain([red.fit.friction_nm.value.min(0.0)]),
        0.05,
    );
    let mut chart = Frame::FIGURE.y_area(80).on(
        &root,
        "Falling-mass rig: torque against angular acceleration",
        x0..x1,
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("α = a/r  [rad/s²]")
        .y_desc("m(g − a)r  [N m]")
        .draw()?;
    chart
        .draw_series(
            red.drops
                .iter()
                .map(|d| Circle::new((d.alpha_radps2, d.torque_nm), 4, BLACK.filled())),
        )?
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
        ))?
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
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(root.present()?)
}

/// Spin-down: measured ω(t) per run with the method-2 fit (integrated from
/// each run's fitted start) and the method-1 parameters integrated the same way.
pub(crate) fn spindown_omega(
    data: &crate::rig::spindown::SpinData,
    diag: &crate::diagnose::TraceDiagnosis,
    method1: (f64, f64),
    path: &Path,
) -> PlotResult {
    use crate::rig::spindown::integrate;
    let root = canvas(path, (900, 550))?;
    let t_max = data
        .runs
        .iter()
        .map(|r| *r.t_s.last().unwrap())
        .fold(0.0, f64::max);
    let (w0, w1) = range(data.runs.iter().flat_map(|r| r.value.iter().copied()), 0.05);
    let mut chart = Frame::FIGURE.on(
        &root,
        "Spin-down: ω(t), measured and fitted (method 2 solid, method 1 dashed)",
        0f64..t_max * 1.02,
        w0..w1,
    )?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("ω [rad/s]")
        .draw()?;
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
            )?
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
        chart.draw_series(LineSeries::new(
            fine.iter().zip(&w_fit).map(|(t, w)| (t - t0, *w)),
            color.stroke_width(2),
        ))?;
        let w_m1 = integrate(
            &fine,
            ext.nuisance[k][0],
            data.inertia_kgm2,
            method1.0,
            method1.1,
            0.0,
        );
        chart.draw_series(DashedLineSeries::new(
            fine.iter().zip(&w_m1).map(|(t, w)| (t - t0, *w)),
            6,
            4,
            color.mix(0.6).stroke_width(1),
        ))?;
    }
    legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(root.present()?)
}

/// Spin-down: resisting moment I·dω/dt against ω (report figure 16). The
/// points are finite differences of the log, for looking only; the curve is
/// the fitted law, which was fitted to ω(t) itself.
pub(crate) fn spindown_moment(
    data: &crate::rig::spindown::SpinData,
    diag: &crate::diagnose::TraceDiagnosis,
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (900, 550))?;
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
    let lin = ext.index_of(0);
    let (b, c) = (ext.params[0], ext.params[1]);
    let linear = lin.map(|j| ext.params[j]).unwrap_or(0.0);
    let (x0, x1) = range(pts.iter().map(|p| p.0), 0.05);
    // Twenty bins over the speeds run.
    let bins = binned(&pts, (x1 - x0) / 20.0);
    let (y0, y1) = range(
        bins.iter()
            .flat_map(|b| [b.1 - b.2, b.1 + b.2])
            .chain([0.0]),
        0.08,
    );
    let mut chart = Frame::FIGURE.font(17).y_area(70).on(
        &root,
        "Spin-down: resisting moment I·dω/dt against ω (binned means ± 95 %; fitted law ± 95 % band)",
        x0..x1,
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("ω [rad/s]")
        .y_desc("moment [N m]")
        .draw()?;
    let law = move |p: &[f64], w: f64| p[0] + p[1] * w * w + lin.map(|j| p[j]).unwrap_or(0.0) * w;
    binned_over_law(
        &mut chart,
        &bins,
        ext,
        &law,
        (x0, x1),
        PALETTE[3],
        "−I·Δω/Δt, mean per bin of ω",
        &format!(
            "B + C·ω²{}: B = {b:.3e} N m, C = {c:.3e} N m s²",
            if linear != 0.0 { " + b·ω" } else { "" }
        ),
    )?;
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(root.present()?)
}

/// Spin-down: energy split per run (report figures 14–15), stacked bars in J.
pub(crate) fn energy_bars(splits: &[crate::rig::spindown::EnergySplit], path: &Path) -> PlotResult {
    let root = canvas(path, (800, 500))?;
    let top = splits.iter().map(|s| s.kinetic_drop_j).fold(0.0, f64::max) * 1.15;
    let n = splits.len();
    let mut chart = Frame::FIGURE.on(
        &root,
        "Where the wheel's kinetic energy goes, per run",
        -0.5f64..(n as f64 - 0.5),
        0f64..top.max(1e-9),
    )?;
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
        .draw()?;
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
            }))?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.filled()));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(root.present()?)
}

/// Residuals of the baseline and the extended fit, against time from each
/// run's start and against speed, one colour per run, under one title.
pub fn residuals(
    diag: &crate::diagnose::TraceDiagnosis,
    times: &[Vec<f64>],
    speeds: &[Vec<f64>],
    y_label: &str,
    speed_label: &str,
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (1000, 730))?;
    let named = diag.diagnosis.effect_names();
    let title = format!(
        "Residuals per run (one colour each, {} runs): the baseline fit, then with {}",
        times.len(),
        if named.is_empty() {
            "nothing found (extended = baseline)".to_string()
        } else {
            named.join(" + ")
        }
    );
    let root = root.titled(&title, ("sans-serif", 17))?;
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
            let mut chart = Frame::PANEL.on(panel, format!("{name} residuals"), x0..x1, y0..y1)?;
            chart.configure_mesh().x_desc(*xl).y_desc(y_label).draw()?;
            for (k, (r, x)) in res.iter().zip(xs.iter()).enumerate() {
                let color = PALETTE[k % PALETTE.len()];
                let off = if col == 0 { x[0] } else { 0.0 };
                chart.draw_series(
                    x.iter()
                        .zip(r)
                        .map(|(xv, rv)| Circle::new((xv - off, *rv), 2, color.filled())),
                )?;
            }
            chart.draw_series(LineSeries::new(
                [(x0, 0.0), (x1, 0.0)],
                BLACK.stroke_width(1),
            ))?;
        }
    }
    Ok(root.present()?)
}

/// Coast-down: resisting force against speed for each direction — the
/// differenced log's means per 1 km/h with their 95 % intervals, over the
/// fitted law with its 95 % band.
pub(crate) fn coastdown_force(
    model: &crate::rig::coastdown::CoastData,
    out: &crate::diagnose::TraceDiagnosis,
    path: &Path,
) -> PlotResult {
    use crate::diagnose::TraceModel;
    use crate::rig::coastdown::decel;
    let root = canvas(path, (900, 550))?;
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
    let ext = &out.extended;
    let cands = model.candidates();
    let active: Vec<crate::diagnose::Effect> =
        ext.active.iter().map(|&c| cands[c].effect).collect();
    let nb = ext.n_baseline;
    // 1 km/h bins of speed, per direction.
    let by_dir = |dir: f64| -> Vec<(f64, f64)> {
        pts.iter()
            .filter(|p| p.2 == dir)
            .map(|p| (p.0, p.1))
            .collect()
    };
    let bins: Vec<(f64, Vec<Bin>)> = [1.0, -1.0]
        .iter()
        .map(|&d| (d, binned(&by_dir(d), 1.0 / 3.6)))
        .filter(|(_, b)| !b.is_empty())
        .collect();
    let (y0, y1) = range(
        bins.iter()
            .flat_map(|(_, b)| b.iter().flat_map(|b| [b.1 - b.2, b.1 + b.2]))
            .chain([0.0]),
        0.08,
    );
    let mut chart = Frame::FIGURE.font(17).on(
        &root,
        "Coast-down: resisting force against speed (1 km/h bins ± 95 %; fitted law ± 95 % band)",
        x0..x1,
        y0..y1,
    )?;
    chart
        .configure_mesh()
        .x_desc("v [m/s]")
        .y_desc("force [N]")
        .draw()?;
    for (dir, b) in &bins {
        let (colour, name) = if *dir > 0.0 {
            (PALETTE[0], "direction +1")
        } else {
            (PALETTE[3], "direction −1")
        };
        let d = *dir;
        let active = active.clone();
        let law = move |p: &[f64], v: f64| {
            let effects: Vec<(crate::diagnose::Effect, f64)> = active
                .iter()
                .enumerate()
                .map(|(k, &e)| (e, p[nb + k]))
                .collect();
            -veh.mass_effective_kg * decel(v, veh, p[0], p[1], &effects, d)
        };
        binned_over_law(
            &mut chart,
            b,
            ext,
            &law,
            (x0, x1),
            colour,
            &format!("{name}: −m_eff·Δv/Δt, mean per bin"),
            &format!("{name}: fitted law"),
        )?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(root.present()?)
}

/// Road load: each arc's virtual elevation (the altitude the fitted balance
/// implies, started at the logged altitude, or at 0 without one) beside the
/// logged altitude, against time from the first arc's start. A right model on
/// a flat track draws flat lines; a drag area too small, lines that climb.
pub(crate) fn virtual_elevation(
    times: &[Vec<f64>],
    logged: &[Option<Vec<f64>>],
    virtual_m: &[Vec<f64>],
    path: &Path,
) -> PlotResult {
    let root = canvas(path, (1000, 520))?;
    let t0 = times
        .iter()
        .filter_map(|t| t.first())
        .copied()
        .fold(f64::INFINITY, f64::min);
    let start = |k: usize| logged[k].as_ref().map_or(0.0, |h| h[0]);
    let lines: Vec<Vec<(f64, f64)>> = (0..times.len())
        .map(|k| {
            times[k]
                .iter()
                .zip(&virtual_m[k])
                .map(|(t, h)| (t - t0, h + start(k)))
                .collect()
        })
        .collect();
    let logs: Vec<Vec<(f64, f64)>> = (0..times.len())
        .filter_map(|k| {
            logged[k]
                .as_ref()
                .map(|h| times[k].iter().zip(h).map(|(t, h)| (t - t0, *h)).collect())
        })
        .collect();
    let (x0, x1) = range(lines.iter().flatten().map(|p| p.0), 0.01);
    let (y0, y1) = range(lines.iter().chain(&logs).flatten().map(|p| p.1), 0.05);
    let mut chart = Frame::FIGURE.on(
        &root,
        "Virtual elevation (Chung): the altitude the fitted road load implies, per arc, beside the logged one",
        x0..x1.max(x0 + 1e-9),
        y0..y1.max(y0 + 1e-9),
    )?;
    chart
        .configure_mesh()
        .x_desc("t [s] from the first arc's start")
        .y_desc("altitude [m]")
        .draw()?;
    for (k, l) in logs.iter().enumerate() {
        let s = chart.draw_series(LineSeries::new(
            l.iter().copied(),
            BLACK.mix(0.5).stroke_width(1),
        ))?;
        if k == 0 {
            s.label("logged altitude")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], BLACK.mix(0.5)));
        }
    }
    for (k, l) in lines.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let s = chart.draw_series(LineSeries::new(l.iter().copied(), color.stroke_width(2)))?;
        if k == 0 {
            s.label("virtual elevation (one colour per arc)")
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2))
                });
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(root.present()?)
}

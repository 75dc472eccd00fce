//! The one calibrated constant of the engine model: `engine_efficiency_peak`.
//!
//! The report's strategy-0 table (section D.4: seven on/off bands on Lausitz,
//! 7 laps from a standing start) is the only measurement of the whole car and
//! engine together. Fuel is inversely proportional to the efficiency (up to the
//! small fixed fuel per start), so the fit is one-dimensional: the efficiency
//! that makes the mean of ln(km/L_sim / km/L_report) over the seven rows zero,
//! found by the secant method. Mean speeds are not fitted: they follow from the
//! vehicle model and the assumed torque curve.

use super::race::{Car, RaceOptions, Strategy};
use super::track::Track;
use serde::Serialize;

/// Report section D.4, strategy 0: (on km/h, off km/h, km/L, mean speed km/h).
pub const REPORT_STRATEGY_0: [(f64, f64, f64, f64); 7] = [
    (25.0, 35.0, 1351.0, 29.6),
    (26.0, 36.0, 1300.0, 30.6),
    (27.0, 37.0, 1234.0, 31.6),
    (25.0, 36.0, 1339.0, 30.04),
    (26.0, 37.0, 1269.0, 31.0),
    (25.0, 37.0, 1271.0, 30.5),
    (24.0, 37.0, 1331.0, 29.9),
];

#[derive(Debug, Clone, Serialize)]
/// One row of the strategy-0 table: the report's and the simulator's values.
pub struct Row {
    pub on_kmh: f64,
    pub off_kmh: f64,
    pub km_per_l: f64,
    pub km_per_l_report: f64,
    pub mean_speed_kmh: f64,
    pub mean_speed_kmh_report: f64,
}

#[derive(Debug, Clone, Serialize)]
/// The calibrated engine efficiency and the table it reproduces.
pub struct Calibration {
    pub efficiency_peak: f64,
    pub rows: Vec<Row>,
    /// Largest |km/L − report|/report over the rows.
    pub worst_km_per_l: f64,
    /// Largest |mean speed − report| over the rows, km/h.
    pub worst_mean_speed_kmh: f64,
}

/// Run the seven rows with `car` as it is.
pub fn table(car: &Car, track: &Track, opts: &RaceOptions) -> Vec<Row> {
    REPORT_STRATEGY_0
        .iter()
        .map(|&(on, off, kml, vm)| {
            let r = car.race(
                track,
                &Strategy::Band {
                    on_kmh: on,
                    off_kmh: off,
                },
                opts,
            );
            Row {
                on_kmh: on,
                off_kmh: off,
                km_per_l: r.km_per_l,
                km_per_l_report: kml,
                mean_speed_kmh: r.mean_speed_kmh,
                mean_speed_kmh_report: vm,
            }
        })
        .collect()
}

fn mean_log_ratio(rows: &[Row]) -> f64 {
    rows.iter()
        .map(|r| (r.km_per_l / r.km_per_l_report).ln())
        .sum::<f64>()
        / rows.len() as f64
}

/// Fit `engine_efficiency_peak`.
pub fn calibrate(car: &Car, track: &Track, opts: &RaceOptions) -> Calibration {
    let mut c = car.clone();
    let f = |eta: f64, c: &mut Car| {
        c.engine.efficiency_peak = eta;
        mean_log_ratio(&table(c, track, opts))
    };
    let (mut x0, mut x1) = (
        car.engine.efficiency_peak,
        car.engine.efficiency_peak * 1.05,
    );
    let (mut f0, mut f1) = (f(x0, &mut c), f(x1, &mut c));
    for _ in 0..20 {
        if (f1 - f0).abs() < 1e-15 {
            break;
        }
        let x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
        x0 = x1;
        f0 = f1;
        x1 = x2;
        f1 = f(x1, &mut c);
        if f1.abs() < 1e-9 {
            break;
        }
    }
    c.engine.efficiency_peak = x1;
    let rows = table(&c, track, opts);
    Calibration {
        efficiency_peak: x1,
        worst_km_per_l: rows
            .iter()
            .map(|r| (r.km_per_l / r.km_per_l_report - 1.0).abs())
            .fold(0.0, f64::max),
        worst_mean_speed_kmh: rows
            .iter()
            .map(|r| (r.mean_speed_kmh - r.mean_speed_kmh_report).abs())
            .fold(0.0, f64::max),
        rows,
    }
}

//! `vera-rig calibrate`: the engine model's one calibrated constant, fitted
//! to the report's strategy-0 table (section D.4).

use super::context::{display, parameters_json, Loaded, Parameters};
use super::Output;
use crate::cli::Common;
use crate::io::measurements::RunLog;
use crate::sheet::{Parameter, Sheet, Source, SourceKind};
use crate::sim::calibrate::{Calibration, LogCalibration};
use crate::uncertainty::CONDITIONAL_ON;
use anyhow::{bail, Result};
use indexmap::IndexMap;
use serde::Serialize;
use serde_json::Map;
use std::path::Path;

/// `calibrate --json`.
#[derive(Debug, Serialize)]
pub struct CalibrateResult {
    pub command: &'static str,
    pub parameters: Parameters,
    pub calibration: Calibration,
}

/// Fit `engine_efficiency_peak` so that the simulator reproduces the strategy-0 table on `track_path`.
pub fn run(common: &Common, track_path: &Path) -> Result<Output> {
    let Loaded { car, track, .. } = Loaded::new(common, track_path)?;
    let c = crate::sim::calibrate::calibrate(&car, &track, &Default::default())
        .map_err(|e| anyhow::anyhow!("{}: {e}", display(&common.data)))?;
    // The report's table is the truth here: an efficiency out of its range is the sheet's car's fault.
    if !c.efficiency_peak.is_finite() {
        bail!(
            "{}: no engine efficiency makes this sheet's car burn the report's strategy-0 fuel on {} (the fit found none: the car may not race the table's strategies); the sheet's car is not the report's (check its resistance and engine keys), or the track is not the one the table was driven on (the report's Lausitz)",
            display(&common.data),
            display(track_path)
        );
    }
    if let Some(r) =
        crate::ranges::outside_sheet_range("engine_efficiency_peak", "1", c.efficiency_peak)
    {
        bail!(
            "{}: the engine efficiency that makes this sheet's car burn the report's strategy-0 fuel on {} is {:.4}, expected {}; the sheet's car is not the report's (check its resistance and engine keys), or the track is not the one the table was driven on (the report's Lausitz)",
            display(&common.data),
            display(track_path),
            c.efficiency_peak,
            r.expected()
        );
    }
    let mut source = Source::measured("calibrate", "report section D.4 strategy-0 table", "", 7);
    source.kind = SourceKind::Fitted;
    source.rig = None;
    source.method = Some(format!(
        "vera-rig calibrate: secant fit of the mean log km/L ratio over the seven rows, {}, 7 laps",
        display(track_path)
    ));
    source.note = Some("The one calibrated constant of the assumed engine model; the report does not describe its engine model.".into());
    let efficiency = Parameter {
        value: (c.efficiency_peak * 1e6).round() / 1e6,
        unit: "1".into(),
        ci95: None,
        source,
        extra: Map::new(),
    };
    let mut up = IndexMap::new();
    up.insert("engine_efficiency_peak".to_string(), efficiency);
    let text = crate::render::text::calibration(&c, &display(track_path));
    let result = CalibrateResult {
        command: "calibrate",
        parameters: parameters_json(&up),
        calibration: c,
    };
    Ok(Output::new(&result, text)?.with_updates(up))
}

/// `calibrate --log --json`.
#[derive(Debug, Serialize)]
pub struct LogCalibrateResult {
    pub command: &'static str,
    pub input: String,
    pub parameters: Parameters,
    pub calibration: LogCalibration,
    /// How a GPS export became the run log (absent for an odometer log).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gps: Option<crate::gpslog::GpsSummary>,
    /// What reading the log did (its one summary line).
    pub details: LogDetails,
}

/// `calibrate --log --json`'s `details`.
#[derive(Debug, Serialize)]
pub struct LogDetails {
    pub log: crate::io::measurements::RunLogSummary,
}

/// Fit `engine_efficiency_peak` to the fuel of the run log `log` (or the
/// weighed total `fuel_ml`), at the logged speeds and engine states.
pub fn run_log(
    common: &Common,
    log: &Path,
    track: &Path,
    fuel_ml: Option<f64>,
    columns: Option<&[String]>,
) -> Result<Output> {
    if let Some(f) = fuel_ml {
        if !(f.is_finite() && f > 0.0 && f <= 1e5) {
            anyhow::bail!("--fuel-ml {f}: expected a fuel total above 0 and at most 100000 mL");
        }
    }
    let sheet = crate::sheet::Sheet::read(&common.data)?;
    let car = crate::sim::check::checked_car(&sheet, &display(&common.data))
        .map_err(anyhow::Error::msg)?;
    if car.electric().is_some() {
        if fuel_ml.is_some() {
            anyhow::bail!("--fuel-ml: the sheet's car is electric; its log's power_w is the energy it calibrates against");
        }
        return run_electric_log(&car, log, columns, track);
    }
    super::context::refuse_electric_log(common, log, columns)?;
    // A GPS export is matched onto the track (read only for one).
    let read = crate::gpslog::read_race_log(log, columns, &car, || crate::io::read_track(track))?;
    let run = &read.log;
    let gps_notes = read.gps.as_ref().map(|g| g.notes()).unwrap_or_default();
    let input = display(log);
    let c = crate::sim::calibrate::from_log(&car, run, fuel_ml)
        .map_err(|e| anyhow::anyhow!("{input}: {e}"))?;
    let mut source = Source::measured("calibrate", &input, "", c.burns);
    source.kind = SourceKind::Fitted;
    source.rig = None;
    source.method = Some(match fuel_ml {
        Some(f) => format!("vera-rig calibrate --log: the burns' model fuel at the logged speeds against a weighed {f} mL"),
        None => "vera-rig calibrate --log: ratio estimator of the logged fuel per burn against the model's at the logged speeds, Student-t interval over the burns".into(),
    });
    let (value, ci95) = rounded_within(c.efficiency_peak, c.ci95, 1e-6);
    let dependences = dependences(&sheet, run, fuel_ml, (c.efficiency_peak, c.starts));
    let mut extra = Map::new();
    if !dependences.is_empty() {
        source.note = Some(format!(
            "Fitted given the sheet's assumed engine shape: {CONDITIONAL_ON} keeps the log's burn time at each speed, and `uncertainty` moves η with a drawn shape as a refit on this log would, so that the shape's uncertainty is not counted twice; the ci95 is the fit's, given the shape."
        ));
        extra.insert(
            CONDITIONAL_ON.into(),
            serde_json::Value::Object(dependences.clone()),
        );
    }
    let efficiency = Parameter {
        value,
        unit: "1".into(),
        ci95: Some(ci95),
        source,
        extra,
    };
    let mut up = IndexMap::new();
    up.insert("engine_efficiency_peak".to_string(), efficiency);
    let text = format!(
        "Calibration of engine_efficiency_peak on the fuel of {input}: {:.5} [{:.5}, {:.5}] (was {:.5}); \
         {} burns, {:.3} mL logged against {:.3} mL the sheet's engine burns at the logged speeds\n",
        c.efficiency_peak,
        c.ci95[0],
        c.ci95[1],
        c.efficiency_before,
        c.burns,
        c.fuel_logged_l * 1000.0,
        c.fuel_model_l * 1000.0
    ) + &format!("  read {}\n", run.summary().line(&input))
        + &gps_notes.iter().map(|n| format!("  {n}\n")).collect::<String>()
        + &dependences_text(&dependences);
    let result = LogCalibrateResult {
        command: "calibrate",
        input,
        parameters: parameters_json(&up),
        calibration: c,
        details: LogDetails {
            log: read.log.summary(),
        },
        gps: read.gps,
    };
    Ok(Output::new(&result, text)?.with_updates(up))
}

/// What `uncertainty` needs to carry the calibration with a drawn shape
/// (issue 29 item 8, [`crate::uncertainty::follow_calibrations`]): the
/// burns' time at each speed, the weighed total and starts (with
/// `--fuel-ml`), and for the text how far η moves per σ of each uncertain
/// value (the same rule at ±σ, one value at a time; kept where it moves).
fn dependences(
    sheet: &Sheet,
    run: &RunLog,
    fuel_ml: Option<f64>,
    (eta, starts): (f64, usize),
) -> Map<String, serde_json::Value> {
    let profile = crate::sim::calibrate::burn_time_at_speed(run, fuel_ml.is_some());
    let mut dep = Map::new();
    dep.insert(
        "burn_time_at_speed".into(),
        serde_json::json!({
            "speed_kmh": profile.iter().map(|p| (p.0 * 3.6 * 1e3).round() / 1e3).collect::<Vec<_>>(),
            "seconds": profile.iter().map(|p| (p.1 * 1e3).round() / 1e3).collect::<Vec<_>>(),
        }),
    );
    if let Some(f) = fuel_ml {
        dep.insert(
            "weighed".into(),
            serde_json::json!({"fuel_l": f / 1000.0, "starts": starts}),
        );
    }
    let mut with_dep = sheet.clone();
    if let Some(p) = with_dep.parameters.get_mut("engine_efficiency_peak") {
        p.value = eta;
        p.extra.insert(
            CONDITIONAL_ON.into(),
            serde_json::Value::Object(dep.clone()),
        );
    }
    let eta_at = |u: &crate::uncertainty::Uncertain, d: f64| {
        let mut s = with_dep.clone();
        u.set(&mut s, u.value + d);
        crate::uncertainty::follow_calibrations(&mut s, &with_dep).ok()?;
        s.get("engine_efficiency_peak").map(|p| p.value)
    };
    let moves: Map<String, serde_json::Value> = crate::uncertainty::uncertain_parameters(sheet)
        .iter()
        .filter(|u| u.extension.is_none() && u.key != "engine_efficiency_peak")
        .filter_map(|u| {
            let m = match (eta_at(u, u.sigma), eta_at(u, -u.sigma)) {
                (Some(a), Some(b)) => Some((a - b) / 2.0),
                _ => None,
            };
            m.is_none_or(|m| m.abs() > 1e-9 * eta)
                .then(|| (u.key.clone(), serde_json::json!(m)))
        })
        .collect();
    if moves.is_empty() {
        return Map::new();
    }
    dep.insert(
        "moves_eta_per_sigma".into(),
        serde_json::Value::Object(moves),
    );
    dep
}

/// The text's line for the calibration's dependences, largest first.
fn dependences_text(d: &Map<String, serde_json::Value>) -> String {
    let Some(moves) = d.get("moves_eta_per_sigma").and_then(|m| m.as_object()) else {
        return String::new();
    };
    let mut rows: Vec<(&String, Option<f64>)> =
        moves.iter().map(|(k, v)| (k, v.as_f64())).collect();
    rows.sort_by(|a, b| {
        let key = |m: Option<f64>| m.map_or(f64::INFINITY, f64::abs);
        key(b.1).total_cmp(&key(a.1))
    });
    let list: Vec<String> = rows
        .iter()
        .map(|(k, m)| match m {
            Some(m) => format!("{k} {m:+.5}"),
            None => format!("{k} (its car burns nothing at ±σ)"),
        })
        .collect();
    format!(
        "  fitted given the assumed shape; η per σ of each: {} (`uncertainty` moves η with them)\n",
        list.join(", ")
    )
}

/// `calibrate --log --json` of an electric car.
#[derive(Debug, Serialize)]
pub struct ElectricCalibrateResult {
    pub command: &'static str,
    pub input: String,
    pub parameters: Parameters,
    pub calibration: crate::sim::electric_calibrate::ElectricCalibration,
    /// How a logger's export was read (empty for the tidy electric run log).
    pub warnings: Vec<String>,
}

/// Fit `idle_power` and `controller_efficiency` to an electric car's run log.
fn run_electric_log(
    car: &crate::sim::race::Car,
    log: &Path,
    columns: Option<&[String]>,
    track: &Path,
) -> Result<Output> {
    let input = display(log);
    let (run, read_notes) = crate::powerlog::electric::read_electric_run(log, columns, || {
        Ok(crate::io::read_track(track)?)
    })?;
    let c = crate::sim::electric_calibrate::from_electric_log(car, &run)
        .map_err(|e| anyhow::anyhow!("{input}: {e}"))?;
    let fitted = |method: String, n: usize| {
        let mut source = Source::measured("calibrate", &input, "", n);
        source.kind = SourceKind::Fitted;
        source.rig = None;
        source.method = Some(method);
        source
    };
    let (idle, idle_ci) = rounded_within(c.idle_power_w, c.idle_ci95, 1e-3);
    let (eta_c, eta_c_ci) = rounded_within(c.controller_efficiency, c.ci95, 1e-6);
    let mut up = IndexMap::new();
    up.insert(
        "idle_power".to_string(),
        Parameter {
            value: idle,
            unit: "W".into(),
            ci95: Some(idle_ci),
            source: fitted(
                format!("vera-rig calibrate --log: mean logged power of the glides (throttle 0, each after its first {} s), less the pack's loss; Student-t interval over the glides", crate::sim::electric_calibrate::GLIDE_SETTLE_S),
                c.glides,
            ),
            extra: Map::new(),
        },
    );
    up.insert(
        "controller_efficiency".to_string(),
        Parameter {
            value: eta_c,
            unit: "1".into(),
            ci95: Some(eta_c_ci),
            source: fitted(
                "vera-rig calibrate --log: the pulses' model battery energy at the logged speeds and throttles equated to the logged energy; ratio-estimator interval over the pulses, the idle's interval carried".into(),
                c.pulses,
            ),
            extra: Map::new(),
        },
    );
    let text = format!(
        "Calibration of an electric car on the battery power of {input}:\n  idle_power {:.2} W [{:.2}, {:.2}] (was {:.2}) from {} glides\n  controller_efficiency {:.4} [{:.4}, {:.4}] (was {:.4}) from {} pulses: {:.2} Wh logged against {:.2} Wh the model draws at the fit\n  read {input}: {} samples, drive on {:.0} s\n",
        c.idle_power_w,
        c.idle_ci95[0],
        c.idle_ci95[1],
        c.idle_before_w,
        c.glides,
        c.controller_efficiency,
        c.ci95[0],
        c.ci95[1],
        c.efficiency_before,
        c.pulses,
        c.energy_logged_wh,
        c.energy_model_wh,
        run.t_s.len(),
        (1..run.t_s.len())
            .filter(|&k| run.driving(k - 1))
            .map(|k| run.t_s[k] - run.t_s[k - 1])
            .sum::<f64>(),
    );
    let mut text = text;
    for n in &read_notes {
        text.push_str(&format!("  {n}\n"));
    }
    let result = ElectricCalibrateResult {
        command: "calibrate",
        input,
        parameters: parameters_json(&up),
        calibration: c,
        warnings: read_notes,
    };
    Ok(Output::new(&result, text)?.with_updates(up))
}

/// A fitted value rounded to `step` for the sheet, with its interval rounded
/// outward to the same step (and widened to hold the value), so that the
/// written value always lies inside its written interval (issue 31 item 8:
/// eight `engine_efficiency_peak` values were rounded out of their own ci95).
fn rounded_within(value: f64, ci: [f64; 2], step: f64) -> (f64, [f64; 2]) {
    let v = (value / step).round() * step;
    let lo = (ci[0].min(value) / step).floor() * step;
    let hi = (ci[1].max(value) / step).ceil() * step;
    (v, [lo.min(v), hi.max(v)])
}

#[cfg(test)]
mod tests {
    use super::rounded_within;

    #[test]
    fn a_rounded_value_stays_inside_its_rounded_interval() {
        // By hand: 0.1698004 in [0.16979, 0.1698001] (an interval tighter than the step).
        let (v, [lo, hi]) = rounded_within(0.1698004, [0.16979, 0.1698001], 1e-6);
        assert!((v - 0.169800).abs() < 1e-12);
        assert!(lo <= v && v <= hi, "{lo} {v} {hi}");
        assert!((lo - 0.169790).abs() < 1e-12 && (hi - 0.169801).abs() < 1e-12);
        // A zero-width interval at the value.
        let (v, [lo, hi]) = rounded_within(0.15000049, [0.15000049; 2], 1e-6);
        assert!(lo <= v && v <= hi, "{lo} {v} {hi}");
    }
}

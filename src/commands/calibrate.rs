//! `vera-rig calibrate`: the engine model's one calibrated constant, fitted
//! to the report's strategy-0 table (section D.4).

use super::context::{display, parameters_json, Loaded, Parameters};
use super::Output;
use crate::cli::Common;
use crate::sheet::{Parameter, Source, SourceKind};
use crate::sim::calibrate::Calibration;
use anyhow::Result;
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
    let c = crate::sim::calibrate::calibrate(&car, &track, &Default::default());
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

//! `diagnose`'s details: the replay, the race comparison and what the fit saw (the types of its `--json` `details`, which the text prints too).

use crate::diagnose::replay::{BeforeAfter, BeforeAfterMeasured, RaceComparison};
use crate::diagnose::run::{Alignment, CannotShow, RunTrial};
use serde::Serialize;
use serde_json::Value;

/// The free replays of every lap, plain and extended.
#[derive(Debug, Clone, Serialize)]
pub struct FreeLaps {
    pub km_per_l: BeforeAfter<f64>,
    pub fuel_l: BeforeAfter<f64>,
}

/// `details.replay` (INTERFACE.md).
#[derive(Debug, Clone, Serialize)]
pub struct ReplayDetails {
    pub speed_rmse_kmh: BeforeAfter<f64>,
    pub per_lap_rmse_kmh: BeforeAfter<Vec<f64>>,
    pub method: &'static str,
    pub km_per_l: BeforeAfterMeasured,
    pub fuel_l: BeforeAfterMeasured,
    /// An electric car's: the energy the fitted arcs draw (before, after) and
    /// the log's own (`power_w` integrated), Wh, and km/kWh of each.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_wh: Option<BeforeAfterMeasured>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<BeforeAfterMeasured>,
    pub free_laps: FreeLaps,
}

#[derive(Debug, Clone, Serialize)]
/// `diagnose --json`'s `details` (INTERFACE.md).
pub struct DiagnoseDetails {
    pub method: &'static str,
    pub alignment: Alignment,
    pub arcs: usize,
    pub samples: usize,
    pub mean_speed_kmh: f64,
    pub residual_rmse_kmh: f64,
    pub warnings: Vec<String>,
    pub cannot_show: Vec<CannotShow>,
    pub replay: ReplayDetails,
    pub race: Option<RaceComparison>,
    pub residual_speed_by_position_kmh: Vec<(f64, f64)>,
    pub trials: Vec<RunTrial>,
    pub extensions: Vec<Value>,
    /// How a GPS export became the run log (absent for an odometer log).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gps: Option<crate::gpslog::GpsSummary>,
    /// What reading the log did (its one summary line).
    pub log: crate::io::measurements::RunLogSummary,
}

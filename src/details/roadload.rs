//! `roadload`'s details (the types of its `--json` `details`, which the text prints too).

use crate::fit::Estimate;
use crate::powerlog::ReadSummary;
use crate::rig::roadload::reduce::{Assumed, Contribution};
use crate::rig::roadload::{RoadVehicle, Separability};
use serde::Serialize;

/// Assumed relative standard uncertainties of values given by flag (assumed:
/// a scale reading with clothing, a density from a forecast, a drive's
/// efficiency from a catalogue, a tyre's C_rr from a table).
pub const MASS_REL: f64 = 0.02;
pub const AIR_DENSITY_REL: f64 = 0.02;
pub const EFFICIENCY_REL: f64 = 0.02;
pub const ROLLING_REL: f64 = 0.25;

/// One configuration's result.
#[derive(Debug, Clone, Serialize)]
pub struct Configuration {
    pub label: String,
    pub input: String,
    pub arcs: usize,
    pub drag_area: Interval,
    pub rolling_resistance: Interval,
}

/// A value with its 95 % interval, as the contract prints it.
#[derive(Debug, Clone, Serialize)]
pub struct Interval {
    pub value: f64,
    pub ci95: [f64; 2],
}

impl From<&Estimate> for Interval {
    fn from(e: &Estimate) -> Interval {
        Interval {
            value: e.value,
            ci95: e.ci95(),
        }
    }
}

/// A configuration's drag area minus the first's.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    pub a: String,
    pub b: String,
    pub drag_area: Interval,
}

/// One log as read.
#[derive(Debug, Clone, Serialize)]
pub struct LogRead {
    pub input: String,
    pub summary: ReadSummary,
}

/// `details` of `roadload --json`.
#[derive(Debug, Clone, Serialize)]
pub struct RoadloadDetails {
    pub separable: bool,
    pub separability: Separability,
    pub drive_efficiency_fitted: bool,
    pub drive_efficiency_note: String,
    /// The intervals are cluster-robust (laps as clusters), wider than the AR(1) model's.
    pub robust_intervals: bool,
    pub logs: Vec<LogRead>,
    pub vehicle: RoadVehicle,
    pub altitude: &'static str,
    pub assumptions: Vec<Assumed>,
    pub contributions: Vec<Contribution>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub by: Option<&'static str>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub configurations: Vec<Configuration>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub differences: Vec<Difference>,
    pub rmse_mps: f64,
}

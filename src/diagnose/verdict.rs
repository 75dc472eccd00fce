//! The diagnosis block of a rig's JSON output (INTERFACE.md, "JSON output"):
//! the baseline fit, the effects of the vocabulary the data demand, the groups
//! the data cannot tell apart, the extended fit and its held-out check.

use serde::Serialize;

/// The fixed vocabulary of effects (INTERFACE.md, "Effects").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Effect {
    SpeedLinear,
    ConstantDrag,
    QuadraticDrag,
    Wind,
    Grade,
    Cornering,
    Drivetrain,
}

#[derive(Debug, Clone, Serialize)]
/// A fit as the diagnosis reports it: its terms, RMSE and AICc.
pub struct FitSummary {
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub terms: Vec<String>,
    pub rmse: f64,
    pub aicc: f64,
}

#[derive(Debug, Clone, Serialize)]
/// An effect the data demand, with its interval and the tests it passed.
pub struct FoundEffect {
    pub effect: Effect,
    pub value: f64,
    pub unit: String,
    pub ci95: Option<[f64; 2]>,
    /// AICc of the extended fit minus the baseline's (negative = better).
    pub delta_aicc: f64,
    pub p_value: f64,
    /// `wind` on a run log: the direction it blows from, degrees (0 = the track's +x, counter-clockwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from_deg: Option<f64>,
    /// `grade` on a run log: the lap stretch, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub to_m: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
/// Effects the data cannot tell apart, and why.
pub struct Undecidable {
    pub effects: Vec<Effect>,
    pub why: String,
}

#[derive(Debug, Clone, Serialize)]
/// The held-out check of the baseline against the extended model.
pub struct Heldout {
    pub baseline_rmse: f64,
    pub extended_rmse: f64,
    /// How the held-out data were chosen.
    pub scheme: String,
}

/// The smallest size of a candidate not named that this data would have
/// named with 90 % power: (t_{1−α/2} + z_{0.90})·σ̂ of its estimate.
#[derive(Debug, Clone, Serialize)]
pub struct Detectable {
    pub effect: Effect,
    pub min_value: f64,
    pub unit: String,
}

/// The residual model the tests and intervals used.
#[derive(Debug, Clone, Serialize)]
pub struct NoiseModel {
    /// "white", "ar1", or "ar1+white" (AR(1) with a white share beside it).
    pub model: String,
    /// Lag-1 correlation between consecutive samples (0 for white).
    pub rho: f64,
    /// The white share of the noise's variance beside the AR(1) (a
    /// display's rounding), where the model has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub white_share: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
/// The diagnosis block of a command's JSON (INTERFACE.md).
pub struct Diagnosis {
    pub baseline: FitSummary,
    pub effects: Vec<FoundEffect>,
    pub undecidable: Vec<Undecidable>,
    pub extended: FitSummary,
    pub heldout: Heldout,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub detectable: Vec<Detectable>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseModel>,
}

//! `coastdown`'s details (the types of its `--json` `details`, which the text prints too).

use crate::rig::coastdown::{Agreement, CoastVehicle, ComponentPrediction};
use crate::rig::coastdown::{PairFit, PairMean, SummaryReduction};
use serde::Serialize;

/// The sheet's components against the coast-down's lumped values.
#[derive(Debug, Clone, Serialize)]
pub struct Components {
    pub prediction: ComponentPrediction,
    pub rolling: Agreement,
    pub drag: Agreement,
}

/// A summary has `summary`; traces have `runs`, `pairs`, `pair_mean`, `rmse_mps`.
#[derive(Debug, Clone, Serialize)]
pub struct CoastDetails {
    pub kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub summary: Option<SummaryReduction>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runs: Option<usize>,
    pub vehicle: CoastVehicle,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pairs: Option<Vec<PairFit>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pair_mean: Option<PairMean>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rmse_mps: Option<f64>,
    pub components: Components,
}

//! `spindown`'s details: both methods, the one-way clutch, the SKF comparison (the types of its `--json` `details`, which the text prints too).

use crate::fit::Estimate;
use crate::rig::spindown::{EnergyMethod, EnergySplit};
use serde::Serialize;

/// The free-wheel result an OWC reduction differences against.
pub struct FreeWheel {
    pub bearing: Estimate,
    pub aero: Estimate,
    pub from: String,
}

/// Method 2: the integrated Newton fit.
#[derive(Debug, Clone, Serialize)]
pub struct Method2 {
    pub constant_nm: Estimate,
    pub wheel_aero_coefficient: Estimate,
    pub speed_linear_nms: Option<Estimate>,
    pub rmse_radps: f64,
    pub runs: usize,
}

/// The paper's OWC moment by its two methods.
#[derive(Debug, Clone, Serialize)]
pub struct OwcPaper {
    pub method1: f64,
    pub method2: f64,
}

/// The one-way clutch's moment: with-OWC constant minus the free wheel's B.
#[derive(Debug, Clone, Serialize)]
pub struct OwcDetails {
    pub method2_nm: Estimate,
    pub method1_per_run_nm: Vec<f64>,
    pub method1_nm: Option<Estimate>,
    pub free_from: String,
    pub free_bearing_nm: Estimate,
    pub free_wheel_aero_coefficient: Estimate,
    pub aero_with_owc_vs_free: f64,
    pub report: OwcPaper,
}

/// SKF's simplified bearing moment beside the measured B.
#[derive(Debug, Clone, Serialize)]
pub struct SkfDetails {
    pub mu: f64,
    pub bore_m: f64,
    pub radial_load_n: f64,
    pub moment_nm: f64,
    pub measured_over_skf: f64,
}

#[derive(Debug, Clone, Serialize)]
/// `spindown --json`'s `details`: method 2, method 1, the energy split, and the OWC or SKF comparison.
pub struct SpindownDetails {
    pub inertia_kgm2: Estimate,
    pub method2: Method2,
    pub method1: EnergyMethod,
    pub energy_split: Vec<EnergySplit>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub owc: Option<OwcDetails>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skf: Option<SkfDetails>,
}

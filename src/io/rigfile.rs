//! Rig description files `rigs/*.json`: the constants of each test rig.
//! Unknown keys are errors (a typo must fail loudly), every length and mass
//! must be positive.

use super::{read_text, InputError};
use crate::ranges::*;
use serde::de::DeserializeOwned;
use std::path::Path;

/// `rigs/cg.json`: the axle-tilt CG rig (report C.1).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CgRig {
    /// Wheelbase L, m.
    pub wheelbase_m: f64,
    /// Vertical rise p of the front wheel centres over the rear ones, m.
    pub raise_m: f64,
    /// Loaded rolling radius R (height of the wheel centres when flat), m.
    pub loaded_radius_m: f64,
    /// Display resolution of the scales, kg (a reading is uniform within ±res/2).
    pub scale_resolution_kg: f64,
    /// Resolution of the ruler that measured L, p and R, m (default 0: exact).
    #[serde(default)]
    pub length_resolution_m: f64,
    /// Mass added on the front axle after the weighing (the shell), kg (default 0).
    #[serde(default)]
    pub shell_front_kg: f64,
    /// Mass added on the rear axle after the weighing, kg (default 0).
    #[serde(default)]
    pub shell_rear_kg: f64,
    /// Free text: where the constants come from.
    #[serde(default)]
    pub note: Option<String>,
}

/// `rigs/pendulum.json`: the rolling-resistance pendulum (report C.3).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumRig {
    /// Loaded wheel radius r, m.
    pub wheel_radius_m: f64,
    /// Distance h of the pendulum's CG below the wheel axle, m.
    pub cg_below_axle_m: f64,
    /// Whole pendulum mass m, kg.
    pub mass_kg: f64,
    /// Pendulum inertia about its CG, kg m²; inferred from the measured period when absent.
    #[serde(default)]
    pub inertia_cg_kgm2: Option<f64>,
    /// Gravity, m/s² (default 9.81).
    #[serde(default = "default_g")]
    pub g_mps2: f64,
    #[serde(default)]
    pub note: Option<String>,
}

/// `rigs/inertia.json`: the falling-mass wheel inertia rig (report C.4).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaRig {
    /// Radius at which the string acts, m.
    pub radius_m: f64,
    /// Gravity, m/s².
    pub g_mps2: f64,
    #[serde(default)]
    pub note: Option<String>,
}

/// `rigs/spindown.json`: the wheel spin-down rig (report C.6).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpindownRig {
    /// Radius that converts the bicycle computer's speed to ω, m.
    pub wheel_radius_m: f64,
    /// Wheel inertia, kg m²; the sheet's `wheel_inertia` when absent.
    #[serde(default)]
    pub wheel_inertia_kgm2: Option<f64>,
    /// SKF friction coefficient for the comparison (default 0.0015, groove ball bearing).
    #[serde(default = "default_mu")]
    pub bearing_mu: f64,
    /// Bearing bore, m (default 0.015).
    #[serde(default = "default_bore")]
    pub bearing_bore_m: f64,
    /// Total radial load on the wheel's bearings during the test, N; the
    /// sheet's `wheel_mass`·g when absent (the wheel spins unloaded).
    #[serde(default)]
    pub bearing_load_n: Option<f64>,
    #[serde(default)]
    pub note: Option<String>,
}

fn default_mu() -> f64 {
    0.0015
}

fn default_bore() -> f64 {
    0.015
}

impl SpindownRig {
    /// Every value of the rig file in its range; errors name `file` and the key.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        within(file, "wheel_radius_m", self.wheel_radius_m, &WHEEL_RADIUS_M)?;
        if let Some(i) = self.wheel_inertia_kgm2 {
            within(file, "wheel_inertia_kgm2", i, &INERTIA_KGM2)?;
        }
        if let Some(p) = self.bearing_load_n {
            within(file, "bearing_load_n", p, &BEARING_LOAD_N)?;
        }
        within(file, "bearing_mu", self.bearing_mu, &BEARING_MU)?;
        within(file, "bearing_bore_m", self.bearing_bore_m, &BEARING_BORE_M)
    }
}

fn default_g() -> f64 {
    crate::units::G_MPS2
}

/// Parse a rig file, mapping serde's error to file, line and column.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<T, InputError> {
    let text = read_text(path)?;
    parse(&path.display().to_string(), &text)
}

/// A rig description from its JSON text; errors name `file`, line and column.
pub fn parse<T: DeserializeOwned>(file: &str, text: &str) -> Result<T, InputError> {
    serde_json::from_str(text).map_err(|e| InputError::Json {
        file: file.into(),
        line: e.line(),
        column: e.column(),
        msg: e.to_string(),
    })
}

fn require(file: &str, key: &str, value: f64, ok: bool, expected: &str) -> Result<(), InputError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(InputError::BadRigValue {
            file: file.into(),
            key: key.into(),
            value,
            expected: expected.into(),
        })
    }
}

/// `value` of `key` inside its physical `range`, or an error naming the key.
fn within(file: &str, key: &str, value: f64, range: &Range) -> Result<(), InputError> {
    require(file, key, value, range.contains(value), &range.expected())
}

impl CgRig {
    /// Every value of the rig file in its range; errors name `file` and the key.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        within(file, "wheelbase_m", self.wheelbase_m, &WHEELBASE_M)?;
        require(
            file,
            "raise_m",
            self.raise_m,
            self.raise_m >= 0.01 && self.raise_m < self.wheelbase_m,
            "a rise in m of at least 0.01, smaller than the wheelbase",
        )?;
        within(
            file,
            "loaded_radius_m",
            self.loaded_radius_m,
            &WHEEL_RADIUS_M,
        )?;
        within(
            file,
            "scale_resolution_kg",
            self.scale_resolution_kg,
            &RESOLUTION_KG,
        )?;
        within(
            file,
            "length_resolution_m",
            self.length_resolution_m,
            &RESOLUTION_M,
        )?;
        within(file, "shell_front_kg", self.shell_front_kg, &PART_MASS_KG)?;
        within(file, "shell_rear_kg", self.shell_rear_kg, &PART_MASS_KG)
    }
}

impl PendulumRig {
    /// Every value of the rig file in its range; errors name `file` and the key.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        within(file, "wheel_radius_m", self.wheel_radius_m, &WHEEL_RADIUS_M)?;
        within(
            file,
            "cg_below_axle_m",
            self.cg_below_axle_m,
            &CG_BELOW_AXLE_M,
        )?;
        within(file, "mass_kg", self.mass_kg, &BODY_MASS_KG)?;
        within(file, "g_mps2", self.g_mps2, &GRAVITY_MPS2)?;
        if let Some(i) = self.inertia_cg_kgm2 {
            within(file, "inertia_cg_kgm2", i, &INERTIA_KGM2)?;
        }
        Ok(())
    }
}

impl InertiaRig {
    /// Every value of the rig file in its range; errors name `file` and the key.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        within(file, "radius_m", self.radius_m, &DRUM_RADIUS_M)?;
        within(file, "g_mps2", self.g_mps2, &GRAVITY_MPS2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_fails_with_position() {
        let e = parse::<InertiaRig>("r.json", "{\n \"radius_m\": 0.2,\n \"g\": 9.81\n}")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.json, line 3") && e.contains("unknown field `g`"),
            "{e}"
        );
    }

    #[test]
    fn negative_radius_rejected() {
        let r: InertiaRig = parse("r.json", r#"{"radius_m": -0.2, "g_mps2": 9.81}"#).unwrap();
        assert!(r
            .validate("r.json")
            .unwrap_err()
            .to_string()
            .contains("radius_m"));
    }
}

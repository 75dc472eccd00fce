//! The simulator: the report's 2.5D Vera model ([`vehicle`]), tracks
//! ([`track`]), engine and fuel ([`engine`]), and the race loop with its
//! energy ledger ([`race`]). The simulator never parses CSV: [`car_from_sheet`]
//! reads the parameter sheet, `io::track` the track files.

mod bracket;
pub mod calibrate;
pub mod check;
pub mod electric;
pub mod electric_calibrate;
pub mod engine;
pub mod keys;
pub mod ledger;
pub mod race;
mod stepping;
pub use stepping::COASTED_TO_A_STOP;
pub mod track;
mod trig;
pub mod vehicle;

use crate::sheet::Sheet;
use electric::Electric;
use engine::Engine;
use race::{Car, Powertrain};
use vehicle::{Extensions, Vehicle};

#[derive(Debug, thiserror::Error)]
/// Why the sheet cannot make a car.
pub enum SimError {
    #[error("{sheet}: the sheet has no `{key}`, which the simulator needs ({what})")]
    MissingKey {
        sheet: String,
        key: String,
        what: &'static str,
    },
    #[error("{sheet}: `{key}` = {value} is not allowed; expected {expected}")]
    BadValue {
        sheet: String,
        key: String,
        value: f64,
        expected: &'static str,
    },
    #[error("{sheet}: extension {index} has the effect `{effect}`; expected one of {}", EFFECTS.join(", "))]
    UnknownEffect {
        sheet: String,
        index: usize,
        effect: String,
    },
    #[error("{sheet}: `{key}` is {value}; expected {expected}")]
    BadSwitch {
        sheet: String,
        key: String,
        value: String,
        expected: &'static str,
    },
    #[error("{sheet}: extension {index} ({effect}) has no numeric `{field}`")]
    BadExtension {
        sheet: String,
        index: usize,
        effect: String,
        field: &'static str,
    },
    #[error("{sheet}: extension {index} ({effect}) has the value {value}; expected {expected} (where its physics has a meaning)")]
    ExtensionOutOfRange {
        sheet: String,
        index: usize,
        effect: String,
        value: f64,
        expected: String,
    },
    #[error("{sheet}: `\"powertrain\": \"none\"`: the vehicle has no drive the simulator can command (it is known only through logs of its measured drive power); `roadload` reads its logs; or describe its drive (`\"engine\"` or `\"electric\"`)")]
    NoDrive { sheet: String },
    #[error("{sheet}: the motor's no-load speed is {kmh:.1} km/h (battery_voltage / motor_torque_constant at the wheel through gear_ratio); expected at least 10 km/h, or the car cannot race")]
    BackEmfTooLow { sheet: String, kmh: f64 },
}

impl SimError {
    /// The sheet key at fault (`extensions` for an extension).
    pub fn key(&self) -> &str {
        match self {
            SimError::MissingKey { key, .. }
            | SimError::BadValue { key, .. }
            | SimError::BadSwitch { key, .. } => key,
            SimError::UnknownEffect { .. }
            | SimError::BadExtension { .. }
            | SimError::ExtensionOutOfRange { .. } => "extensions",
            SimError::NoDrive { .. } => "powertrain",
            SimError::BackEmfTooLow { .. } => "motor_torque_constant",
        }
    }
}

/// Build the car from the sheet. `sheet_name` is used in messages.
/// The sheet's values as the simulator needs them: each key present, and
/// positive or a fraction where the physics needs it.
struct Keys<'a> {
    sheet: &'a Sheet,
    name: &'a str,
}

impl Keys<'_> {
    fn get(&self, key: &str, what: &'static str) -> Result<f64, SimError> {
        self.sheet
            .get(key)
            .map(|p| p.value)
            .ok_or_else(|| SimError::MissingKey {
                sheet: self.name.into(),
                key: key.into(),
                what,
            })
    }

    fn bad(&self, key: &str, value: f64, expected: &'static str) -> SimError {
        SimError::BadValue {
            sheet: self.name.into(),
            key: key.into(),
            value,
            expected,
        }
    }

    fn non_negative(&self, key: &str, what: &'static str) -> Result<f64, SimError> {
        let v = self.get(key, what)?;
        if v >= 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(self.bad(key, v, "a value of at least 0"))
        }
    }

    fn positive(&self, key: &str, what: &'static str) -> Result<f64, SimError> {
        let v = self.get(key, what)?;
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(self.bad(key, v, "a positive value"))
        }
    }

    /// In [0, 1); an efficiency may be 1.
    fn fraction(&self, key: &str, what: &'static str) -> Result<f64, SimError> {
        let v = self.get(key, what)?;
        if (0.0..1.0).contains(&v) || (key.ends_with("efficiency") && v > 0.0 && v <= 1.0) {
            Ok(v)
        } else {
            Err(self.bad(key, v, "a fraction between 0 and 1"))
        }
    }
}

/// The car the sheet describes; a missing or impossible key is an error naming it.
pub fn car_from_sheet(sheet: &Sheet, sheet_name: &str) -> Result<Car, SimError> {
    let k = Keys {
        sheet,
        name: sheet_name,
    };
    let vehicle = vehicle_from(&k)?;
    let powertrain = match powertrain_kind(sheet, sheet_name)? {
        PowertrainKind::Engine => Powertrain::Engine(engine_from(&k)?),
        PowertrainKind::Electric => Powertrain::Electric(electric_from(&k, &vehicle)?),
        PowertrainKind::None => {
            return Err(SimError::NoDrive {
                sheet: sheet_name.into(),
            })
        }
    };
    Ok(Car {
        vehicle,
        powertrain,
    })
}

/// The sheet's `"powertrain"` (INTERFACE.md, "Battery-electric cars").
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PowertrainKind {
    /// Vera's on/off engine (the default when the key is absent).
    Engine,
    /// A battery, a controller and a motor.
    Electric,
    /// Known only through logs of its measured drive power.
    None,
}

/// The sheet's powertrain; absent means `engine`.
pub fn powertrain_kind(sheet: &Sheet, sheet_name: &str) -> Result<PowertrainKind, SimError> {
    match sheet.extra.get("powertrain") {
        None => Ok(PowertrainKind::Engine),
        Some(v) => match v.as_str() {
            Some("engine") => Ok(PowertrainKind::Engine),
            Some("electric") => Ok(PowertrainKind::Electric),
            Some("none") => Ok(PowertrainKind::None),
            _ => Err(SimError::BadSwitch {
                sheet: sheet_name.into(),
                key: "powertrain".into(),
                value: v.to_string(),
                expected: "\"engine\" (an on/off engine and fuel), \"electric\" (a battery, a controller and a motor) or \"none\" (known only through logs)",
            }),
        },
    }
}

/// The electric drive: the constants positive where the physics divides by
/// them, the resistances and losses not negative, and the motor's no-load
/// speed at the wheel at least 10 km/h.
fn electric_from(k: &Keys, vehicle: &Vehicle) -> Result<Electric, SimError> {
    let e = Electric {
        battery_voltage_v: k.positive("battery_voltage", "the pack")?,
        battery_resistance_ohm: k.non_negative("battery_resistance", "the pack")?,
        torque_constant: k.positive("motor_torque_constant", "the motor")?,
        motor_resistance_ohm: k.non_negative("motor_resistance", "the motor")?,
        friction_torque_nm: k.non_negative("motor_friction_torque", "the motor")?,
        current_max_a: k.positive("motor_current_max", "the controller")?,
        controller_efficiency: k.fraction("controller_efficiency", "the controller")?,
        idle_power_w: k.non_negative("idle_power", "the idle draw")?,
        throttle: 1.0,
        current_command_a: None,
    };
    if e.controller_efficiency <= 0.0 {
        return Err(k.bad(
            "controller_efficiency",
            e.controller_efficiency,
            "an efficiency above 0 and at most 1",
        ));
    }
    let kmh = no_load_kmh(&e, vehicle);
    if kmh.is_nan() || kmh < 10.0 {
        return Err(SimError::BackEmfTooLow {
            sheet: k.name.into(),
            kmh,
        });
    }
    Ok(e)
}

/// The road speed at which the motor's back-EMF equals the pack's voltage,
/// km/h: v₀ = (V₀/k)/i·R·(1 − s_rear).
pub fn no_load_kmh(e: &Electric, v: &Vehicle) -> f64 {
    e.no_load_radps() / v.gear_ratio
        * v.wheel_radius_m
        * (1.0 - v.slip_rear)
        * crate::units::KMH_PER_MPS
}

/// Where the car's resistance comes from: the sheet's `resistance_source`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ResistanceSource {
    /// Each part measured on its rig: tyres (pendulum), bearings, wheel aero
    /// and one-way clutch (spin-down), the shell's C_D (assumed or tunnel).
    Components,
    /// The whole car's coast-down: `coastdown_rolling_resistance` and
    /// `coastdown_drag_coefficient` lump every loss (bearings, wheel aero and
    /// the clutch's drag included, so those are zero). The clutch's drag is
    /// then also counted while the engine drives (a coast-down cannot tell).
    Coastdown,
}

fn resistance_source(k: &Keys) -> Result<ResistanceSource, SimError> {
    match k.sheet.extra.get("resistance_source") {
        None => Ok(ResistanceSource::Components),
        Some(v) => match v.as_str() {
            Some("components") => Ok(ResistanceSource::Components),
            Some("coastdown") => Ok(ResistanceSource::Coastdown),
            _ => Err(SimError::BadSwitch {
                sheet: k.name.into(),
                key: "resistance_source".into(),
                value: v.to_string(),
                expected: "\"components\" (each part from its rig) or \"coastdown\" (the whole car's coast-down)",
            }),
        },
    }
}

fn vehicle_from(k: &Keys) -> Result<Vehicle, SimError> {
    let mut v = components_vehicle(k)?;
    if resistance_source(k)? == ResistanceSource::Coastdown {
        v.rolling_resistance = k.get(
            "coastdown_rolling_resistance",
            "the coast-down's lumped rolling resistance",
        )?;
        v.drag_area_m2 = k
            .positive("coastdown_drag_coefficient", "the coast-down's lumped drag")?
            * k.positive("frontal_area", "shell drag")?;
        v.bearing_mu = 0.0;
        v.wheel_aero_coefficient = 0.0;
        v.owc_moment_nm = 0.0;
    }
    Ok(v)
}

fn components_vehicle(k: &Keys) -> Result<Vehicle, SimError> {
    let g = crate::units::G_MPS2;
    let wheel_mass = k.positive("wheel_mass", "bearing load and hub forces")?;
    let bore = k.positive("bearing_bore_diameter", "SKF bearing model")?;
    let bearing = k.get("bearing_moment", "bearing friction")?;
    Ok(Vehicle {
        mass_kg: k.positive("mass_total", "laden mass")?,
        wheelbase_m: k.positive("wheelbase", "axle loads")?,
        track_width_m: k.positive("track_width", "lateral load transfer")?,
        cg_lf_m: k.positive("cg_lf", "axle loads")?,
        cg_lr_m: k.positive("cg_lr", "axle loads")?,
        cg_height_m: k.positive("cg_height", "load transfer")?,
        pressure_centre_height_m: k.get("pressure_centre_height", "aero pitch moment")?,
        wheel_radius_m: k.positive("wheel_radius", "wheel speed")?,
        wheel_mass_kg: wheel_mass,
        wheel_inertia_kgm2: k.positive("wheel_inertia", "rotating inertia")?,
        rolling_resistance: k.get("rolling_resistance", "tyre rolling resistance")?,
        // SKF M = 0.5·μ·P·d scaled to the measured moment at the spin-down's load (the wheel's weight).
        bearing_mu: 2.0 * bearing / (wheel_mass * g * bore),
        bearing_bore_m: bore,
        wheel_aero_coefficient: k.get("wheel_aero_coefficient", "wheel aerodynamics")?,
        owc_moment_nm: k.get("owc_moment", "one-way clutch drag")?,
        drag_area_m2: k.positive("drag_coefficient", "shell drag")?
            * k.positive("frontal_area", "shell drag")?,
        air_density: k.positive("air_density", "aerodynamics")?,
        gear_ratio: k.positive("gear_ratio", "transmission")?,
        transmission_efficiency: k.fraction("transmission_efficiency", "transmission")?,
        slip_rear: k.fraction("slip_rear", "longitudinal slip while driving")?,
        slip_front: k.fraction("slip_front", "longitudinal slip while driving")?,
        tyre_pressure_bar: k.positive("tyre_pressure_bar", "cornering stiffness")?,
        g_mps2: g,
        ext: extensions(k.sheet, k.name)?,
    })
}

fn engine_from(k: &Keys) -> Result<Engine, SimError> {
    Ok(Engine {
        torque_peak_nm: k.positive("engine_torque_peak", "engine")?,
        torque_peak_rpm: k.positive("engine_torque_peak_rpm", "engine")?,
        rpm_max: k.positive("engine_rpm_max", "engine")?,
        efficiency_peak: k.fraction("engine_efficiency_peak", "fuel")?,
        efficiency_rpm: k.positive("engine_efficiency_rpm", "fuel")?,
        efficiency_rpm_curvature: k.get("engine_efficiency_rpm_curvature", "fuel")?,
        efficiency_load_curvature: k.get("engine_efficiency_load_curvature", "fuel")?,
        fuel_density: k.positive("fuel_density", "fuel volume")?,
        fuel_heating_value: k.positive("fuel_heating_value", "fuel energy")?,
        clutch_engage_rpm: k.positive("clutch_engage_rpm", "centrifugal clutch")?,
        clutch_slip_time_s: k.get("clutch_slip_time", "centrifugal clutch")?,
        start_fuel_l: k.get("engine_start_fuel_l", "fuel per start")?,
    })
}

/// The effect vocabulary (INTERFACE.md, "Effects"); the simulator models every one.
pub const EFFECTS: [&str; 7] = [
    "speed-linear",
    "constant-drag",
    "quadratic-drag",
    "wind",
    "grade",
    "cornering",
    "drivetrain",
];

/// The sheet's `extensions` as model effects; an effect outside the vocabulary is refused.
/// The physical limits of an extension's `value` (assumed, for an
/// Eco-marathon car on a circuit), by effect name: a resistance coefficient
/// f1 within ±0.01 s/m (+0.1 of f_r at 10 m/s), a force within ±100 N (thirty
/// times a prototype's rolling resistance), a drag area within ±1 m², a wind
/// of 0 to 25 m/s (a gale: no race runs in it), a grade within ±10 %, a
/// cornering k of 0 to 2 (a negative k would make curves give energy), an
/// efficiency above 0 and at most 1. The diagnoses name nothing beyond them
/// and the simulator refuses an extension beyond them.
pub fn extension_limit(effect: &str) -> Option<(f64, f64, &'static str)> {
    Some(match effect {
        "speed-linear" => (-0.01, 0.01, "s/m"),
        "constant-drag" => (-100.0, 100.0, "N"),
        "quadratic-drag" => (-1.0, 1.0, "m²"),
        "wind" => (0.0, 25.0, "m/s"),
        "grade" => (-0.10, 0.10, "rise per metre"),
        "cornering" => (0.0, 2.0, "k"),
        "drivetrain" => (f64::MIN_POSITIVE, 1.0, "efficiency"),
        _ => return None,
    })
}

pub fn extensions(sheet: &Sheet, sheet_name: &str) -> Result<Extensions, SimError> {
    let mut ext = Extensions::default();
    for (index, e) in sheet.extensions.iter().enumerate() {
        let effect = e
            .get("effect")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string();
        let num = |field: &'static str| {
            let v =
                e.get(field)
                    .and_then(|v| v.as_f64())
                    .ok_or_else(|| SimError::BadExtension {
                        sheet: sheet_name.into(),
                        index,
                        effect: effect.clone(),
                        field,
                    })?;
            match extension_limit(&effect).filter(|_| field == "value") {
                Some((lo, hi, unit)) if !(lo..=hi).contains(&v) => {
                    Err(SimError::ExtensionOutOfRange {
                        sheet: sheet_name.into(),
                        index,
                        effect: effect.clone(),
                        value: v,
                        expected: format!("{} to {hi} {unit}", if lo > 0.0 { 0.0 } else { lo }),
                    })
                }
                _ => Ok(v),
            }
        };
        match effect.as_str() {
            "speed-linear" => ext.speed_linear += num("value")?,
            "constant-drag" => ext.constant_drag += num("value")?,
            "quadratic-drag" => ext.quadratic_cda += num("value")?,
            "wind" => ext.wind = Some((num("value")?, num("from_deg")?.to_radians())),
            "grade" => ext
                .grade
                .push((num("from_m")?, num("to_m")?, num("value")?)),
            "cornering" => ext.cornering += num("value")?,
            "drivetrain" => ext.drivetrain = Some(num("value")?),
            _ => {
                return Err(SimError::UnknownEffect {
                    sheet: sheet_name.into(),
                    index,
                    effect,
                })
            }
        }
    }
    Ok(ext)
}

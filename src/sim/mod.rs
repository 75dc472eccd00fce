//! The simulator: the report's 2.5D Vera model ([`vehicle`]), tracks
//! ([`track`]), engine and fuel ([`engine`]), and the race loop with its
//! energy ledger ([`race`]). The simulator never parses CSV: [`car_from_sheet`]
//! reads the parameter sheet, `io::track` the track files.

pub mod calibrate;
pub mod engine;
pub mod race;
mod stepping;
pub mod track;
pub mod vehicle;

use crate::sheet::Sheet;
use engine::Engine;
use race::Car;
use vehicle::{Extensions, Vehicle};

#[derive(Debug, thiserror::Error)]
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
    #[error("{sheet}: extension {index} ({effect}) has no numeric `{field}`")]
    BadExtension {
        sheet: String,
        index: usize,
        effect: String,
        field: &'static str,
    },
}

/// Build the car from the sheet. `sheet_name` is used in messages.
pub fn car_from_sheet(sheet: &Sheet, sheet_name: &str) -> Result<Car, SimError> {
    let get = |key: &str, what: &'static str| {
        sheet
            .get(key)
            .map(|p| p.value)
            .ok_or_else(|| SimError::MissingKey {
                sheet: sheet_name.into(),
                key: key.into(),
                what,
            })
    };
    let positive = |key: &str, what: &'static str| {
        let v = get(key, what)?;
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(SimError::BadValue {
                sheet: sheet_name.into(),
                key: key.into(),
                value: v,
                expected: "a positive value",
            })
        }
    };
    let fraction = |key: &str, what: &'static str| {
        let v = get(key, what)?;
        if (0.0..1.0).contains(&v) || (key.ends_with("efficiency") && v > 0.0 && v <= 1.0) {
            Ok(v)
        } else {
            Err(SimError::BadValue {
                sheet: sheet_name.into(),
                key: key.into(),
                value: v,
                expected: "a fraction between 0 and 1",
            })
        }
    };
    let g = crate::units::G_MPS2;
    let wheel_mass = positive("wheel_mass", "bearing load and hub forces")?;
    let bore = positive("bearing_bore_diameter", "SKF bearing model")?;
    let bearing = get("bearing_moment", "bearing friction")?;
    let vehicle = Vehicle {
        mass_kg: positive("mass_total", "laden mass")?,
        wheelbase_m: positive("wheelbase", "axle loads")?,
        track_width_m: positive("track_width", "lateral load transfer")?,
        cg_lf_m: positive("cg_lf", "axle loads")?,
        cg_lr_m: positive("cg_lr", "axle loads")?,
        cg_height_m: positive("cg_height", "load transfer")?,
        pressure_centre_height_m: get("pressure_centre_height", "aero pitch moment")?,
        wheel_radius_m: positive("wheel_radius", "wheel speed")?,
        wheel_mass_kg: wheel_mass,
        wheel_inertia_kgm2: positive("wheel_inertia", "rotating inertia")?,
        rolling_resistance: get("rolling_resistance", "tyre rolling resistance")?,
        // SKF M = 0.5·μ·P·d scaled to the measured moment at the spin-down's load (the wheel's weight).
        bearing_mu: 2.0 * bearing / (wheel_mass * g * bore),
        bearing_bore_m: bore,
        wheel_aero_coefficient: get("wheel_aero_coefficient", "wheel aerodynamics")?,
        owc_moment_nm: get("owc_moment", "one-way clutch drag")?,
        drag_area_m2: positive("drag_coefficient", "shell drag")?
            * positive("frontal_area", "shell drag")?,
        air_density: positive("air_density", "aerodynamics")?,
        gear_ratio: positive("gear_ratio", "transmission")?,
        transmission_efficiency: fraction("transmission_efficiency", "transmission")?,
        slip_rear: fraction("slip_rear", "longitudinal slip while driving")?,
        slip_front: fraction("slip_front", "longitudinal slip while driving")?,
        tyre_pressure_bar: positive("tyre_pressure_bar", "cornering stiffness")?,
        g_mps2: g,
        ext: extensions(sheet, sheet_name)?,
    };
    let engine = Engine {
        torque_peak_nm: positive("engine_torque_peak", "engine")?,
        torque_peak_rpm: positive("engine_torque_peak_rpm", "engine")?,
        rpm_max: positive("engine_rpm_max", "engine")?,
        efficiency_peak: fraction("engine_efficiency_peak", "fuel")?,
        efficiency_rpm: positive("engine_efficiency_rpm", "fuel")?,
        efficiency_rpm_curvature: get("engine_efficiency_rpm_curvature", "fuel")?,
        efficiency_load_curvature: get("engine_efficiency_load_curvature", "fuel")?,
        fuel_density: positive("fuel_density", "fuel volume")?,
        fuel_heating_value: positive("fuel_heating_value", "fuel energy")?,
        clutch_engage_rpm: positive("clutch_engage_rpm", "centrifugal clutch")?,
        clutch_slip_time_s: get("clutch_slip_time", "centrifugal clutch")?,
        start_fuel_l: get("engine_start_fuel_l", "fuel per start")?,
    };
    Ok(Car { vehicle, engine })
}

/// The sheet's `extensions` as model effects.
pub fn extensions(sheet: &Sheet, sheet_name: &str) -> Result<Extensions, SimError> {
    let mut ext = Extensions::default();
    for (index, e) in sheet.extensions.iter().enumerate() {
        let effect = e
            .get("effect")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string();
        let num = |field: &'static str| {
            e.get(field)
                .and_then(|v| v.as_f64())
                .ok_or_else(|| SimError::BadExtension {
                    sheet: sheet_name.into(),
                    index,
                    effect: effect.clone(),
                    field,
                })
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
            _ => {}
        }
    }
    Ok(ext)
}

//! The keys the simulator needs, each with its unit, a plausible range for a
//! Shell Eco-marathon prototype and what to measure to replace the template
//! value: one table for `init` (which writes them) and `check` (which holds a
//! sheet to them). The ranges and template values are **assumed** (a
//! generic 90 kg prototype with driver, a 25–50 cc four-stroke), not
//! measured; they bound plausibility, while `io::ranges` refuses the impossible.

use super::PowertrainKind;

/// One key of the simulator.
#[derive(Debug, Clone, Copy)]
pub struct KeySpec {
    pub key: &'static str,
    pub unit: &'static str,
    /// Plausible range (assumed): outside it `check` warns.
    pub lo: f64,
    pub hi: f64,
    /// `init`'s template value (assumed).
    pub template: f64,
    /// How to measure it (the rig or the method).
    pub measure: &'static str,
}

const fn key(
    key: &'static str,
    unit: &'static str,
    (lo, hi): (f64, f64),
    template: f64,
    measure: &'static str,
) -> KeySpec {
    KeySpec {
        key,
        unit,
        lo,
        hi,
        template,
        measure,
    }
}

/// The keys of every car: body, wheels, resistance and transmission.
pub const VEHICLE_KEYS: [KeySpec; 23] = [
    key(
        "mass_total",
        "kg",
        (40.0, 250.0),
        90.0,
        "weigh the car with its driver (`cg` rig)",
    ),
    key("wheelbase", "m", (0.8, 3.0), 1.5, "measure axle to axle"),
    key(
        "track_width",
        "m",
        (0.3, 1.5),
        0.6,
        "measure between the front tyres' centres",
    ),
    key("cg_lf", "m", (0.1, 2.5), 0.6, "the `cg` rig (axle loads)"),
    key("cg_lr", "m", (0.1, 2.5), 0.9, "the `cg` rig (axle loads)"),
    key(
        "cg_height",
        "m",
        (0.05, 1.0),
        0.25,
        "the `cg` rig with a raised axle",
    ),
    key(
        "pressure_centre_height",
        "m",
        (0.0, 1.0),
        0.25,
        "assume the frontal area's centre",
    ),
    key(
        "wheel_radius",
        "m",
        (0.15, 0.4),
        0.24,
        "roll the wheel one turn at pressure, /2π",
    ),
    key("wheel_mass", "kg", (0.2, 5.0), 1.2, "weigh one wheel"),
    key(
        "wheel_inertia",
        "kg m2",
        (0.005, 0.3),
        0.04,
        "the `inertia` rig (falling mass)",
    ),
    key(
        "rolling_resistance",
        "1",
        (0.0005, 0.01),
        0.0025,
        "the `pendulum` rig",
    ),
    key(
        "bearing_bore_diameter",
        "m",
        (0.005, 0.05),
        0.015,
        "the bearing's data sheet",
    ),
    key(
        "bearing_moment",
        "N m",
        (0.0, 0.05),
        0.0003,
        "the `spindown` rig",
    ),
    key(
        "wheel_aero_coefficient",
        "N m s2",
        (0.0, 1e-3),
        1.5e-5,
        "the `spindown` rig",
    ),
    key(
        "owc_moment",
        "N m",
        (0.0, 0.1),
        0.004,
        "`spindown --with-owc`",
    ),
    key(
        "drag_coefficient",
        "1",
        (0.05, 0.6),
        0.15,
        "a `coastdown`, or a wind tunnel",
    ),
    key(
        "frontal_area",
        "m2",
        (0.15, 1.0),
        0.35,
        "a front photo with a scale",
    ),
    key(
        "air_density",
        "kg/m3",
        (1.0, 1.35),
        1.2,
        "the day's temperature and pressure",
    ),
    key(
        "gear_ratio",
        "1",
        (3.0, 40.0),
        12.0,
        "count the sprockets' teeth",
    ),
    key(
        "transmission_efficiency",
        "1",
        (0.6, 1.0),
        0.85,
        "assume a chain's, or bench it",
    ),
    key(
        "slip_rear",
        "1",
        (0.0, 0.1),
        0.03,
        "assume; wheel against road speed while driving",
    ),
    key(
        "slip_front",
        "1",
        (0.0, 0.1),
        0.0,
        "assume 0 (the front wheels do not drive)",
    ),
    key(
        "tyre_pressure_bar",
        "bar",
        (1.0, 10.0),
        5.0,
        "read the gauge",
    ),
];

/// The keys of an engine car's engine, clutch and fuel.
pub const ENGINE_KEYS: [KeySpec; 12] = [
    key(
        "engine_torque_peak",
        "N m",
        (0.3, 10.0),
        1.2,
        "an engine dyno or the data sheet",
    ),
    key(
        "engine_torque_peak_rpm",
        "rpm",
        (1500.0, 12000.0),
        5000.0,
        "an engine dyno",
    ),
    key(
        "engine_rpm_max",
        "rpm",
        (3000.0, 15000.0),
        9000.0,
        "the governor or the data sheet",
    ),
    key(
        "engine_efficiency_peak",
        "1",
        (0.05, 0.45),
        0.19,
        "`calibrate --log` on your own run",
    ),
    key(
        "engine_efficiency_rpm",
        "rpm",
        (1500.0, 12000.0),
        4500.0,
        "a fuel bench",
    ),
    key(
        "engine_efficiency_rpm_curvature",
        "1",
        (0.0, 1.0),
        0.3,
        "a fuel bench",
    ),
    key(
        "engine_efficiency_load_curvature",
        "1",
        (0.0, 1.0),
        0.6,
        "a fuel bench",
    ),
    key(
        "fuel_density",
        "kg/m3",
        (700.0, 800.0),
        745.0,
        "EN 228 petrol at 15 °C",
    ),
    key(
        "fuel_heating_value",
        "J/kg",
        (4.0e7, 4.5e7),
        4.3e7,
        "the fuel's data sheet",
    ),
    key(
        "clutch_engage_rpm",
        "rpm",
        (500.0, 6000.0),
        1700.0,
        "the clutch's data sheet",
    ),
    key(
        "clutch_slip_time",
        "s",
        (0.0, 3.0),
        0.3,
        "time a take-up on a video",
    ),
    key(
        "engine_start_fuel_l",
        "L",
        (0.0, 1e-4),
        2.6e-6,
        "weigh the fuel of 50 starts",
    ),
];

/// The keys of an electric car's pack, controller and motor (assumed
/// template: a 48 V pack and a small geared hub-less BLDC motor of an urban
/// prototype; its no-load speed through the template gear about 56 km/h).
pub const ELECTRIC_KEYS: [KeySpec; 8] = [
    key(
        "battery_voltage",
        "V",
        (12.0, 100.0),
        48.0,
        "the pack's open-circuit voltage with a multimeter, rested",
    ),
    key(
        "battery_resistance",
        "Ω",
        (0.0, 1.0),
        0.1,
        "the voltage drop at a known current step, ΔV/ΔI (or the cells' data sheet × cells in series ÷ in parallel)",
    ),
    key(
        "motor_torque_constant",
        "N m/A",
        (0.01, 1.0),
        0.06,
        "spin the motor unpowered at a known speed and read the open-circuit voltage: k = V/ω",
    ),
    key(
        "motor_resistance",
        "Ω",
        (0.0, 2.0),
        0.2,
        "a four-wire resistance between two phases, halved for a star winding",
    ),
    key(
        "motor_friction_torque",
        "N m",
        (0.0, 0.5),
        0.02,
        "the no-load current × k at a few speeds",
    ),
    key(
        "motor_current_max",
        "A",
        (2.0, 100.0),
        20.0,
        "the controller's set current limit (its configuration tool)",
    ),
    key(
        "controller_efficiency",
        "1",
        (0.7, 1.0),
        0.95,
        "`calibrate --log` on a run with logged power, or a bench with power meters on both sides",
    ),
    key(
        "idle_power",
        "W",
        (0.0, 50.0),
        8.0,
        "the logged power at 0 % throttle, standing",
    ),
];

/// Every key `car_from_sheet` reads for `kind`: the vehicle's and its drive's.
pub fn simulator_keys(kind: PowertrainKind) -> Vec<&'static KeySpec> {
    let drive: &'static [KeySpec] = match kind {
        PowertrainKind::Engine => &ENGINE_KEYS,
        PowertrainKind::Electric => &ELECTRIC_KEYS,
        PowertrainKind::None => &[],
    };
    VEHICLE_KEYS.iter().chain(drive).collect()
}

/// Every key the simulator reads for any powertrain.
pub fn all_keys() -> impl Iterator<Item = &'static KeySpec> {
    VEHICLE_KEYS
        .iter()
        .chain(&ENGINE_KEYS)
        .chain(&ELECTRIC_KEYS)
}

/// The template sheet `init` writes: every key at its assumed template
/// value, `assumed`, with its plausible `range` and a note saying what to measure.
pub fn template_sheet(kind: PowertrainKind) -> crate::sheet::Sheet {
    use crate::sheet::{Parameter, Source};
    let parameters = simulator_keys(kind)
        .into_iter()
        .map(|k| {
            let mut extra = serde_json::Map::new();
            extra.insert("range".into(), serde_json::Value::from(vec![k.lo, k.hi]));
            let note = format!(
                "template value (a generic prototype, not your car); plausible {}–{} {}; measure: {}",
                k.lo, k.hi, k.unit, k.measure
            );
            let p = Parameter {
                value: k.template,
                unit: k.unit.into(),
                ci95: None,
                source: Source::assumed(&note),
                extra,
            };
            (k.key.to_string(), p)
        })
        .collect();
    let mut extra = serde_json::Map::new();
    if kind != PowertrainKind::Engine {
        extra.insert(
            "powertrain".into(),
            serde_json::to_value(kind).unwrap_or_default(),
        );
    }
    crate::sheet::Sheet {
        schema: 1,
        parameters,
        extensions: vec![],
        extra,
    }
}

/// The spec of `key`, if the simulator needs it.
pub fn spec(key: &str) -> Option<&'static KeySpec> {
    all_keys().find(|k| k.key == key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_are_plausible_and_inside_the_hard_ranges() {
        for k in all_keys() {
            assert!(k.lo <= k.template && k.template <= k.hi, "{}", k.key);
            assert!(
                crate::ranges::outside_sheet_range(k.key, k.unit, k.template).is_none(),
                "{}",
                k.key
            );
        }
        // Each key once.
        let mut names: Vec<_> = all_keys().map(|k| k.key).collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n);
    }
}

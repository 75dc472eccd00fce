//! The physical ranges every numeric input is checked against before any
//! computation: CSV cells, rig-file values, sheet values and flags. One
//! table, so that the messages, README's "what is refused" table and the
//! later `init`/`check` agree. The ranges are generous bounds for a Shell
//! Eco-marathon car and its lab rigs (assumed, not measured): they exist to
//! refuse typing errors and hostile values (1e200 kg, a 1e-308 m rise)
//! before they overflow a reduction, not to judge a plausible measurement.

/// A closed range [lo, hi] for one kind of quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub what: &'static str,
    pub unit: &'static str,
    pub lo: f64,
    pub hi: f64,
}

impl Range {
    /// Whether `v` is inside the range (ends included).
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && self.lo <= v && v <= self.hi
    }

    /// "a mass in kg between 0.001 and 1000".
    pub fn expected(&self) -> String {
        let unit = if dimensionless(self.unit) {
            String::new()
        } else {
            format!(" in {}", self.unit)
        };
        format!("{}{unit} between {} and {}", self.what, self.lo, self.hi)
    }
}

/// A unit that is no unit (empty, or the sheet's "1" of a pure number):
/// not printed after a value.
pub(crate) fn dimensionless(unit: &str) -> bool {
    unit.is_empty() || unit == "1"
}

pub(crate) const fn range(what: &'static str, unit: &'static str, lo: f64, hi: f64) -> Range {
    Range { what, unit, lo, hi }
}

/// A scale reading under one wheel or axle (CG rig).
pub const AXLE_LOAD_KG: Range = range("a load", "kg", 0.001, 1000.0);
/// The falling mass of the inertia rig.
pub const DROP_MASS_KG: Range = range("a mass", "kg", 0.001, 100.0);
/// A whole car, or a pendulum's swinging mass.
pub const BODY_MASS_KG: Range = range("a mass", "kg", 0.01, 2000.0);
/// Lengths on a rig: radii, wheelbases, drop heights, raises, CG offsets.
pub const RIG_LENGTH_M: Range = range("a length", "m", 1e-4, 100.0);
/// A wheel's radius (rigs and sheet).
pub const WHEEL_RADIUS_M: Range = range("a wheel radius", "m", 0.01, 2.0);
/// The radius the inertia rig's string is wound on.
pub const DRUM_RADIUS_M: Range = range("a radius", "m", 0.005, 2.0);
/// A car's wheelbase.
pub const WHEELBASE_M: Range = range("a wheelbase", "m", 0.1, 10.0);
/// How far a pendulum's CG hangs below its axle.
pub const CG_BELOW_AXLE_M: Range = range("a distance", "m", 0.001, 2.0);
/// A scale's resolution.
pub const RESOLUTION_KG: Range = range("a resolution", "kg", 0.0, 10.0);
/// A ruler's resolution.
pub const RESOLUTION_M: Range = range("a resolution", "m", 0.0, 0.1);
/// A part of the car (a shell half).
pub const PART_MASS_KG: Range = range("a mass", "kg", 0.0, 500.0);
/// A bearing's radial load.
pub const BEARING_LOAD_N: Range = range("a load", "N", 0.0, 1e5);
/// A bearing's bore.
pub const BEARING_BORE_M: Range = range("a bore", "m", 0.001, 0.5);
/// A timed interval of a rig (a drop, a count of swings, a coast-down).
pub const RIG_TIME_S: Range = range("a time", "s", 1e-3, 1e5);
/// A time stamp in a trace or log.
pub const TIMESTAMP_S: Range = range("a time", "s", -1e6, 1e6);
/// A road or wheel speed.
pub const SPEED_KMH: Range = range("a speed", "km/h", 0.0, 300.0);
/// Gravity on Earth, from the poles to the equator at altitude.
pub const GRAVITY_MPS2: Range = range("a gravity", "m/s²", 9.7, 9.9);
/// A moment of inertia of a wheel or a pendulum.
pub const INERTIA_KGM2: Range = range("an inertia", "kg m²", 1e-6, 100.0);
/// A number of counted swings.
pub const PERIODS: Range = range("a number of periods", "", 0.01, 1e5);
/// A distance along a track or a log.
pub const TRACK_DISTANCE_M: Range = range("a distance", "m", -1.0, 1e6);
/// An altitude.
pub const ALTITUDE_M: Range = range("an altitude", "m", -500.0, 9000.0);
/// A signed curve radius (0: straight); its magnitude, when not 0, at least 1 m.
pub const CURVE_RADIUS_M: Range = range("a signed radius", "m", -1e7, 1e7);
/// A cumulative fuel reading.
pub const FUEL_ML: Range = range("a cumulative fuel", "mL", 0.0, 1e5);
/// A lap number.
pub const LAP: Range = range("a lap number", "", 1.0, 1e4);
/// A bearing's friction coefficient or bore.
pub const BEARING_MU: Range = range("a friction coefficient", "", 0.0, 1.0);

/// The range of a sheet value: by key where the key says more than its unit
/// (a rolling coefficient, an efficiency, a fuel property), else by unit.
/// `None`: only finiteness is checked (a unit this table does not know).
pub(crate) fn sheet_range(key: &str, unit: &str) -> Option<Range> {
    let by_key = match key {
        k if k.contains("rolling_resistance") => {
            Some(range("a rolling coefficient", "1", -0.01, 0.1))
        }
        k if k.contains("drag_coefficient") => Some(range("a drag coefficient", "1", 0.0, 3.0)),
        k if k.contains("efficiency") && unit == "1" => Some(range("an efficiency", "1", 0.0, 1.0)),
        k if k.starts_with("slip_") => Some(range("a slip", "1", 0.0, 0.5)),
        "gear_ratio" => Some(range("a gear ratio", "1", 0.1, 1000.0)),
        "air_density" => Some(range("an air density", "kg/m3", 0.5, 2.0)),
        "fuel_density" => Some(range("a fuel density", "kg/m3", 500.0, 1200.0)),
        "fuel_heating_value" => Some(range("a heating value", "J/kg", 1e6, 1.5e8)),
        "engine_start_fuel_l" => Some(range("a start's fuel", "L", 0.0, 1e-3)),
        // The whole car with its driver: a mass of grams made the race NaN
        // (the command fuzzer: 8.06e-5 kg).
        "mass_total" => Some(range("a mass (the car with its driver)", "kg", 1.0, 2000.0)),
        _ => None,
    };
    by_key.or(match unit {
        "kg" => Some(range("a mass", "kg", 0.0, 2000.0)),
        "m" => Some(range("a length", "m", -100.0, 100.0)),
        "m2" => Some(range("an area", "m2", 0.0, 100.0)),
        "kg m2" => Some(INERTIA_KGM2),
        "N m" => Some(range("a moment", "N m", -100.0, 100.0)),
        "N m s2" => Some(range("an aero moment coefficient", "N m s2", 0.0, 1.0)),
        "rpm" => Some(range("a speed", "rpm", 0.0, 50_000.0)),
        "s" => Some(range("a time", "s", 0.0, 1e4)),
        "bar" => Some(range("a pressure", "bar", 0.0, 50.0)),
        "V" => Some(range("a voltage", "V", 0.0, 1000.0)),
        "Ω" => Some(range("a resistance", "Ω", 0.0, 100.0)),
        "N m/A" => Some(range("a torque constant", "N m/A", 0.0, 10.0)),
        "A" => Some(range("a current", "A", 0.0, 1000.0)),
        "W" => Some(range("a power", "W", 0.0, 1e5)),
        "1" => Some(range("a dimensionless value", "1", -1e3, 1e3)),
        _ => None,
    })
}

/// The range `value` of sheet key `key` (in `unit`) falls outside, if it does.
pub(crate) fn outside_sheet_range(key: &str, unit: &str, value: f64) -> Option<Range> {
    sheet_range(key, unit).filter(|r| !r.contains(value))
}

/// Caps on work a flag or an input can multiply (each refused above, with a
/// message that says the cap).
/// The steepest grade a track's rows may have between them (the steepest
/// public streets are about 35 %; Shell Eco-marathon tracks stay under 10 %).
pub const TRACK_GRADE_MAX: f64 = 0.35;

pub mod caps {
    /// Bytes of any one input file.
    pub const INPUT_BYTES: u64 = 64 * 1024 * 1024;
    /// Monte Carlo draws (`uncertainty`, `whatif`).
    pub const DRAWS: usize = 100_000;
    /// Laps of one race.
    pub const LAPS: u32 = 1000;
    /// The smallest simulator step, s.
    pub const DT_MIN_S: f64 = 1e-3;
    /// The smallest grid step of `optimize`, km/h.
    pub const STEP_KMH_MIN: f64 = 0.05;
    /// A track's length, m.
    pub const TRACK_LENGTH_M: f64 = 100_000.0;
    /// Counted pendulum tests in one table: a session counts 5 to 20; each
    /// test costs about 20 ms (its exact-equation solve, the leave-one-out
    /// and the power of the effect search), so 200 take about 4 s. Found by
    /// the command fuzzer (`tests/it/fuzz_commands.rs`): 2,006 rows took 52 s.
    pub const PENDULUM_TESTS: usize = 200;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_non_finite_and_say_their_bounds() {
        assert!(AXLE_LOAD_KG.contains(40.0));
        assert!(!AXLE_LOAD_KG.contains(1e100));
        assert!(!AXLE_LOAD_KG.contains(f64::NAN));
        assert_eq!(
            AXLE_LOAD_KG.expected(),
            "a load in kg between 0.001 and 1000"
        );
        assert_eq!(sheet_range("mass_total", "kg").unwrap().hi, 2000.0);
        // The key decides before the unit: a rolling coefficient is not any "1".
        assert_eq!(sheet_range("rolling_resistance", "1").unwrap().hi, 0.1);
        assert!(sheet_range("nothing", "furlong").is_none());
    }
}

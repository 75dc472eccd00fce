//! Whether a sheet describes a car the simulator can race: every key of
//! [`SIMULATOR_KEYS`] present in its unit and inside its hard range (else an
//! error naming the key), inside its plausible range (else a warning), and
//! the car consistent with itself — l_f + l_r = L within the intervals, the
//! engine's torque positive from the clutch's engagement to the peak, the
//! peak below the maximum speed.

use super::keys::simulator_keys;
use super::race::Car;
use super::PowertrainKind;
use crate::sheet::Sheet;
use serde::Serialize;

/// One finding of [`check`]: the key at fault and what is wrong.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Finding {
    pub key: String,
    pub message: String,
}

/// What [`check`] found: errors make the sheet unusable, warnings do not.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Checked {
    pub errors: Vec<Finding>,
    pub warnings: Vec<Finding>,
}

impl Checked {
    fn error(&mut self, key: &str, message: String) {
        self.errors.push(Finding {
            key: key.into(),
            message,
        });
    }

    fn warn(&mut self, key: &str, message: String) {
        self.warnings.push(Finding {
            key: key.into(),
            message,
        });
    }
}

impl Checked {
    /// The findings as lines, `  key: message`.
    pub fn lines(findings: &[Finding]) -> String {
        findings
            .iter()
            .map(|f| format!("  {}: {}\n", f.key, f.message))
            .collect()
    }

    /// What every command that builds a car says of a sheet `check` refuses
    /// (issue 29 item 1), the same words as `check`; `None` when it has no error.
    pub fn refusal(&self, name: &str) -> Option<String> {
        (!self.errors.is_empty()).then(|| {
            format!(
                "{name}: the sheet cannot make a car:\n{}{}",
                Checked::lines(&self.errors),
                if self.warnings.is_empty() {
                    String::new()
                } else {
                    format!("and warnings:\n{}", Checked::lines(&self.warnings))
                }
            )
        })
    }
}

/// The car of `sheet`, refused with `check`'s own message where `check`
/// refuses the sheet: no command races, diagnoses or calibrates a car that
/// `check` calls unusable (a relabelled unit, a value out of its hard range).
pub fn checked_car(sheet: &Sheet, name: &str) -> Result<Car, String> {
    if let Some(refusal) = check(sheet).refusal(name) {
        return Err(refusal.trim_end().to_string());
    }
    super::car_from_sheet(sheet, name).map_err(|e| e.to_string())
}

/// Check `sheet` as the simulator will read it.
pub fn check(sheet: &Sheet) -> Checked {
    let mut out = Checked::default();
    let kind = match super::powertrain_kind(sheet, "the sheet") {
        Ok(kind) => kind,
        Err(e) => {
            out.error("powertrain", e.to_string());
            return out;
        }
    };
    for spec in simulator_keys(kind) {
        let Some(p) = sheet.get(spec.key) else {
            out.error(
                spec.key,
                format!(
                    "missing; the simulator needs it (in {}; measure: {}; `vera-rig init` writes a template)",
                    spec.unit, spec.measure
                ),
            );
            continue;
        };
        if p.unit != spec.unit {
            out.error(
                spec.key,
                format!(
                    "in `{}`; expected `{}` (convert the value, do not relabel it)",
                    p.unit, spec.unit
                ),
            );
            continue;
        }
        if let Some(r) = crate::ranges::outside_sheet_range(spec.key, &p.unit, p.value) {
            out.error(
                spec.key,
                format!("{} {}; expected {}", p.value, p.unit, r.expected()),
            );
            continue;
        }
        if !(spec.lo..=spec.hi).contains(&p.value) {
            out.warn(
                spec.key,
                format!(
                    "{} {} is outside the plausible {}–{} {} for a prototype (assumed range); measure: {}",
                    p.value, p.unit, spec.lo, spec.hi, spec.unit, spec.measure
                ),
            );
        }
    }
    // Whatever else the simulator needs to build the car (the switches, the
    // coast-down's keys when it is the resistance source, the extensions).
    if out.errors.is_empty() && kind == PowertrainKind::None {
        out.warn(
            "powertrain",
            "\"none\": no drive the simulator can command; `roadload` reads its logs, the race commands and `diagnose` refuse it".into(),
        );
        if let Err(e) = super::extensions(sheet, "the sheet") {
            out.error("extensions", e.to_string());
        }
    } else if out.errors.is_empty() {
        match super::car_from_sheet(sheet, "the sheet") {
            Ok(car) => consistency(sheet, &car, &mut out),
            Err(e) => out.error(e.key(), e.to_string()),
        }
    } else if let Err(e) = super::extensions(sheet, "the sheet") {
        out.error("extensions", e.to_string());
    }
    out
}

/// The car against itself: the CG position against the wheelbase, and the
/// engine's full-load torque (the simulator's own curve) at the clutch's engagement.
/// The resistances a car may not have negative: each resists the motion, so
/// a negative one feeds the car energy (a bearing moment of −0.05 N m raced
/// Vera at 75 km/h for 27,495 km/L; issue 31 item 8).
const RESISTANCES: [(&str, &str); 8] = [
    ("rolling_resistance", "rolling resistance"),
    ("bearing_moment", "bearing moment"),
    ("owc_moment", "one-way clutch drag"),
    ("wheel_aero_coefficient", "wheel aero moment"),
    ("drag_coefficient", "drag"),
    ("frontal_area", "frontal area"),
    ("coastdown_rolling_resistance", "rolling resistance"),
    ("coastdown_drag_coefficient", "drag"),
];

fn consistency(sheet: &Sheet, car: &Car, out: &mut Checked) {
    for (key, what) in RESISTANCES {
        if let Some(p) = sheet.get(key).filter(|p| p.value < 0.0) {
            out.error(
                key,
                format!(
                    "{} {}: a negative {what} would feed the car energy as it rolls; expected 0 or more",
                    p.value, p.unit
                ),
            );
        }
    }
    let value = |k: &str| sheet.get(k).map(|p| p.value).unwrap_or(f64::NAN);
    let half = |k: &str| {
        sheet
            .get(k)
            .and_then(|p| p.ci95)
            .map(|[lo, hi]| 0.5 * (hi - lo))
            .unwrap_or(0.0)
    };
    let (lf, lr, l) = (value("cg_lf"), value("cg_lr"), value("wheelbase"));
    // Intervals added in quadrature, and at least 1 mm (the values' rounding).
    let tol = (half("cg_lf").powi(2) + half("cg_lr").powi(2) + half("wheelbase").powi(2))
        .sqrt()
        .max(1e-3);
    if (lf + lr - l).abs() > tol {
        out.error(
            "wheelbase",
            format!(
                "cg_lf + cg_lr = {:.4} m but wheelbase = {l:.4} m (they must agree within {tol:.4} m): one of the three is not this car's",
                lf + lr
            ),
        );
    }
    if let Some(e) = car.electric() {
        electric_consistency(e, car, out);
    }
    let Some(engine) = car.engine() else {
        return;
    };
    let (peak_rpm, max_rpm) = (engine.torque_peak_rpm, engine.rpm_max);
    if peak_rpm >= max_rpm {
        out.error(
            "engine_torque_peak_rpm",
            format!(
                "the torque peak ({peak_rpm} rpm) must be below engine_rpm_max ({max_rpm} rpm)"
            ),
        );
        return;
    }
    let engage = engine.clutch_engage_rpm;
    let at_engage = engine.full_load_torque(engage);
    if at_engage <= 0.0 {
        out.error(
            "clutch_engage_rpm",
            format!(
                "the engine's full-load torque at the clutch's engagement ({engage} rpm) is {at_engage:.3} N m: it must be positive from the engagement to the peak, or the car stalls at the start"
            ),
        );
    }
}

/// Below this no-load road speed an electric car cannot pulse above the
/// 25–30 km/h a race's mean demands (assumed margin: a band's top at 35 km/h
/// and the current falling to 0 at the no-load speed).
const NO_LOAD_WARN_KMH: f64 = 40.0;

/// An electric car against itself: the motor's no-load speed (where the
/// back-EMF meets the pack's voltage) above the speeds of a race, and the
/// current limit's torque above the motor's own friction.
fn electric_consistency(e: &super::electric::Electric, car: &Car, out: &mut Checked) {
    let kmh = super::no_load_kmh(e, &car.vehicle);
    if kmh < NO_LOAD_WARN_KMH {
        out.warn(
            "motor_torque_constant",
            format!(
                "the motor's no-load speed at the wheel is {kmh:.1} km/h (battery_voltage / motor_torque_constant through gear_ratio): below {NO_LOAD_WARN_KMH} km/h the drive fades before a race's band; a smaller gear_ratio or torque constant raises it"
            ),
        );
    }
    let torque = e.torque_constant * e.current_max_a;
    if torque <= e.friction_torque_nm {
        out.error(
            "motor_current_max",
            format!(
                "the current limit's torque ({torque:.3} N m = motor_torque_constant × motor_current_max) does not exceed motor_friction_torque ({} N m): the motor cannot turn the wheel",
                e.friction_torque_nm
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::sim::keys::template_sheet as template;

    fn set(s: &mut Sheet, key: &str, value: f64, unit: &str) {
        let p = s.parameters.get_mut(key).unwrap();
        p.value = value;
        p.unit = unit.into();
    }

    #[test]
    fn the_template_is_usable_and_every_fault_is_named() {
        let s = template(PowertrainKind::Engine);
        let c = check(&s);
        assert!(c.errors.is_empty() && c.warnings.is_empty(), "{c:?}");
        // 1600 "mm" is a unit the simulator does not read.
        let mut bad = template(PowertrainKind::Engine);
        set(&mut bad, "wheelbase", 1600.0, "mm");
        assert_eq!(check(&bad).errors[0].key, "wheelbase");
        // l_f + l_r = 1.5 m against a 1.41 m wheelbase.
        let mut bad = template(PowertrainKind::Engine);
        set(&mut bad, "wheelbase", 1.41, "m");
        let c = check(&bad);
        assert_eq!(c.errors.len(), 1);
        assert!(
            c.errors[0].message.contains("cg_lf + cg_lr = 1.5000"),
            "{c:?}"
        );
        // T(1700) = 1.2·(1 − ((1700 − 5000)/(5200 − 5000))²) < 0.
        let mut bad = template(PowertrainKind::Engine);
        set(&mut bad, "engine_rpm_max", 5200.0, "rpm");
        assert_eq!(check(&bad).errors[0].key, "clutch_engage_rpm");
        // An effect outside the vocabulary (a typo) is refused, not ignored.
        let mut bad = template(PowertrainKind::Engine);
        bad.extensions
            .push(serde_json::json!({"effect": "constant_drag", "value": 5.0}));
        assert_eq!(check(&bad).errors[0].key, "extensions");
        // Missing, and merely implausible.
        let mut bad = template(PowertrainKind::Engine);
        bad.parameters.shift_remove("gear_ratio");
        set(&mut bad, "mass_total", 300.0, "kg");
        let c = check(&bad);
        assert_eq!(c.errors[0].key, "gear_ratio");
        assert_eq!(c.warnings[0].key, "mass_total");
    }

    #[test]
    fn the_electric_template_is_usable_and_its_faults_are_named() {
        let e = || template(PowertrainKind::Electric);
        let c = check(&e());
        assert!(c.errors.is_empty() && c.warnings.is_empty(), "{c:?}");
        // An engine key is not needed; an electric one is.
        assert!(e().get("engine_torque_peak").is_none());
        let mut bad = e();
        bad.parameters.shift_remove("motor_current_max");
        assert_eq!(check(&bad).errors[0].key, "motor_current_max");
        // A negative resistance is refused by the hard range.
        let mut bad = e();
        set(&mut bad, "motor_resistance", -0.1, "Ω");
        assert_eq!(check(&bad).errors[0].key, "motor_resistance");
        // A zero current limit cannot drive.
        let mut bad = e();
        set(&mut bad, "motor_current_max", 0.0, "A");
        assert_eq!(check(&bad).errors[0].key, "motor_current_max");
        // k = 1 N m/A: 48 rad/s at the motor, 4 rad/s at the wheel, 4·0.24·0.97 m/s = 3.4 km/h: refused.
        let mut bad = e();
        set(&mut bad, "motor_torque_constant", 1.0, "N m/A");
        let c = check(&bad);
        assert_eq!(c.errors[0].key, "motor_torque_constant", "{c:?}");
        assert!(c.errors[0].message.contains("3.4 km/h"), "{c:?}");
        // k = 0.1: 33.5 km/h, a warning.
        let mut bad = e();
        set(&mut bad, "motor_torque_constant", 0.1, "N m/A");
        let c = check(&bad);
        assert!(c.errors.is_empty(), "{c:?}");
        assert_eq!(c.warnings[0].key, "motor_torque_constant", "{c:?}");
        // A powertrain the simulator does not know.
        let mut bad = e();
        bad.extra.insert("powertrain".into(), "diesel".into());
        assert_eq!(check(&bad).errors[0].key, "powertrain");
        // "none": usable for logs, with the race commands' refusal said.
        let mut none = template(PowertrainKind::None);
        none.extra.insert("powertrain".into(), "none".into());
        let c = check(&none);
        assert!(c.errors.is_empty(), "{c:?}");
        assert_eq!(c.warnings[0].key, "powertrain");
        let err = crate::sim::car_from_sheet(&none, "s").unwrap_err();
        assert!(
            err.to_string()
                .contains("no drive the simulator can command"),
            "{err}"
        );
    }
}

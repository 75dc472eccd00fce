//! A rig's worth of SYNTHETIC example data for a new car (issue 30 item 6):
//! `vera-rig example DIR` writes the files every rig reads, a logged run and
//! a GPS walk of a lap, all generated from one known car ([`ExampleCar`]) by
//! the generators of [`super::rigs`] (which share no code with the
//! estimators), so that a team can try the whole path of README's "Your own
//! car" before it has measured anything, and compare what the rigs find
//! with `truth.json`. Every file says SYNTHETIC in its header (the rig JSON
//! files, which take no comments, are named `*-rig.json` beside them).

use super::files::{coastdown_csv, drops_csv, pendulum_counts_csv, spindown_csv};
use super::rigs::{
    coastdown_runs, drops, pendulum_counts, spindown_runs, CoastTruth, DropTruth, PendulumTruth,
    SpinTruth,
};
use super::SpeedSensor;
use crate::sheet::{Sheet, Source};
use crate::sim::race::Strategy;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// The car the example files are generated from: a 95 kg three-wheeler close
/// to `init`'s template (the truth the rigs should find, within their intervals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExampleCar {
    pub mass_kg: f64,
    pub wheelbase_m: f64,
    /// Front axle to CG, m.
    pub cg_lf_m: f64,
    pub cg_height_m: f64,
    pub wheel_radius_m: f64,
    pub rolling_resistance: f64,
    pub wheel_inertia_kgm2: f64,
    pub bearing_moment_nm: f64,
    pub wheel_aero_nms2: f64,
    pub owc_moment_nm: f64,
    pub engine_efficiency_peak: f64,
    /// The whole car's coast-down constants, and the wind it met (m/s).
    pub coast_rolling_resistance: f64,
    pub coast_drag_coefficient: f64,
    pub coast_frontal_area_m2: f64,
    pub coast_wind_mps: f64,
}

impl ExampleCar {
    /// The car of README's walkthrough (and of its test).
    pub const WALKTHROUGH: ExampleCar = ExampleCar {
        mass_kg: 95.0,
        wheelbase_m: 1.6,
        cg_lf_m: 0.7,
        cg_height_m: 0.32,
        wheel_radius_m: 0.24,
        rolling_resistance: 0.0030,
        wheel_inertia_kgm2: 0.055,
        bearing_moment_nm: 0.0007,
        wheel_aero_nms2: 2.0e-5,
        owc_moment_nm: 0.004,
        engine_efficiency_peak: 0.15,
        coast_rolling_resistance: 0.0040,
        coast_drag_coefficient: 0.16,
        coast_frontal_area_m2: 0.35,
        coast_wind_mps: 1.0,
    };

    /// The truth as a sheet: `init`'s engine template with this car's values
    /// (each `assumed`, noted SYNTHETIC truth).
    pub fn truth_sheet(&self) -> Sheet {
        let mut sheet = crate::sim::keys::template_sheet(crate::sim::PowertrainKind::Engine);
        let values = [
            ("engine_efficiency_peak", self.engine_efficiency_peak),
            ("mass_total", self.mass_kg),
            ("wheelbase", self.wheelbase_m),
            ("cg_lf", self.cg_lf_m),
            ("cg_lr", self.wheelbase_m - self.cg_lf_m),
            ("cg_height", self.cg_height_m),
            ("wheel_radius", self.wheel_radius_m),
            ("rolling_resistance", self.rolling_resistance),
            ("wheel_inertia", self.wheel_inertia_kgm2),
            ("bearing_moment", self.bearing_moment_nm),
            ("wheel_aero_coefficient", self.wheel_aero_nms2),
            ("owc_moment", self.owc_moment_nm),
        ];
        for (key, value) in values {
            if let Some(p) = sheet.parameters.get_mut(key) {
                p.value = value;
                p.source = Source::assumed(
                    "SYNTHETIC truth: the car `vera-rig example` generated its files from",
                );
            }
        }
        sheet
    }
}

/// The rig constants the example's rig files declare.
const RAISE_M: f64 = 0.25;
const PENDULUM_MASS_KG: f64 = 30.0;
const PENDULUM_CG_BELOW_AXLE_M: f64 = 0.10;
const STRING_RADIUS_M: f64 = 0.245;

/// Every example file: its name and its text. `seed` draws the noise.
pub fn example_files(car: &ExampleCar, seed: u64) -> anyhow::Result<Vec<(String, String)>> {
    let r = car.wheel_radius_m;
    let mut files = vec![
        ("cg.csv".to_string(), cg_weighings_csv(car, seed)),
        (
            "cg-rig.json".into(),
            format!(
                "{{\"wheelbase_m\": {}, \"raise_m\": {RAISE_M}, \"loaded_radius_m\": {r}, \"scale_resolution_kg\": 0.1, \"length_resolution_m\": 0.001}}\n",
                car.wheelbase_m
            ),
        ),
    ];
    let pendulum = PendulumTruth {
        mass_kg: PENDULUM_MASS_KG,
        radius_m: r,
        cg_below_axle_m: PENDULUM_CG_BELOW_AXLE_M,
        inertia_cg_kgm2: 0.25,
        g_mps2: 9.81,
        f0: car.rolling_resistance,
        f1: 0.0,
    };
    files.push((
        "pendulum.csv".into(),
        pendulum_counts_csv(
            &pendulum_counts(seed.wrapping_add(1), &pendulum, 6, 20.0, 10.0, 0.05),
            "SYNTHETIC pendulum tests (vera-rig example): six releases 20° to 10°, 5 % test-to-test scatter",
        ),
    ));
    files.push((
        "pendulum-rig.json".into(),
        format!("{{\"wheel_radius_m\": {r}, \"cg_below_axle_m\": {PENDULUM_CG_BELOW_AXLE_M}, \"mass_kg\": {PENDULUM_MASS_KG}, \"g_mps2\": 9.81}}\n"),
    ));
    // A clean axle: a friction below what 48 drops detect (0.002 N m was tried) makes the
    // rig take the drop mean, biased high by up to τ/(m·g·r) of the lightest drop (1.9 %)
    // with an interval that does not see it; that is the rig's to mend, not the example's
    // to show (issue 29's note).
    let drop_truth = DropTruth {
        inertia_kgm2: car.wheel_inertia_kgm2,
        radius_m: STRING_RADIUS_M,
        friction_nm: 0.0,
        g_mps2: 9.81,
    };
    files.push((
        "inertia.csv".into(),
        drops_csv(
            &drops(seed.wrapping_add(2), &drop_truth, 0.03),
            "SYNTHETIC falling-mass drops (vera-rig example): stopwatch scatter 0.03 s",
        ),
    ));
    files.push((
        "inertia-rig.json".into(),
        format!("{{\"radius_m\": {STRING_RADIUS_M}, \"g_mps2\": 9.81}}\n"),
    ));
    files.extend(spindown_files(car, seed));
    let coast = CoastTruth {
        mass_kg: car.mass_kg,
        wheels: 3,
        wheel_inertia_kgm2: car.wheel_inertia_kgm2,
        wheel_radius_m: r,
        frontal_area_m2: car.coast_frontal_area_m2,
        air_density: 1.2,
        f_r: car.coast_rolling_resistance,
        f1: 0.0,
        cd: car.coast_drag_coefficient,
        shell_cd: car.coast_drag_coefficient,
        wind_mps: car.coast_wind_mps,
        grade: 0.0,
    };
    files.push((
        "coastdown.csv".into(),
        coastdown_csv(
            &coastdown_runs(
                seed.wrapping_add(5),
                &coast,
                &[1.0, -1.0, 1.0, -1.0],
                SpeedSensor::BICYCLE,
            ),
            &format!(
                "SYNTHETIC coast-downs both ways (vera-rig example) in a {} m/s wind",
                car.coast_wind_mps
            ),
        ),
    ));
    files.push(("run.csv".into(), run_log_csv(car)?));
    files.push(("laps.csv".into(), gps_laps_csv(seed.wrapping_add(6))));
    files.push(("ev-export.csv".into(), ev_export_csv(seed.wrapping_add(7))?));
    files.push((
        "truth.json".into(),
        serde_json::to_string_pretty(&car.truth_sheet())? + "\n",
    ));
    Ok(files)
}

/// Four free-wheel spin-downs, four with the one-way clutch engaged, and the rig file.
fn spindown_files(car: &ExampleCar, seed: u64) -> Vec<(String, String)> {
    let r = car.wheel_radius_m;
    let mut files = vec![];
    let spin = SpinTruth {
        inertia_kgm2: car.wheel_inertia_kgm2,
        radius_m: r,
        constant_nm: car.bearing_moment_nm,
        viscous_nms: 0.0,
        aero_nms2: car.wheel_aero_nms2,
    };
    files.push((
        "spindown-free.csv".into(),
        spindown_csv(
            &spindown_runs(seed.wrapping_add(3), &spin, 4, SpeedSensor::BICYCLE),
            r,
            "SYNTHETIC free-wheel spin-downs (vera-rig example)",
        ),
    ));
    let with_owc = SpinTruth {
        constant_nm: car.bearing_moment_nm + car.owc_moment_nm,
        ..spin
    };
    files.push((
        "spindown-owc.csv".into(),
        spindown_csv(
            &spindown_runs(seed.wrapping_add(4), &with_owc, 4, SpeedSensor::BICYCLE),
            r,
            "SYNTHETIC spin-downs with the one-way clutch engaged (vera-rig example)",
        ),
    ));
    files.push((
        "spindown-rig.json".into(),
        format!("{{\"wheel_radius_m\": {r}, \"bearing_mu\": 0.0015, \"bearing_bore_m\": 0.015}}\n"),
    ));
    files
}

/// Four flat and four raised weighings (the front raised `RAISE_M`), read to
/// 0.1 kg with 0.05 kg of scatter. Flat, the front carries m·l_r/L; raised by
/// p, the CG's height above the axles h − r shifts the share by
/// (h − r)·tan θ / L with tan θ = p / √(L² − p²).
fn cg_weighings_csv(car: &ExampleCar, seed: u64) -> String {
    let (m, l, lf) = (car.mass_kg, car.wheelbase_m, car.cg_lf_m);
    let front = (l - lf) / l;
    let tan = RAISE_M / (l * l - RAISE_M * RAISE_M).sqrt();
    let front_raised = front - (car.cg_height_m - car.wheel_radius_m) * tan / l;
    let mut rng = StdRng::seed_from_u64(seed);
    let scatter = Normal::new(0.0, 0.05).expect("σ > 0");
    let mut read = |x: f64| ((x + scatter.sample(&mut rng)) * 10.0).round() / 10.0;
    let mut csv = String::from(
        "# SYNTHETIC CG weighings (vera-rig example): four flat, four with the front raised 0.25 m\n# provenance: synthetic\ntest,condition,front_left_kg,front_right_kg,rear_kg\n",
    );
    for (condition, share) in [("flat", front), ("raised", front_raised)] {
        for t in 1..=4 {
            let (fl, fr, rear) = (
                read(0.5 * m * share),
                read(0.5 * m * share),
                read(m * (1.0 - share)),
            );
            csv.push_str(&format!("{t},{condition},{fl},{fr},{rear}\n"));
        }
    }
    csv
}

/// Three laps of Lausitz in the 26–36 km/h band, logged at 1 Hz with the fuel
/// used (a perfect logger: the rigs' noise is in their own files).
fn run_log_csv(car: &ExampleCar) -> anyhow::Result<String> {
    let sheet = car.truth_sheet();
    let sim = crate::sim::car_from_sheet(&sheet, "the example's truth")?;
    let track = crate::io::read_track(std::path::Path::new("lausitz"))?;
    let band = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let log = super::race_log(&sim, &track, &band, 3, &super::Logger::exact(1.0));
    Ok(super::to_csv(
        &log,
        "SYNTHETIC run log (vera-rig example): three laps of Lausitz in the 26-36 km/h band, 1 Hz, fuel_ml from the simulated engine",
    ))
}

/// The columns of `ev-export.csv`, for `--columns`.
pub const EV_EXPORT_COLUMNS: &str = super::powerride::QUIRKY_COLUMNS;

/// An electric car's logger export: `init --from electric`'s template car,
/// four laps of the circuit of `laps.csv` in the 26–36 km/h band at 70 %
/// throttle, logged by the independent generator
/// ([`super::electric_race`]) and exported as a real team's logger writes
/// it ([`super::electric_export`]): no header, 10 rows a second, two
/// sessions, GPS stalls. The lap is built in a scratch directory, as
/// `vera-rig track` builds it from a noise-free walk, and removed.
fn ev_export_csv(seed: u64) -> anyhow::Result<String> {
    use super::electric_race::{electric_race_log, Driving};
    use super::gps::{walked_track, ArcLap, GpsError};
    let scratch =
        std::env::temp_dir().join(format!("vera-rig-example-{}-{seed}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let exact = GpsError {
        wander_m: 0.0,
        tau_s: 60.0,
        jitter_m: 0.0,
    };
    let track = walked_track(&ArcLap::study(), 0, &exact, 1.0, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    let track = track?;
    let sheet = crate::sim::keys::template_sheet(crate::sim::PowertrainKind::Electric);
    let car = crate::sim::car_from_sheet(&sheet, "the electric template")?
        .with_throttle(0.7)
        .map_err(anyhow::Error::msg)?;
    let driving = Driving {
        throttle: (0.7, 0.7),
        ..Driving::STUDY
    };
    let log = electric_race_log(&car, &track, 4, &driving, &super::Logger::gps(seed, 0.0));
    let (rows, _) = super::electric_export::logger_export(
        &log,
        &track,
        &GpsError::CONSUMER,
        Some(log.t_s.len() / 2),
        97,
        70.0,
        seed,
    );
    Ok(format!(
        "# SYNTHETIC electric logger export (vera-rig example): `init --from electric`'s template car (idle_power 8 W, controller_efficiency 0.95), four laps of the circuit of laps.csv at 70 % throttle, the controller's current ramping down after each release; no header, its columns: {EV_EXPORT_COLUMNS}\n{rows}"
    ))
}

/// Three GPS laps of a 1206 m circuit (300 and 150 m straights, four arcs), a
/// consumer receiver's error, as `lat_deg,lon_deg`.
fn gps_laps_csv(seed: u64) -> String {
    use super::gps::{gps_walk, unproject, ArcLap, GpsError, SYNTHETIC_ORIGIN};
    let fixes = unproject(
        &gps_walk(&ArcLap::study(), seed, &GpsError::CONSUMER, 3.0),
        SYNTHETIC_ORIGIN,
    );
    let mut csv = String::from(
        "# SYNTHETIC GPS walk (vera-rig example): three laps of a 1206 m circuit, a fix every 2.5 m, 1.5 m wander\nlat_deg,lon_deg\n",
    );
    for f in &fixes {
        csv.push_str(&format!("{:.8},{:.8}\n", f[0], f[1]));
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cg_weighings_hold_the_car_and_its_front_share() {
        let car = ExampleCar::WALKTHROUGH;
        let csv = cg_weighings_csv(&car, 1);
        let flat: Vec<f64> = csv
            .lines()
            .filter(|l| l.contains(",flat,"))
            .map(|l| {
                l.split(',')
                    .skip(2)
                    .map(|x| x.parse::<f64>().unwrap())
                    .sum()
            })
            .collect();
        assert_eq!(flat.len(), 4);
        for total in flat {
            // Three readings of ±0.05 kg scatter and 0.05 kg rounding each.
            assert!((total - 95.0).abs() < 0.6, "{total}");
        }
        // By hand: front share flat 0.9/1.6 = 0.5625 → 26.72 kg per front wheel.
        let fl: f64 = csv
            .lines()
            .nth(3)
            .unwrap()
            .split(',')
            .nth(2)
            .unwrap()
            .parse()
            .unwrap();
        assert!((fl - 26.72).abs() < 0.3, "{fl}");
    }

    #[test]
    fn every_file_says_synthetic_and_the_truth_makes_a_car() {
        let files = example_files(&ExampleCar::WALKTHROUGH, 7).unwrap();
        for (name, text) in &files {
            if name.ends_with(".csv") {
                assert!(text.starts_with("# SYNTHETIC"), "{name}");
            }
        }
        let truth = ExampleCar::WALKTHROUGH.truth_sheet();
        assert!(crate::sim::car_from_sheet(&truth, "t").is_ok());
        assert_eq!(truth.get("mass_total").unwrap().value, 95.0);
    }
}

//! The simulator against the report and against physics: the strategy-0
//! table, energy closure, step convergence, the matrix oracle, monotonicity,
//! conservation with zero losses, the paper-covered wheels, and bad input.

use proptest::prelude::*;
use std::path::Path;
use vera_rig::sim::calibrate::{calibrate, table};
use vera_rig::sim::race::{Car, RaceOptions, Strategy};
use vera_rig::sim::track::Track;
use vera_rig::sim::vehicle::accel_matrix;

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn car() -> Car {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap()
}

fn lausitz() -> Track {
    vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap()
}

fn nogaro() -> Track {
    vera_rig::io::read_track(&root("data/tracks/nogaro.csv")).unwrap()
}

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

#[test]
fn strategy_0_table_of_the_report() {
    let car = car();
    let rows = table(&car, &lausitz(), &RaceOptions::default());
    for r in &rows {
        let dv = r.mean_speed_kmh - r.mean_speed_kmh_report;
        let dk = r.km_per_l / r.km_per_l_report - 1.0;
        // README states the calibrated model within 3.0 % in km/L and 0.46 km/h in
        // mean speed of every row (the issue asked ±8 % and ±1 km/h): pinned there.
        assert!(
            dv.abs() <= 0.465,
            "{}–{}: mean speed {:.2} vs {} km/h",
            r.on_kmh,
            r.off_kmh,
            r.mean_speed_kmh,
            r.mean_speed_kmh_report
        );
        assert!(
            dk.abs() <= 0.0305,
            "{}–{}: {:.0} vs {} km/L",
            r.on_kmh,
            r.off_kmh,
            r.km_per_l,
            r.km_per_l_report
        );
    }
}

#[test]
fn the_sheets_efficiency_is_the_fit_not_a_hand_value() {
    let car = car();
    let c = calibrate(&car, &lausitz(), &RaceOptions::default()).unwrap();
    let sheet = car.engine().unwrap().efficiency_peak;
    let rel = (c.efficiency_peak / sheet - 1.0).abs();
    assert!(rel < 1e-4, "sheet {sheet} vs fit {}", c.efficiency_peak);
}

#[test]
fn energy_balance_closes_for_every_strategy_and_track() {
    let car = car();
    for track in [lausitz(), nogaro()] {
        for s in [
            BAND,
            Strategy::Finish {
                on_kmh: 26.0,
                off_kmh: 36.0,
                finish_m: 500.0,
            },
            Strategy::Corner {
                on_kmh: 26.0,
                off_kmh: 36.0,
            },
        ] {
            let r = car.race(&track, &s, &RaceOptions::default());
            let e = &r.energy;
            let sum: f64 = e.losses.values().sum::<f64>() + e.kinetic_final_j + e.potential_j;
            assert!(
                // Issue 28's target: the ledger closes to 1e-6 of the engine work
                // (README: 1e-9 on Lausitz, 1.5e-7 on Nogaro's grades since the
                // coasting step is 1 s; a fourth-order error, 8e-9 at half the step).
                ((e.engine_j - sum) / e.engine_j).abs() <= 1e-6,
                "{}: {s:?}: {} vs {}",
                track.name,
                e.engine_j,
                sum
            );
            assert!(r.km_per_l.is_finite() && r.km_per_l > 0.0);
        }
    }
}

#[test]
fn halving_the_step_changes_km_per_l_by_less_than_0_1_percent() {
    let car = car();
    let a = car.race(&lausitz(), &BAND, &RaceOptions::default());
    let b = car.race(
        &lausitz(),
        &BAND,
        &RaceOptions {
            dt_s: 0.25,
            ..RaceOptions::default()
        },
    );
    let rel = (a.km_per_l / b.km_per_l - 1.0).abs();
    assert!(
        rel < 1e-3,
        "dt 0.5 → 0.25 s changes km/L by {:.4} %",
        rel * 100.0
    );
}

#[test]
fn closed_form_agrees_with_the_matrix_solve() {
    let car = car();
    let track = lausitz();
    let veh = &car.vehicle;
    for (k, s) in [10.0, 450.0, 700.0, 1500.0, 3000.0].iter().enumerate() {
        for &(torque, driving) in &[(0.0, false), (12.0, true)] {
            let p = track.at(*s, 0);
            let v = 6.0 + k as f64;
            let f = veh.forces(v, &p, *s, torque, driving, 0.1);
            let owc = if driving { 0.0 } else { veh.owc_moment_nm };
            let res = [
                f.roll_moment_nm[0] + f.bearing_moment_nm[0] + f.wheel_aero_moment_nm[0],
                f.roll_moment_nm[1] + f.bearing_moment_nm[1] + f.wheel_aero_moment_nm[1],
                f.roll_moment_nm[2] + f.bearing_moment_nm[2] + f.wheel_aero_moment_nm[2] + owc,
            ];
            let x = accel_matrix(veh, res, torque, p.grade_rad(), f.external_n, driving);
            assert!(
                (x[6] - f.accel_mps2).abs() <= 1e-9 * f.accel_mps2.abs().max(1e-3),
                "a: {} vs {}",
                x[6],
                f.accel_mps2
            );
            assert!((x[2] - f.traction_rear_n).abs() <= 1e-9 * f.traction_rear_n.abs().max(1.0));
        }
    }
}

#[test]
fn zero_losses_on_a_flat_track_conserve_energy() {
    let mut car = car();
    let v = &mut car.vehicle;
    v.rolling_resistance = 0.0;
    v.bearing_mu = 0.0;
    v.wheel_aero_coefficient = 0.0;
    v.owc_moment_nm = 0.0;
    v.drag_area_m2 = 0.0;
    v.transmission_efficiency = 1.0;
    v.slip_rear = 0.0;
    let flat = Track::new(
        "flat",
        &[
            (0.0, 0.0, 0.0, 0.0, 2),
            (500.0, 0.0, 0.0, 0.0, 3),
            (1000.0, 0.0, 0.0, 0.0, 4),
        ],
    )
    .unwrap();
    let r = car.race(
        &flat,
        &BAND,
        &RaceOptions {
            laps: 2,
            ..RaceOptions::default()
        },
    );
    let e = &r.energy;
    // Only the clutch, which slips while the car is below its engagement speed, loses anything.
    for (k, val) in &e.losses {
        if k != "clutch" {
            assert!(val.abs() < 1e-9 * e.engine_j, "{k} = {val}");
        }
    }
    // Conserved to the integrator's accuracy: the ledger integrates the engine
    // power by RK4 while the kinetic energy is evaluated from the final speed.
    let expect = e.losses["clutch"] + e.kinetic_final_j;
    assert!(
        ((e.engine_j - expect) / e.engine_j).abs() < 1e-6,
        "engine {} vs {expect}: {:?}",
        e.engine_j,
        e.losses
    );
    // With nothing to slow it down it burns once and coasts to the finish at the off speed.
    assert_eq!(r.engine_starts, 1);
    assert!(
        (r.final_speed_kmh - 36.0).abs() < 0.01,
        "{}",
        r.final_speed_kmh
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]
    /// More drag, more rolling resistance or more mass never gives more km/L.
    #[test]
    fn more_resistance_never_more_km_per_l(scale in 1.1f64..1.6, which in 0usize..3) {
        let base = car();
        let track = lausitz();
        let mut worse = base.clone();
        match which {
            0 => worse.vehicle.drag_area_m2 *= scale,
            1 => worse.vehicle.rolling_resistance *= scale,
            _ => worse.vehicle.mass_kg *= scale,
        }
        let a = base.race(&track, &BAND, &RaceOptions::default());
        let b = worse.race(&track, &BAND, &RaceOptions::default());
        prop_assert!(b.km_per_l <= a.km_per_l, "{which} ×{scale}: {} > {}", b.km_per_l, a.km_per_l);
    }
}

#[test]
fn paper_covered_wheels_gain_about_4_percent() {
    // Report E.1: covering the spokes with paper cut the wheels' aerodynamic
    // energy by 61.47 % and the model went from 1300 to 1353 km/L (+4.1 %)
    // with the engine on below 25 and off above 38 km/h.
    let base = car();
    let mut covered = base.clone();
    covered.vehicle.wheel_aero_coefficient *= 1.0 - 0.6147;
    let s = Strategy::Band {
        on_kmh: 25.0,
        off_kmh: 38.0,
    };
    let a = base.race(&lausitz(), &s, &RaceOptions::default());
    let b = covered.race(&lausitz(), &s, &RaceOptions::default());
    let wheel_cut = 1.0 - b.energy.losses["wheel_aero"] / a.energy.losses["wheel_aero"];
    let gain = b.km_per_l / a.km_per_l - 1.0;
    assert!(
        (wheel_cut - 0.6147).abs() < 0.02,
        "wheel aero energy cut {wheel_cut}"
    );
    assert!((gain - 0.041).abs() < 0.015, "gain {:.2} %", gain * 100.0);
}

#[test]
fn a_hill_the_car_cannot_climb_is_an_invalid_run_not_a_panic() {
    let car = car();
    // A 30 % ramp: more than the engine can pull.
    let hill = Track::new(
        "wall",
        &[
            (0.0, 0.0, 0.0, 0.0, 2),
            (100.0, 0.0, 0.0, 0.0, 3),
            (400.0, 90.0, 0.0, 0.0, 4),
            (800.0, 0.0, 0.0, 0.0, 5),
        ],
    )
    .unwrap();
    let r = car.race(
        &hill,
        &BAND,
        &RaceOptions {
            laps: 1,
            ..RaceOptions::default()
        },
    );
    assert!(!r.valid);
    assert!(
        r.invalid.as_deref().unwrap().contains("stalled"),
        "{:?}",
        r.invalid
    );
    assert!(r.km_per_l.is_finite() && r.fuel_l.is_finite());
}

#[test]
fn strategy_off_not_above_on_is_rejected() {
    assert!(Strategy::Band {
        on_kmh: 30.0,
        off_kmh: 30.0
    }
    .validate()
    .is_err());
    assert!(Strategy::Band {
        on_kmh: 30.0,
        off_kmh: 25.0
    }
    .validate()
    .is_err());
    assert!(Strategy::Finish {
        on_kmh: 25.0,
        off_kmh: 35.0,
        finish_m: -1.0
    }
    .validate()
    .is_err());
}

/// The grade extension's force is constant on its stretch, so its work is
/// the force times the distance: m·g·slope·200 m a lap. A race step never
/// crosses a stretch's end (each is located as an event) and RK4 weighs
/// F·v with the position's own weights, so the ledger's `grade` is that to
/// the events' 1 µm (14 ends over 1,400 m: 1e-8), at the default step and at
/// a 4 s coasting step alike (with
/// the ends inside steps it was off by 1.5e-3 of itself at the 1 s coasting
/// step, 1.1e-3 at 2 s and 9.5e-3 at 4 s).
#[test]
fn a_grade_stretchs_work_is_its_force_times_its_length() {
    let mut sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    sheet.extensions.push(
        serde_json::json!({"effect": "grade", "value": 0.01, "from_m": 1000.0, "to_m": 1200.0}),
    );
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let veh = &car.vehicle;
    let exact = veh.mass_kg * veh.g_mps2 * 0.01 * 200.0 * 7.0;
    for coast in [4.0, 8.0] {
        let opts = RaceOptions {
            coast_step_factor: coast,
            ..RaceOptions::default()
        };
        let grade = car.race(&lausitz(), &BAND, &opts).energy.losses["grade"];
        assert!(
            (grade / exact - 1.0).abs() < 1e-8,
            "coasting {} s: {grade} J against {exact} J",
            0.5 * coast
        );
    }
}

#[test]
fn every_extension_acts_and_has_its_own_loss_channel() {
    let base_sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let track = lausitz();
    let base = vera_rig::sim::car_from_sheet(&base_sheet, "sheet")
        .unwrap()
        .race(&track, &BAND, &RaceOptions::default());
    let cases = [
        (
            serde_json::json!({"effect": "speed-linear", "value": 2e-4}),
            "speed-linear",
        ),
        (
            serde_json::json!({"effect": "constant-drag", "value": 0.5}),
            "constant-drag",
        ),
        (
            serde_json::json!({"effect": "quadratic-drag", "value": 0.005}),
            "quadratic-drag",
        ),
        (
            serde_json::json!({"effect": "wind", "value": 2.0, "from_deg": 30.0}),
            "wind",
        ),
        (
            serde_json::json!({"effect": "grade", "value": 0.01, "from_m": 1000.0, "to_m": 1200.0}),
            "grade",
        ),
        (
            serde_json::json!({"effect": "cornering", "value": 0.5}),
            "cornering",
        ),
        (
            serde_json::json!({"effect": "drivetrain", "value": 0.7}),
            "drivetrain",
        ),
    ];
    for (ext, channel) in cases {
        let mut sheet = base_sheet.clone();
        sheet.extensions.push(ext);
        let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
        let r = car.race(&track, &BAND, &RaceOptions::default());
        let loss = r.energy.losses.get(channel).copied().unwrap_or(0.0);
        assert!(loss > 0.0, "{channel}: loss {loss}");
        assert!(
            r.km_per_l < base.km_per_l,
            "{channel}: {} ≥ {}",
            r.km_per_l,
            base.km_per_l
        );
        assert!(
            // v² is integrated from 1 m/s: the ledger closes at any step
            // but for the standing start's steps on v (1.3e-11 measured).
            r.energy.closure_error.abs() < 1e-10,
            "{channel}: closure {}",
            r.energy.closure_error
        );
    }
    // No extensions: none of their channels appears.
    for ch in vera_rig::sim::EFFECTS {
        assert!(
            !base.energy.losses.contains_key(ch),
            "{ch} without an extension"
        );
    }
}

/// The history at fixed instants (issue 12): each sample is the model's state
/// at k·sample_s, integrated to, not a step's start. Over the first burn and
/// coast (later a phase error of ~1e-4 s, amplified by the burn's 20× larger
/// acceleration, dominates any same-instant comparison) the samples at the
/// default 0.5 s step agree with a race at 1/8 of it, and every engine
/// switch has its own sample at the band's speed.
#[test]
fn history_is_at_fixed_instants_and_switches_are_samples() {
    let (car, track) = (car(), lausitz());
    let race = |dt_s: f64| {
        let opts = RaceOptions {
            dt_s,
            history: true,
            // Not a multiple of the step: no step starts at most instants.
            sample_s: 0.3,
            ..RaceOptions::default()
        };
        car.race(&track, &BAND, &opts)
    };
    let (coarse, fine) = (race(0.5), race(0.0625));
    let at_instants = |r: &vera_rig::sim::race::RaceResult| -> Vec<(f64, f64)> {
        r.history
            .iter()
            .filter(|s| {
                let k = s.t_s / 0.3;
                (k - k.round()).abs() < 1e-9 && s.t_s <= 80.0
            })
            .map(|s| (s.t_s, s.speed_kmh))
            .collect()
    };
    let (a, b) = (at_instants(&coarse), at_instants(&fine));
    assert!(a.len() >= 267 && a.len() == b.len(), "a sample every 0.3 s");
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| {
            assert_eq!(x.0, y.0);
            (x.1 - y.1).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 5e-4, "sample speeds differ by {worst} km/h");
    // Samples never go back in time, and each switch is a sample at its speed.
    assert!(coarse.history.windows(2).all(|w| w[1].t_s >= w[0].t_s));
    let switches: Vec<_> = coarse
        .history
        .windows(2)
        .filter(|w| w[1].engine != w[0].engine)
        .map(|w| &w[1])
        .collect();
    assert_eq!(switches.len() as u32, 2 * coarse.engine_starts - 1);
    for s in switches {
        let band = if s.engine { 26.0 } else { 36.0 };
        assert!(
            (s.speed_kmh - band).abs() < 1e-4 || s.t_s == 0.0,
            "switch at {} km/h",
            s.speed_kmh
        );
    }
    let last = coarse.history.last().unwrap();
    assert_eq!(last.t_s, coarse.time_s, "the finish is the last sample");
}

/// `calibrate --log` (issue 14): a car whose engine is 10 % less efficient
/// than the sheet says, raced and logged by a 1 Hz GPS logger (speed noise,
/// odometer drift), gives its efficiency back within 1 % for every one of
/// 10 seeds. The printed interval is the burns' scatter only; its coverage
/// over 400 seeds is `examples/calibrate_power.rs`'s, stated in README.
#[test]
fn calibrate_on_a_logged_run_recovers_the_engine() {
    use vera_rig::synthetic::{race_log, Logger};
    let sheet_car = car();
    let mut truth = sheet_car.clone();
    truth.engine_mut().unwrap().efficiency_peak *= 0.9;
    let track = lausitz();
    let eta = truth.engine().unwrap().efficiency_peak;
    let mut covered = 0;
    for seed in 0..10 {
        let log = race_log(&truth, &track, &BAND, 3, &Logger::gps(seed, 0.003));
        let c = vera_rig::sim::calibrate::from_log(&sheet_car, &log, None).unwrap();
        assert!(
            (c.efficiency_peak / eta - 1.0).abs() < 0.01,
            "seed {seed}: {} for {eta}",
            c.efficiency_peak
        );
        covered += (c.ci95[0] <= eta && eta <= c.ci95[1]) as usize;
        // A weighed total instead: the burns' lengths from the sample midpoints.
        let total_ml = log.fuel_ml.as_ref().map(|f| f[f.len() - 1] - f[0]).unwrap();
        let w = vera_rig::sim::calibrate::from_log(&sheet_car, &log, Some(total_ml)).unwrap();
        assert!(
            w.ci95[0] <= eta && eta <= w.ci95[1],
            "seed {seed} weighed: {w:?}"
        );
    }
    eprintln!("calibrate --log: {covered} of 10 intervals cover the truth");
    // The method's own bias, on a perfect 1 Hz log: the trapezoid left −0.065 %
    // (about the interval's half-width under 0.2 km/h noise), Simpson's −0.02 %.
    let log = race_log(&truth, &track, &BAND, 3, &Logger::exact(1.0));
    let c = vera_rig::sim::calibrate::from_log(&sheet_car, &log, None).unwrap();
    let bias = c.efficiency_peak / eta - 1.0;
    assert!(bias.abs() < 4e-4, "bias {bias:e} on an exact log");
}

/// Event rules as data (issue 14): a track file's `# rules: min_mean_kmh=X`
/// line sets the least mean speed a race is judged by; a slow band invalid
/// under the default 30 km/h is valid under a lower rule, and a rule that is
/// not a speed is refused with its line.
#[test]
fn the_mean_speed_rule_comes_from_the_track() {
    let car = car();
    let slow = Strategy::Band {
        on_kmh: 21.0,
        off_kmh: 29.0,
    };
    let r = car.race(&lausitz(), &slow, &RaceOptions::default());
    assert!(!r.valid && r.mean_speed_kmh < 30.0, "{}", r.mean_speed_kmh);
    assert_eq!(r.min_mean_kmh, 30.0);
    let text = std::fs::read_to_string(root("data/tracks/lausitz.csv")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rule = (r.mean_speed_kmh - 1.0).floor();
    let own = dir.path().join("event.csv");
    std::fs::write(&own, format!("# rules: min_mean_kmh={rule}\n{text}")).unwrap();
    let event = vera_rig::io::read_track(&own).unwrap();
    assert_eq!(event.min_mean_kmh, rule);
    let r = car.race(&event, &slow, &RaceOptions::default());
    assert!(r.valid, "{:?}", r.invalid);
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, format!("{text}# rules: min_mean_kmh=fast\n")).unwrap();
    let err = vera_rig::io::read_track(&bad).unwrap_err().to_string();
    assert!(
        err.contains("bad.csv, line") && err.contains("min_mean_kmh"),
        "{err}"
    );
}

/// The coast-down can feed the model (issue 14): `resistance_source:
/// "coastdown"` races on the coast-down's lumped rolling resistance and drag
/// coefficient, with no separate bearing, wheel-aero or clutch loss; an
/// unknown source is refused naming the key.
#[test]
fn the_coastdown_can_be_the_resistance_source() {
    let mut sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let (rr, cd) = (0.0030, 0.12);
    sheet
        .parameters
        .get_mut("coastdown_rolling_resistance")
        .unwrap()
        .value = rr;
    sheet
        .parameters
        .get_mut("coastdown_drag_coefficient")
        .unwrap()
        .value = cd;
    sheet
        .extra
        .insert("resistance_source".into(), "coastdown".into());
    let lumped = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    assert_eq!(lumped.vehicle.rolling_resistance, rr);
    let area = sheet.get("frontal_area").unwrap().value;
    assert!((lumped.vehicle.drag_area_m2 - cd * area).abs() < 1e-15);
    let r = lumped.race(&lausitz(), &BAND, &RaceOptions::default());
    for part in ["bearing", "wheel_aero", "owc"] {
        assert_eq!(r.energy.losses[part], 0.0, "{part}");
    }
    assert!(r.energy.closure_error.abs() < 1e-6);
    let components = car().race(&lausitz(), &BAND, &RaceOptions::default());
    assert!(components.energy.losses["bearing"] > 0.0);
    sheet
        .extra
        .insert("resistance_source".into(), "tunnel".into());
    let err = vera_rig::sim::car_from_sheet(&sheet, "sheet")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("resistance_source") && err.contains("coastdown"),
        "{err}"
    );
}

#[test]
fn matched_km_per_l_does_not_jump_with_one_more_start_before_the_finish() {
    // The finish distance swept in 10 m steps from 0 to 1500 m: the step that
    // removes a start near the finish moves km/L by the start's whole burn
    // (its kinetic energy left on the line); the matched km/L takes that
    // energy off at the race's mean cost, so it moves far less.
    let (car, t) = (car(), lausitz());
    let races: Vec<_> = (0..=150)
        .map(|k| {
            car.race(
                &t,
                &Strategy::Finish {
                    on_kmh: 26.0,
                    off_kmh: 36.0,
                    finish_m: 10.0 * k as f64,
                },
                &RaceOptions::default(),
            )
        })
        .collect();
    // Only where both races reach the line rolling (a long finish coast
    // stalls the car; the mean-speed rule is not the point here).
    let rolling = |r: &vera_rig::sim::race::RaceResult| r.final_speed_kmh > 1.0;
    let jump = |f: &dyn Fn(&vera_rig::sim::race::RaceResult) -> f64| {
        races
            .windows(2)
            .filter(|w| rolling(&w[0]) && rolling(&w[1]))
            .map(|w| (f(&w[1]) / f(&w[0]) - 1.0).abs())
            .fold(0.0, f64::max)
    };
    let plain = jump(&|r| r.km_per_l);
    let matched = jump(&|r| r.km_per_l_matched);
    eprintln!(
        "largest step: km/L {:.2} %, matched {:.2} %",
        plain * 100.0,
        matched * 100.0
    );
    assert!(plain > 0.02, "a start falls out of the sweep: {plain}");
    assert!(matched < 0.1 * plain, "matched {matched} against {plain}");
    // Matched to a standing start, the carried energy is a credit.
    assert!(races.iter().all(|r| r.km_per_l_matched >= r.km_per_l));
}

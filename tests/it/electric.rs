//! Battery-electric cars (INTERFACE.md, "Battery-electric cars"): the ledger
//! from the pack to the road, the idle draw, the throttle, the step
//! convergence, and the commands as a new team runs them.

use crate::support::Sandbox;
use std::path::Path;
use vera_rig::sim::keys::template_sheet;
use vera_rig::sim::race::{Car, RaceOptions, RaceResult, Strategy};
use vera_rig::sim::track::Track;
use vera_rig::sim::PowertrainKind;

fn track(name: &str) -> Track {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("data/tracks/{name}.csv"));
    vera_rig::io::read_track(&p).unwrap()
}

/// The electric template's car, with `key` set to `value` where given.
fn electric(set: &[(&str, f64)]) -> Car {
    let mut s = template_sheet(PowertrainKind::Electric);
    for &(k, v) in set {
        s.parameters.get_mut(k).unwrap().value = v;
    }
    vera_rig::sim::car_from_sheet(&s, "electric template").unwrap()
}

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

fn race(car: &Car, t: &Track, throttle: f64, dt_s: f64) -> RaceResult {
    car.race(
        t,
        &BAND,
        &RaceOptions {
            throttle: Some(throttle),
            dt_s,
            ..RaceOptions::default()
        },
    )
}

/// A sandbox whose sheet is `init --from electric`'s template.
fn electric_sandbox() -> Sandbox {
    let sb = Sandbox::new();
    std::fs::remove_file(sb.sheet()).unwrap();
    sb.json(&["init", "--from", "electric"]);
    sb
}

#[test]
fn the_ledger_closes_from_the_pack_to_the_road() {
    let car = electric(&[]);
    for name in ["lausitz", "nogaro"] {
        let t = track(name);
        for throttle in [1.0, 0.6, 0.35] {
            let r = race(&car, &t, throttle, 0.5);
            assert!(r.valid, "{name} {throttle}: {:?}", r.invalid);
            let e = &r.energy;
            let battery = e.battery_j.unwrap();
            // Round-off but for the standing start (on v, under 1 m/s, at the
            // nominal step): 3.4e-13 at most (the 2 s driving step from rest
            // left 9.2e-11).
            assert!(e.closure_error.abs() <= 1e-11, "{name} {throttle}: {e:?}");
            for k in [
                "battery",
                "controller",
                "motor_copper",
                "motor_friction",
                "idle",
            ] {
                assert!(
                    e.losses[k] > 0.0,
                    "{name} {throttle}: {k} = {}",
                    e.losses[k]
                );
            }
            assert!(!e.losses.contains_key("clutch"));
            assert_eq!(e.engine_j, 0.0);
            // km/kWh and Wh agree with the ledger; no km/L.
            let wh = r.energy_wh.unwrap();
            assert!((wh * 3600.0 / battery - 1.0).abs() < 1e-12);
            let k = r.km_per_kwh.unwrap();
            assert!((k - r.distance_m / wh).abs() < 1e-9 * k);
            assert!(r.km_per_l.is_nan() && r.fuel_l.is_nan());
        }
    }
}

#[test]
fn ten_watts_more_idle_cost_ten_watts_times_the_race_time() {
    let t = track("lausitz");
    let base = race(&electric(&[]), &t, 1.0, 0.5);
    let more = race(&electric(&[("idle_power", 18.0)]), &t, 1.0, 0.5);
    // The idle draw does not move the car: the same race, 10 W more all along
    // (plus the pack's loss on it, R_b·(2·I_b·ΔI), a fraction of a per cent).
    assert_eq!(base.time_s, more.time_s);
    let extra = more.energy.battery_j.unwrap() - base.energy.battery_j.unwrap();
    let expected = 10.0 * base.time_s;
    assert!(
        (extra / expected - 1.0).abs() < 0.01,
        "{extra} J for {expected} J"
    );
}

#[test]
fn a_partial_throttle_draws_less_current_and_pulses_longer() {
    let t = track("lausitz");
    let car = electric(&[]);
    let full = race(&car, &t, 1.0, 0.5);
    let part = race(&car, &t, 0.5, 0.5);
    assert!(part.engine_on_s > 1.5 * full.engine_on_s);
    // Less copper loss per second on: I² R at half the current.
    let copper = |r: &RaceResult| r.energy.losses["motor_copper"] / r.engine_on_s;
    assert!(copper(&part) < 0.5 * copper(&full));
    // The engine car refuses any throttle but full.
    let sheet = vera_rig::sim::keys::template_sheet(PowertrainKind::Engine);
    let engine = vera_rig::sim::car_from_sheet(&sheet, "t").unwrap();
    assert!(engine.clone().with_throttle(0.5).is_err());
    assert!(engine.with_throttle(1.0).is_ok());
}

#[test]
fn the_default_step_is_converged_for_an_electric_race() {
    // The default steps (0.5 s, coasting at up to 3 s, driving at up to
    // 2 s), judged against 0.02 s (the same factors): the switches are
    // located exactly, the drive law is smooth between them. Measured
    // 7.8e-6 (full throttle) and 1.2e-5 (half).
    let t = track("nogaro");
    let car = electric(&[]);
    for throttle in [1.0, 0.5] {
        let coarse = race(&car, &t, throttle, 0.5).km_per_kwh.unwrap();
        let fine = race(&car, &t, throttle, 0.02).km_per_kwh.unwrap();
        let rel = (coarse / fine - 1.0).abs();
        eprintln!("throttle {throttle}: dt 0.5 s {coarse} vs 0.02 s {fine} km/kWh ({rel:.1e})");
        assert!(
            rel < 1e-4,
            "throttle {throttle}: {coarse} vs {fine} ({rel:.1e})"
        );
    }
}

#[test]
fn a_new_electric_team_runs_init_check_and_simulate() {
    let sb = Sandbox::new();
    std::fs::remove_file(sb.sheet()).unwrap();
    let init = sb.json(&["init", "--from", "electric"]);
    assert_eq!(init["from"], "electric");
    let sheet = sb.sheet_json();
    assert_eq!(sheet["powertrain"], "electric");
    assert_eq!(sheet["parameters"]["motor_resistance"]["unit"], "Ω");
    assert!(sheet["parameters"]["engine_torque_peak"].is_null());
    let check = sb.json(&["check"]);
    assert_eq!(check["usable"], true);
    let r = sb.json(&["simulate", "--throttle", "60"]);
    assert!(r["km_per_l"].is_null() && r["fuel_l"].is_null(), "{r}");
    let (wh, k) = (
        r["energy_wh"].as_f64().unwrap(),
        r["km_per_kwh"].as_f64().unwrap(),
    );
    assert!(wh > 10.0 && k > 100.0, "{r}");
    assert!(r["energy"]["battery_j"].as_f64().unwrap() > 0.0);
    assert!(r["energy"]["losses"]["idle"].as_f64().unwrap() > 0.0);
    // The run log: power, throttle and energy in place of engine and fuel.
    let log = sb.path("run.csv");
    sb.cmd(&[
        "simulate",
        "--throttle",
        "60",
        "--log",
        log.to_str().unwrap(),
        "--log-hz",
        "1",
    ])
    .assert()
    .success();
    let text = std::fs::read_to_string(&log).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert_eq!(
        header,
        "t_s,distance_m,speed_kmh,throttle_pct,lap,power_w,energy_wh"
    );
    let last: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    assert!(
        last[6] > 0.9 * wh && last[6] <= wh,
        "{last:?} against {wh} Wh"
    );
    // Text: km/kWh, no NaN.
    let out = sb
        .cmd(&["simulate"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let out = String::from_utf8(out).unwrap();
    assert!(
        out.contains("km/kWh") && !out.contains("NaN") && !out.contains("inf"),
        "{out}"
    );
}

#[test]
fn bad_electric_sheets_are_named_and_none_is_refused_with_its_reason() {
    let sb = electric_sandbox();
    let mut sheet = sb.sheet_json();
    // A zero current limit: refused by check and by the race commands alike.
    sheet["parameters"]["motor_current_max"]["value"] = 0.0.into();
    std::fs::write(sb.sheet(), sheet.to_string()).unwrap();
    assert!(sb.fails(&["check"]).contains("motor_current_max"));
    assert!(sb.fails(&["simulate"]).contains("motor_current_max"));
    // "none": known only through logs.
    sheet["parameters"]["motor_current_max"]["value"] = 20.0.into();
    sheet["powertrain"] = "none".into();
    std::fs::write(sb.sheet(), sheet.to_string()).unwrap();
    let err = sb.fails(&["simulate"]);
    assert!(err.contains("no drive the simulator can command"), "{err}");
    // Vera's engine car refuses a throttle, from the flag or from a schedule.
    let vera = Sandbox::new();
    assert!(vera
        .fails(&["simulate", "--throttle", "50"])
        .contains("full load"));
    let plan = vera.write(
        "plan.json",
        r#"{"kind": "schedule", "on_intervals": [[0, 100]], "throttle_pct": [50]}"#,
    );
    for cmd in ["simulate", "uncertainty", "whatif"] {
        let mut args = vec![cmd, "--strategy-file", plan.to_str().unwrap()];
        if cmd == "whatif" {
            args.extend(["--set", "mass_total=180"]);
        }
        let err = vera.fails(&args);
        assert!(
            err.contains("the schedule's") && err.contains("full load"),
            "{cmd}: {err}"
        );
    }
}

/// A 1 Hz electric log of `r`'s history (sampled at 1 s): speed with white
/// noise `speed_sd_kmh`, power with AR(1) noise of σ `power_sd_w` and
/// correlation `rho` (a logger's current sensor), seeded.
fn noisy_log(
    r: &RaceResult,
    speed_sd_kmh: f64,
    power_sd_w: f64,
    rho: f64,
    seed: u64,
) -> vera_rig::io::measurements::ElectricLog {
    use rand::{rngs::StdRng, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = StdRng::seed_from_u64(seed);
    let mut gauss = move || -> f64 { StandardNormal.sample(&mut rng) };
    let mut log = vera_rig::io::measurements::ElectricLog {
        t_s: vec![],
        distance_m: vec![],
        speed_mps: vec![],
        throttle: vec![],
        power_w: vec![],
        energy_wh: None,
        lap: None,
        start_m: 0.0,
    };
    let mut e = 0.0;
    let mut last = -1.0;
    for h in &r.history {
        if (h.t_s - h.t_s.round()).abs() > 1e-6 || h.t_s <= last {
            continue;
        }
        last = h.t_s;
        e = rho * e + (1.0 - rho * rho).sqrt() * power_sd_w * gauss();
        log.t_s.push(h.t_s);
        log.distance_m.push(h.distance_m);
        log.speed_mps
            .push(((h.speed_kmh + speed_sd_kmh * gauss()) / 3.6).max(0.0));
        log.throttle.push(h.throttle_pct / 100.0);
        log.power_w.push((h.power_w + e).max(0.0));
    }
    log
}

#[test]
fn calibrate_log_covers_the_true_idle_and_controller_efficiency() {
    // Truth η_c = 0.90, idle 10 W; the sheet says 0.95 and 8 W. 100 noise
    // draws of one 3-lap race at 70 % throttle: white speed noise 0.2 km/h,
    // power noise 5 W, white and AR(1) ρ = 0.6.
    use vera_rig::sim::electric_calibrate::from_electric_log;
    let t = track("lausitz");
    let truth = electric(&[("controller_efficiency", 0.90), ("idle_power", 10.0)]);
    let sheet = electric(&[]);
    let r = truth.race(
        &t,
        &BAND,
        &RaceOptions {
            laps: 3,
            history: true,
            sample_s: 1.0,
            throttle: Some(0.7),
            ..RaceOptions::default()
        },
    );
    for rho in [0.0, 0.6] {
        let (mut eta_in, mut idle_in, n) = (0usize, 0usize, 100u64);
        let mut worst = 0.0f64;
        for seed in 0..n {
            let log = noisy_log(&r, 0.2, 5.0, rho, seed);
            let c = from_electric_log(&sheet, &log).unwrap();
            eta_in += (c.ci95[0] <= 0.90 && 0.90 <= c.ci95[1]) as usize;
            idle_in += (c.idle_ci95[0] <= 10.0 && 10.0 <= c.idle_ci95[1]) as usize;
            worst = worst.max((c.controller_efficiency / 0.90 - 1.0).abs());
        }
        eprintln!(
            "ρ = {rho}: η_c held {eta_in}/{n}, idle held {idle_in}/{n}, worst η_c error {:.2} %",
            worst * 100.0
        );
        let n_us = n as usize;
        assert!(
            eta_in * 10 >= n_us * 9 && idle_in * 10 >= n_us * 9,
            "ρ = {rho}: η {eta_in}/{n}, idle {idle_in}/{n}"
        );
        assert!(worst < 0.02, "ρ = {rho}: worst η_c error {worst}");
    }
}

/// The 1 Hz run log `simulate --log` writes for the car of sheet `truth` at
/// 70 % throttle (the sandbox's own sheet left as it is).
fn logged_run(sb: &Sandbox, truth: &serde_json::Value) -> std::path::PathBuf {
    let truth_path = sb.write("truth.json", &truth.to_string());
    let log = sb.path("run.csv");
    let mut c = assert_cmd::Command::cargo_bin("vera-rig").unwrap();
    c.current_dir(crate::support::ROOT)
        .args(["simulate", "--throttle", "70", "--log-hz", "1", "--log"])
        .arg(&log)
        .arg("--data")
        .arg(&truth_path)
        .arg("--reports")
        .arg(sb.reports())
        .assert()
        .success();
    log
}

#[test]
fn calibrate_log_of_an_electric_run_writes_both_constants() {
    let sb = electric_sandbox();
    // The "true" car: η_c 0.90, idle 10 W; its own simulated 1 Hz log.
    let mut truth = sb.sheet_json();
    truth["parameters"]["controller_efficiency"]["value"] = 0.90.into();
    truth["parameters"]["idle_power"]["value"] = 10.0.into();
    let log = logged_run(&sb, &truth);
    let r = sb.json(&["calibrate", "--log", log.to_str().unwrap()]);
    let p = &r["parameters"];
    assert!(
        (p["controller_efficiency"]["value"].as_f64().unwrap() - 0.90).abs() < 1e-4,
        "{r}"
    );
    assert!(
        (p["idle_power"]["value"].as_f64().unwrap() - 10.0).abs() < 1e-3,
        "{r}"
    );
    let sheet = sb.sheet_json();
    assert_eq!(
        sheet["parameters"]["idle_power"]["source"]["kind"],
        "fitted"
    );
    // The same log against Vera's engine sheet: named as an electric car's.
    let vera = Sandbox::new();
    let err = vera.fails(&["calibrate", "--log", log.to_str().unwrap()]);
    assert!(err.contains("looks like an electric car's"), "{err}");
}

#[test]
fn diagnose_of_an_electric_log_names_a_hidden_drag_and_replays_the_energy() {
    let sb = electric_sandbox();
    let mut hidden = sb.sheet_json();
    hidden["extensions"] = serde_json::json!([{"effect": "constant-drag", "value": 1.5}]);
    let log = logged_run(&sb, &hidden);
    let d = sb.json(&["diagnose", log.to_str().unwrap(), "--dry-run"]);
    let effects = d["diagnosis"]["effects"].as_array().unwrap();
    assert_eq!(effects.len(), 1, "{}", d["diagnosis"]);
    assert_eq!(effects[0]["effect"], "constant-drag");
    assert!((effects[0]["value"].as_f64().unwrap() - 1.5).abs() < 0.02);
    let e = &d["details"]["replay"]["energy_wh"];
    let (after, measured) = (
        e["after"].as_f64().unwrap(),
        e["measured"].as_f64().unwrap(),
    );
    assert!((after / measured - 1.0).abs() < 0.01, "{e}");
    assert!(
        d["details"]["replay"]["km_per_kwh"]["after"]
            .as_f64()
            .unwrap()
            > 100.0
    );
    assert!(d["details"]["replay"]["km_per_l"]["before"].is_null());
    // The text's reading line says the drive, not an engine, was on.
    let out = sb
        .cmd(&["diagnose", log.to_str().unwrap(), "--dry-run"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains(" drive on ") && !said.contains("engine on"),
        "{said}"
    );
    // The arcs follow the logged power, and the reading says so.
    let warned = |d: &serde_json::Value, what: &str| {
        d["details"]["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains(what))
    };
    assert!(warned(&d, "driven by the logged battery power"), "{d}");
    // A throttle that varies while driving (its power as logged) is diagnosed
    // the same, with the range said: the fit follows the power.
    let text = std::fs::read_to_string(&log).unwrap();
    let mut k = 0;
    let varied: String = text
        .lines()
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            if cells.len() == 7 && cells[3] == "70.0" {
                k += 1;
                if k % 2 == 0 {
                    return [&cells[..3], &["40.0"], &cells[4..]].concat().join(",") + "\n";
                }
            }
            format!("{l}\n")
        })
        .collect();
    let varied_path = sb.write("varied.csv", &varied);
    let v = sb.json(&["diagnose", varied_path.to_str().unwrap(), "--dry-run"]);
    assert!(warned(&v, "throttle varies while driving (40–70 %)"), "{v}");
    let effects = v["diagnosis"]["effects"].as_array().unwrap();
    assert_eq!(effects.len(), 1, "{}", v["diagnosis"]);
    assert_eq!(effects[0]["effect"], "constant-drag");
    assert!((effects[0]["value"].as_f64().unwrap() - 1.5).abs() < 0.02);
}

#[test]
fn the_dp_over_throttle_levels_races_as_planned_and_beats_on_off() {
    // Off, full and half throttle against off and full alone, on Nogaro:
    // the levels' DP is raced again from its plan (a strategy file's) to the
    // same result, and it is no worse than the on/off DP it contains.
    use vera_rig::optimize::dp::{optimize, DpOptions};
    let t = track("nogaro");
    let car = electric(&[]);
    let on_off = optimize(&car, &t, &DpOptions::default()).unwrap();
    let levels = optimize(
        &car,
        &t,
        &DpOptions {
            second_throttle: Some(0.5),
            ..DpOptions::default()
        },
    )
    .unwrap();
    let (a, b) = (on_off.full.economy, levels.full.economy);
    eprintln!("DP on/off at 100 %: {a:.1} km/kWh; with a 50 % level: {b:.1} km/kWh");
    assert!(on_off.throttle_pct.is_none());
    let u = levels.throttle_pct.as_ref().unwrap();
    assert_eq!(u.len(), levels.schedule.len());
    assert!(u.iter().all(|&x| x == 100.0 || x == 50.0), "{u:?}");
    assert!(levels.full.admissible && b >= a, "{b} against {a}");
    let again = car.race_plan(&t, &levels.plan(), &RaceOptions::default());
    assert_eq!(again.km_per_kwh, levels.full.km_per_kwh);
    // The plan round-trips through its JSON (a strategy file's `dp`).
    let json = serde_json::to_string(&levels.plan()).unwrap();
    let back: vera_rig::sim::race::Plan = serde_json::from_str(&json).unwrap();
    assert_eq!(back, levels.plan());
}

#[test]
fn diagnose_follows_the_logged_power_through_a_varying_throttle_and_the_controllers_ramp() {
    // Logs from the generator written apart from the diagnosis (its own
    // integrator and motor law, every pulse at its own throttle in 50–100 %,
    // the controller's current ramping down after each release): a clean log
    // names nothing, a hidden constant drag of 1 N is named alone and held
    // by its interval, on two seeds each (the power study,
    // `race_power --electric 70 --independent`, runs 100 per row).
    use vera_rig::diagnose::run::{diagnose_run, logged_drive};
    use vera_rig::synthetic::electric_race::{electric_race_log, Driving};
    use vera_rig::synthetic::Logger;
    let t = track("lausitz");
    let model = electric(&[]).with_throttle(0.7).unwrap();
    for seed in [11, 12] {
        let clean = electric_race_log(&model, &t, 7, &Driving::STUDY, &Logger::gps(seed, 0.002));
        // The ramp is read from the log: samples after a release still driving.
        let drive = logged_drive(&model, &clean).unwrap();
        assert!(drive.ramp_samples > 5, "{}", drive.ramp_samples);
        let d = diagnose_run(&model, &t, &clean, "clean").unwrap();
        assert!(
            d.diagnosis.effects.is_empty() && d.diagnosis.undecidable.is_empty(),
            "seed {seed}: {:?}",
            d.diagnosis
        );
        let mut truth = model.clone();
        truth.vehicle.ext.constant_drag = 1.0;
        let log = electric_race_log(&truth, &t, 7, &Driving::STUDY, &Logger::gps(seed, 0.002));
        let d = diagnose_run(&model, &t, &log, "drag").unwrap();
        let e = &d.diagnosis.effects;
        assert_eq!(e.len(), 1, "seed {seed}: {:?}", d.diagnosis);
        assert_eq!(e[0].effect, vera_rig::diagnose::Effect::ConstantDrag);
        let ci = e[0].ci95.unwrap();
        assert!(ci[0] <= 1.0 && 1.0 <= ci[1], "seed {seed}: {:?}", e[0]);
    }
}

#[test]
fn a_logger_export_with_its_quirks_is_read_diagnosed_and_calibrated() {
    // The export a real team's logger writes (../shared/real/README.md), made
    // SYNTHETIC from the independent generator's race on a lap of known
    // geometry: no header (`--columns`), ten rows a second repeating each
    // GPS fix, receive times in bursts, two sessions (clock, energy and
    // distance reset), GPS stalls. Diagnosed on a track the team built from
    // three GPS laps, as `vera-rig track` builds it: a clean export names
    // nothing, a hidden 1.5 N drag is named alone and held by its interval,
    // and `calibrate --log` reads the same export.
    use vera_rig::synthetic::electric_export::logger_export;
    use vera_rig::synthetic::electric_race::{electric_race_log, Driving};
    use vera_rig::synthetic::gps::{walked_track, ArcLap, GpsError};
    use vera_rig::synthetic::powerride::QUIRKY_COLUMNS;
    use vera_rig::synthetic::Logger;
    let sb = electric_sandbox();
    let lap = ArcLap::study();
    let (a, b) = (sb.path("truth"), sb.path("built"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let exact = GpsError {
        wander_m: 0.0,
        tau_s: 60.0,
        jitter_m: 0.0,
    };
    let truth_track = walked_track(&lap, 0, &exact, 1.0, &a).unwrap();
    walked_track(&lap, 7, &GpsError::CONSUMER, 3.0, &b).unwrap();
    let built = b.join("walked.csv");
    let model = electric(&[]).with_throttle(0.7).unwrap();
    let export = |car: &Car, seed: u64, name: &str| {
        // One throttle and no ramp, so that the replay's energy (the model's
        // throttle law at the log's throttle) is comparable with the export's.
        let driving = Driving {
            throttle: (0.7, 0.7),
            ramp_tau_s: 0.0,
            ..Driving::STUDY
        };
        let log = electric_race_log(car, &truth_track, 7, &driving, &Logger::gps(seed, 0.0));
        let split = log.t_s.len() / 2;
        let (text, q) = logger_export(
            &log,
            &truth_track,
            &GpsError::CONSUMER,
            Some(split),
            97,
            70.0,
            seed,
        );
        assert_eq!((q.sessions, q.stalls > 3), (2, true), "{q:?}");
        (sb.write(name, &text), log)
    };
    let diagnose = |file: &Path| {
        sb.json(&[
            "diagnose",
            file.to_str().unwrap(),
            "--track",
            built.to_str().unwrap(),
            "--columns",
            QUIRKY_COLUMNS,
            "--dry-run",
        ])
    };
    let said =
        |d: &serde_json::Value, what: &str| d["details"]["warnings"].to_string().contains(what);
    let (clean_file, clean_log) = export(&model, 21, "clean.csv");
    let clean = diagnose(&clean_file);
    assert!(
        said(&clean, "2 sessions"),
        "{}",
        clean["details"]["warnings"]
    );
    assert!(
        said(&clean, "lap position from GPS"),
        "{}",
        clean["details"]["warnings"]
    );
    assert!(
        said(&clean, "stale GPS fixes"),
        "{}",
        clean["details"]["warnings"]
    );
    assert!(
        clean["diagnosis"]["effects"].as_array().unwrap().is_empty(),
        "{}",
        clean["diagnosis"]
    );
    let mut truth = model.clone();
    truth.vehicle.ext.constant_drag = 1.5;
    let (drag_file, _) = export(&truth, 22, "drag.csv");
    let d = diagnose(&drag_file);
    let effects = d["diagnosis"]["effects"].as_array().unwrap();
    assert_eq!(effects.len(), 1, "{}", d["diagnosis"]);
    assert_eq!(effects[0]["effect"], "constant-drag");
    let ci = [
        effects[0]["ci95"][0].as_f64().unwrap(),
        effects[0]["ci95"][1].as_f64().unwrap(),
    ];
    assert!(ci[0] <= 1.5 && 1.5 <= ci[1], "{}", effects[0]);
    // The replay's energy against the export's (its current over its rows).
    let e = &d["details"]["replay"]["energy_wh"];
    let (after, measured) = (
        e["after"].as_f64().unwrap(),
        e["measured"].as_f64().unwrap(),
    );
    assert!((after / measured - 1.0).abs() < 0.02, "{e}");
    // calibrate --log on the same export: the template's idle draw within its interval.
    let c = sb.json(&[
        "calibrate",
        "--log",
        clean_file.to_str().unwrap(),
        "--track",
        built.to_str().unwrap(),
        "--columns",
        QUIRKY_COLUMNS,
        "--dry-run",
    ]);
    // The export loses nothing the calibration needs: its estimates lie
    // inside the intervals of the generator's own log read as the tidy
    // electric run log (whose coverage over seeds is
    // `calibrate_log_covers_the_true_idle_and_controller_efficiency`'s).
    let tidy = vera_rig::io::measurements::ElectricLog {
        t_s: clean_log.t_s.clone(),
        distance_m: clean_log.distance_m.clone(),
        speed_mps: clean_log.speed_mps.clone(),
        throttle: clean_log
            .engine
            .iter()
            .map(|&on| if on { 0.7 } else { 0.0 })
            .collect(),
        power_w: clean_log.power_w.clone().unwrap(),
        energy_wh: clean_log.energy_wh.clone(),
        lap: None,
        start_m: 0.0,
    };
    let want = vera_rig::sim::electric_calibrate::from_electric_log(&model, &tidy).unwrap();
    let got = &c["calibration"];
    let idle = got["idle_power_w"].as_f64().unwrap();
    let eta = got["controller_efficiency"].as_f64().unwrap();
    assert!(
        want.idle_ci95[0] <= idle && idle <= want.idle_ci95[1],
        "{got} against {want:?}"
    );
    assert!(
        want.ci95[0] <= eta && eta <= want.ci95[1],
        "{got} against {want:?}"
    );
    assert!(c["warnings"].to_string().contains("2 sessions"), "{c}");
    // An engine sheet refuses the electric logger's columns with the reason.
    let engine = Sandbox::new();
    let m = engine.fails(&[
        "diagnose",
        clean_file.to_str().unwrap(),
        "--track",
        built.to_str().unwrap(),
        "--columns",
        QUIRKY_COLUMNS,
    ]);
    assert!(m.contains("electric car's logger column"), "{m}");
}

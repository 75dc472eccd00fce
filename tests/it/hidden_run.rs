//! Hidden effects in race logs: SYNTHETIC 1 Hz logs made with the simulator
//! (the effect in the car's extensions), seen as a GPS logger sees them
//! (`vera_rig::synthetic::Logger::gps`: 0.2 km/h noise, 0.5 m jitter, an
//! odometer drift); the diagnosis is given only the log, the track and the
//! sheet. Seeds below 1000 (the power study, `examples/race_power.rs`, uses
//! 1000 and up).

use serde_json::{json, Value};
use std::path::Path;
use vera_rig::diagnose::replay::replay;
use vera_rig::diagnose::run::{diagnose_run, RunDiagnosis};
use vera_rig::diagnose::Effect;
use vera_rig::sim::race::{Car, RaceOptions, Strategy};
use vera_rig::sim::track::Track;
use vera_rig::synthetic::{race_log, Logger};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn sheet() -> vera_rig::sheet::Sheet {
    vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap()
}

fn track(name: &str) -> Track {
    vera_rig::io::read_track(&root(&format!("data/tracks/{name}.csv"))).unwrap()
}

fn model() -> Car {
    vera_rig::sim::car_from_sheet(&sheet(), "sheet").unwrap()
}

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

struct Run {
    d: RunDiagnosis,
    truth: Car,
    log: vera_rig::io::measurements::RunLog,
}

/// Diagnose a log made with `hidden` extensions on `track`; the seed sets noise and drift.
fn run(hidden: &[Value], track: &Track, seed: u64) -> Run {
    run_with(hidden, track, seed, 0.0)
}

/// As [`run`], with AR(1) speed noise of lag-1 correlation `rho` (a filtering sensor).
fn run_with(hidden: &[Value], track: &Track, seed: u64, rho: f64) -> Run {
    let mut truth = sheet();
    truth.extensions.extend(hidden.iter().cloned());
    let truth = vera_rig::sim::car_from_sheet(&truth, "truth").unwrap();
    let drift = 0.003 * (((seed * 7919) % 21) as f64 / 10.0 - 1.0);
    let log = race_log(
        &truth,
        track,
        &BAND,
        7,
        &Logger::gps(seed, drift).with_ar1(rho),
    );
    let d = diagnose_run(&model(), track, &log, "test").unwrap();
    Run { d, truth, log }
}

fn named(d: &RunDiagnosis) -> Vec<Effect> {
    d.diagnosis.effects.iter().map(|e| e.effect).collect()
}

/// The race's km/L with the extended model against the truth's, as a fraction.
fn km_per_l_error(r: &Run, track: &Track) -> f64 {
    let o = RaceOptions::default();
    r.d.extended_car.race(track, &BAND, &o).km_per_l / r.truth.race(track, &BAND, &o).km_per_l - 1.0
}

#[test]
fn clean_logs_name_nothing() {
    let (lausitz, nogaro) = (track("lausitz"), track("nogaro"));
    let mut false_hits = 0;
    let seeds: Vec<(u64, &Track)> = (0..6)
        .map(|s| (s, &lausitz))
        .chain((0..4).map(|s| (s, &nogaro)))
        .collect();
    for &(seed, t) in &seeds {
        let r = run(&[], t, seed);
        if !r.d.diagnosis.effects.is_empty() || !r.d.diagnosis.undecidable.is_empty() {
            false_hits += 1;
            eprintln!(
                "seed {seed}: {:?} {:?}",
                named(&r.d),
                r.d.diagnosis.undecidable
            );
        }
    }
    assert!(false_hits <= 1, "{false_hits} false in {}", seeds.len());
}

#[test]
fn a_drivetrain_efficiency_is_named_from_every_burn() {
    let t = track("lausitz");
    for seed in 10..14 {
        let r = run(&[json!({"effect": "drivetrain", "value": 0.9})], &t, seed);
        assert_eq!(named(&r.d), vec![Effect::Drivetrain], "seed {seed}");
        let ci = r.d.diagnosis.effects[0].ci95.unwrap();
        assert!(
            ci[0] <= 0.9 + 0.005 && 0.9 - 0.005 <= ci[1],
            "seed {seed}: {ci:?}"
        );
        assert!(km_per_l_error(&r, &t).abs() < 0.01, "seed {seed}");
    }
}

#[test]
fn a_hidden_wind_is_named_with_its_direction_and_nothing_beside_it() {
    let t = track("lausitz");
    let mut covered = 0;
    for seed in 20..24 {
        let from = (seed * 47 % 360) as f64;
        let r = run(
            &[json!({"effect": "wind", "value": 2.0, "from_deg": from})],
            &t,
            seed,
        );
        assert_eq!(named(&r.d), vec![Effect::Wind], "seed {seed}");
        let w = &r.d.diagnosis.effects[0];
        let ci = w.ci95.unwrap();
        covered += (ci[0] <= 2.0 && 2.0 <= ci[1]) as usize;
        let diff = (w.from_deg.unwrap() - from).rem_euclid(360.0);
        assert!(
            diff.min(360.0 - diff) <= 30.0,
            "seed {seed}: from {} not {from}",
            w.from_deg.unwrap()
        );
        assert!(r.d.diagnosis.heldout.extended_rmse < r.d.diagnosis.heldout.baseline_rmse);
    }
    assert!(covered >= 3, "covered {covered} of 4");
}

#[test]
fn cornering_is_named_on_a_track_with_curves_and_not_tested_without() {
    let t = track("lausitz");
    for seed in 30..33 {
        let r = run(&[json!({"effect": "cornering", "value": 0.6})], &t, seed);
        assert_eq!(named(&r.d), vec![Effect::Cornering], "seed {seed}");
        let ci = r.d.diagnosis.effects[0].ci95.unwrap();
        assert!(ci[0] <= 0.6 && 0.6 <= ci[1], "seed {seed}: {ci:?}");
    }
    let r = run(&[], &track("nogaro"), 30);
    let cannot: Vec<Effect> = r.d.cannot_show.iter().map(|c| c.effect).collect();
    assert!(cannot.contains(&Effect::Cornering) && cannot.contains(&Effect::Wind));
    assert!(!r
        .d
        .trials
        .iter()
        .any(|t| matches!(t.effect, Effect::Cornering | Effect::Wind)));
}

#[test]
fn a_missing_hill_is_named_located_and_closes_on_the_lap() {
    // 1.2 m high on Nogaro's real survey: +0.8 % over 2000–2150 m, −0.8 % over 2150–2300 m.
    let t = track("nogaro");
    let hill = [
        json!({"effect": "grade", "value": 0.008, "from_m": 2000.0, "to_m": 2150.0}),
        json!({"effect": "grade", "value": -0.008, "from_m": 2150.0, "to_m": 2300.0}),
    ];
    for seed in 40..43 {
        let r = run(&hill, &t, seed);
        let g = &r.d.diagnosis.effects;
        assert!(
            !g.is_empty() && g.iter().all(|e| e.effect == Effect::Grade),
            "seed {seed}: {:?}",
            named(&r.d)
        );
        // The rise and the fall, located within 50 m, and their altitudes cancel.
        let rise: f64 = g
            .iter()
            .map(|e| e.value * (e.to_m.unwrap() - e.from_m.unwrap()))
            .sum();
        assert!(rise.abs() < 1e-9, "seed {seed}: net rise {rise} m");
        for e in g {
            let (ta, tb) = if e.value > 0.0 {
                (2000.0, 2150.0)
            } else {
                (2150.0, 2300.0)
            };
            assert!(
                (e.from_m.unwrap() - ta).abs() <= 50.0 && (e.to_m.unwrap() - tb).abs() <= 50.0,
                "seed {seed}: {e:?}"
            );
        }
    }
}

#[test]
fn speed_family_effects_are_named_or_undecidable_and_applied() {
    // An extra drag area of 30 % of the shell's and a constant drag of 0.5 N:
    // over 26–36 km/h the family looks alike; whichever form carries it, the
    // race's km/L after --apply is the truth's.
    let t = track("lausitz");
    let cda = model().vehicle.drag_area_m2;
    for (seed, (name, value, e)) in [
        ("quadratic-drag", 0.3 * cda, Effect::QuadraticDrag),
        ("constant-drag", 0.5, Effect::ConstantDrag),
        ("quadratic-drag", 0.3 * cda, Effect::QuadraticDrag),
    ]
    .into_iter()
    .enumerate()
    {
        let seed = 50 + seed as u64;
        let r = run(&[json!({"effect": name, "value": value})], &t, seed);
        let g = &r.d.diagnosis;
        let in_group = g.undecidable.iter().any(|u| u.effects.contains(&e));
        assert!(
            named(&r.d) == vec![e] || (g.effects.is_empty() && in_group),
            "seed {seed}: {:?} {:?}",
            named(&r.d),
            g.undecidable
        );
        if in_group {
            assert!(r
                .d
                .extensions
                .iter()
                .any(|x| x["form_undecidable"].is_array()));
        }
        // What --apply writes is what the sheet's reader builds: the same race.
        let mut applied = sheet();
        applied.extensions.extend(r.d.extensions.iter().cloned());
        let car = vera_rig::sim::car_from_sheet(&applied, "applied").unwrap();
        let o = RaceOptions::default();
        let (a, b) = (
            car.race(&t, &BAND, &o).km_per_l,
            r.d.extended_car.race(&t, &BAND, &o).km_per_l,
        );
        assert!(
            (a / b - 1.0).abs() < 1e-9,
            "seed {seed}: sheet {a} vs extended car {b}"
        );
        let err = km_per_l_error(&r, &t);
        assert!(
            err.abs() < 0.01,
            "seed {seed}: km/L off by {:.2} %",
            err * 100.0
        );
    }
}

#[test]
fn the_replay_of_a_true_model_closes_on_the_logged_fuel() {
    // The fuel the fitted arcs burn against the logger's: each 1 Hz log's
    // switch times are known to ~0.05 s, so single runs scatter by ~0.2 %
    // (the power study prints the spread); their mean closes within 0.3 %.
    let mut errs = Vec::new();
    for (name, seed) in [
        ("lausitz", 60),
        ("nogaro", 61),
        ("lausitz", 62),
        ("nogaro", 63),
    ] {
        let t = track(name);
        let r = run(&[], &t, seed);
        let f = r.log.fuel_ml.as_ref().unwrap();
        let logged = (f[f.len() - 1] - f[0]) / 1000.0;
        let [plain, extended] = r.d.fuel_fitted_l;
        assert_eq!(plain, extended, "nothing found, nothing changed");
        let e = plain / logged - 1.0;
        assert!(
            e.abs() < 0.006,
            "{name}: fitted arcs burn {plain} L, logged {logged} L"
        );
        errs.push(e);
        // Every lap replayed freely from its logged start stays on the logged speeds.
        let rp = replay(
            &model(),
            &t,
            &r.log,
            &r.d.alignment,
            Some(&r.d.switch_times),
        );
        assert!(rp.speed_rmse_kmh < 1.0, "{name}: {}", rp.speed_rmse_kmh);
    }
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    assert!(
        mean.abs() < 0.003,
        "mean fuel error {:.3} % ({errs:?})",
        mean * 100.0
    );
}

#[test]
fn correlated_sensor_noise_is_estimated_and_names_nothing_false() {
    // AR(1) noise of ρ = 0.8 between samples, as a filtering GPS makes it,
    // read on a 0.1 km/h display (white rounding noise beside it). The
    // diagnosis estimates both (a parametric bootstrap of its own design's
    // lag-1 and lag-2: `noise::noise_matching`), whitens every arc with
    // them, names nothing in clean logs and still finds a drivetrain.
    let t = track("lausitz");
    for seed in 70..73 {
        let r = run_with(&[], &t, seed, 0.8);
        let noise = r.d.diagnosis.noise.as_ref().unwrap();
        assert!(noise.model.starts_with("ar1"), "{noise:?}");
        assert!(
            (0.7..0.9).contains(&noise.rho),
            "seed {seed}: ρ {}",
            noise.rho
        );
        assert!(noise.white_share.unwrap_or(0.0) < 0.3, "{noise:?}");
        assert!(
            r.d.diagnosis.effects.is_empty() && r.d.diagnosis.undecidable.is_empty(),
            "seed {seed}: {:?}",
            named(&r.d)
        );
    }
    let r = run_with(
        &[json!({"effect": "drivetrain", "value": 0.9})],
        &t,
        73,
        0.8,
    );
    assert_eq!(named(&r.d), vec![Effect::Drivetrain]);
    let ci = r.d.diagnosis.effects[0].ci95.unwrap();
    assert!(ci[0] <= 0.9 && 0.9 <= ci[1], "{ci:?}");
    // White noise is read as white.
    let r = run(&[], &t, 74);
    assert_eq!(r.d.diagnosis.noise.as_ref().unwrap().model, "white");
}

#[test]
fn every_candidate_not_named_says_the_smallest_size_it_would_have_named() {
    // On a clean 1 Hz log every candidate is reported with its 90 %-power
    // size, and the power study's smaller sizes lie above them (that is why
    // they are named in every seed).
    let t = track("lausitz");
    let r = run(&[], &t, 80);
    let det = &r.d.diagnosis.detectable;
    let size = |e: Effect| {
        det.iter()
            .find(|d| d.effect == e)
            .map(|d| d.min_value)
            .unwrap()
    };
    let cda = model().vehicle.drag_area_m2;
    for (e, studied) in [
        (Effect::SpeedLinear, 7.5e-5),
        (Effect::ConstantDrag, 0.5),
        (Effect::QuadraticDrag, 0.3 * cda),
        (Effect::Cornering, 0.3),
        (Effect::Drivetrain, 0.1),
        (Effect::Wind, 1.0),
        (Effect::Grade, 0.004),
    ] {
        let m = size(e);
        assert!(
            m > 0.0 && m < studied,
            "{e:?}: detectable {m}, studied {studied}"
        );
    }
}

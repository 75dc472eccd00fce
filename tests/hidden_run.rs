//! Hidden effects in race logs: synthetic 1 Hz logs made with the simulator
//! (the effect in the car's extensions), GPS-like noise and odometer drift;
//! the diagnosis is given only the log, the track and the sheet.

mod support;

use std::path::Path;
use support::runlog::{race_log, Logger};
use vera_rig::diagnose::run::diagnose_run;
use vera_rig::diagnosis::Effect;
use vera_rig::sim::race::Strategy;
use vera_rig::sim::track::Track;

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn sheet() -> vera_rig::sheet::Sheet {
    vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap()
}

fn lausitz() -> Track {
    vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap()
}

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

/// Diagnose a log made with `hidden` extensions; seed sets noise and drift.
fn run(hidden: &[serde_json::Value], seed: u64) -> vera_rig::diagnose::run::RunDiagnosis {
    let mut truth = sheet();
    truth.extensions.extend(hidden.iter().cloned());
    let car = vera_rig::sim::car_from_sheet(&truth, "truth").unwrap();
    let track = lausitz();
    let drift = 0.01 * (((seed * 7919) % 21) as f64 / 10.0 - 1.0); // −1 % … +1 %
    let noise = 0.1 + 0.2 * ((seed * 104729) % 11) as f64 / 10.0; // 0.1 … 0.3 km/h
    let log = race_log(
        &car,
        &track,
        &BAND,
        7,
        &Logger {
            speed_noise_kmh: noise,
            distance_drift: drift,
            seed,
        },
    );
    let model = vera_rig::sim::car_from_sheet(&sheet(), "sheet").unwrap();
    diagnose_run(&model, &track, &log, "test").unwrap()
}

fn effect(
    d: &vera_rig::diagnose::run::RunDiagnosis,
    e: Effect,
) -> Vec<&vera_rig::diagnosis::FoundEffect> {
    d.diagnosis
        .effects
        .iter()
        .filter(|x| x.effect == e)
        .collect()
}

#[test]
fn clean_logs_name_nothing() {
    let seeds = 20;
    let mut false_hits = 0;
    for seed in 0..seeds {
        let d = run(&[], seed);
        if !d.diagnosis.effects.is_empty() || !d.diagnosis.undecidable.is_empty() {
            false_hits += 1;
            eprintln!(
                "seed {seed}: {:?}",
                d.diagnosis
                    .effects
                    .iter()
                    .map(|e| e.effect)
                    .collect::<Vec<_>>()
            );
        }
    }
    assert!(
        false_hits as f64 <= 0.05 * seeds as f64,
        "{false_hits} false in {seeds}"
    );
}

#[test]
fn a_hidden_wind_is_named_with_its_direction() {
    let seeds = 20;
    let (mut named, mut covered, mut aimed, mut gained) = (0, 0, 0, 0);
    for seed in 0..seeds {
        let from = (seed * 47 % 360) as f64;
        let d = run(
            &[serde_json::json!({"effect": "wind", "value": 2.5, "from_deg": from})],
            100 + seed,
        );
        if let Some(w) = effect(&d, Effect::Wind).first() {
            named += 1;
            let ci = w.ci95.unwrap();
            covered += (ci[0] <= 2.5 && 2.5 <= ci[1]) as usize;
            let diff = (w.from_deg.unwrap() - from).rem_euclid(360.0);
            aimed += (diff.min(360.0 - diff) <= 30.0) as usize;
            gained +=
                (d.diagnosis.heldout.extended_rmse < d.diagnosis.heldout.baseline_rmse) as usize;
        }
    }
    eprintln!("wind: named {named}, covered {covered}, direction {aimed}, held-out gain {gained} of {seeds}");
    assert!(
        named >= 18
            && covered as f64 >= 0.9 * named as f64
            && aimed >= named - 1
            && gained == named
    );
}

#[test]
fn a_missing_hill_is_named_and_located() {
    // 2.25 m high: +1.5 % over 1500–1650 m, −1.5 % over 1650–1800 m of the lap.
    let hill = [
        serde_json::json!({"effect": "grade", "value": 0.015, "from_m": 1500.0, "to_m": 1650.0}),
        serde_json::json!({"effect": "grade", "value": -0.015, "from_m": 1650.0, "to_m": 1800.0}),
    ];
    let seeds = 20;
    let (mut named, mut located, mut covered) = (0, 0, 0);
    for seed in 0..seeds {
        let d = run(&hill, 200 + seed);
        let g = effect(&d, Effect::Grade);
        if g.is_empty() {
            continue;
        }
        named += 1;
        let ok = g.iter().all(|e| {
            let (a, b) = (e.from_m.unwrap(), e.to_m.unwrap());
            let (ta, tb) = if e.value > 0.0 {
                (1500.0, 1650.0)
            } else {
                (1650.0, 1800.0)
            };
            (a - ta).abs() <= 50.0 && (b - tb).abs() <= 50.0
        });
        located += ok as usize;
        covered += g.iter().all(|e| {
            let t = if e.value > 0.0 { 0.015 } else { -0.015 };
            let ci = e.ci95.unwrap();
            ci[0] <= t && t <= ci[1]
        }) as usize;
    }
    eprintln!("hill: named {named}, located {located}, covered {covered} of {seeds}");
    assert!(
        named >= 18 && located as f64 >= 0.9 * named as f64 && covered as f64 >= 0.9 * named as f64
    );
}

#[test]
fn two_effects_at_once_are_both_found() {
    let seeds = 10;
    let mut both = 0;
    for seed in 0..seeds {
        let d = run(
            &[
                serde_json::json!({"effect": "wind", "value": 2.5, "from_deg": 200.0}),
                serde_json::json!({"effect": "drivetrain", "value": 0.70}),
            ],
            300 + seed,
        );
        let w = !effect(&d, Effect::Wind).is_empty();
        let t = effect(&d, Effect::Drivetrain).first().map(|e| {
            let ci = e.ci95.unwrap();
            ci[0] <= 0.70 && 0.70 <= ci[1]
        });
        if !(w && t == Some(true)) {
            eprintln!(
                "seed {seed}: wind {w}, drivetrain {:?}",
                effect(&d, Effect::Drivetrain)
                    .first()
                    .map(|e| (e.value, e.ci95))
            );
            for t in &d.trials {
                eprintln!(
                    "   {:?} {:?} {:?} {:?} {:?} {}",
                    t.effect, t.value, t.delta_aicc, t.p_value, t.stable, t.note
                );
            }
            eprintln!(
                "   undecidable {:?}",
                d.diagnosis
                    .undecidable
                    .iter()
                    .map(|u| (&u.effects, &u.why))
                    .collect::<Vec<_>>()
            );
        }
        both += (w && t == Some(true)) as usize;
    }
    assert!(both >= 9, "both found in {both}/{seeds}");
}

#[test]
fn speed_family_effects_end_undecidable_not_guessed() {
    // An extra drag area of 0.006 m² (17 % of the shell's): over 26–36 km/h a
    // constant, a speed-linear and a quadratic force look alike.
    let seeds = 10;
    let mut honest = 0;
    for seed in 0..seeds {
        let d = run(
            &[serde_json::json!({"effect": "quadratic-drag", "value": 0.006})],
            400 + seed,
        );
        let guessed = d
            .diagnosis
            .effects
            .iter()
            .any(|e| matches!(e.effect, Effect::SpeedLinear | Effect::ConstantDrag));
        let undecided = d
            .diagnosis
            .undecidable
            .iter()
            .any(|u| u.effects.contains(&Effect::QuadraticDrag));
        let right = effect(&d, Effect::QuadraticDrag).len() == 1;
        honest += (!guessed && (undecided || right)) as usize;
        if undecided {
            eprintln!(
                "seed {seed}: undecidable {:?}",
                d.diagnosis
                    .undecidable
                    .iter()
                    .map(|u| &u.effects)
                    .collect::<Vec<_>>()
            );
        }
    }
    assert!(honest >= 9, "honest in {honest}/{seeds}");
}

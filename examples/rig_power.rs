//! The trace rigs' power study (issue 18): spin-down, coast-down and
//! pendulum-trace diagnoses over many seeds of SYNTHETIC data from the
//! independent generators (`vera_rig::synthetic::rigs`), with the sensor
//! white, AR(1) ρ = 0.8 (a filtering sensor) and quantised (a 0.5 km/h
//! display, no other noise). For clean data: how often anything is named
//! (false %), the median estimated ρ and the median detectable size of each
//! candidate; for a hidden effect: named %, the interval holding the truth
//! (of the named), another effect named beside it.
//!
//! Run: `cargo run --release --example rig_power [-- --seeds 100 --base 0 --rig coastdown
//! --noise AR --case speed-linear]` (filters: a rig, substrings of the noise and case labels).
//! The tests (`tests/it/hidden_effects.rs`) use the same generators and seed
//! bases from 0; `--base` rotates them.

use vera_rig::diagnose::Effect;
use vera_rig::synthetic::power::{study, Rates};
use vera_rig::synthetic::rigs::{
    coastdown_runs, pendulum_traces_ar1, spindown_runs, CoastTruth, PendulumTruth, SpeedSensor,
    SpinTruth,
};

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn pct(k: usize, n: usize) -> String {
    if n == 0 {
        "–".into()
    } else {
        format!("{:.0}", 100.0 * k as f64 / n as f64)
    }
}

fn row(rig: &str, noise: &str, case: &str, r: &Rates, clean: &Rates, effect: Option<Effect>) {
    let detect = effect
        .and_then(|e| clean.detectable.iter().find(|d| d.0 == e))
        .map_or("–".into(), |d| format!("{:.2e}", d.1));
    match effect {
        None => println!(
            "| {rig} | {noise} | {case} | {} false | – | – | {:.2} |  |",
            pct(r.named, r.seeds),
            r.rho_median
        ),
        Some(_) => println!(
            "| {rig} | {noise} | {case} | {} | {} | {} | {:.2} | {detect} |",
            pct(r.named, r.seeds),
            pct(r.covered, r.named),
            pct(r.other, r.seeds),
            r.rho_median
        ),
    }
}

fn main() {
    let seeds: u64 = arg("--seeds").and_then(|s| s.parse().ok()).unwrap_or(100);
    let base: u64 = arg("--base").and_then(|s| s.parse().ok()).unwrap_or(0);
    let only = arg("--rig");
    let want = |r: &str| only.as_deref().is_none_or(|o| o == r);
    let case_filter = arg("--case");
    let want_case = |c: &str| case_filter.as_deref().is_none_or(|f| c.contains(f));
    let noise_filter = arg("--noise");
    let want_noise = |n: &str| noise_filter.as_deref().is_none_or(|f| n.contains(f));
    let sensors = |coast: bool| {
        [
            (
                "white",
                if coast {
                    SpeedSensor::white(0.05)
                } else {
                    SpeedSensor::BICYCLE
                },
            ),
            (
                "AR(1) 0.8",
                SpeedSensor::ar1(0.8, if coast { 0.15 } else { 0.1 }),
            ),
            ("quantised 0.5", SpeedSensor::quantised(0.5)),
        ]
    };
    println!(
        "{seeds} seeds from base {base}; the detectable size is the median over the clean seeds.\n"
    );
    println!("| rig | noise | case | named % | interval holds % | other named % | median ρ | detectable |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    // Issue 29 item 4: a hidden effect at 1.5× the size the clean data state
    // they would name with 90 % power; its interval should hold the truth in
    // ≥ 90 % of the seeds that name it.
    let at_stated = |clean: &vera_rig::synthetic::power::Rates, e: Effect| {
        clean
            .detectable
            .iter()
            .find(|d| d.0 == e)
            .map(|d| 1.5 * d.1)
    };
    if want("spindown") {
        let b = 1.5e-4;
        for (label, sensor) in sensors(false) {
            if !want_noise(label) {
                continue;
            }
            let clean = study(
                seeds,
                base,
                |s| spindown_runs(s, &SpinTruth::VERA, 4, sensor),
                None,
            );
            row("spin-down", label, "clean", &clean, &clean, None);
            let hidden = SpinTruth::vera_with_viscous(b);
            let r = study(
                seeds,
                base + 100_000,
                |s| spindown_runs(s, &hidden, 4, sensor),
                Some((Effect::SpeedLinear, b)),
            );
            row(
                "spin-down",
                label,
                "speed-linear b 1.5e-4 N m s",
                &r,
                &clean,
                Some(Effect::SpeedLinear),
            );
            if let Some(b15) = at_stated(&clean, Effect::SpeedLinear).filter(|_| want_case("1.5×"))
            {
                let hidden = SpinTruth::vera_with_viscous(b15);
                let r = study(
                    seeds,
                    base + 150_000,
                    |s| spindown_runs(s, &hidden, 4, sensor),
                    Some((Effect::SpeedLinear, b15)),
                );
                row(
                    "spin-down",
                    label,
                    &format!("speed-linear at 1.5× the detectable, b {b15:.2e} N m s"),
                    &r,
                    &clean,
                    Some(Effect::SpeedLinear),
                );
            }
        }
    }
    if want("coastdown") {
        let ways = [1.0, -1.0, 1.0, -1.0];
        for (label, sensor) in sensors(true) {
            if !want_noise(label) {
                continue;
            }
            let clean = study(
                seeds,
                base + 200_000,
                |s| coastdown_runs(s, &CoastTruth::CLEAN, &ways, sensor),
                None,
            );
            row("coast-down", label, "clean", &clean, &clean, None);
            let c = CoastTruth::CLEAN;
            let hidden: [(&str, CoastTruth, Effect, f64); 5] = [
                (
                    "wind 1 m/s",
                    CoastTruth { wind_mps: 1.0, ..c },
                    Effect::Wind,
                    1.0,
                ),
                (
                    "wind 1.5 m/s on the shell only",
                    CoastTruth {
                        wind_mps: 1.5,
                        shell_cd: 0.108,
                        ..c
                    },
                    Effect::Wind,
                    1.5 * 0.108 / 0.126,
                ),
                (
                    "grade 0.2 %",
                    CoastTruth { grade: 0.002, ..c },
                    Effect::Grade,
                    0.002,
                ),
                (
                    "speed-linear 1e-4 s/m",
                    CoastTruth { f1: 1e-4, ..c },
                    Effect::SpeedLinear,
                    1e-4,
                ),
                // Above the AR(1) detectable size: is the stated size honest?
                (
                    "speed-linear 3e-4 s/m",
                    CoastTruth { f1: 3e-4, ..c },
                    Effect::SpeedLinear,
                    3e-4,
                ),
            ];
            for (k, (case, truth, effect, value)) in hidden.iter().enumerate() {
                if !want_case(case) {
                    continue;
                }
                let r = study(
                    seeds,
                    base + 300_000 + 100_000 * k as u64,
                    |s| coastdown_runs(s, truth, &ways, sensor),
                    Some((*effect, *value)),
                );
                row("coast-down", label, case, &r, &clean, Some(*effect));
            }
            for (k, effect) in [Effect::Grade, Effect::SpeedLinear].into_iter().enumerate() {
                let Some(v) = at_stated(&clean, effect).filter(|_| want_case("1.5×")) else {
                    continue;
                };
                let truth = match effect {
                    Effect::Grade => CoastTruth { grade: v, ..c },
                    _ => CoastTruth { f1: v, ..c },
                };
                let r = study(
                    seeds,
                    base + 1_900_000 + 100_000 * k as u64,
                    |s| coastdown_runs(s, &truth, &ways, sensor),
                    Some((effect, v)),
                );
                let name = if effect == Effect::Grade {
                    "grade"
                } else {
                    "speed-linear"
                };
                let case = format!("{name} at 1.5× the detectable, {v:.2e}");
                row("coast-down", label, &case, &r, &clean, Some(effect));
            }
        }
    }
    if want("pendulum") {
        let hidden = PendulumTruth {
            f0: 0.0020,
            f1: 0.002,
            ..PendulumTruth::VERA
        };
        for (label, rho) in [("white 0.05°", 0.0), ("AR(1) 0.8, 0.05°", 0.8)] {
            if !want_noise(label) {
                continue;
            }
            let clean = study(
                seeds,
                base + 800_000,
                |s| pendulum_traces_ar1(s, &PendulumTruth::VERA, rho),
                None,
            );
            row("pendulum trace", label, "clean", &clean, &clean, None);
            let r = study(
                seeds,
                base + 900_000,
                |s| pendulum_traces_ar1(s, &hidden, rho),
                Some((Effect::SpeedLinear, 0.002)),
            );
            row(
                "pendulum trace",
                label,
                "speed-linear 0.002 s/m",
                &r,
                &clean,
                Some(Effect::SpeedLinear),
            );
            if let Some(f1) = at_stated(&clean, Effect::SpeedLinear).filter(|_| want_case("1.5×"))
            {
                let at = PendulumTruth { f1, ..hidden };
                let r = study(
                    seeds,
                    base + 2_900_000,
                    |s| pendulum_traces_ar1(s, &at, rho),
                    Some((Effect::SpeedLinear, f1)),
                );
                row(
                    "pendulum trace",
                    label,
                    &format!("speed-linear at 1.5× the detectable, {f1:.2e} s/m"),
                    &r,
                    &clean,
                    Some(Effect::SpeedLinear),
                );
            }
        }
    }
}

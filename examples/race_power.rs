//! The race diagnosis's power study (issue 11): for each effect of the
//! vocabulary at two realistic sizes, and for clean logs, on Lausitz and
//! Nogaro, over many seeds: how often it is named, how often its interval
//! covers the truth, how often another effect is named beside it, the km/L
//! of `simulate` with the same strategy before and after `--apply` against
//! the truth, and the time per diagnosis.
//!
//! The logs are SYNTHETIC: the simulator's race with the hidden effect in
//! the car's extensions, logged at 1 Hz with 0.2 km/h speed noise, 0.5 m
//! distance jitter and a ±0.3 % odometer drift (`vera_rig::synthetic`).
//! Seeds 1000 and up; the tests use seeds below 1000.
//!
//! `--electric PCT`: the same study for a battery-electric car (the electric
//! template, `init --from electric`, pulsing at PCT % throttle): km/kWh in
//! place of km/L, and the replay's battery energy against the truth's.
//!
//! `--independent` (with `--electric`): the logs come from
//! `vera_rig::synthetic::electric_race`, written apart from the diagnosis
//! (its own integrator and motor law, the controller's ramp after each
//! release, every pulse at its own throttle in 50–100 %); `--steady` holds
//! every pulse at PCT instead. `--throttle-law` drops the logged power, so
//! that the diagnosis drives its arcs by the model's throttle law at PCT
//! (the method before the logged drive), for comparison.
//!
//! Run: `cargo run --release --example race_power [-- --seeds 20] [--case LABEL] [--track FILE] [--ar1 RHO] [--electric PCT [--independent [--steady]] [--throttle-law]]`.

use rayon::prelude::*;
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;
use vera_rig::diagnose::Effect;
use vera_rig::sim::race::{Car, RaceOptions, Strategy};
use vera_rig::synthetic::electric_race::{electric_race_log, Driving};
use vera_rig::synthetic::{race_log, Logger};

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

struct Case {
    label: String,
    effect: Option<Effect>,
    /// The hidden extensions for a seed.
    hidden: Box<dyn Fn(u64) -> Vec<Value> + Sync>,
    /// The true value the interval should cover (wind: its speed; grade: the rise's slope).
    truth: f64,
}

fn family(e: Effect) -> bool {
    matches!(
        e,
        Effect::SpeedLinear | Effect::ConstantDrag | Effect::QuadraticDrag
    )
}

/// Extra force of a speed-family effect at speed v, N.
fn force(e: Effect, value: f64, car: &Car, v: f64) -> f64 {
    let veh = &car.vehicle;
    match e {
        Effect::SpeedLinear => value * veh.mass_kg * veh.g_mps2 * v,
        Effect::ConstantDrag => value,
        Effect::QuadraticDrag => 0.5 * veh.air_density * value * v * v,
        _ => 0.0,
    }
}

fn cases(car: &Car, curves: bool, hill_at: f64) -> Vec<Case> {
    let cda = car.vehicle.drag_area_m2;
    let mut c: Vec<Case> = vec![Case {
        label: "clean".into(),
        effect: None,
        hidden: Box::new(|_| vec![]),
        truth: 0.0,
    }];
    let simple = |e: Effect, name: &'static str, v: f64, label: String| Case {
        label,
        effect: Some(e),
        hidden: Box::new(move |_| vec![json!({"effect": name, "value": v})]),
        truth: v,
    };
    for v in [0.9, 0.7] {
        c.push(simple(
            Effect::Drivetrain,
            "drivetrain",
            v,
            format!("drivetrain {v}"),
        ));
    }
    if curves {
        for v in [0.3, 0.6] {
            c.push(simple(
                Effect::Cornering,
                "cornering",
                v,
                format!("cornering {v}"),
            ));
        }
        for w in [1.0, 2.0] {
            c.push(Case {
                label: format!("wind {w} m/s"),
                effect: Some(Effect::Wind),
                hidden: Box::new(move |seed| {
                    vec![
                        json!({"effect": "wind", "value": w, "from_deg": (seed * 47 % 360) as f64}),
                    ]
                }),
                truth: w,
            });
        }
    }
    for g in [0.004, 0.008] {
        c.push(Case {
            label: format!("hill ±{:.1} %", g * 100.0),
            effect: Some(Effect::Grade),
            hidden: Box::new(move |_| {
                vec![
                    json!({"effect": "grade", "value": g, "from_m": hill_at, "to_m": hill_at + 150.0}),
                    json!({"effect": "grade", "value": -g, "from_m": hill_at + 150.0, "to_m": hill_at + 300.0}),
                ]
            }),
            truth: g,
        });
    }
    for f in [0.5, 1.0] {
        c.push(simple(
            Effect::ConstantDrag,
            "constant-drag",
            f,
            format!("constant-drag +{f} N"),
        ));
    }
    for k in [0.3, 0.6] {
        c.push(simple(
            Effect::QuadraticDrag,
            "quadratic-drag",
            k * cda,
            format!("quadratic-drag +{:.0} %", k * 100.0),
        ));
    }
    for f1 in [7.5e-5, 1.5e-4] {
        c.push(simple(
            Effect::SpeedLinear,
            "speed-linear",
            f1,
            format!("speed-linear {f1:e} s/m"),
        ));
    }
    c
}

#[derive(Default, Clone)]
struct Tally {
    named: usize,
    covered: usize,
    other: usize,
    err_before: Vec<f64>,
    err_after: Vec<f64>,
    /// The same against the matched economy (`RaceResult::economy_matched`).
    err_after_matched: Vec<f64>,
    fuel_err: Vec<f64>,
    rho: Vec<f64>,
    ms: Vec<f64>,
    n: usize,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args
        .iter()
        .position(|a| a == "--seeds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let ar1: f64 = args
        .iter()
        .position(|a| a == "--ar1")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0);
    let only: Option<String> = args
        .iter()
        .position(|a| a == "--case")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let electric: Option<f64> = args
        .iter()
        .position(|a| a == "--electric")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok());
    let sheet = match electric {
        Some(_) => vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric),
        None => vera_rig::sheet::Sheet::read(Path::new("data/vera-data.json")).expect("sheet"),
    };
    let throttle = electric.map_or(1.0, |pct| pct / 100.0);
    let flag = |f: &str| args.iter().any(|a| a == f);
    let independent = electric.is_some() && flag("--independent");
    let throttle_law = flag("--throttle-law");
    let driving = Driving {
        throttle: if flag("--steady") {
            (throttle, throttle)
        } else {
            Driving::STUDY.throttle
        },
        ..Driving::STUDY
    };
    let car_of = |s: &vera_rig::sheet::Sheet| {
        vera_rig::sim::car_from_sheet(s, "sheet")
            .expect("car")
            .with_throttle(throttle)
            .expect("throttle")
    };
    let model = car_of(&sheet);
    let unit = if electric.is_some() { "km/kWh" } else { "km/L" };
    if let Some(pct) = electric {
        println!("Electric car: the electric template (`init --from electric`) pulsing at {pct} % throttle; economy in km/kWh; replay energy error: the battery energy the extended model's fitted arcs draw against the truth race's.");
        if independent {
            println!("Logs from the independent generator (`synthetic::electric_race`: semi-implicit Euler at 10 ms, its own motor law, a controller ramp of τ = {} s after each release, every pulse's throttle in {:.0}–{:.0} %); the replay's energy against the logged power's. The races (km/kWh) are the simulator's at {pct} %.", vera_rig::synthetic::electric_race::RAMP_TAU_S, driving.throttle.0 * 100.0, driving.throttle.1 * 100.0);
        }
        if throttle_law {
            println!("The logged power dropped: the diagnosis drives its arcs by the model's throttle law at {pct} % (the method before the logged drive).");
        }
    }
    println!("Race diagnosis power study: SYNTHETIC 1 Hz logs, 0.2 km/h speed noise ({}), 0.5 m distance jitter, ±0.3 % odometer drift,", if ar1 > 0.0 { format!("AR(1), ρ = {ar1}") } else { "white".to_string() });
    println!("7 laps, band 26–36 km/h, {seeds} seeds per row (seeds 1000 + k). km/L errors: `simulate` with the band, against the truth; matched: the same with the finish matched to the start (`km_per_l_matched`, the kinetic energy carried over the line taken off);");
    println!("replay fuel error: the fuel the extended model's fitted arcs burn against the logged fuel; ms: wall time per diagnosis, two run at once.");
    println!();
    println!("| track | hidden | {unit} effect | named % | coverage % | other named % | {unit} error before | after: mean (max) | after within 1 % | matched within 1 % | replay {} error: mean abs (max) | ρ fitted | ms |", if electric.is_some() { "energy" } else { "fuel" });
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    // `--track FILE`: one track instead (one with curves, e.g. a built one:
    // data/tracks/ims.csv), the hidden hill's rise at 1500 m.
    let tracks: Vec<(String, bool, f64)> = match args.iter().position(|a| a == "--track") {
        Some(i) => vec![(
            args.get(i + 1).cloned().expect("--track FILE"),
            true,
            1500.0,
        )],
        None => vec![
            ("data/tracks/lausitz.csv".into(), true, 1500.0),
            ("data/tracks/nogaro.csv".into(), false, 2000.0),
        ],
    };
    for (track_file, curves, hill_at) in tracks {
        let track_file = track_file.as_str();
        let track = vera_rig::io::read_track(Path::new(track_file)).expect("track");
        let opts = RaceOptions::default();
        let plain = model.race(&track, &BAND, &opts).economy();
        for case in cases(&model, curves, hill_at) {
            if only
                .as_ref()
                .is_some_and(|o| !case.label.contains(o.as_str()))
            {
                continue;
            }
            let tallies: Vec<Tally> = (0..seeds)
                .into_par_iter()
                .map(|k| {
                    let seed = 1000 + k;
                    let mut truth_sheet = sheet.clone();
                    truth_sheet.extensions.extend((case.hidden)(seed));
                    let truth = car_of(&truth_sheet);
                    let drift = 0.003 * (((seed * 7919) % 21) as f64 / 10.0 - 1.0);
                    let logger = Logger::gps(seed, drift).with_ar1(ar1);
                    let mut log = match independent {
                        true => electric_race_log(&truth, &track, 7, &driving, &logger),
                        false => race_log(&truth, &track, &BAND, 7, &logger),
                    };
                    // The logged energy (kWh), before `--throttle-law` drops the power.
                    let logged_kwh = log
                        .power_w
                        .as_ref()
                        .map(|p| vera_rig::io::measurements::energy_drawn_wh(&log.t_s, p) / 1000.0);
                    if throttle_law {
                        log.power_w = None;
                    }
                    let t0 = Instant::now();
                    let d = vera_rig::diagnose::run::diagnose_run(&model, &track, &log, "study");
                    let ms = t0.elapsed().as_secs_f64() * 1e3;
                    let mut t = Tally {
                        n: 1,
                        ms: vec![ms],
                        ..Default::default()
                    };
                    let Ok(d) = d else {
                        return t;
                    };
                    let truth_race = truth.race(&track, &BAND, &opts);
                    let after_race = d.extended_car.race(&track, &BAND, &opts);
                    let km_truth = truth_race.economy();
                    let km_after = after_race.economy();
                    t.err_before.push((plain / km_truth - 1.0) * 100.0);
                    t.err_after.push((km_after / km_truth - 1.0) * 100.0);
                    t.err_after_matched.push(
                        (after_race.economy_matched() / truth_race.economy_matched() - 1.0) * 100.0,
                    );
                    // What the log spent: its fuel, or the truth race's battery energy (kWh).
                    let logged = match electric {
                        Some(_) if independent => logged_kwh.expect("an electric log"),
                        Some(_) => {
                            let o = RaceOptions {
                                laps: 7,
                                dt_s: vera_rig::synthetic::TRUTH_DT_S,
                                ..RaceOptions::default()
                            };
                            truth.race(&track, &BAND, &o).energy_wh.unwrap_or(f64::NAN) / 1000.0
                        }
                        None => {
                            let f = log.fuel_ml.as_ref().expect("fuel");
                            (f[f.len() - 1] - f[0]) / 1000.0
                        }
                    };
                    t.fuel_err.push((d.fuel_fitted_l[1] / logged - 1.0) * 100.0);
                    let g = &d.diagnosis;
                    let v_mean = d.mean_speed_mps;
                    match case.effect {
                        None => {
                            t.other = (!g.effects.is_empty() || !g.undecidable.is_empty()) as usize;
                        }
                        Some(e) => {
                            let hits: Vec<_> = g.effects.iter().filter(|x| x.effect == e).collect();
                            let group = g.undecidable.iter().find(|u| u.effects.contains(&e));
                            t.named = (!hits.is_empty() || group.is_some()) as usize;
                            t.other = (g.effects.iter().any(|x| x.effect != e)
                                || g.undecidable.iter().any(|u| !u.effects.contains(&e)))
                                as usize;
                            if let Some(h) = hits.first() {
                                let ci = h.ci95.unwrap_or([f64::NAN; 2]);
                                t.covered = match e {
                                    // A hill by its height (slope × length of the rise), which
                                    // does not depend on where the 25 m bins put its ends.
                                    Effect::Grade => {
                                        let rise: Vec<_> =
                                            hits.iter().filter(|h| h.value > 0.0).collect();
                                        let len = |h: &&&vera_rig::diagnose::FoundEffect| {
                                            h.to_m.unwrap_or(0.0) - h.from_m.unwrap_or(0.0)
                                        };
                                        let height: f64 =
                                            rise.iter().map(|h| h.value * len(h)).sum();
                                        let (lo, hi) = rise.iter().fold((0.0, 0.0), |(a, b), h| {
                                            let c = h.ci95.unwrap_or([f64::NAN; 2]);
                                            (a + c[0] * len(h), b + c[1] * len(h))
                                        });
                                        let truth = case.truth * 150.0;
                                        !rise.is_empty()
                                            && height.is_finite()
                                            && lo <= truth
                                            && truth <= hi
                                    }
                                    _ => ci[0] <= case.truth && case.truth <= ci[1],
                                } as usize;
                            } else if group.is_some() && family(e) {
                                // The representative's force interval at the mean speed covers the truth's force.
                                if let Some(x) = d
                                    .extensions
                                    .iter()
                                    .find(|x| x.get("form_undecidable").is_some())
                                {
                                    let rep = match x["effect"].as_str() {
                                        Some("speed-linear") => Effect::SpeedLinear,
                                        Some("constant-drag") => Effect::ConstantDrag,
                                        _ => Effect::QuadraticDrag,
                                    };
                                    let ci = [
                                        x["ci95"][0].as_f64().unwrap_or(f64::NAN),
                                        x["ci95"][1].as_f64().unwrap_or(f64::NAN),
                                    ];
                                    let (lo, hi) = (
                                        force(rep, ci[0], &model, v_mean),
                                        force(rep, ci[1], &model, v_mean),
                                    );
                                    let f_true = force(e, case.truth, &model, v_mean);
                                    t.covered =
                                        (lo.min(hi) <= f_true && f_true <= lo.max(hi)) as usize;
                                }
                            }
                        }
                    }
                    t.rho.push(d.rho);
                    if std::env::var("STUDY_VERBOSE").is_ok() {
                        eprintln!(
                            "{} seed {seed}: rho {:.3} effects {:?} groups {:?} after {:+.2} %",
                            case.label,
                            d.rho,
                            g.effects
                                .iter()
                                .map(|x| (x.effect, x.value, x.ci95))
                                .collect::<Vec<_>>(),
                            g.undecidable.iter().map(|u| &u.effects).collect::<Vec<_>>(),
                            t.err_after[0]
                        );
                    }
                    t
                })
                .collect();
            let mut s = Tally::default();
            for t in tallies {
                s.named += t.named;
                s.covered += t.covered;
                s.other += t.other;
                s.err_before.extend(t.err_before);
                s.err_after.extend(t.err_after);
                s.err_after_matched.extend(t.err_after_matched);
                s.fuel_err.extend(t.fuel_err);
                s.rho.extend(t.rho);
                s.ms.extend(t.ms);
                s.n += t.n;
            }
            let pct = |k: usize, n: usize| {
                if n == 0 {
                    "—".to_string()
                } else {
                    format!("{:.0}", 100.0 * k as f64 / n as f64)
                }
            };
            let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len().max(1) as f64;
            let maxabs = |x: &[f64]| {
                x.iter()
                    .fold(0.0f64, |m, v| if v.abs() > m.abs() { *v } else { m })
            };
            let name = track_file
                .rsplit('/')
                .next()
                .unwrap_or(track_file)
                .trim_end_matches(".csv");
            let within = s.err_after.iter().filter(|e| e.abs() <= 1.0).count();
            let within_matched = s
                .err_after_matched
                .iter()
                .filter(|e| e.abs() <= 1.0)
                .count();
            let abs_fuel: Vec<f64> = s.fuel_err.iter().map(|e| e.abs()).collect();
            println!(
                "| {name} | {} | {:+.1} % | {} | {} | {} | {:+.2} % | {:+.2} % ({:+.2} %) | {} % | {} % | {:.2} % ({:+.2} %) | {:.2} | {:.0} |",
                case.label,
                -mean(&s.err_before),
                if case.effect.is_some() { pct(s.named, s.n) } else { "—".into() },
                if case.effect.is_some() { pct(s.covered, s.named) } else { "—".into() },
                pct(s.other, s.n),
                mean(&s.err_before),
                mean(&s.err_after),
                maxabs(&s.err_after),
                pct(within, s.err_after.len()),
                pct(within_matched, s.err_after_matched.len()),
                mean(&abs_fuel),
                maxabs(&s.fuel_err),
                mean(&s.rho),
                mean(&s.ms)
            );
        }
    }
}

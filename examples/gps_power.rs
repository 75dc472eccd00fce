//! The race diagnosis on GPS logs (issue 16): a track built by `vera-rig
//! track` from a noisy GPS walk, races logged as a GPS logger exports them
//! (latitude/longitude with a wandering receiver error, Doppler speed or
//! none, engine column or none), map-matched onto the built track and
//! diagnosed. For each hidden effect and each export, over many seeds: how
//! often the effect is named, how often its interval covers the truth, how
//! often another is named, and how many burns the inference found against
//! the truth.
//!
//! Everything here is SYNTHETIC: the study lap (`ArcLap::study`, 1206 m,
//! arcs of 30–80 m), the truth race on the track built from a noise-free
//! walk, the diagnosis on the track built from a walk of three laps with a
//! consumer receiver's error (1.5 m wandering over a minute, 0.3 m jitter),
//! a new walk for each seed, so that the coverage includes the track's own
//! error. Seeds 1000 and up.
//!
//! Run: `cargo run --release --example gps_power [-- --seeds 20] [--case LABEL] [--export LABEL]`.

use rayon::prelude::*;
use serde_json::{json, Value};
use std::path::Path;
use vera_rig::diagnose::Effect;
use vera_rig::sim::race::Strategy;
use vera_rig::synthetic::gps::{gps_export, walked_track, ArcLap, GpsError, GpsLogger};
use vera_rig::synthetic::{race_log, Logger};

/// One seed's outcome: named, covered, another named, burns found = true,
/// the switch σ (s), the value's error (%).
type Row = (bool, bool, bool, bool, f64, f64);

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

fn arg<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = arg(&args, "--seeds").unwrap_or(20);
    let only_case: Option<String> = arg(&args, "--case");
    let only_export: Option<String> = arg(&args, "--export");
    let sheet = vera_rig::sheet::Sheet::read(Path::new("data/vera-data.json"))?;
    let model = vera_rig::sim::car_from_sheet(&sheet, "sheet")?;
    let dir = std::env::temp_dir().join(format!("vera-gps-power-{}", std::process::id()));
    let (truth_dir, built_dir) = (dir.join("truth"), dir.join("built"));
    std::fs::create_dir_all(&truth_dir)?;
    std::fs::create_dir_all(&built_dir)?;
    let lap = ArcLap::study();
    let exact = GpsError {
        wander_m: 0.0,
        tau_s: 60.0,
        jitter_m: 0.0,
    };
    let truth_track = walked_track(&lap, 0, &exact, 1.0, &truth_dir)?;
    let built = walked_track(&lap, 7, &GpsError::CONSUMER, 3.0, &built_dir)?;
    // `--dump DIR`: one log (seed 1000, cornering 0.3, speed and engine dropped
    // as `--export` says) and the built track written to DIR, to run by hand.
    if let Some(out) = arg::<String>(&args, "--dump") {
        let out = Path::new(&out);
        std::fs::create_dir_all(out)?;
        let mut s = sheet.clone();
        s.extensions
            .push(json!({"effect": "cornering", "value": 0.3}));
        let truth = vera_rig::sim::car_from_sheet(&s, "truth")?;
        let exact_log = race_log(&truth, &truth_track, &BAND, 7, &Logger::exact(1.0));
        let ex = only_export.as_deref().unwrap_or("");
        let g = gps_export(
            &exact_log,
            &truth_track,
            &GpsLogger {
                error: GpsError::CONSUMER,
                speed_noise_kmh: (!ex.contains("speed")).then_some(0.2),
                engine: !ex.contains("engine"),
                fuel: true,
                seed: 1000,
            },
        );
        std::fs::write(
            out.join("gps-log.csv"),
            vera_rig::synthetic::gps::export_csv(&g, "SYNTHETIC: a GPS logger's export of a simulated race (cornering 0.3 hidden)\nprovenance: synthetic"),
        )?;
        std::fs::copy(built_dir.join("walked.csv"), out.join("walked.csv"))?;
        std::fs::remove_dir_all(&dir).ok();
        return Ok(());
    }
    println!("GPS race-log diagnosis power study: SYNTHETIC. Track built by `vera-rig track` from a 3-lap GPS walk of the study lap");
    println!("({:.1} m, built {:.1} m; 1.5 m receiver error wandering over 60 s, 0.3 m jitter); races of 7 laps, band 26–36 km/h, on the", lap.length(), built.lap_m);
    println!("track built from a noise-free walk; logged at 1 Hz by a GPS logger with the same receiver error (Doppler speed 0.2 km/h).");
    println!("{seeds} seeds per row (1000 + k); each seed's log is diagnosed on a track built from its own walk (walk seed = log seed).");
    println!();
    println!("| export | hidden | named % | coverage % | median value error % | other named % | burns found = true % | switch σ s |");
    println!("|---|---|---|---|---|---|---|---|");
    let exports: [(&str, bool, bool); 4] = [
        ("speed + engine", true, true),
        ("speed, no engine", true, false),
        ("engine, no speed", false, true),
        ("positions only", false, false),
    ];
    type Hidden = Box<dyn Fn(u64) -> Vec<Value> + Sync>;
    let cases: Vec<(String, Option<Effect>, f64, Hidden)> = vec![
        ("clean".into(), None, 0.0, Box::new(|_| vec![])),
        (
            "cornering 0.3".into(),
            Some(Effect::Cornering),
            0.3,
            Box::new(|_| vec![json!({"effect": "cornering", "value": 0.3})]),
        ),
        (
            "wind 2 m/s".into(),
            Some(Effect::Wind),
            2.0,
            Box::new(|s| {
                vec![json!({"effect": "wind", "value": 2.0, "from_deg": (s * 47 % 360) as f64})]
            }),
        ),
        (
            "drivetrain 0.9".into(),
            Some(Effect::Drivetrain),
            0.9,
            Box::new(|_| vec![json!({"effect": "drivetrain", "value": 0.9})]),
        ),
    ];
    for (label, speed, engine) in exports {
        if only_export
            .as_ref()
            .is_some_and(|o| !label.contains(o.as_str()))
        {
            continue;
        }
        for (case, effect, truth_value, hidden) in &cases {
            if only_case
                .as_ref()
                .is_some_and(|o| !case.contains(o.as_str()))
            {
                continue;
            }
            let rows: Vec<Row> = (0..seeds)
                .into_par_iter()
                .map(|k| {
                    let seed = 1000 + k;
                    let mut s = sheet.clone();
                    s.extensions.extend(hidden(seed));
                    let truth = vera_rig::sim::car_from_sheet(&s, "truth").expect("truth car");
                    let exact_log = race_log(&truth, &truth_track, &BAND, 7, &Logger::exact(1.0));
                    let g = gps_export(
                        &exact_log,
                        &truth_track,
                        &GpsLogger {
                            error: GpsError::CONSUMER,
                            speed_noise_kmh: speed.then_some(0.2),
                            engine,
                            fuel: true,
                            seed,
                        },
                    );
                    // Each seed's team walks its own track (walk seed = the log's seed).
                    let own = built_dir.join(format!("seed-{seed}"));
                    std::fs::create_dir_all(&own).expect("a directory for the seed's track");
                    let built = walked_track(&lap, seed, &GpsError::CONSUMER, 3.0, &own)
                        .expect("the walked track builds");
                    let Ok(read) = vera_rig::gpslog::from_export(&g, &model, &built) else {
                        return (false, false, true, false, f64::NAN, f64::NAN);
                    };
                    let true_burns = (0..exact_log.engine.len())
                        .filter(|&i| exact_log.engine[i] && (i == 0 || !exact_log.engine[i - 1]))
                        .count();
                    let gps = read.gps.expect("a GPS log");
                    let burns_ok = gps.burns_inferred.is_none_or(|b| b == true_burns);
                    let sigma = gps.switch_sigma_s.unwrap_or(f64::NAN);
                    let Ok(d) =
                        vera_rig::diagnose::run::diagnose_run(&model, &built, &read.log, "study")
                    else {
                        return (false, false, true, burns_ok, sigma, f64::NAN);
                    };
                    let g = &d.diagnosis;
                    match effect {
                        None => (
                            false,
                            false,
                            !g.effects.is_empty() || !g.undecidable.is_empty(),
                            burns_ok,
                            sigma,
                            f64::NAN,
                        ),
                        Some(e) => {
                            let hit = g.effects.iter().find(|x| x.effect == *e);
                            let group = g.undecidable.iter().any(|u| u.effects.contains(e));
                            let covered = hit
                                .and_then(|h| h.ci95)
                                .is_some_and(|ci| ci[0] <= *truth_value && *truth_value <= ci[1]);
                            let other = g.effects.iter().any(|x| x.effect != *e)
                                || g.undecidable.iter().any(|u| !u.effects.contains(e));
                            let err = hit
                                .map_or(f64::NAN, |h| (h.value / *truth_value - 1.0).abs() * 100.0);
                            (hit.is_some() || group, covered, other, burns_ok, sigma, err)
                        }
                    }
                })
                .collect();
            let n = rows.len() as f64;
            let pct =
                |f: &dyn Fn(&Row) -> bool| 100.0 * rows.iter().filter(|r| f(r)).count() as f64 / n;
            let named = pct(&|r| r.0);
            let sig: Vec<f64> = rows.iter().map(|r| r.4).filter(|s| s.is_finite()).collect();
            let mut errs: Vec<f64> = rows.iter().map(|r| r.5).filter(|e| e.is_finite()).collect();
            errs.sort_by(f64::total_cmp);
            println!(
                "| {label} | {case} | {} | {} | {} | {:.0} | {} | {} |",
                if effect.is_some() {
                    format!("{named:.0}")
                } else {
                    "–".into()
                },
                if effect.is_some() {
                    format!("{:.0}", pct(&|r| r.1))
                } else {
                    "–".into()
                },
                errs.get(errs.len() / 2)
                    .map_or("–".into(), |e| format!("{e:.1}")),
                pct(&|r| r.2),
                if engine {
                    "–".into()
                } else {
                    format!("{:.0}", pct(&|r| r.3))
                },
                if sig.is_empty() {
                    "–".into()
                } else {
                    format!("{:.2}", sig.iter().sum::<f64>() / sig.len() as f64)
                },
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}

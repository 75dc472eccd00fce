//! NOT BUILT (cargo does not discover examples/legacy/): the power study run on the
//! energy-segment race diagnosis as it stood before issue 11 (commit 4910eba), for the
//! comparison table in README.md. To rerun: `git worktree add ../old 4910eba`, copy this
//! file and `src/synthetic.rs` (as `synth_logger.rs`, `crate::` → `vera_rig::`) into
//! `../old/examples/`, then `cargo run --release --example old_power -- 20` there.
//! The energy-segment race diagnosis (before issue 11) on the issue-11 power study's logs.
#[path = "synth_logger.rs"]
mod synth;
use rayon::prelude::*;
use serde_json::json;
use std::path::Path;
use vera_rig::diagnosis::Effect;
use vera_rig::sim::race::{RaceOptions, Strategy};
const BAND: Strategy = Strategy::Band { on_kmh: 26.0, off_kmh: 36.0 };
fn main() {
    let seeds: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let sheet = vera_rig::sheet::Sheet::read(Path::new("data/vera-data.json")).unwrap();
    let model = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let cda = model.vehicle.drag_area_m2;
    println!("| track | hidden | named % | other named % | km/L error after: mean (max) | after within 1 % |");
    println!("|---|---|---|---|---|---|");
    for (tf, curves, hill) in [("data/tracks/lausitz.csv", true, 1500.0), ("data/tracks/nogaro.csv", false, 2000.0)] {
        let track = vera_rig::io::read_track(Path::new(tf)).unwrap();
        let mut cases: Vec<(String, Option<Effect>, Vec<serde_json::Value>)> = vec![("clean".into(), None, vec![])];
        for v in [0.9, 0.7] { cases.push((format!("drivetrain {v}"), Some(Effect::Drivetrain), vec![json!({"effect":"drivetrain","value":v})])); }
        if curves {
            for v in [0.3, 0.6] { cases.push((format!("cornering {v}"), Some(Effect::Cornering), vec![json!({"effect":"cornering","value":v})])); }
            for w in [1.0, 2.0] { cases.push((format!("wind {w} m/s"), Some(Effect::Wind), vec![json!({"effect":"wind","value":w,"from_deg":120.0})])); }
        }
        for g in [0.004, 0.008] { cases.push((format!("hill ±{:.1} %", g*100.0), Some(Effect::Grade), vec![json!({"effect":"grade","value":g,"from_m":hill,"to_m":hill+150.0}), json!({"effect":"grade","value":-g,"from_m":hill+150.0,"to_m":hill+300.0})])); }
        for f in [0.5, 1.0] { cases.push((format!("constant-drag +{f} N"), Some(Effect::ConstantDrag), vec![json!({"effect":"constant-drag","value":f})])); }
        for k in [0.3, 0.6] { cases.push((format!("quadratic-drag +{:.0} %", k*100.0), Some(Effect::QuadraticDrag), vec![json!({"effect":"quadratic-drag","value":k*cda})])); }
        for f1 in [7.5e-5, 1.5e-4] { cases.push((format!("speed-linear {f1:e} s/m"), Some(Effect::SpeedLinear), vec![json!({"effect":"speed-linear","value":f1})])); }
        let opts = RaceOptions::default();
        for (label, eff, hidden) in cases {
            let r: Vec<(usize, usize, f64)> = (0..seeds).into_par_iter().map(|k| {
                let seed = 1000 + k;
                let mut ts = sheet.clone();
                let mut h = hidden.clone();
                if eff == Some(Effect::Wind) { h[0]["from_deg"] = json!((seed * 47 % 360) as f64); }
                ts.extensions.extend(h);
                let truth = vera_rig::sim::car_from_sheet(&ts, "t").unwrap();
                let drift = 0.003 * (((seed * 7919) % 21) as f64 / 10.0 - 1.0);
                let log = synth::race_log(&truth, &track, &BAND, 7, &synth::Logger::gps(seed, drift));
                let Ok(d) = vera_rig::diagnose::run::diagnose_run(&model, &track, &log, "old") else { return (0, 1, f64::NAN) };
                let g = &d.diagnosis;
                let (named, other) = match eff {
                    None => (0, (!g.effects.is_empty() || !g.undecidable.is_empty()) as usize),
                    Some(e) => ((g.effects.iter().any(|x| x.effect == e) || g.undecidable.iter().any(|u| u.effects.contains(&e))) as usize,
                                (g.effects.iter().any(|x| x.effect != e) || g.undecidable.iter().any(|u| !u.effects.contains(&e))) as usize),
                };
                let segs = vera_rig::diagnose::run::segments(&model, &track, &log, &d.alignment);
                let mut c = model.clone();
                c.vehicle.ext = vera_rig::diagnose::run::extensions_of(&d.extended, &model, segs[0].bins.len());
                let err = c.race(&track, &BAND, &opts).km_per_l / truth.race(&track, &BAND, &opts).km_per_l - 1.0;
                (named, other, err * 100.0)
            }).collect();
            let n = r.len() as f64;
            let named: usize = r.iter().map(|x| x.0).sum();
            let other: usize = r.iter().map(|x| x.1).sum();
            let errs: Vec<f64> = r.iter().map(|x| x.2).filter(|x| x.is_finite()).collect();
            let mean = errs.iter().sum::<f64>() / errs.len().max(1) as f64;
            let mx = errs.iter().fold(0.0f64, |m, v| if v.abs() > m.abs() { *v } else { m });
            let within = errs.iter().filter(|e| e.abs() <= 1.0).count() as f64;
            let name = tf.rsplit('/').next().unwrap().trim_end_matches(".csv");
            println!("| {name} | {label} | {} | {:.0} | {:+.2} % ({:+.2} %) | {:.0} % |", if eff.is_some() { format!("{:.0}", 100.0 * named as f64 / n) } else { "—".into() }, 100.0 * other as f64 / n, mean, mx, 100.0 * within / n);
        }
    }
}

//! The energy ledger against the coasting step (issue 28): the races the
//! closure tests run (the default car on Lausitz and Nogaro, each extension
//! on Lausitz, the electric template at three throttles on both), each at the
//! coasting factors given (0.5 s drive step), against the converged race
//! (0.0625 s, coasting equal): per factor the km/L (km/kWh) error, the
//! largest error of a ledger channel as a share of the energy put in, and
//! the closure error; the worst of each at the foot.
//! Run: `cargo run --release --example ledger_convergence [-- 1,2,4,8]`.

use std::path::Path;
use vera_rig::optimize::convergence;
use vera_rig::sim::keys::template_sheet;
use vera_rig::sim::race::{Car, RaceOptions, Strategy};
use vera_rig::sim::PowertrainKind;

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let factors: Vec<f64> = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "1,1.5,2,3,4".into())
        .split(',')
        .map(|x| x.parse().expect("a coasting factor"))
        .collect();
    let sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
    let track =
        |n: &str| vera_rig::io::read_track(&root.join(format!("data/tracks/{n}.csv"))).unwrap();
    let (lausitz, nogaro) = (track("lausitz"), track("nogaro"));
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let mut cases: Vec<(String, Car, &vera_rig::sim::track::Track, Option<f64>)> = vec![
        ("default, lausitz".into(), car.clone(), &lausitz, None),
        ("default, nogaro".into(), car, &nogaro, None),
    ];
    for ext in [
        serde_json::json!({"effect": "speed-linear", "value": 2e-4}),
        serde_json::json!({"effect": "constant-drag", "value": 0.5}),
        serde_json::json!({"effect": "quadratic-drag", "value": 0.01}),
        serde_json::json!({"effect": "wind", "value": 2.0, "from_deg": 30.0}),
        serde_json::json!({"effect": "grade", "value": 0.01, "from_m": 1000.0, "to_m": 1200.0}),
        serde_json::json!({"effect": "cornering", "value": 0.5}),
        serde_json::json!({"effect": "drivetrain", "value": 0.7}),
    ] {
        let mut s = sheet.clone();
        let name = format!("{}, lausitz", ext["effect"].as_str().unwrap());
        s.extensions.push(ext);
        cases.push((
            name,
            vera_rig::sim::car_from_sheet(&s, "sheet").unwrap(),
            &lausitz,
            None,
        ));
    }
    let ev =
        vera_rig::sim::car_from_sheet(&template_sheet(PowertrainKind::Electric), "ev").unwrap();
    for (t, n) in [(&lausitz, "lausitz"), (&nogaro, "nogaro")] {
        for th in [1.0, 0.6, 0.35] {
            cases.push((format!("electric {th}, {n}"), ev.clone(), t, Some(th)));
        }
    }
    print!("| race |");
    for f in &factors {
        print!(" coasting {} s: economy, channel, closure |", 0.5 * f);
    }
    println!();
    println!("|---|{}", "---|".repeat(factors.len()));
    let mut worst = vec![[0.0f64; 3]; factors.len()];
    for (name, car, t, throttle) in &cases {
        let reference = car.race(
            t,
            &BAND,
            &RaceOptions {
                throttle: *throttle,
                ..convergence::at(0.0625)
            },
        );
        let input = reference.energy.engine_j + reference.energy.battery_j.unwrap_or(0.0);
        print!("| {name} |");
        for (i, &f) in factors.iter().enumerate() {
            let o = RaceOptions {
                coast_step_factor: f,
                throttle: *throttle,
                ..RaceOptions::default()
            };
            let r = car.race(t, &BAND, &o);
            let economy = (r.economy() / reference.economy() - 1.0).abs();
            let mut channel = ((r.energy.potential_j - reference.energy.potential_j) / input).abs();
            for (k, x) in &reference.energy.losses {
                let y = r.energy.losses.get(k).copied().unwrap_or(0.0);
                channel = channel.max(((y - x) / input).abs());
            }
            let closure = r.energy.closure_error.abs();
            for (w, x) in worst[i].iter_mut().zip([economy, channel, closure]) {
                *w = w.max(x);
            }
            print!(" {economy:.1e}, {channel:.1e}, {closure:.1e} |");
        }
        println!();
    }
    print!("| worst |");
    for [a, b, c] in worst {
        print!(" {a:.1e}, {b:.1e}, {c:.1e} |");
    }
    println!();
}

//! Wall time of one 7-lap Lausitz race (the `race` bench's race), per race and per
//! simulated second, as one line of JSON: totals only and with the full history.
//!
//! `benches/fastsim/ratio` interleaves its rounds with FASTSim 3's UDDS runs so that the
//! two are timed in the same session (issue 28). Run alone:
//! `cargo run --release --example race_timing -- [RUNS]` (default 200).

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;
use vera_rig::sim::race::{RaceOptions, Strategy};

/// Min, median and max of `runs` timed races, s.
fn time_races(runs: usize, race: impl Fn() -> f64) -> (f64, f64, f64) {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            black_box(race());
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (times[0], times[runs / 2], times[runs - 1])
}

fn main() -> anyhow::Result<()> {
    let runs: usize = match std::env::args().nth(1) {
        Some(arg) => arg.parse()?,
        None => 200,
    };
    anyhow::ensure!(runs >= 1, "RUNS must be at least 1");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json"))?;
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet")?;
    let track = vera_rig::io::read_track(&root.join("data/tracks/lausitz.csv"))?;
    let strategy = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let totals = RaceOptions::default();
    let history = RaceOptions {
        history: true,
        ..RaceOptions::default()
    };
    let simulated_s = car.race(&track, &strategy, &totals).time_s;
    for _ in 0..20 {
        black_box(car.race(&track, &strategy, &totals)); // warm-up
    }
    let mut out = serde_json::Map::new();
    out.insert("race".into(), "7 laps Lausitz, band 26-36 km/h".into());
    out.insert("simulated_s".into(), simulated_s.into());
    for (name, options) in [("totals", &totals), ("history", &history)] {
        let (min, median, max) = time_races(runs, || {
            car.race(black_box(&track), &strategy, options).time_s
        });
        out.insert(
            name.into(),
            serde_json::json!({"min_s": min, "median_s": median, "max_s": max}),
        );
    }
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}

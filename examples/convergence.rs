//! The race integrator's convergence study (issue 12): km/L, mean speed and
//! the highest speed of the default race against the step, each against the
//! converged reference (the smallest step), and with `--grid` every strategy
//! of the default grid at each step against the reference.
//! Run: `cargo run --release --example convergence [-- --grid]`.

use std::path::Path;
use std::time::Instant;
use vera_rig::optimize::Grid;
use vera_rig::sim::race::{RaceOptions, Strategy};

const STEPS: [f64; 7] = [2.0, 1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125];

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root.join("data/tracks/lausitz.csv")).unwrap();
    let band = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let at = |dt: f64| RaceOptions {
        dt_s: dt,
        ..RaceOptions::default()
    };
    let reference = car.race(&track, &band, &at(STEPS[STEPS.len() - 1]));
    println!(
        "| dt [s] | km/L | error | mean speed [km/h] | error | max speed [km/h] | ms per race |"
    );
    println!("|---|---|---|---|---|---|---|");
    for dt in STEPS {
        let t0 = Instant::now();
        let n = 20;
        let mut r = car.race(&track, &band, &at(dt));
        for _ in 1..n {
            r = car.race(&track, &band, &at(dt));
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
        println!(
            "| {dt} | {:.3} | {:+.2e} | {:.4} | {:+.2e} | {:.4} | {ms:.2} |",
            r.km_per_l,
            r.km_per_l / reference.km_per_l - 1.0,
            r.mean_speed_kmh,
            r.mean_speed_kmh / reference.mean_speed_kmh - 1.0,
            r.max_speed_kmh,
        );
    }
    if std::env::args().any(|a| a == "--grid") {
        grid_study(&car, &track);
    }
}

/// Every default-grid strategy at each step against the reference step 0.0625 s.
fn grid_study(car: &vera_rig::sim::race::Car, track: &vera_rig::sim::track::Track) {
    let grid = Grid::default();
    let race_all = |dt: f64| -> Vec<(f64, bool)> {
        let opts = RaceOptions {
            dt_s: dt,
            ..RaceOptions::default()
        };
        let races = grid.race_all(car, track, &opts, &|| {});
        races
            .iter()
            .map(|(_, r)| (r.km_per_l, r.valid && r.mean_speed_kmh >= 30.3))
            .collect()
    };
    let reference = race_all(0.0625);
    println!(
        "\n{} grid strategies against dt = 0.0625 s:",
        reference.len()
    );
    println!("| dt [s] | p99 km/L error | max | over 0.1 % | admissibility flips | races/s |");
    println!("|---|---|---|---|---|---|");
    for dt in [2.0, 1.0, 0.5, 0.25, 0.125] {
        let t0 = Instant::now();
        let r = race_all(dt);
        let rate = r.len() as f64 / t0.elapsed().as_secs_f64();
        let mut err: Vec<f64> = r
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a.0 / b.0 - 1.0).abs())
            .collect();
        let flips = r.iter().zip(&reference).filter(|(a, b)| a.1 != b.1).count();
        err.sort_by(f64::total_cmp);
        let p99 = err[(err.len() * 99) / 100];
        let over = err.iter().filter(|&&e| e > 1e-3).count();
        println!(
            "| {dt} | {:.4} % | {:.4} % | {over} | {flips} | {rate:.0} |",
            p99 * 100.0,
            err[err.len() - 1] * 100.0
        );
    }
}

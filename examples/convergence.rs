//! The race integrator's convergence study (issue 12): km/L, mean speed and
//! the highest speed of the default race against the step, each against the
//! converged reference (the smallest step), and with `--grid` every strategy
//! of the default grid at each step against the reference.
//! Run: `cargo run --release --example convergence [-- --grid] [--track nogaro]
//! [--coast F,G,… [--dt X]] [--take-up N] [--grade-change X]
//! [--car electric [--throttle U] [--drive F,G,…]] [--worst]` (`--drive`: the
//! electric car's driving step factors, each tried at every coasting
//! candidate; `--worst`: each candidate's ten largest errors).

use std::path::Path;
use std::time::Instant;
use vera_rig::optimize::{convergence, Grid};
use vera_rig::sim::race::{RaceOptions, Strategy};

const STEPS: [f64; 7] = [2.0, 1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125];

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let args: Vec<String> = std::env::args().collect();
    let arg = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .map(|i| args[i + 1].clone())
    };
    // The bundled sheet's car, or `--car electric` the electric template's
    // (at `--throttle U`, 0–1, where given).
    let car = match arg("--car").as_deref() {
        Some("electric") => {
            let sheet =
                vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric);
            let car = vera_rig::sim::car_from_sheet(&sheet, "electric template").unwrap();
            match arg("--throttle") {
                Some(u) => car
                    .with_throttle(u.parse().expect("--throttle U: 0-1"))
                    .unwrap(),
                None => car,
            }
        }
        Some(other) => panic!("--car {other}: expected electric (or no --car: the bundled sheet)"),
        None => {
            let sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
            vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap()
        }
    };
    let name = arg("--track").unwrap_or_else(|| "lausitz".into());
    let track = vera_rig::io::read_track(&root.join(format!("data/tracks/{name}.csv"))).unwrap();
    let band = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    // Each step with the default coasting factor; the reference at its step throughout.
    let at = |dt: f64| RaceOptions {
        dt_s: dt,
        ..RaceOptions::default()
    };
    let reference = car.race(&track, &band, &convergence::at(STEPS[STEPS.len() - 1]));
    println!(
        "| dt [s] | {} | error | mean speed [km/h] | error | max speed [km/h] | ms per race |",
        reference.economy_unit()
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
            r.economy(),
            r.economy() / reference.economy() - 1.0,
            r.mean_speed_kmh,
            r.mean_speed_kmh / reference.mean_speed_kmh - 1.0,
            r.max_speed_kmh,
        );
    }
    if std::env::args().any(|a| a == "--grid") {
        grid_study(&car, &track);
    }
}

/// The (step, coasting factor) pairs of the grid study: the steps of
/// [`STEPS`] down to 0.125 s with the coasting step equal, then 0.5 s with
/// the coasting step 1.5, 2 and 3 times it; or `--coast F,G,…` at 0.5 s
/// (at `--dt X` s where given).
fn candidates() -> Vec<(f64, f64)> {
    let args: Vec<String> = std::env::args().collect();
    let dt = match args.iter().position(|a| a == "--dt") {
        Some(i) => args[i + 1].parse().expect("--dt X: a number"),
        None => 0.5,
    };
    match args.iter().position(|a| a == "--coast") {
        Some(i) => args[i + 1]
            .split(',')
            .map(|f| (dt, f.parse().expect("--coast F,G,...: numbers")))
            .collect(),
        None => [2.0, 1.0, 0.5, 0.25, 0.125]
            .map(|dt| (dt, 1.0))
            .into_iter()
            .chain([1.5, 2.0, 3.0].map(|f| (0.5, f)))
            .collect(),
    }
}

/// Every default-grid strategy at each step against the reference step 0.0625 s.
fn grid_study(car: &vera_rig::sim::race::Car, track: &vera_rig::sim::track::Track) {
    let args: Vec<String> = std::env::args().collect();
    let grid = Grid::default();
    let reference_dt = 0.0625;
    let reference = convergence::reference(car, track, &grid, reference_dt);
    println!(
        "\n{} grid strategies against dt = {reference_dt} s (knife edges: the converged km/L moves by over 0.1 % when the band moves by 0.001 km/h):",
        reference.len()
    );
    println!("| dt [s] (coasting step [s]) | p99 economy error | max (knife edges apart) | over 0.1 % | knife edges | admissibility flips | stalled (flips only) | races/s |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut edges = Vec::new();
    // `--drive F,G,…`: an electric car's driving step factors, each at every candidate.
    let drives: Vec<f64> = match args.iter().position(|a| a == "--drive") {
        Some(i) => args[i + 1]
            .split(',')
            .map(|f| f.parse().expect("--drive F,G,...: numbers"))
            .collect(),
        None => vec![RaceOptions::default().electric_drive_step_factor],
    };
    let runs = candidates()
        .into_iter()
        .flat_map(|c| drives.iter().map(move |&d| (c, d)));
    for ((dt, coast), drive) in runs {
        let take_up_steps = match args.iter().position(|a| a == "--take-up") {
            Some(i) => args[i + 1].parse().expect("--take-up N: a count"),
            None => RaceOptions::default().take_up_steps,
        };
        let coast_grade_change = match args.iter().position(|a| a == "--grade-change") {
            Some(i) => args[i + 1].parse().expect("--grade-change X: a number"),
            None => RaceOptions::default().coast_grade_change,
        };
        let opts = RaceOptions {
            dt_s: dt,
            coast_step_factor: coast,
            take_up_steps,
            coast_grade_change,
            electric_drive_step_factor: drive,
            ..RaceOptions::default()
        };
        let st = convergence::study(car, track, &grid, &opts, &reference, reference_dt);
        println!(
            "| {dt} (coasting {}{}) | {:.4} % | {:.4} % | {} | {} | {} | {} | {:.0} |",
            dt * coast,
            if car.electric().is_some() {
                format!(", driving {}", dt * drive)
            } else {
                String::new()
            },
            st.p99 * 100.0,
            st.max * 100.0,
            st.over,
            st.knife_edges.len(),
            st.flips,
            st.stalled,
            st.races_per_s
        );
        if args.iter().any(|a| a == "--worst") {
            for (s, e) in &st.worst {
                println!("  worst: {s:?}: {:.4} %", e * 100.0);
            }
        }
        edges.extend(st.knife_edges.into_iter().map(|k| (dt, k)));
    }
    for (dt, (s, e, sens)) in edges {
        let (on, off) = s.band();
        println!(
            "knife edge at dt {dt}: {on}–{off} km/h ({s:?}): error {:.3} %, a 0.001 km/h band change moves the converged km/L {:.3} %",
            e * 100.0,
            sens * 100.0
        );
    }
}

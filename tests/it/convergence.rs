//! The race integrator against a converged reference (issue 12): the
//! default step (0.5 s) with exact events is chosen by this study, and every
//! strategy of the default grid is held to it.

use std::path::Path;
use vera_rig::optimize::{convergence, Grid};
use vera_rig::sim::race::{Car, RaceOptions, Strategy};
use vera_rig::sim::track::Track;

fn setup() -> (Car, Track) {
    setup_on("lausitz")
}

/// The bundled sheet's car and the bundled track `name`.
fn setup_on(name: &str) -> (Car, Track) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let path = root.join(format!("data/tracks/{name}.csv"));
    (car, vera_rig::io::read_track(&path).unwrap())
}

fn at(dt_s: f64) -> RaceOptions {
    RaceOptions {
        dt_s,
        ..RaceOptions::default()
    }
}

/// The engine's switches of a race with its history: where each lands and
/// whether it starts (true) or stops the engine; and the race's starts.
fn switches(
    car: &Car,
    track: &Track,
    band: &Strategy,
    opts: RaceOptions,
) -> (Vec<(f64, bool)>, u32) {
    let r = car.race(
        track,
        band,
        &RaceOptions {
            history: true,
            ..opts
        },
    );
    let at = r.history.windows(2).filter(|w| w[0].engine != w[1].engine);
    (
        at.map(|w| (w[1].distance_m, w[1].engine)).collect(),
        r.engine_starts,
    )
}

/// The reference step: with 0.03125 s the default race agrees to 1e-6.
const REFERENCE_S: f64 = 0.0625;

#[test]
fn events_are_exact_and_the_default_race_is_converged() {
    let (car, track) = setup();
    let band = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let reference = car.race(&track, &band, &convergence::at(REFERENCE_S / 2.0));
    // The reference step as the studies race it (coasting and the clutch's
    // take-up at it too), then the default steps.
    for (dt, opts) in [
        (REFERENCE_S, convergence::at(REFERENCE_S)),
        (0.5, at(0.5)),
        (1.0, at(1.0)),
    ] {
        let r = car.race(&track, &band, &opts);
        // The off speed is met, not overshot (it was 36.0024 km/h with one linear redo).
        assert!(
            (r.max_speed_kmh - 36.0).abs() < 1e-6,
            "dt {dt}: max {}",
            r.max_speed_kmh
        );
        // The finish is met to 10 µm.
        assert!(
            (r.distance_m - 7.0 * track.lap_m).abs() < 1e-6,
            "dt {dt}: {}",
            r.distance_m
        );
        let e = (r.km_per_l / reference.km_per_l - 1.0).abs();
        let tol = if dt < 0.1 { 1e-6 } else { 2e-5 };
        assert!(
            e < tol,
            "dt {dt}: km/L {} vs {} ({e:.1e})",
            r.km_per_l,
            reference.km_per_l
        );
        let ev = (r.mean_speed_kmh / reference.mean_speed_kmh - 1.0).abs();
        assert!(ev < 5e-5, "dt {dt}: mean speed off by {ev:.1e}");
        assert!(
            r.energy.closure_error.abs() <= 1e-6,
            "closure {}",
            r.energy.closure_error
        );
    }
}

/// Issue 12's targets at the default step: 0.01 % at the 99th percentile,
/// 0.1 % at most and no admissibility flip. A strategy over 0.1 % is let off
/// only as a knife edge: its converged km/L itself moves by over 0.1 % when
/// the band moves by 0.001 km/h (checked at the reference step). On the flat
/// Lausitz and on Nogaro's surveyed hills (whose grades bind the coasting
/// step); the bundled car and the electric template (its km/kWh, at its
/// 2 s driving step), each on both.
#[test]
fn every_grid_strategy_at_the_default_step_is_within_the_targets() {
    let electric = vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric);
    let electric = vera_rig::sim::car_from_sheet(&electric, "electric template").unwrap();
    let cases = ["lausitz", "nogaro"].into_iter().flat_map(|name| {
        let (car, track) = setup_on(name);
        [(name, car, track.clone()), (name, electric.clone(), track)]
    });
    for (name, car, track) in cases {
        let name = match car.electric() {
            Some(_) => format!("{name}, electric"),
            None => name.to_string(),
        };
        let grid = Grid::default();
        let reference = convergence::reference(&car, &track, &grid, REFERENCE_S);
        let st = convergence::study(
            &car,
            &track,
            &grid,
            &RaceOptions::default(),
            &reference,
            REFERENCE_S,
        );
        assert!(
            st.p99 <= convergence::P99_TOLERANCE,
            "{name}: p99 {:.4} %",
            st.p99 * 100.0
        );
        assert!(
            st.max <= convergence::MAX_TOLERANCE,
            "{name}: max {:.4} %",
            st.max * 100.0
        );
        assert_eq!(st.over, 0, "{name}");
        assert_eq!(st.flips, 0, "{name}: admissibility flips");
        // The economy is judged over the races that finish in the reference
        // (660-1,116 of the 3,186 stall): most of the grid.
        assert!(
            st.stalled * 2 < reference.len(),
            "{name}: {} of {} stall",
            st.stalled,
            reference.len()
        );
        // Knife edges are rare: at most one strategy in a thousand.
        assert!(
            st.knife_edges.len() * 1000 <= reference.len(),
            "{name}: {} knife edges",
            st.knife_edges.len()
        );
    }
}

/// A coasting car whose speed dips under the on speed and rises again inside
/// one step (a valley) starts its engine there: the step's ends are both
/// above the on speed, the turn of its continuous extension is not. On
/// Nogaro a 23–33 km/h band's coast from 4,533 m reaches its least speed
/// just under 23 km/h in such a dip; the reference starts at 5,118.87 m.
/// With coasting steps of 1.5 to 4 s the engine did not start there (the
/// next start was at 6,198 m, the race 41 starts, not 42, and 81 s longer).
/// Now every coasting step from 1 to 4 s starts it, with the reference's
/// number of starts; within 0.5 m up to 2 s (the default; 0.02, 0.14 and
/// 0.32 m at 1, 1.5 and 2 s), within 4 m at 3 and 4 s, which drift that
/// far by their own error before the dip (they are not admissible steps).
#[test]
fn a_dip_under_the_on_speed_inside_a_step_starts_the_engine() {
    let (car, track) = setup_on("nogaro");
    let band = Strategy::Band {
        on_kmh: 23.0,
        off_kmh: 33.0,
    };
    let start_past_5_km = |opts: RaceOptions| {
        let (switches, starts) = switches(&car, &track, &band, opts);
        let start = switches
            .into_iter()
            .find(|&(d, on)| on && d > 5000.0)
            .unwrap();
        (start.0, starts)
    };
    let (reference, starts) = start_past_5_km(convergence::at(REFERENCE_S));
    assert!((reference - 5118.87).abs() < 0.01, "{reference}");
    for (coast, within_m) in [(2.0, 0.5), (3.0, 0.5), (4.0, 0.5), (6.0, 4.0), (8.0, 4.0)] {
        let (x, n) = start_past_5_km(RaceOptions {
            coast_step_factor: coast,
            ..at(0.5)
        });
        assert!(
            (x - reference).abs() < within_m,
            "coasting {} s: start at {x} m, reference {reference} m",
            0.5 * coast
        );
        assert_eq!(n, starts, "coasting {} s", 0.5 * coast);
    }
}

/// A step that ends on a break (a curve's entry or exit) takes the region it
/// lies in at every RK4 stage: its last stage, at s + h·v₃, lands a hair past
/// the break and once weighed the curve's steer drag by h/6. The first coast
/// of a 29–41.5 km/h band crosses the entry at 400 m: where the engine next
/// starts was 12.5, 32, 32 and 72 mm short of the reference at coasting steps
/// of 0.5, 1, 1.5 and 2 s; now within 0.2 mm at each.
#[test]
fn a_step_that_ends_on_a_curve_entry_does_not_feel_the_curve() {
    let (car, track) = setup();
    let band = Strategy::Band {
        on_kmh: 29.0,
        off_kmh: 41.5,
    };
    let first_restart = |opts: RaceOptions| {
        // The history records every switch: the start, the first stop, the restart.
        switches(&car, &track, &band, opts).0[1].0
    };
    let reference = first_restart(convergence::at(REFERENCE_S));
    for coast in [1.0, 2.0, 3.0, 4.0] {
        let x = first_restart(RaceOptions {
            coast_step_factor: coast,
            ..at(0.5)
        });
        assert!(
            (x - reference).abs() < 1e-3,
            "coasting {} s: restart at {x} m, reference {reference} m",
            0.5 * coast
        );
    }
}

/// With v² integrated the ledger closes at any step, so the closure no
/// longer judges the step: each channel against the converged race does.
/// At the default step every loss channel and the potential energy are
/// within 0.01 % of the energy put in (the km/L target's share) of the
/// reference's: the default car on Lausitz and Nogaro, a grade stretch on
/// Lausitz, the electric template on Nogaro. Measured worst 1.0e-5
/// (`cargo run --release --example ledger_convergence`, which also runs
/// every extension and three throttles).
#[test]
fn every_ledger_channel_at_the_default_step_is_converged() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
    let mut graded = sheet.clone();
    graded.extensions.push(
        serde_json::json!({"effect": "grade", "value": 0.01, "from_m": 1000.0, "to_m": 1200.0}),
    );
    let electric = vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric);
    let band = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    for (sheet, track) in [
        (&sheet, "lausitz"),
        (&sheet, "nogaro"),
        (&graded, "lausitz"),
        (&electric, "nogaro"),
    ] {
        let car = vera_rig::sim::car_from_sheet(sheet, "sheet").unwrap();
        let (_, t) = setup_on(track);
        let reference = car.race(&t, &band, &convergence::at(REFERENCE_S)).energy;
        let e = car.race(&t, &band, &RaceOptions::default()).energy;
        let input = reference.engine_j + reference.battery_j.unwrap_or(0.0);
        let mut worst = ((e.potential_j - reference.potential_j) / input).abs();
        for (k, x) in &reference.losses {
            let y = e.losses.get(k).copied().unwrap_or(0.0);
            worst = worst.max(((y - x) / input).abs());
        }
        assert!(
            worst < 1e-4,
            "{track}: a channel off by {worst:.1e} of the input"
        );
        assert!(
            e.closure_error.abs() < 1e-10,
            "{track}: {}",
            e.closure_error
        );
    }
}

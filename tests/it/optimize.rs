//! The grid optimizer: its best is admissible in the full simulator, at least
//! as good as every admissible strategy of the report, and reproducible.

use std::path::Path;
use vera_rig::optimize::{compare, grid, Grid};
use vera_rig::sim::race::RaceOptions;

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn best_grid_strategy_is_admissible_and_beats_the_reports() {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let g = Grid {
        step_kmh: 1.0,
        finish_m: vec![0.0, 500.0, 1000.0],
        ..Grid::default()
    };
    let margin = 0.3;
    let r = grid(&car, &track, &g, 7, margin, &|| {});
    assert_eq!(r.evaluated, g.strategies().len());
    let best = r.best.clone().expect("some strategy is admissible");
    // The full simulator, run again on the best strategy, agrees and accepts it.
    let again = car.race(&track, &best.strategy, &RaceOptions::default());
    assert!(again.valid && again.mean_speed_kmh >= 30.0 + margin);
    assert!((again.km_per_l - best.km_per_l).abs() < 1e-9);
    // Every admissible report strategy is on or beaten.
    for (label, e) in compare(&car, &track, 7, margin, Some(&best)) {
        if e.admissible {
            assert!(
                best.km_per_l >= e.km_per_l - 1e-9,
                "{label}: {} > best {}",
                e.km_per_l,
                best.km_per_l
            );
        }
    }
    // The ranking is sorted and admissible throughout.
    assert!(r.ranking.windows(2).all(|w| w[0].km_per_l >= w[1].km_per_l));
    assert!(r.ranking.iter().all(|e| e.admissible));
}

#[test]
fn dp_schedule_is_admissible_in_the_full_simulator_and_as_good_as_the_grid() {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let d = vera_rig::optimize::dp::optimize(&car, &track, &Default::default()).unwrap();
    // The reported figure is the full simulator's run of the schedule.
    let again = car.race_schedule(&track, &d.schedule, &RaceOptions::default());
    assert!(
        again.valid && again.mean_speed_kmh >= 30.3,
        "{}",
        again.mean_speed_kmh
    );
    assert!((again.km_per_l - d.full.km_per_l).abs() < 1e-9);
    let g = grid(
        &car,
        &track,
        &Grid {
            step_kmh: 1.0,
            ..Grid::default()
        },
        7,
        0.3,
        &|| {},
    );
    let best = g.best.unwrap();
    // On the converged footing (exact events, issue 12) the burn map does not
    // beat the best band: its optimum is the reduced model's, on a 1 km/h ×
    // 25 m grid. Measured: 0.010 % below it on Lausitz (before, +0.011 %
    // ahead, within the integrator's error). It must stay within 0.1 %.
    assert!(
        d.full.km_per_l >= best.km_per_l * (1.0 - 1e-3),
        "dp {} vs grid {}",
        d.full.km_per_l,
        best.km_per_l
    );
}

#[test]
fn dp_on_a_flat_straight_track_is_a_band_oscillation() {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let flat = vera_rig::sim::track::Track::new(
        "flat",
        &[
            (0.0, 0.0, 0.0, 0.0, 2),
            (1600.0, 0.0, 0.0, 0.0, 3),
            (3200.0, 0.0, 0.0, 0.0, 4),
        ],
    )
    .unwrap();
    let d = vera_rig::optimize::dp::optimize(&car, &flat, &Default::default()).unwrap();
    let race = car.race_schedule(
        &flat,
        &d.schedule,
        &RaceOptions {
            history: true,
            ..RaceOptions::default()
        },
    );
    let burns = vera_rig::optimize::dp::burn_map(&d.schedule, None, &flat, &race);
    // Leave out the standing start and the run-in to the finish.
    let mid: Vec<_> = burns.iter().filter(|b| b.lap >= 2 && b.lap <= 6).collect();
    assert!(mid.len() >= 10, "{} burns", mid.len());
    let spread = |xs: Vec<f64>| {
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        xs.iter().map(|x| (x - m).abs()).fold(0.0, f64::max)
    };
    // Every burn starts and stops at about the same speeds: a band.
    assert!(spread(mid.iter().map(|b| b.start_kmh).collect()) < 1.0);
    assert!(spread(mid.iter().map(|b| b.stop_kmh).collect()) < 1.0);
    // Burns are evenly spaced.
    let gaps: Vec<f64> = mid
        .windows(2)
        .map(|w| {
            (w[1].lap as f64 * 3200.0 + w[1].start_m) - (w[0].lap as f64 * 3200.0 + w[0].start_m)
        })
        .collect();
    assert!(spread(gaps.clone()) <= 50.0, "{gaps:?}");
}

#[test]
fn finish_variants_resumed_from_the_band_equal_their_own_races_bit_for_bit() {
    use vera_rig::sim::race::Strategy;
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    // Distances that branch early, late, at a lap and beyond the race; with and without history.
    let finish = [0.0, 250.0, 1500.0, track.lap_m, 3.0 * track.lap_m, 1e6];
    for (band, history) in [((26.0, 36.0), false), ((22.0, 30.0), true)] {
        let opts = RaceOptions {
            laps: 3,
            history,
            ..RaceOptions::default()
        };
        let variants = car.race_finish_variants(&track, band, &finish, &opts);
        for (f, v) in finish.iter().zip(&variants) {
            let s = if *f == 0.0 {
                Strategy::Band {
                    on_kmh: band.0,
                    off_kmh: band.1,
                }
            } else {
                Strategy::Finish {
                    on_kmh: band.0,
                    off_kmh: band.1,
                    finish_m: *f,
                }
            };
            let alone = car.race(&track, &s, &opts);
            let key = |r: &vera_rig::sim::race::RaceResult| {
                (
                    r.km_per_l.to_bits(),
                    r.fuel_l.to_bits(),
                    r.time_s.to_bits(),
                    r.distance_m.to_bits(),
                    r.engine_starts,
                    r.energy.engine_j.to_bits(),
                    r.history.len(),
                    r.history.last().map(|h| h.speed_kmh.to_bits()),
                )
            };
            assert_eq!(key(v), key(&alone), "finish {f} m, band {band:?}");
        }
        // The variants differ where they should: a long finish distance starts less often.
        assert!(variants[2].engine_starts < variants[0].engine_starts);
    }
}

/// A minimum burn length (issue 14): with `min_burn_m` = 50 m every burn of
/// the DP's schedule lasts at least 50 m (the last may be cut by the finish),
/// the schedule stays admissible in the full simulator, and it costs km/L
/// against the free schedule (the car's natural burns are 25–50 m).
#[test]
fn the_dp_keeps_a_minimum_burn_length() {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let free = vera_rig::optimize::dp::optimize(&car, &track, &Default::default()).unwrap();
    let opts = vera_rig::optimize::dp::DpOptions {
        min_burn_m: 50.0,
        ..Default::default()
    };
    let long = vera_rig::optimize::dp::optimize(&car, &track, &opts).unwrap();
    let total = 7.0 * track.lap_m;
    for &(a, b) in &long.schedule {
        assert!(b - a >= 50.0 - 1e-6 || b >= total - 1e-6, "burn {a}–{b} m");
    }
    assert!(free.schedule.iter().any(|&(a, b)| b - a < 50.0 - 1e-6));
    assert!(long.full.admissible);
    assert!(long.full.km_per_l < free.full.km_per_l);
}

#[test]
fn the_lap_invariant_dp_drives_the_same_burns_every_lap() {
    use vera_rig::optimize::dp::{burn_map, optimize, DpOptions};
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let free = optimize(&car, &track, &Default::default()).unwrap();
    let at = |lap_station_m: f64| {
        let opts = DpOptions {
            lap_invariant: true,
            lap_station_m,
            ..Default::default()
        };
        optimize(&car, &track, &opts).unwrap()
    };
    let d = at(5.0);
    assert!(d.full.admissible, "{:?}", d.full);
    let race = car.race_schedule(
        &track,
        &d.schedule,
        &RaceOptions {
            history: true,
            ..RaceOptions::default()
        },
    );
    let burns = burn_map(&d.schedule, None, &track, &race);
    let positions = |lap: u32| -> Vec<(f64, f64)> {
        burns
            .iter()
            .filter(|b| b.lap == lap)
            .map(|b| (b.start_m, b.stop_m))
            .collect()
    };
    let repeated = positions(2);
    assert!(!repeated.is_empty());
    for lap in 3..=7 {
        let p = positions(lap);
        assert_eq!(p.len(), repeated.len(), "lap {lap}");
        for (a, b) in p.iter().zip(&repeated) {
            assert!(
                (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6,
                "lap {lap}: {a:?} against {b:?}"
            );
        }
    }
    let pattern = d.lap_pattern.as_ref().unwrap();
    assert_eq!(pattern.lap_burns.len(), repeated.len());
    // Fixing the laps costs fuel, but not much: the free DP is the bound.
    let cost = 1.0 - d.full.km_per_l / free.full.km_per_l;
    assert!((0.0..0.06).contains(&cost), "{cost}");
    // The station study: halving the 5 m station moves km/L by under 2 %
    // (the mean speed's staircase, one station's burn on every lap, is what
    // is left: 1286 km/L at 30.80 km/h against 1304 at 30.42).
    let fine = at(2.5);
    assert!(fine.full.admissible);
    let moved = (fine.full.km_per_l / d.full.km_per_l - 1.0).abs();
    assert!(moved < 0.02, "{moved}");
}

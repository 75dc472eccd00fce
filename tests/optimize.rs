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

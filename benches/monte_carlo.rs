//! The Monte Carlo of 1,000 races (the uncertainty command's default) on both
//! cores, with intervals on the main values. Run: `cargo bench --bench monte_carlo`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use vera_rig::sim::race::{Plan, RaceOptions, Strategy};

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
    for k in [
        "rolling_resistance",
        "drag_coefficient",
        "mass_total",
        "wheel_aero_coefficient",
        "bearing_moment",
    ] {
        let p = sheet.parameters.get_mut(k).unwrap();
        let h = p.value * 0.05;
        p.ci95 = Some([p.value - h, p.value + h]);
    }
    let track = vera_rig::io::read_track(&root.join("data/tracks/lausitz.csv")).unwrap();
    let s = Plan::Rule(Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    });
    let mut g = c.benchmark_group("monte_carlo");
    g.sample_size(10);
    g.bench_function("1000 races", |b| {
        b.iter(|| {
            vera_rig::uncertainty::propagate(
                &sheet,
                &track,
                &s,
                &RaceOptions::default(),
                1000,
                1,
                &|| {},
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(monte_carlo, benches);
criterion_main!(monte_carlo);

//! One 7-lap Lausitz race with the bundled sheet: totals only (what a sweep
//! needs) and with the full history (plots and logs); and the electric
//! template's car on the same race (per simulated second against the engine's).
//! Run: `cargo bench --bench race`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;
use vera_rig::sim::race::{RaceOptions, Strategy};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn benches(c: &mut Criterion) {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let strategy = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let totals = RaceOptions::default();
    c.bench_function("race: 7 laps Lausitz, totals only", |b| {
        b.iter(|| car.race(black_box(&track), &strategy, &totals))
    });
    let full = RaceOptions {
        history: true,
        ..RaceOptions::default()
    };
    c.bench_function("race: 7 laps Lausitz, full history", |b| {
        b.iter(|| car.race(black_box(&track), &strategy, &full))
    });
    let electric_sheet =
        vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric);
    let electric = vera_rig::sim::car_from_sheet(&electric_sheet, "electric template").unwrap();
    c.bench_function("race: 7 laps Lausitz, electric car, totals only", |b| {
        b.iter(|| electric.race(black_box(&track), &strategy, &totals))
    });
}

criterion_group! {
    name = race;
    config = Criterion::default().sample_size(30);
    targets = benches
}
criterion_main!(race);

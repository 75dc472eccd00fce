//! One 7-lap race-log diagnosis (issue 11's target: ≤ 2 s on this machine):
//! the bundled SYNTHETIC 1 Hz Lausitz log (a hidden wind), and a clean 1 Hz
//! Nogaro log from the power study's logger.
//! Run: `cargo bench --bench diagnose`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;
use vera_rig::diagnose::run::diagnose_run;
use vera_rig::sim::race::Strategy;
use vera_rig::synthetic::{race_log, Logger};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn benches(c: &mut Criterion) {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let lausitz = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let table = vera_rig::io::Table::read(
        &root("data/runs/lausitz-synthetic.csv"),
        "t_s,distance_m,speed_kmh,engine",
    )
    .unwrap();
    let bundled = vera_rig::io::measurements::parse_run_log(&table).unwrap();
    c.bench_function("diagnose: bundled 7-lap Lausitz log, 1 Hz", |b| {
        b.iter(|| diagnose_run(&car, black_box(&lausitz), &bundled, "bench").unwrap())
    });
    let nogaro = vera_rig::io::read_track(&root("data/tracks/nogaro.csv")).unwrap();
    let band = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let clean = race_log(&car, &nogaro, &band, 7, &Logger::gps(7, 0.002));
    c.bench_function("diagnose: clean 7-lap Nogaro log, 1 Hz", |b| {
        b.iter(|| diagnose_run(&car, black_box(&nogaro), &clean, "bench").unwrap())
    });
}

criterion_group! {
    name = diagnose;
    config = Criterion::default().sample_size(10);
    targets = benches
}
criterion_main!(diagnose);

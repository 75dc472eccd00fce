//! One dynamic-programming optimization on Lausitz (transition tables, the
//! λ search, every candidate schedule run in the full simulator).
//! Run: `cargo bench --bench dp`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn benches(c: &mut Criterion) {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let mut g = c.benchmark_group("dp");
    g.sample_size(10);
    g.bench_function("optimize 7 laps Lausitz", |b| {
        b.iter(|| vera_rig::optimize::dp::optimize(&car, &track, &Default::default()).unwrap())
    });
    g.finish();
}

criterion_group!(dp, benches);
criterion_main!(dp);

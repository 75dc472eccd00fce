//! Grid races per second on both cores: a 72-race sweep (bands 22–30 × 32–40 km/h
//! in 1 km/h steps), each a full 7-lap Lausitz race; and the same bands with the
//! default grid's six finish distances (each band raced once, its finish
//! variants resumed from the band's state: issue 12). Run: `cargo bench --bench sweep`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::Path;
use vera_rig::optimize::{grid, Grid};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn benches(c: &mut Criterion) {
    let sheet = vera_rig::sheet::Sheet::read(&root("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap();
    let g = Grid {
        on_kmh: (22.0, 30.0),
        off_kmh: (32.0, 39.0),
        step_kmh: 1.0,
        min_band_kmh: 2.0,
        finish_m: vec![0.0],
    };
    let n = g.strategies().len() as u64;
    let mut group = c.benchmark_group("sweep");
    group.throughput(Throughput::Elements(n));
    group.sample_size(10);
    group.bench_function(format!("{n} races, rayon on all cores"), |b| {
        b.iter(|| grid(&car, &track, &g, 7, 0.0, &|| {}))
    });
    let with_finish = Grid {
        finish_m: Grid::default().finish_m,
        ..g.clone()
    };
    let n = with_finish.strategies().len() as u64;
    group.throughput(Throughput::Elements(n));
    group.bench_function(format!("{n} races (bands × 6 finish distances)"), |b| {
        b.iter(|| grid(&car, &track, &with_finish, 7, 0.0, &|| {}))
    });
    group.finish();
}

criterion_group!(sweep, benches);
criterion_main!(sweep);

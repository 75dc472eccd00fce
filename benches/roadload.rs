//! The road-load reduction of a 1-hour 1 Hz power log (issue 27's target:
//! ≤ 2 s on this machine): a SYNTHETIC ride from `synthetic::powerride`,
//! read from its CSV and cleaned, then reduced (separability, η, the trace
//! diagnosis, the assumed values' refits, the cluster-robust intervals).
//! Run: `cargo bench --bench roadload`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use vera_rig::cli::{AltitudeUse, RoadloadArgs};
use vera_rig::commands::roadload::{assumptions, load};
use vera_rig::rig::roadload::reduce::reduce;
use vera_rig::rig::roadload::{Held, RoadLoadData, RoadVehicle};
use vera_rig::synthetic::powerride::{protocol, ride, tidy_csv, RideTruth, Sensor};

fn benches(c: &mut Criterion) {
    let truth = RideTruth::STUDY;
    let sensor = Sensor::STUDY;
    // 12 stretches of 4.5 min held and 30 s coasted: one hour.
    let speeds = [
        5.0, 7.0, 9.0, 11.0, 6.0, 8.0, 10.0, 12.0, 5.5, 7.5, 9.5, 11.5,
    ];
    let samples = ride(&truth, &protocol(&speeds, 270.0, 30.0), &sensor, 1);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("hour.csv");
    std::fs::write(&file, tidy_csv(&samples, "one hour for the bench")).unwrap();
    let args = RoadloadArgs {
        files: vec![file],
        by: None,
        labels: None,
        columns: None,
        mass_kg: Some(80.0),
        rotating_kg: Some(1.5),
        air_density: Some(1.2),
        drive_efficiency: Some(0.97),
        rolling_resistance: Some(0.0045),
        altitude: AltitudeUse::Flat,
        arc_s: 60.0,
    };
    let mut g = c.benchmark_group("roadload");
    g.sample_size(10);
    g.bench_function("roadload: a 1-hour 1 Hz log, read and reduced", |b| {
        b.iter(|| {
            let loaded = load(black_box(&args)).unwrap();
            let a = assumptions(&args, None, "").unwrap();
            let data = RoadLoadData {
                arcs: loaded.arcs,
                vehicle: RoadVehicle {
                    mass_kg: 80.0,
                    rotating_kg: 1.5,
                    air_density: 1.2,
                },
                configs: 1,
                rolling: Held::Free,
                efficiency: Held::Free,
                profile_rho: 0.0,
            };
            reduce(&data, &a).unwrap()
        })
    });
    g.finish();
}

criterion_group!(roadload, benches);
criterion_main!(roadload);

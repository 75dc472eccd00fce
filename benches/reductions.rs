//! Speed of the three static reductions on the bundled report data.
//! Run: `cargo bench --bench reductions`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;
use vera_rig::diagnose::diagnose;
use vera_rig::io::{measurements, rigfile};
use vera_rig::rig::{cg, coastdown, inertia, pendulum, spindown};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn benches(c: &mut Criterion) {
    let cg_rig: rigfile::CgRig = rigfile::read(&root("rigs/cg.json")).unwrap();
    let cg_tests = measurements::read_cg(&root("data/cg.csv")).unwrap();
    c.bench_function("cg reduce (6 weighings)", |b| {
        b.iter(|| cg::reduce(black_box(&cg_tests), &cg_rig))
    });

    let p_rig: rigfile::PendulumRig = rigfile::read(&root("rigs/pendulum.json")).unwrap();
    let p_tests = measurements::read_pendulum_counts(&root("data/asphalt.csv")).unwrap();
    c.bench_function(
        "pendulum reduce (6 tests, exact Eq. 13 with inertia inferred)",
        |b| b.iter(|| pendulum::reduce(black_box(&p_tests), &p_rig)),
    );

    let i_rig: rigfile::InertiaRig = rigfile::read(&root("rigs/inertia.json")).unwrap();
    let drops = measurements::read_inertia(&root("data/inertia.csv"), i_rig.g_mps2).unwrap();
    c.bench_function("inertia reduce (48 drops, fit + leave-one-out)", |b| {
        b.iter(|| inertia::reduce(black_box(&drops), &i_rig).unwrap())
    });

    let s_rig: rigfile::SpindownRig = rigfile::read(&root("rigs/spindown.json")).unwrap();
    let mut trace = measurements::read_speed_trace(&root("data/spindown-free.csv"), true).unwrap();
    for r in &mut trace.runs {
        for v in &mut r.value {
            *v /= s_rig.wheel_radius_m;
        }
    }
    let spin = spindown::SpinData {
        runs: trace.runs,
        inertia_kgm2: 0.0404,
    };
    c.bench_function(
        "spindown diagnosis (3 runs, all fits and leave-one-out)",
        |b| b.iter(|| diagnose(black_box(&spin), None).unwrap()),
    );

    let coast = measurements::read_speed_trace(&root("data/coastdown.csv"), false).unwrap();
    let data = coastdown::CoastData {
        runs: coast.runs,
        vehicle: coastdown::CoastVehicle::new(80.6, 0.0404, 0.236, 3.0, 0.32, 1.2),
    };
    c.bench_function(
        "coastdown diagnosis (4 runs, 3 candidates, leave-one-out)",
        |b| b.iter(|| diagnose(black_box(&data), None).unwrap()),
    );
}

criterion_group! {
    name = reductions;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(reductions);

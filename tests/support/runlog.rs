//! Synthetic race logs: the simulator's race with the car as given (any
//! hidden effect is in its extensions), sampled at 1 Hz like a GPS logger,
//! with speed noise, a distance drift (wrong wheel circumference) and laps.
//! Shared by the hidden-effect tests and `examples/synthetic_run.rs`.

#![allow(dead_code)]

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use vera_rig::io::measurements::RunLog;
use vera_rig::sim::race::{Car, RaceOptions, Strategy};
use vera_rig::sim::track::Track;

pub struct Logger {
    pub speed_noise_kmh: f64,
    pub distance_drift: f64,
    pub seed: u64,
}

pub fn race_log(
    car: &Car,
    track: &Track,
    strategy: &Strategy,
    laps: u32,
    logger: &Logger,
) -> RunLog {
    let r = car.race(
        track,
        strategy,
        &RaceOptions {
            laps,
            dt_s: 0.25,
            history: true,
            ..RaceOptions::default()
        },
    );
    let h = &r.history;
    let mut rng = StdRng::seed_from_u64(logger.seed);
    let noise = Normal::new(0.0, logger.speed_noise_kmh).unwrap();
    let mut log = RunLog {
        t_s: vec![],
        distance_m: vec![],
        speed_mps: vec![],
        engine: vec![],
        lap: Some(vec![]),
        fuel_ml: Some(vec![]),
        spikes_excluded: 0,
        gaps: vec![],
    };
    let mut k = 0;
    let mut t = 0.0;
    while t <= r.time_s && k + 1 < h.len() {
        while k + 1 < h.len() && h[k + 1].t_s <= t {
            k += 1;
        }
        if k + 1 >= h.len() {
            break;
        }
        let (a, b) = (&h[k], &h[k + 1]);
        let u = (t - a.t_s) / (b.t_s - a.t_s);
        let s = a.distance_m + u * (b.distance_m - a.distance_m);
        let v = a.speed_kmh + u * (b.speed_kmh - a.speed_kmh);
        log.t_s.push(t);
        log.distance_m.push(s * (1.0 + logger.distance_drift));
        log.speed_mps
            .push(((v + noise.sample(&mut rng)).max(0.0) * 10.0).round() / 10.0 / 3.6);
        log.engine.push(a.engine);
        log.lap
            .as_mut()
            .unwrap()
            .push((s / track.lap_m).floor() as u32 + 1);
        log.fuel_ml
            .as_mut()
            .unwrap()
            .push(a.fuel_ml + u * (b.fuel_ml - a.fuel_ml));
        t += 1.0;
    }
    log
}

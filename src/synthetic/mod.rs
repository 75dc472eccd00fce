//! SYNTHETIC race logs (not measured): the simulator's own race, seen as a
//! GPS logger sees it. Used by the power study (`examples/race_power.rs`),
//! the hidden-effect tests and `examples/synthetic_run.rs`; every file made
//! from it says so.
//!
//! The logger: samples every `period_s` (1 s for a 1 Hz GPS), speed with
//! Gaussian noise σ = `speed_noise_kmh` shown to 0.1 km/h, distance with a
//! wheel-circumference drift (`distance_drift`, a fraction) and a Gaussian
//! jitter σ = `distance_jitter_m` held monotone, the engine state of the
//! moment, the lap, and the cumulative fuel.
//!
//! [`rigs`]: synthetic rig data (spin-down, coast-down, pendulum, inertia)
//! from generators that share no code with the estimators.

pub mod power;
pub mod rigs;

use crate::io::measurements::RunLog;
use crate::sim::race::{Car, RaceOptions, RaceResult, Strategy};
use crate::sim::track::Track;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

#[derive(Debug, Clone, Copy)]
pub struct Logger {
    pub period_s: f64,
    pub speed_noise_kmh: f64,
    pub distance_drift: f64,
    pub distance_jitter_m: f64,
    /// The display's resolution, km/h (0: none).
    pub display_kmh: f64,
    /// Lag-1 correlation of the speed noise between samples (a filtering
    /// sensor: AR(1) with marginal σ = `speed_noise_kmh`); 0 = white.
    pub speed_noise_rho: f64,
    pub seed: u64,
}

impl Logger {
    /// The issue-11 logger: 1 Hz, 0.2 km/h, 0.5 m jitter, the given drift.
    pub fn gps(seed: u64, distance_drift: f64) -> Logger {
        Logger {
            period_s: 1.0,
            speed_noise_kmh: 0.2,
            distance_drift,
            distance_jitter_m: 0.5,
            display_kmh: 0.1,
            speed_noise_rho: 0.0,
            seed,
        }
    }

    /// The same logger with AR(1) speed noise of lag-1 correlation `rho`.
    pub fn with_ar1(mut self, rho: f64) -> Logger {
        self.speed_noise_rho = rho;
        self
    }

    /// A perfect logger at `hz` samples per second (for `simulate --log-hz`).
    pub fn exact(hz: f64) -> Logger {
        Logger {
            period_s: 1.0 / hz,
            speed_noise_kmh: 0.0,
            distance_drift: 0.0,
            distance_jitter_m: 0.0,
            display_kmh: 0.0,
            speed_noise_rho: 0.0,
            seed: 0,
        }
    }
}

/// The race step the synthetic logs are made with, s.
pub const TRUTH_DT_S: f64 = 0.25;

/// Race `laps` laps with `car` (any hidden effect in its extensions) and log it.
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
            dt_s: TRUTH_DT_S,
            history: true,
            ..RaceOptions::default()
        },
    );
    log_of(&r, track, logger)
}

/// A race's history (`RaceOptions::history`) as the logger sees it: speed
/// and distance interpolated linearly between the simulator's steps, the
/// engine state of the step that holds the sample.
pub fn log_of(r: &RaceResult, track: &Track, logger: &Logger) -> RunLog {
    let h = &r.history;
    let mut rng = StdRng::seed_from_u64(logger.seed);
    let noise = Normal::new(0.0, logger.speed_noise_kmh.max(1e-12)).expect("σ > 0");
    let jitter = Normal::new(0.0, logger.distance_jitter_m.max(1e-12)).expect("σ > 0");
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
    let (mut k, mut i) = (0, 0u64);
    let (rho, mut e_prev) = (logger.speed_noise_rho, 0.0);
    let innovation = (1.0 - rho * rho).sqrt();
    loop {
        let t = i as f64 * logger.period_s;
        i += 1;
        if t > r.time_s {
            break;
        }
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
        let mut d = s * (1.0 + logger.distance_drift);
        if logger.distance_jitter_m > 0.0 {
            d += jitter.sample(&mut rng);
        }
        if let Some(&prev) = log.distance_m.last() {
            d = d.max(prev);
        }
        let v_noisy = if logger.speed_noise_kmh > 0.0 {
            // AR(1), stationary from the first sample: e_i = ρ·e_{i−1} + √(1 − ρ²)·σ·z_i.
            let z = noise.sample(&mut rng);
            let e = if i == 1 {
                z
            } else {
                rho * e_prev + innovation * z
            };
            e_prev = e;
            v + e
        } else {
            v
        };
        log.t_s.push(t);
        log.distance_m.push(d.max(0.0));
        let shown = if logger.display_kmh > 0.0 {
            (v_noisy.max(0.0) / logger.display_kmh).round() * logger.display_kmh
        } else {
            v_noisy.max(0.0)
        };
        log.speed_mps.push(shown / 3.6);
        log.engine.push(a.engine);
        if let Some(l) = log.lap.as_mut() {
            l.push((s / track.lap_m).floor() as u32 + 1);
        }
        if let Some(f) = log.fuel_ml.as_mut() {
            f.push(a.fuel_ml + u * (b.fuel_ml - a.fuel_ml));
        }
    }
    log
}

/// A log as CSV in the run-log format (INTERFACE.md), with a header comment.
pub fn to_csv(log: &RunLog, comment: &str) -> String {
    csv_with(log, comment, 1)
}

/// As [`to_csv`], speeds with `speed_decimals` decimals (km/h).
pub fn csv_with(log: &RunLog, comment: &str, speed_decimals: usize) -> String {
    let mut s = String::new();
    for line in comment.lines() {
        s.push_str("# ");
        s.push_str(line);
        s.push('\n');
    }
    s.push_str("t_s,distance_m,speed_kmh,engine,lap,fuel_ml\n");
    for i in 0..log.t_s.len() {
        s.push_str(&format!(
            "{:.3},{:.3},{:.*},{},{},{:.6}\n",
            log.t_s[i],
            log.distance_m[i],
            speed_decimals,
            log.speed_mps[i] * 3.6,
            log.engine[i] as u8,
            log.lap.as_ref().map(|l| l[i]).unwrap_or(1),
            log.fuel_ml.as_ref().map(|f| f[i]).unwrap_or(0.0)
        ));
    }
    s
}

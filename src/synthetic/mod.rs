//! SYNTHETIC race logs (not measured): the simulator's own race, seen as a
//! GPS logger sees it. Used by the power study (`examples/race_power.rs`),
//! the hidden-effect tests and `examples/synthetic_run.rs`; every file made
//! from it says so.
//!
//! The logger: samples every `period_s` (1 s for a 1 Hz GPS), speed read by
//! a [`SpeedSensor`] (Gaussian, white or AR(1), shown to the display's step:
//! the same sensor model as the rig generators'), distance with a
//! wheel-circumference drift (`distance_drift`, a fraction) and a Gaussian
//! jitter σ = `distance_jitter_m` held monotone, the engine state of the
//! moment, the lap, and the cumulative fuel.
//!
//! [`rigs`]: synthetic rig data (spin-down, coast-down, pendulum, inertia)
//! from generators that share no code with the estimators; [`files`]: those
//! data as the files the rig commands read.

pub mod electric_export;
pub mod electric_race;
pub mod example;
pub mod files;
pub mod gps;
pub mod power;
pub mod powerride;
pub mod rigs;

use crate::io::measurements::RunLog;
use crate::sim::race::{Car, RaceOptions, RaceResult, Strategy};
use crate::sim::track::Track;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal, StandardNormal};

/// A speed sensor: Gaussian noise of marginal σ `sigma_kmh`, lag-1
/// correlated by `rho` between samples (AR(1), a filtering sensor; 0: white),
/// shown to `resolution_kmh` (the display's or the pulse counter's step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedSensor {
    pub sigma_kmh: f64,
    pub rho: f64,
    pub resolution_kmh: f64,
}

impl SpeedSensor {
    /// A bicycle computer: 0.05 km/h white noise, 0.1 km/h display.
    pub const BICYCLE: SpeedSensor = SpeedSensor {
        sigma_kmh: 0.05,
        rho: 0.0,
        resolution_kmh: 0.1,
    };

    /// White noise of σ `sigma_kmh` on a 0.1 km/h display.
    pub fn white(sigma_kmh: f64) -> SpeedSensor {
        SpeedSensor {
            sigma_kmh,
            rho: 0.0,
            resolution_kmh: 0.1,
        }
    }

    /// A filtering sensor: AR(1) noise of lag-1 correlation `rho`, marginal
    /// σ `sigma_kmh`, on a 0.1 km/h display.
    pub fn ar1(rho: f64, sigma_kmh: f64) -> SpeedSensor {
        SpeedSensor {
            sigma_kmh,
            rho,
            resolution_kmh: 0.1,
        }
    }

    /// Quantisation only: a display (or pulse counter) of `step_kmh` and no
    /// other noise. The error is a deterministic sawtooth of σ step/√12,
    /// correlated wherever the speed changes by less than a step per sample.
    pub fn quantised(step_kmh: f64) -> SpeedSensor {
        SpeedSensor {
            sigma_kmh: 0.0,
            rho: 0.0,
            resolution_kmh: step_kmh,
        }
    }

    pub(crate) fn start(&self) -> SensorState {
        SensorState {
            sensor: *self,
            error: None,
        }
    }
}

/// A sensor in use: it remembers the last error (the AR(1) state).
pub(crate) struct SensorState {
    sensor: SpeedSensor,
    error: Option<f64>,
}

impl SensorState {
    /// The reading of a true speed `v_kmh`: noise added, clipped at 0, shown to the resolution.
    pub(crate) fn read(&mut self, v_kmh: f64, rng: &mut StdRng) -> f64 {
        let s = self.sensor;
        let z = if s.sigma_kmh > 0.0 {
            Normal::new(0.0, s.sigma_kmh).expect("σ > 0").sample(rng)
        } else {
            0.0
        };
        let e = match self.error {
            Some(prev) => s.rho * prev + (1.0 - s.rho * s.rho).sqrt() * z,
            None => z,
        };
        self.error = Some(e);
        let shown = (v_kmh + e).max(0.0);
        if s.resolution_kmh > 0.0 {
            (shown / s.resolution_kmh).round() * s.resolution_kmh
        } else {
            shown
        }
    }
}

#[derive(Debug, Clone, Copy)]
/// A logger as the synthetic race logs see it: sample period, speed sensor (noise, correlation,
/// display), odometer drift and GPS jitter, seed.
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
    /// The time of the first sample, s (0 ≤ phase < period): where the
    /// logger's clock falls against the race's switches. A race is
    /// deterministic, so logs that differ only in noise share every switch's
    /// sampling phase; a study of what the phase does must vary it.
    pub phase_s: f64,
    /// An electric log's power noise, white: σ = `.0` W + `.1` × the reading
    /// (assumed, a Hall-effect current sensor's offset and gain noise).
    pub power_noise: (f64, f64),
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
            phase_s: 0.0,
            power_noise: (0.5, 0.01),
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
            phase_s: 0.0,
            power_noise: (0.0, 0.0),
        }
    }

    /// The same logger with its first sample at `phase_s` (within one period).
    pub fn with_phase(mut self, phase_s: f64) -> Logger {
        self.phase_s = phase_s.rem_euclid(self.period_s);
        self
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
            // The truth coasts at its own fine step too.
            coast_step_factor: 1.0,
            electric_drive_step_factor: 1.0,
            history: true,
            // The history at the logger's own instants (no interpolation); a
            // logger with a phase reads a history 50 times finer instead.
            sample_s: if logger.phase_s == 0.0 {
                logger.period_s
            } else {
                logger.period_s / 50.0
            },
            ..RaceOptions::default()
        },
    );
    log_of(&r, track, logger)
}

/// A race's history (`RaceOptions::history`) as the logger sees it: the
/// sample at each logger instant (a history sampled at the logger's period
/// has one exactly there; otherwise speed and distance are interpolated
/// linearly between samples), the engine state of the sample before.
pub(crate) fn log_of(r: &RaceResult, track: &Track, logger: &Logger) -> RunLog {
    let h = &r.history;
    let mut rng = StdRng::seed_from_u64(logger.seed);
    let jitter = Normal::new(0.0, logger.distance_jitter_m.max(1e-12)).expect("σ > 0");
    let mut log = RunLog::empty(true, true, 0.0);
    // An electric race's battery power, read with its own noise stream (so
    // that the speed noise of a seed is the same as an engine log's).
    let electric = r.energy_wh.is_some();
    if electric {
        log.power_w = Some(vec![]);
        log.energy_wh = Some(vec![]);
    }
    let mut power_rng = StdRng::seed_from_u64(logger.seed ^ 0x005e_ed0f_90e5);
    let (mut k, mut i) = (0, 0u64);
    let mut sensor = SpeedSensor {
        sigma_kmh: logger.speed_noise_kmh,
        rho: logger.speed_noise_rho,
        resolution_kmh: logger.display_kmh,
    }
    .start();
    loop {
        let t = logger.phase_s + i as f64 * logger.period_s;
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
        let shown = sensor.read(v, &mut rng);
        log.t_s.push(t);
        log.distance_m.push(d.max(0.0));
        log.speed_mps.push(shown / 3.6);
        log.engine.push(a.engine);
        if let Some(l) = log.lap.as_mut() {
            l.push((s / track.lap_m).floor() as u32 + 1);
        }
        if let Some(f) = log.fuel_ml.as_mut() {
            f.push(a.fuel_ml + u * (b.fuel_ml - a.fuel_ml));
        }
        if let Some(p) = log.power_w.as_mut() {
            // The power of the history sample at or before the instant: it
            // jumps at a switch, which the history records as its own row.
            let (abs, rel) = logger.power_noise;
            let sigma = abs + rel * a.power_w.abs();
            let noise: f64 = StandardNormal.sample(&mut power_rng);
            p.push((a.power_w + sigma * noise).max(0.0));
        }
        if let Some(e) = log.energy_wh.as_mut() {
            e.push(a.energy_wh + u * (b.energy_wh - a.energy_wh));
        }
    }
    log
}

/// A log as CSV in the run-log format (INTERFACE.md), with a header comment.
pub fn to_csv(log: &RunLog, comment: &str) -> String {
    csv_with(log, comment, 1)
}

/// A race's own history as a run log: one row per fixed instant and engine
/// switch (at most one row per written millisecond).
pub(crate) fn history_log_csv(r: &RaceResult) -> String {
    let mut s = String::from(
        "# SYNTHETIC: vera-rig simulate, one row per 0.5 s and per engine switch\n# provenance: synthetic\nt_s,distance_m,speed_kmh,engine,lap,fuel_ml\n",
    );
    let mut last = f64::NEG_INFINITY;
    for h in &r.history {
        let t = (h.t_s * 1e3).round() / 1e3;
        if t <= last {
            continue;
        }
        last = t;
        s.push_str(&format!(
            "{:.3},{:.3},{:.4},{},{},{:.6}\n",
            t, h.distance_m, h.speed_kmh, h.engine as u8, h.lap, h.fuel_ml
        ));
    }
    s
}

/// An electric car's race history as a run log (INTERFACE.md, "Battery-electric
/// cars"): `power_w`, `throttle_pct` and `energy_wh` in place of `engine` and
/// `fuel_ml`; one row per history sample (at most one per written
/// millisecond), or with `every_s` only the rows at its multiples (a logger's
/// instants; the switches' own rows left out).
pub(crate) fn electric_log_csv(r: &RaceResult, comment: &str, every_s: Option<f64>) -> String {
    let mut s = crate::io::comment_lines(comment);
    s.push_str("t_s,distance_m,speed_kmh,throttle_pct,lap,power_w,energy_wh\n");
    let mut last = f64::NEG_INFINITY;
    for h in &r.history {
        if let Some(every) = every_s {
            let k = h.t_s / every;
            if (k - k.round()).abs() > 1e-6 {
                continue;
            }
        }
        let t = (h.t_s * 1e3).round() / 1e3;
        if t <= last {
            continue;
        }
        last = t;
        s.push_str(&format!(
            "{:.3},{:.3},{:.4},{:.1},{},{:.3},{:.6}\n",
            t, h.distance_m, h.speed_kmh, h.throttle_pct, h.lap, h.power_w, h.energy_wh
        ));
    }
    s
}

/// As [`to_csv`], speeds with `speed_decimals` decimals (km/h).
pub(crate) fn csv_with(log: &RunLog, comment: &str, speed_decimals: usize) -> String {
    let mut s = crate::io::comment_lines(comment);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantised_sensor_shows_steps() {
        let mut s = SpeedSensor::quantised(0.5).start();
        let mut rng = StdRng::seed_from_u64(1);
        assert_eq!(s.read(30.26, &mut rng), 30.5);
        assert_eq!(s.read(30.24, &mut rng), 30.0);
    }
}

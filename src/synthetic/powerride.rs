//! SYNTHETIC logs with measured drive power, for `roadload`'s tests and
//! power study, written apart from the estimator: its own statement of the
//! law (Newton's second law in force form, not the estimator's energy form),
//! its own integrator (semi-implicit Euler at 10 ms, not RK4 at the
//! samples), a driver who holds target speeds with a proportional
//! controller and coasts between them, and a power meter that reports the
//! mean power of the second before each sample (the estimator interpolates
//! linearly between samples). Two exports: a tidy CSV with a header, and an
//! electric car's headerless logger export with its quirks.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// The truth of a synthetic ride.
#[derive(Debug, Clone, Copy)]
pub struct RideTruth {
    pub mass_kg: f64,
    pub rotating_kg: f64,
    pub air_density: f64,
    pub rolling_resistance: f64,
    /// Drag area of each configuration, m² (a ride uses one).
    pub drag_area_m2: f64,
    pub efficiency: f64,
}

impl RideTruth {
    /// The rider of the tests, the bench and the power study (SYNTHETIC):
    /// 80 kg, 1.5 kg rotating, ρ 1.2, C_rr 0.005, CdA 0.30 m², η 0.97.
    pub const STUDY: RideTruth = RideTruth {
        mass_kg: 80.0,
        rotating_kg: 1.5,
        air_density: 1.2,
        rolling_resistance: 0.005,
        drag_area_m2: 0.30,
        efficiency: 0.97,
    };
}

/// One stretch of a ride: hold `speed_mps` for `seconds` (0: coast).
#[derive(Debug, Clone, Copy)]
pub struct Stretch {
    pub speed_mps: f64,
    pub seconds: f64,
    pub coast: bool,
}

/// Noise of the logger: speed sensor (m/s), power meter (relative, per sample).
#[derive(Debug, Clone, Copy)]
pub struct Sensor {
    pub speed_sd_mps: f64,
    pub power_rel_sd: f64,
    /// The rider's power wobble around the controller's demand (W, per 0.5 s).
    pub pedal_sd_w: f64,
}

impl Sensor {
    /// The logger of the tests, the bench and the power study: speed noise
    /// 0.03 m/s, power noise 2 %, a pedalling wobble of 15 W.
    pub const STUDY: Sensor = Sensor {
        speed_sd_mps: 0.03,
        power_rel_sd: 0.02,
        pedal_sd_w: 15.0,
    };
}

/// A 1 Hz log (t_s, speed_mps, power_w, lap), one lap per stretch.
pub type Samples = Vec<(f64, f64, f64, usize)>;

/// Ride the stretches from the first one's speed; samples at 1 Hz.
pub fn ride(truth: &RideTruth, stretches: &[Stretch], sensor: &Sensor, seed: u64) -> Samples {
    let mut rng = StdRng::seed_from_u64(seed);
    let g = 9.80665;
    let dt = 0.01;
    let m_eff = truth.mass_kg + truth.rotating_kg;
    let wobble = Normal::new(0.0, sensor.pedal_sd_w.max(1e-12)).unwrap();
    let mut v = stretches[0].speed_mps;
    let mut out = Vec::new();
    let mut energy_in_second = 0.0;
    let mut extra = 0.0;
    // Steps counted as integers: a sample every 100 steps, a wobble every 50.
    let mut step = 0usize;
    for (lap, s) in stretches.iter().enumerate() {
        let steps = (s.seconds / dt).round() as usize;
        for _ in 0..steps {
            let road = truth.rolling_resistance * truth.mass_kg * g
                + 0.5 * truth.air_density * truth.drag_area_m2 * v * v;
            let power = if s.coast {
                0.0
            } else {
                if step.is_multiple_of(50) {
                    extra = wobble.sample(&mut rng);
                }
                // Hold the road load plus a correction toward the target.
                (road * v + 60.0 * (s.speed_mps - v) * v + extra).clamp(0.0, 1500.0)
            };
            let force = truth.efficiency * power / v.max(0.5) - road;
            v = (v + dt * force / m_eff).max(0.5);
            energy_in_second += power * dt;
            step += 1;
            let t = step as f64 * dt;
            if step.is_multiple_of(100) {
                let speed =
                    v + sensor.speed_sd_mps * rng.sample::<f64, _>(rand_distr::StandardNormal);
                let p = energy_in_second
                    * (1.0
                        + sensor.power_rel_sd * rng.sample::<f64, _>(rand_distr::StandardNormal));
                out.push((t.round(), speed.max(0.0), p.max(0.0), lap + 1));
                energy_in_second = 0.0;
            }
        }
    }
    out
}

/// The stretches of a test at several speeds with coasting between them:
/// `speeds` held for `hold_s` each, each followed by a `coast_s` coast.
pub fn protocol(speeds: &[f64], hold_s: f64, coast_s: f64) -> Vec<Stretch> {
    let mut s = Vec::new();
    for &v in speeds {
        s.push(Stretch {
            speed_mps: v,
            seconds: hold_s,
            coast: false,
        });
        if coast_s > 0.0 {
            s.push(Stretch {
                speed_mps: v,
                seconds: coast_s,
                coast: true,
            });
        }
    }
    s
}

/// The tidy export: `t_s,speed_kmh,power_w,lap`, headed SYNTHETIC.
pub fn tidy_csv(samples: &Samples, note: &str) -> String {
    let mut s = format!("# SYNTHETIC power log ({note}); not a measurement\n# provenance: synthetic\nt_s,speed_kmh,power_w,lap\n");
    for (t, v, p, lap) in samples {
        s.push_str(&format!("{t:.1},{:.3},{p:.1},{lap}\n", v * 3.6));
    }
    s
}

/// What the quirky export did, to compare with the reader's summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Quirks {
    pub rows: usize,
    pub fixes: usize,
    pub sessions: usize,
    pub stalls: usize,
}

/// The columns of the electric car's export, as `--columns` names them.
pub const QUIRKY_COLUMNS: &str =
    "time_iso,lat_deg,lon_deg,speed_kmh,-,throttle_pct,current_ma,voltage_v,power_w,energy_wh,distance_km,clock_ms";

/// The electric car's logger (SYNTHETIC, after `../shared/real/README.md`):
/// no header, rows every ~102 ms repeating a 1 Hz GPS fix, power changing
/// every other row, receive times in bursts, a second session with the
/// clock, energy and distance reset after a minutes-long gap, GPS stalls of
/// 2 s while moving (every `stall_every` fixes; 0: none), a constant voltage.
pub fn quirky_export(sessions: &[Samples], stall_every: usize, seed: u64) -> (String, Quirks) {
    let mut rng = StdRng::seed_from_u64(seed ^ 0x51ed);
    let mut out = String::new();
    let mut q = Quirks {
        rows: 0,
        fixes: 0,
        sessions: sessions.len(),
        stalls: 0,
    };
    let mut receive = 1_684_000_000.0; // 2023-05-13
    let mut pending: Vec<String> = Vec::new();
    let flush = |pending: &mut Vec<String>, out: &mut String, stamp: &str| {
        for row in pending.drain(..) {
            out.push_str(&row.replace("{T}", stamp));
            out.push('\n');
        }
    };
    for samples in sessions {
        let (mut energy_wh, mut dist_km) = (0.0, 0.0);
        let mut shown = (0.0, String::new());
        for (k, &(t, v, p, _)) in samples.iter().enumerate() {
            // A stalled fix repeats the previous one exactly, while the car moves on.
            let stalled =
                stall_every > 0 && k > 0 && k.is_multiple_of(stall_every) && k + 2 < samples.len();
            if stalled {
                q.stalls += 1;
            } else {
                q.fixes += 1;
                shown = (v, format!("{:.7}", 57.7 + dist_km * 1e-2));
            }
            for r in 0..10 {
                let clock_ms = (t * 1000.0 + r as f64 * 102.0).round();
                // The current is read every other row.
                let pw = if (r / 2) % 2 == 0 { p * 0.98 } else { p * 1.02 };
                energy_wh += pw * 0.102 / 3600.0;
                dist_km += v * 0.102 / 1000.0;
                pending.push(format!(
                    "{{T}},{},11.9700000,{:.2},1,{:.0},{:.0},54.00,{pw:.1},{energy_wh:.4},{:.4},{clock_ms:.0}",
                    shown.1,
                    shown.0 * 3.6,
                    if p > 0.0 { 60.0 } else { 0.0 },
                    pw / 54.0 * 1000.0,
                    dist_km
                ));
                q.rows += 1;
                // The paddock PC writes what the radio delivered, in bursts.
                if rng.gen_bool(0.25) || pending.len() >= 20 {
                    flush(&mut pending, &mut out, &iso(receive));
                }
                receive += 0.102;
            }
        }
        flush(&mut pending, &mut out, &iso(receive));
        receive += 300.0;
    }
    (out, q)
}

/// ISO 8601 UTC of seconds since 1970 (civil date by Hinnant's algorithm).
pub(crate) fn iso(t: f64) -> String {
    let days = (t / 86400.0).floor() as i64;
    let secs = t - days as f64 * 86400.0;
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let h = (secs / 3600.0).floor();
    let mi = ((secs - h * 3600.0) / 60.0).floor();
    let s = secs - h * 3600.0 - mi * 60.0;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{s:06.3}Z",
        h as i64, mi as i64
    )
}

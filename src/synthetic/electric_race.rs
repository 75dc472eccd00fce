//! SYNTHETIC electric race logs written apart from the diagnosis (issue 26,
//! item 5): the drive in its own statement and its own integrator, with what
//! a real electric car's log shows and the simulator's races leave out.
//!
//! - **Its own integrator**: semi-implicit Euler at 10 ms (v ← v + a·h, then
//!   s ← s + v·h), not the simulator's RK4 with exact events.
//! - **Its own motor law**, stated here: the controller sets a current
//!   target u·I_max, held to what the pack can push through the winding,
//!   (V₀ − k·ω)/(R_b + R_m); the motor gives T = k·I less a friction torque
//!   T_f (the freewheel lets go below it), through the gear i and the
//!   transmission η to the wheel of radius r: F = (k·I − T_f)·i·η/r, with
//!   ω = v·i/(r·(1 − slip_rear)). The pack delivers the controller's input
//!   (R_m·I² + k·ω·I)/η_c and the idle draw at its terminals; the logger
//!   reads V₀·I_b with I_b from V₀·I_b − R_b·I_b² = P_t.
//! - **A controller ramp**: after a release the current decays as
//!   e^{−t/τ} with τ = [`RAMP_TAU_S`] (to 5 % in about 2 s, as the real
//!   log in `../shared/real/README.md` decays), cut to 0 below 1 % of I_max.
//! - **A driver who varies the throttle**: every pulse of the band at its own
//!   throttle, drawn uniformly in [`THROTTLE_RANGE`].
//! - The road is the simulator's own clean model with the hidden effect in
//!   the car's extensions (`Car::instant` with the drive off: rolling,
//!   air, grade, cornering and every extension), because that model is the
//!   hypothesis a diagnosis tests; only the drive, the driver, the ramp and
//!   the integration are this file's.
//! - The logger: [`super::Logger`]'s speed noise, distance jitter and drift,
//!   its power noise, at 1 Hz from t = 0; the cumulative energy to
//!   [`ENERGY_RESOLUTION_WH`].

use super::Logger;
use crate::io::measurements::RunLog;
use crate::sim::race::Car;
use crate::sim::track::Track;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal, StandardNormal};

/// The controller's current decay after a release, s.
pub const RAMP_TAU_S: f64 = 0.7;
/// The range of the throttle of each pulse, 0–1.
pub const THROTTLE_RANGE: (f64, f64) = (0.5, 1.0);
/// The integrator's step, s.
const H_S: f64 = 0.01;
/// The logger's cumulative energy resolution, Wh (assumed: 3.6 J).
pub const ENERGY_RESOLUTION_WH: f64 = 0.001;

/// What the driver and the controller do in a generated race.
#[derive(Debug, Clone, Copy)]
pub struct Driving {
    /// Start a pulse below this speed, km/h.
    pub on_kmh: f64,
    /// End it at this speed, km/h.
    pub off_kmh: f64,
    /// Each pulse's throttle is drawn in this range (equal ends: one throttle).
    pub throttle: (f64, f64),
    /// The ramp's time constant after a release, s (0: the current stops at once).
    pub ramp_tau_s: f64,
}

impl Driving {
    /// The band 26–36 km/h, the throttle per pulse in [`THROTTLE_RANGE`], the ramp [`RAMP_TAU_S`].
    pub const STUDY: Driving = Driving {
        on_kmh: 26.0,
        off_kmh: 36.0,
        throttle: THROTTLE_RANGE,
        ramp_tau_s: RAMP_TAU_S,
    };
}

/// The electric drive's state at one instant: the motor current, A, the
/// force at the wheel, N, and the battery's chemical power, W.
fn drive(car: &Car, v: f64, current_a: f64) -> (f64, f64, f64) {
    let e = car.electric().expect("an electric car");
    let veh = &car.vehicle;
    let omega = v.max(0.0) * veh.gear_ratio / (veh.wheel_radius_m * (1.0 - veh.slip_rear));
    let emf = e.torque_constant * omega;
    let limit = ((e.battery_voltage_v - emf) / (e.battery_resistance_ohm + e.motor_resistance_ohm))
        .max(0.0);
    let i = current_a.min(limit).max(0.0);
    let torque = (e.torque_constant * i - e.friction_torque_nm).max(0.0);
    let eta = veh.ext.drivetrain.unwrap_or(veh.transmission_efficiency);
    let force = torque * veh.gear_ratio * eta / veh.wheel_radius_m;
    let controller_in = (e.motor_resistance_ohm * i * i + emf * i) / e.controller_efficiency;
    let terminal = controller_in + e.idle_power_w;
    // V₀·I_b − R_b·I_b² = P_t, the smaller root.
    let (v0, rb) = (e.battery_voltage_v, e.battery_resistance_ohm);
    let ib = if rb > 0.0 {
        (v0 - (v0 * v0 - 4.0 * rb * terminal).max(0.0).sqrt()) / (2.0 * rb)
    } else {
        terminal / v0
    };
    (i, force, v0 * ib)
}

/// Race `laps` laps of `track` with the electric `car` (the hidden effect in
/// its extensions) as [`Driving`] says, and log it with `logger` at its
/// period from t = 0 (its phase is not used). The run log carries the
/// logged power (`RunLog::power_w`) and the drive on where the throttle is
/// open.
pub fn electric_race_log(
    car: &Car,
    track: &Track,
    laps: u32,
    driving: &Driving,
    logger: &Logger,
) -> RunLog {
    let e = *car.electric().expect("an electric car");
    let mut rng = StdRng::seed_from_u64(logger.seed);
    let mut driver_rng = StdRng::seed_from_u64(logger.seed ^ 0xd7_1e5);
    let mut power_rng = StdRng::seed_from_u64(logger.seed ^ 0x005e_ed0f_90e5);
    let jitter = Normal::new(0.0, logger.distance_jitter_m.max(1e-12)).expect("σ > 0");
    let mut sensor = super::SpeedSensor {
        sigma_kmh: logger.speed_noise_kmh,
        rho: logger.speed_noise_rho,
        resolution_kmh: logger.display_kmh,
    }
    .start();
    let finish = laps as f64 * track.lap_m;
    let mut log = RunLog::empty(true, false, 0.0);
    log.power_w = Some(vec![]);
    log.energy_wh = Some(vec![]);
    let mut energy_j = 0.0;
    let (mut t, mut s, mut v, mut a_prev) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut hint = 0usize;
    let draw = |rng: &mut StdRng| {
        let (lo, hi) = driving.throttle;
        if hi > lo {
            rng.gen_range(lo..hi)
        } else {
            lo
        }
    };
    let (mut on, mut throttle, mut current) = (true, draw(&mut driver_rng), 0.0f64);
    let steps_per_sample = (logger.period_s / H_S).round().max(1.0) as u64;
    let mut step = 0u64;
    loop {
        // The controller: the target while the throttle is open, the ramp after.
        if on {
            current = throttle * e.current_max_a;
        } else if driving.ramp_tau_s > 0.0 {
            current *= (-H_S / driving.ramp_tau_s).exp();
            if current < 0.01 * e.current_max_a {
                current = 0.0;
            }
        } else {
            current = 0.0;
        }
        let (i, force, power) = drive(car, v, current);
        // What flows (the pack may hold it below the target) is where a ramp starts.
        current = i;
        if step.is_multiple_of(steps_per_sample) {
            let mut d = s * (1.0 + logger.distance_drift);
            if logger.distance_jitter_m > 0.0 {
                d += jitter.sample(&mut rng);
            }
            if let Some(&prev) = log.distance_m.last() {
                d = d.max(prev);
            }
            let shown = sensor.read(v * 3.6, &mut rng);
            log.t_s.push(t);
            log.distance_m.push(d.max(0.0));
            log.speed_mps.push(shown / 3.6);
            log.engine.push(on);
            if let Some(l) = log.lap.as_mut() {
                l.push((s / track.lap_m).floor() as u32 + 1);
            }
            let (abs, rel) = logger.power_noise;
            let z: f64 = StandardNormal.sample(&mut power_rng);
            if let Some(p) = log.power_w.as_mut() {
                p.push((power + (abs + rel * power) * z).max(0.0));
            }
            if let Some(wh) = log.energy_wh.as_mut() {
                let read = (energy_j / crate::units::J_PER_WH / ENERGY_RESOLUTION_WH).round();
                wh.push(read * ENERGY_RESOLUTION_WH);
            }
        }
        if s >= finish {
            break;
        }
        let road = car.instant(track, &mut hint, s, v, false, 1e3, a_prev);
        let a = road.accel_mps2 + force / road.mass_eff_kg;
        let a = if v <= 0.0 { a.max(0.0) } else { a };
        energy_j += power * H_S;
        v = (v + a * H_S).max(0.0);
        s += v * H_S;
        t += H_S;
        a_prev = a;
        step += 1;
        // The driver: on below the band, off at its top, a new throttle per pulse.
        if on && v * 3.6 >= driving.off_kmh {
            on = false;
        } else if !on && v * 3.6 < driving.on_kmh {
            on = true;
            throttle = draw(&mut driver_rng);
        }
    }
    log
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (Car, Track) {
        let sheet = crate::sim::keys::template_sheet(crate::sim::PowertrainKind::Electric);
        let car = crate::sim::car_from_sheet(&sheet, "electric template").unwrap();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let track = crate::io::read_track(&root.join("data/tracks/nogaro.csv")).unwrap();
        (car, track)
    }

    #[test]
    fn the_drive_by_hand() {
        // The template's constants at 7 m/s with 10 A: the force and the power
        // from the statement above, computed by hand from the car's own numbers.
        let (car, _) = setup();
        let e = *car.electric().unwrap();
        let veh = &car.vehicle;
        let (i, f, p) = drive(&car, 7.0, 10.0);
        let w = 7.0 * veh.gear_ratio / (veh.wheel_radius_m * (1.0 - veh.slip_rear));
        let emf = e.torque_constant * w;
        assert!(
            emf < e.battery_voltage_v - 10.0 * (e.battery_resistance_ohm + e.motor_resistance_ohm)
        );
        assert_eq!(i, 10.0);
        let t = e.torque_constant * 10.0 - e.friction_torque_nm;
        let want_f = t * veh.gear_ratio * veh.transmission_efficiency / veh.wheel_radius_m;
        assert!((f / want_f - 1.0).abs() < 1e-12);
        let pt = (e.motor_resistance_ohm * 100.0 + emf * 10.0) / e.controller_efficiency
            + e.idle_power_w;
        let ib = p / e.battery_voltage_v;
        assert!((e.battery_voltage_v * ib - e.battery_resistance_ohm * ib * ib - pt).abs() < 1e-9);
        // The simulator's drive agrees (the same physics, stated twice).
        let sim = crate::sim::electric::Electric {
            throttle: 10.0 / e.current_max_a,
            ..e
        }
        .state(car.motor_radps(7.0), true);
        assert!((sim.battery_w / p - 1.0).abs() < 1e-9);
        // Above the no-load speed: no current, no force, the idle draw.
        let (i, f, p) = drive(&car, 200.0, 10.0);
        assert_eq!((i, f), (0.0, 0.0));
        assert!(p >= e.idle_power_w && p < e.idle_power_w * 1.01);
    }

    #[test]
    fn a_generated_race_pulses_at_varying_throttles_and_ramps_after_each_release() {
        let (car, track) = setup();
        let log = electric_race_log(&car, &track, 2, &Driving::STUDY, &Logger::exact(1.0));
        let power = log.power_w.as_ref().unwrap();
        let n = log.t_s.len();
        assert!(n > 100 && log.distance_m[n - 1] >= 2.0 * track.lap_m * 0.999);
        // The band is held: the drive is on only below its top (downhill
        // glides may run faster), and it reaches the top.
        let driving_max = (0..n)
            .filter(|&k| log.engine[k])
            .map(|k| log.speed_mps[k] * 3.6)
            .fold(0.0f64, f64::max);
        assert!(driving_max < 36.0 && driving_max > 34.0, "{driving_max}");
        // After each release the first sample draws more than twice the
        // idle, the fifth only the idle.
        let idle = car.electric().unwrap().idle_power_w;
        let mut releases = 0;
        for k in 1..n - 5 {
            if log.engine[k - 1] && !log.engine[k] {
                releases += 1;
                assert!(power[k] > 2.0 * idle, "{k}: {}", power[k]);
                // 20 A · e^{−t/0.7 s} falls below the 0.2 A cut within 3.3 s.
                assert!(power[k + 5] < 1.01 * idle, "{k}: {}", power[k + 5]);
            }
        }
        assert!(releases >= 3, "{releases}");
        // The pulses' throttles differ: the power at the first sample of each pulse varies.
        let starts: Vec<f64> = (1..n)
            .filter(|&k| log.engine[k] && !log.engine[k - 1])
            .map(|k| power[k])
            .collect();
        let spread = starts.iter().fold(0.0f64, |a, &b| a.max(b))
            - starts.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(spread > 50.0, "{starts:?}");
    }
}

#[cfg(test)]
mod ramp {
    use super::*;

    /// km/kWh of a generated race: the logged distance over the logged energy.
    fn km_per_kwh(log: &RunLog) -> f64 {
        let n = log.t_s.len();
        let wh = log.energy_wh.as_ref().unwrap();
        log.distance_m[n - 1] / wh[n - 1]
    }

    #[test]
    fn the_controller_ramp_changes_a_race_by_a_fraction_of_a_percent() {
        // Why the simulator's races release at once (README, "Your own electric
        // car"): the ramp's energy still drives the car through the same
        // drive, so a race with it differs little from one without.
        let sheet = crate::sim::keys::template_sheet(crate::sim::PowertrainKind::Electric);
        let car = crate::sim::car_from_sheet(&sheet, "electric template").unwrap();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for name in ["lausitz", "nogaro"] {
            let track =
                crate::io::read_track(&root.join(format!("data/tracks/{name}.csv"))).unwrap();
            let at = |tau: f64| {
                let d = Driving {
                    throttle: (0.7, 0.7),
                    ramp_tau_s: tau,
                    ..Driving::STUDY
                };
                km_per_kwh(&electric_race_log(&car, &track, 7, &d, &Logger::exact(1.0)))
            };
            let (instant, ramped) = (at(0.0), at(RAMP_TAU_S));
            let change = ramped / instant - 1.0;
            eprintln!("{name}: {instant:.2} km/kWh released at once, {ramped:.2} with a {RAMP_TAU_S} s ramp ({:+.3} %)", change * 100.0);
            assert!(change.abs() < 0.01, "{name}: {change}");
        }
    }
}

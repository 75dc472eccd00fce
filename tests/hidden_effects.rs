//! Tests that hide an effect: synthetic traces from known parameters with
//! realistic sampling and noise, generated here (the program is never told
//! what a data set hides). Over many seeds the diagnosis must name the hidden
//! effect with an interval that covers the truth in ≥ 90 % of seeds, must
//! find nothing in clean data in ≥ 95 % of seeds, and must end in
//! `undecidable` when two candidates are collinear.

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use vera_rig::diagnose::{diagnose, Outcome};
use vera_rig::diagnosis::Effect;
use vera_rig::io::measurements::TraceRun;
use vera_rig::rig::spindown::SpinData;

/// Bicycle computer: 1 Hz, 0.05 km/h noise, 0.1 km/h display.
fn bicycle_computer(v_kmh: f64, rng: &mut StdRng) -> f64 {
    let noise = Normal::new(0.0, 0.05).unwrap();
    ((v_kmh + noise.sample(rng)) * 10.0).round() / 10.0
}

/// A filtering sensor: AR(1) noise of lag-1 correlation `rho` and marginal
/// σ `sigma_kmh` between 1 Hz samples, shown to 0.1 km/h.
struct Ar1Sensor {
    rho: f64,
    sigma_kmh: f64,
    e: Option<f64>,
}

impl Ar1Sensor {
    fn read(&mut self, v_kmh: f64, rng: &mut StdRng) -> f64 {
        let z = Normal::new(0.0, self.sigma_kmh).unwrap().sample(rng);
        let e = match self.e {
            None => z,
            Some(prev) => self.rho * prev + (1.0 - self.rho * self.rho).sqrt() * z,
        };
        self.e = Some(e);
        ((v_kmh + e) * 10.0).round() / 10.0
    }
}

/// Spin-down runs by a fine explicit midpoint integration (not the library's RK4).
fn spin_runs(seed: u64, b: f64, c: f64, linear: f64, n_runs: usize) -> SpinData {
    spin_runs_with(seed, b, c, linear, n_runs, None)
}

/// As [`spin_runs`], read by `sensor` (`None`: the bicycle computer, white noise).
fn spin_runs_with(
    seed: u64,
    b: f64,
    c: f64,
    linear: f64,
    n_runs: usize,
    sensor: Option<(f64, f64)>,
) -> SpinData {
    let (inertia, radius) = (0.0404, 0.236);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut runs = Vec::new();
    for k in 0..n_runs {
        let mut ar1 = sensor.map(|(rho, sigma_kmh)| Ar1Sensor {
            rho,
            sigma_kmh,
            e: None,
        });
        let mut w = (45.0 + k as f64 * 0.3) / 3.6 / radius;
        let (mut t, h) = (0.0, 1e-3);
        let (mut t_s, mut value) = (vec![], vec![]);
        let mut next = 0.0;
        loop {
            if t >= next - 1e-9 {
                let v = match ar1.as_mut() {
                    Some(sensor) => sensor.read(w * radius * 3.6, &mut rng),
                    None => bicycle_computer(w * radius * 3.6, &mut rng),
                };
                if v < 12.0 {
                    break;
                }
                t_s.push(next);
                value.push(v / 3.6 / radius);
                next += 1.0;
            }
            let f = |w: f64| -(b + c * w * w + linear * w) / inertia;
            let wm = w + 0.5 * h * f(w);
            w += h * f(wm);
            t += h;
        }
        runs.push(TraceRun {
            run: (k + 1).to_string(),
            direction: None,
            t_s,
            value,
            lines: vec![],
        });
    }
    SpinData {
        runs,
        inertia_kgm2: inertia,
    }
}

fn found(out: &Outcome, e: Effect) -> Option<(f64, [f64; 2])> {
    out.diagnosis
        .effects
        .iter()
        .find(|x| x.effect == e)
        .map(|x| (x.value, x.ci95.unwrap()))
}

#[test]
fn spindown_clean_data_names_nothing() {
    let seeds = 100;
    let mut false_hits = 0;
    for seed in 0..seeds {
        let data = spin_runs(seed, 0.00053, 1.54e-5, 0.0, 4);
        let out = diagnose(&data, None).unwrap();
        false_hits += !out.diagnosis.effects.is_empty() as usize;
    }
    assert!(
        false_hits as f64 <= 0.05 * seeds as f64,
        "{false_hits} false effects in {seeds} seeds"
    );
}

#[test]
fn spindown_correlated_noise_names_nothing_and_finds_a_viscous_moment() {
    // A filtering bicycle computer: AR(1) ρ = 0.8, marginal 0.1 km/h (issue
    // 18's case: white-noise tests named an effect in 5 of 20 clean seeds).
    // 60 seeds each; the bounds are binomial: with a true false rate of 5 %,
    // P(≥ 7 of 60) ≈ 5 %; with a true naming rate of 90 %, P(≤ 48 of 60) ≈ 5 %;
    // with a true coverage of 90 %, P(under 80 % of ~55) ≈ 1 %.
    let seeds = 60;
    let mut false_hits = 0;
    for seed in 0..seeds {
        let data = spin_runs_with(5000 + seed, 0.00053, 1.54e-5, 0.0, 4, Some((0.8, 0.1)));
        let out = diagnose(&data, None).unwrap();
        assert_eq!(
            out.diagnosis.noise.as_ref().unwrap().model,
            "ar1",
            "seed {seed}"
        );
        false_hits += !out.diagnosis.effects.is_empty() as usize;
    }
    let b_true = 1.5e-4;
    let (mut named, mut covered) = (0, 0);
    for seed in 0..seeds {
        let data = spin_runs_with(
            6000 + seed,
            0.00053,
            1.54e-5 - b_true / 35.0,
            b_true,
            4,
            Some((0.8, 0.1)),
        );
        let out = diagnose(&data, None).unwrap();
        if let Some((_, ci)) = found(&out, Effect::SpeedLinear) {
            named += 1;
            covered += (ci[0] <= b_true && b_true <= ci[1]) as usize;
        }
    }
    eprintln!(
        "spin-down AR(1): false {false_hits}/{seeds}; b named {named}/{seeds}, covered {covered}"
    );
    assert!(false_hits < 7, "{false_hits} false in {seeds}");
    assert!(named > 48, "named {named}/{seeds}");
    assert!(
        covered as f64 >= 0.8 * named as f64,
        "covered {covered}/{named}"
    );
}

#[test]
fn spindown_hidden_speed_linear_is_found() {
    // A viscous moment b·ω of 1.5e-4 N m s: 0.005 N m at 35 rad/s, a quarter of
    // the total there, as a spoke-drag or grease-shear term might be.
    let b_true = 1.5e-4;
    let seeds: u64 = std::env::var("SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let (mut named, mut covered) = (0, 0);
    for seed in 0..seeds {
        let data = spin_runs(1000 + seed, 0.00053, 1.54e-5 - 1.5e-4 / 35.0, b_true, 4);
        let out = diagnose(&data, None).unwrap();
        if let Some((_, ci)) = found(&out, Effect::SpeedLinear) {
            named += 1;
            covered += (ci[0] <= b_true && b_true <= ci[1]) as usize;
            assert!(out.diagnosis.heldout.extended_rmse <= out.diagnosis.heldout.baseline_rmse);
        }
    }
    eprintln!("spin-down speed-linear: named {named}/{seeds}, covered {covered}");
    assert!(
        named as f64 >= 0.9 * seeds as f64,
        "named in {named}/{seeds}"
    );
    assert!(
        covered as f64 >= 0.9 * named as f64,
        "covered in {covered}/{named}"
    );
}

mod coastdown {
    use super::*;
    use vera_rig::rig::coastdown::{CoastData, Vehicle};

    pub struct Truth {
        pub f_r: f64,
        pub cd: f64,
        pub f1: f64,
        pub wind: f64,
        pub grade: f64,
        /// The part of `cd` that sees the wind (the shell); 0: all of it. The
        /// rest (the wheels' rotation drag) sees the road speed.
        pub shell_cd: f64,
    }

    pub const CLEAN: Truth = Truth {
        f_r: 0.0030,
        cd: 0.126,
        f1: 0.0,
        wind: 0.0,
        grade: 0.0,
        shell_cd: 0.0,
    };

    /// Coast-downs with a fine midpoint integration, GPS-like 1 Hz, 0.1 km/h.
    /// `directions` gives each run's way along the straight.
    pub fn runs(seed: u64, t: &Truth, directions: &[f64]) -> CoastData {
        runs_with(seed, t, directions, None)
    }

    /// As [`runs`], read by an AR(1) sensor `(ρ, σ km/h)` instead of the white one.
    pub fn runs_with(
        seed: u64,
        t: &Truth,
        directions: &[f64],
        sensor: Option<(f64, f64)>,
    ) -> CoastData {
        let veh = Vehicle::new(80.6, 0.0404, 0.236, 3.0, 0.32, 1.2);
        let mut rng = StdRng::seed_from_u64(seed);
        let mut runs = Vec::new();
        for (k, &d) in directions.iter().enumerate() {
            let mut ar1 = sensor.map(|(rho, sigma_kmh)| super::Ar1Sensor {
                rho,
                sigma_kmh,
                e: None,
            });
            let force = |v: f64| {
                let air = v + t.wind * d;
                let drag = if t.shell_cd > 0.0 {
                    t.shell_cd * air * air.abs() + (t.cd - t.shell_cd) * v * v
                } else {
                    t.cd * air * air.abs()
                };
                (t.f_r + t.f1 * v) * veh.mass_kg * veh.g_mps2
                    + 0.5 * veh.air_density * drag * veh.frontal_area_m2
                    + veh.mass_kg * veh.g_mps2 * t.grade * d
            };
            // From about 48 km/h down to 12 km/h: the span the report proposes (C.2).
            let mut v = (48.0 + 0.5 * k as f64) / 3.6;
            let (mut time, h, mut next) = (0.0, 2e-3, 0.0);
            let (mut t_s, mut value) = (vec![], vec![]);
            loop {
                if time >= next - 1e-9 {
                    let shown = match ar1.as_mut() {
                        Some(sensor) => sensor.read(v * 3.6, &mut rng),
                        None => bicycle_computer(v * 3.6, &mut rng),
                    };
                    if shown < 12.0 {
                        break;
                    }
                    t_s.push(next);
                    value.push(shown / 3.6);
                    next += 1.0;
                }
                let vm = v - 0.5 * h * force(v) / veh.mass_effective_kg;
                v -= h * force(vm) / veh.mass_effective_kg;
                time += h;
            }
            runs.push(TraceRun {
                run: (k + 1).to_string(),
                direction: Some(d),
                t_s,
                value,
                lines: vec![],
            });
        }
        CoastData { runs, vehicle: veh }
    }
}

const BOTH_WAYS: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

/// Run the coast-down diagnosis over seeds; count how often `effect` is named
/// and how often its interval covers `truth`; every named set must be `expect`.
fn coast_study(
    t: &coastdown::Truth,
    seeds: u64,
    base: u64,
    effect: Effect,
    truth: f64,
) -> (usize, usize) {
    let (mut named, mut covered) = (0, 0);
    for seed in 0..seeds {
        let data = coastdown::runs(base + seed, t, &BOTH_WAYS);
        let out = diagnose(&data, None).unwrap();
        if let Some((_, ci)) = found(&out, effect) {
            named += 1;
            covered += (ci[0] <= truth && truth <= ci[1]) as usize;
        }
    }
    (named, covered)
}

#[test]
fn coastdown_clean_data_names_nothing() {
    let seeds = 60;
    let mut false_hits = 0;
    for seed in 0..seeds {
        let data = coastdown::runs(seed, &coastdown::CLEAN, &BOTH_WAYS);
        let out = diagnose(&data, None).unwrap();
        false_hits +=
            !(out.diagnosis.effects.is_empty() && out.diagnosis.undecidable.is_empty()) as usize;
    }
    assert!(
        false_hits as f64 <= 0.05 * seeds as f64,
        "{false_hits} false effects in {seeds} seeds"
    );
}

#[test]
fn coastdown_correlated_noise_names_nothing_and_finds_a_wind() {
    // AR(1) ρ = 0.8, marginal 0.15 km/h (issue 18: white-noise tests named an
    // effect in 3 of 12 clean seeds and held a 1 m/s wind in 5 of 12). 40
    // seeds each; binomial bounds: a true false rate of 5 % gives ≥ 5 of 40
    // with P ≈ 5 %; a true naming rate of 90 %, ≤ 31 of 40 with P ≈ 4 %.
    let seeds = 40;
    let mut false_hits = 0;
    for seed in 0..seeds {
        let data = coastdown::runs_with(
            7000 + seed,
            &coastdown::CLEAN,
            &BOTH_WAYS,
            Some((0.8, 0.15)),
        );
        let out = diagnose(&data, None).unwrap();
        false_hits +=
            !(out.diagnosis.effects.is_empty() && out.diagnosis.undecidable.is_empty()) as usize;
    }
    let t = coastdown::Truth {
        wind: 1.0,
        ..coastdown::CLEAN
    };
    let (mut named, mut covered) = (0, 0);
    for seed in 0..seeds {
        let data = coastdown::runs_with(8000 + seed, &t, &BOTH_WAYS, Some((0.8, 0.15)));
        let out = diagnose(&data, None).unwrap();
        if let Some((_, ci)) = found(&out, Effect::Wind) {
            named += 1;
            covered += (ci[0] <= 1.0 && 1.0 <= ci[1]) as usize;
        }
    }
    eprintln!("coast-down AR(1): false {false_hits}/{seeds}; wind named {named}/{seeds}, covered {covered}");
    assert!(false_hits < 5, "{false_hits} false in {seeds}");
    assert!(named > 31, "named {named}/{seeds}");
    assert!(
        covered as f64 >= 0.8 * named as f64,
        "covered {covered}/{named}"
    );
}

#[test]
fn coastdown_wind_on_the_shell_only_is_found_as_its_effective_wind() {
    // The bundled generator's case, which no test covered: the wind meets the
    // shell (C_D 0.108) but not the wheels' rotation drag (0.018). The
    // contract's `wind` acts on the whole drag, so what the data show is the
    // effective wind w·0.108/0.126 to first order (1.5 m/s → 1.286 m/s).
    // 40 seeds; with a true naming rate of 90 %, ≤ 31 of 40 has P ≈ 4 %.
    let t = coastdown::Truth {
        wind: 1.5,
        shell_cd: 0.108,
        ..coastdown::CLEAN
    };
    let w_eff = 1.5 * 0.108 / 0.126;
    let (named, covered) = coast_study(&t, 40, 9000, Effect::Wind, w_eff);
    eprintln!("coast-down shell-only wind: named {named}/40, effective wind covered {covered}");
    assert!(named > 31, "named {named}/40");
    assert!(
        covered as f64 >= 0.8 * named as f64,
        "covered {covered}/{named}"
    );
}

#[test]
fn coastdown_hidden_wind_is_found() {
    // 1.5 m/s: a light breeze on a test day.
    let t = coastdown::Truth {
        wind: 1.5,
        ..coastdown::CLEAN
    };
    let (named, covered) = coast_study(&t, 60, 100, Effect::Wind, 1.5);
    eprintln!("coast-down wind: named {named}/60, covered {covered}");
    assert!(
        named >= 54 && covered as f64 >= 0.9 * named as f64,
        "named {named}, covered {covered}"
    );
}

#[test]
fn coastdown_hidden_grade_is_found() {
    // 0.2 % rise met by the +1 runs: 2 m over a kilometre, a typical "flat" straight.
    let t = coastdown::Truth {
        grade: 0.002,
        ..coastdown::CLEAN
    };
    let (named, covered) = coast_study(&t, 60, 200, Effect::Grade, 0.002);
    eprintln!("coast-down grade: named {named}/60, covered {covered}");
    assert!(
        named >= 54 && covered as f64 >= 0.9 * named as f64,
        "named {named}, covered {covered}"
    );
}

#[test]
fn coastdown_hidden_speed_linear_is_found() {
    // f_r rising by 0.0001 per m/s: +0.001 at 10 m/s, a third of the constant part.
    let t = coastdown::Truth {
        f1: 1e-4,
        ..coastdown::CLEAN
    };
    let (named, covered) = coast_study(&t, 60, 300, Effect::SpeedLinear, 1e-4);
    eprintln!("coast-down speed-linear: named {named}/60, covered {covered}");
    assert!(
        named >= 54 && covered as f64 >= 0.9 * named as f64,
        "named {named}, covered {covered}"
    );
}

#[test]
fn coastdown_one_way_wind_and_speed_linear_are_undecidable() {
    // All runs the same way: a head wind adds a term linear in v (and a constant),
    // exactly what a speed-linear rolling resistance adds. The data cannot tell
    // them apart, and the diagnosis must say so instead of guessing.
    let t = coastdown::Truth {
        wind: 2.0,
        ..coastdown::CLEAN
    };
    let seeds = 20;
    let mut undecided = 0;
    for seed in 0..seeds {
        let data = coastdown::runs(400 + seed, &t, &[1.0, 1.0, 1.0, 1.0]);
        let out = diagnose(&data, None).unwrap();
        let named: Vec<Effect> = out.diagnosis.effects.iter().map(|e| e.effect).collect();
        assert!(
            !named.contains(&Effect::Wind) && !named.contains(&Effect::SpeedLinear),
            "seed {seed}: guessed {named:?}"
        );
        undecided +=
            out.diagnosis.undecidable.iter().any(|u| {
                u.effects.contains(&Effect::Wind) && u.effects.contains(&Effect::SpeedLinear)
            }) as usize;
    }
    assert!(
        undecided as f64 >= 0.9 * seeds as f64,
        "undecidable in {undecided}/{seeds}"
    );
}

mod pendulum {
    use super::*;
    use vera_rig::io::rigfile::PendulumRig;
    use vera_rig::rig::pendulum_trace::{AngleRun, PendulumTraces};

    pub fn rig() -> PendulumRig {
        PendulumRig {
            wheel_radius_m: 0.236,
            cg_below_axle_m: 0.122,
            mass_kg: 39.45,
            inertia_cg_kgm2: None,
            g_mps2: 9.81,
            note: None,
        }
    }

    /// Releases at 20°, 17° and 14°, logged at 50 Hz by an encoder with 0.05° noise,
    /// integrated here by plain RK4 at 0.1 ms with the friction sign taken per step.
    pub fn traces(seed: u64, f0: f64, f1: f64) -> PendulumTraces {
        let rig = rig();
        let (m, r, h, g, i) = (
            rig.mass_kg,
            rig.wheel_radius_m,
            rig.cg_below_axle_m,
            rig.g_mps2,
            0.32,
        );
        let accel = |th: f64, w: f64| {
            let s = w.signum();
            let f = f0 + f1 * r * w.abs();
            let (sn, cs) = th.sin_cos();
            let num = -m * h * r * sn * w * w
                - m * g * h * sn
                - f * m * h * r * cs * w * w * s
                - f * m * g * r * s;
            let den = i + m * (r * r + h * h) - 2.0 * m * h * r * cs + f * m * h * r * sn * s;
            num / den
        };
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.05f64.to_radians()).unwrap();
        let mut runs = Vec::new();
        for (k, start) in [20.0f64, 17.0, 14.0].iter().enumerate() {
            let (mut th, mut w, mut t, dt) = (start.to_radians(), 0.0f64, 0.0, 1e-4);
            let (mut t_s, mut theta_rad) = (vec![], vec![]);
            let mut next = 0.0;
            while t < 12.0 {
                if t >= next - 1e-9 {
                    t_s.push(next);
                    theta_rad.push(th + noise.sample(&mut rng));
                    next += 0.02;
                }
                if w == 0.0 && th.sin().abs() <= f0 * r / h {
                    t += dt;
                    continue;
                }
                let w_dir = if w == 0.0 { -th.signum() * 1e-12 } else { w };
                let a1 = accel(th, w_dir);
                let (th2, w2) = (th + 0.5 * dt * w, w + 0.5 * dt * a1);
                let a2 = accel(th2, if w2 == 0.0 { w_dir } else { w2 });
                let (th3, w3) = (th + 0.5 * dt * w2, w + 0.5 * dt * a2);
                let a3 = accel(th3, if w3 == 0.0 { w_dir } else { w3 });
                let (th4, w4) = (th + dt * w3, w + dt * a3);
                let a4 = accel(th4, if w4 == 0.0 { w_dir } else { w4 });
                th += dt / 6.0 * (w + 2.0 * w2 + 2.0 * w3 + w4);
                w += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
                t += dt;
            }
            runs.push(AngleRun {
                test: (k + 1).to_string(),
                t_s,
                theta_rad,
            });
        }
        let inertia_start = PendulumTraces::inertia_from_crossings(&runs, &rig).unwrap();
        PendulumTraces {
            runs,
            rig,
            inertia_start,
        }
    }
}

#[test]
fn pendulum_trace_clean_data_recovers_f0_and_names_nothing() {
    let seeds = 20;
    let (mut false_hits, mut covered) = (0, 0);
    for seed in 0..seeds {
        let data = pendulum::traces(seed, 0.0024, 0.0);
        let out = diagnose(&data, None).unwrap();
        false_hits += !out.diagnosis.effects.is_empty() as usize;
        let ci = out.baseline.ci95(0);
        covered += (ci[0] <= 0.0024 && 0.0024 <= ci[1]) as usize;
    }
    eprintln!("pendulum clean: {false_hits} false, f0 covered {covered}/{seeds}");
    assert!(
        false_hits as f64 <= 0.05 * seeds as f64,
        "{false_hits} false effects in {seeds} seeds"
    );
    assert!(
        covered as f64 >= 0.9 * seeds as f64,
        "f0 covered in {covered}/{seeds}"
    );
}

#[test]
fn pendulum_trace_hidden_speed_linear_is_found() {
    // f1 = 0.002 s/m: at the 0.6 m/s peak rolling speed of a 20° swing the
    // hysteresis adds 0.0012 to f0 = 0.0020, the kind of rise the report's
    // wet tests show.
    let seeds = 20;
    let (mut named, mut covered) = (0, 0);
    for seed in 0..seeds {
        let data = pendulum::traces(500 + seed, 0.0020, 0.002);
        let out = diagnose(&data, None).unwrap();
        if let Some((_, ci)) = found(&out, Effect::SpeedLinear) {
            named += 1;
            covered += (ci[0] <= 0.002 && 0.002 <= ci[1]) as usize;
        }
    }
    eprintln!("pendulum speed-linear: named {named}/{seeds}, covered {covered}");
    assert!(
        named as f64 >= 0.9 * seeds as f64,
        "named in {named}/{seeds}"
    );
    assert!(
        covered as f64 >= 0.9 * named as f64,
        "covered in {covered}/{named}"
    );
}

//! Tests that hide an effect: synthetic traces from known parameters with
//! realistic sampling and noise, from generators that share no code with the
//! estimators (`vera_rig::synthetic::rigs`; the program is never told what a
//! data set hides). Every rate is counted over 100 seeds and asserted at the
//! issue's targets through a binomial bound at α = 1 %: clean data name
//! nothing in ≥ 95 % of seeds (pass: at most 11 of 100 false, P(> 11 | 5 %) =
//! 0.4 %), a hidden effect is named in ≥ 90 % (pass: at least 82 of 100,
//! P(< 82 | 90 %) = 0.5 %), its interval holds the truth in ≥ 90 % of the
//! named, nothing else is named beside it in ≥ 95 %. The seeds are those of
//! `examples/rig_power.rs` at `--base 0`, so the README's table is this
//! test's; `SEED_BASE=k` rotates them (bases 0, 1000000 and 2000000 were
//! run for the README).

use vera_rig::diagnose::diagnose;
use vera_rig::diagnose::Effect;
use vera_rig::synthetic::power::{fewest_at_rate, most_at_rate, study, Rates};
use vera_rig::synthetic::rigs::{
    coastdown_runs, pendulum_traces, spindown_runs, CoastTruth, PendulumTruth, SpeedSensor,
    SpinTruth,
};

const SEEDS: u64 = 100;
const ALPHA: f64 = 0.01;

fn seed_base() -> u64 {
    std::env::var("SEED_BASE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Clean data: at most the false count a 5 % rate stays within (α = 1 %).
fn assert_clean(r: &Rates, what: &str) {
    eprintln!(
        "{what}: {} of {} false, median ρ {:.2}",
        r.named, r.seeds, r.rho_median
    );
    let most = most_at_rate(r.seeds, 0.05, ALPHA);
    assert!(
        r.named <= most,
        "{what}: {} of {} false (bound {most})",
        r.named,
        r.seeds
    );
}

/// A hidden effect: named at a 90 % rate, held at 90 % of the named, and
/// nothing beside it at a 5 % rate (each through its binomial bound).
fn assert_found(r: &Rates, what: &str) {
    eprintln!(
        "{what}: named {} of {}, held {}, other {}",
        r.named, r.seeds, r.covered, r.other
    );
    let fewest = fewest_at_rate(r.seeds, 0.90, ALPHA);
    assert!(
        r.named >= fewest,
        "{what}: named {} of {} (bound {fewest})",
        r.named,
        r.seeds
    );
    let held = fewest_at_rate(r.named, 0.90, ALPHA);
    assert!(
        r.covered >= held,
        "{what}: held {} of {} (bound {held})",
        r.covered,
        r.named
    );
    let most = most_at_rate(r.seeds, 0.05, ALPHA);
    assert!(
        r.other <= most,
        "{what}: another effect in {} (bound {most})",
        r.other
    );
}

/// A viscous moment b·ω of 1.5e-4 N m s: 0.005 N m at 35 rad/s, a quarter of
/// the total there, as a spoke-drag or grease-shear term might be (the wheel
/// aero lowered by b/35 so the total at 35 rad/s is unchanged).
fn spindown_study(sensor: SpeedSensor, what: &str) {
    let base = seed_base();
    let clean = spindown_clean(sensor);
    assert_clean(&clean, &format!("spin-down {what} clean"));
    let b = 1.5e-4;
    let hidden = SpinTruth::vera_with_viscous(b);
    let r = study(
        SEEDS,
        base + 100_000,
        |s| spindown_runs(s, &hidden, 4, sensor),
        Some((Effect::SpeedLinear, b)),
    );
    assert_found(&r, &format!("spin-down {what} speed-linear"));
}

/// Clean spin-downs (four runs of Vera's wheel) read by `sensor`, over the seeds.
fn spindown_clean(sensor: SpeedSensor) -> Rates {
    study(
        SEEDS,
        seed_base(),
        |s| spindown_runs(s, &SpinTruth::VERA, 4, sensor),
        None,
    )
}

#[test]
fn spindown_white_noise() {
    spindown_study(SpeedSensor::BICYCLE, "white");
}

#[test]
fn spindown_correlated_noise() {
    // A filtering bicycle computer: AR(1) ρ = 0.8, marginal 0.1 km/h (issue
    // 18's case: the white-noise engine named an effect in 5 of 20 clean seeds).
    spindown_study(SpeedSensor::ar1(0.8, 0.1), "AR(1)");
}

#[test]
fn spindown_quantised_speed() {
    spindown_study(SpeedSensor::quantised(0.5), "quantised");
}

const BOTH_WAYS: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

fn coast(
    truth: CoastTruth,
    sensor: SpeedSensor,
    offset: u64,
    hidden: Option<(Effect, f64)>,
) -> Rates {
    study(
        SEEDS,
        seed_base() + offset,
        |s| coastdown_runs(s, &truth, &BOTH_WAYS, sensor),
        hidden,
    )
}

/// Clean coast-downs and a 1 m/s wind (a light breeze on a test day).
fn coastdown_study(sensor: SpeedSensor, what: &str) {
    let clean = coast(CoastTruth::CLEAN, sensor, 200_000, None);
    assert_clean(&clean, &format!("coast-down {what} clean"));
    let wind = CoastTruth {
        wind_mps: 1.0,
        ..CoastTruth::CLEAN
    };
    let r = coast(wind, sensor, 300_000, Some((Effect::Wind, 1.0)));
    assert_found(&r, &format!("coast-down {what} wind"));
}

#[test]
fn coastdown_white_noise() {
    coastdown_study(SpeedSensor::white(0.05), "white");
}

#[test]
fn coastdown_correlated_noise() {
    // AR(1) ρ = 0.8, marginal 0.15 km/h (issue 18: the white-noise engine
    // named an effect in 3 of 12 clean seeds and held a 1 m/s wind in 5 of 12).
    coastdown_study(SpeedSensor::ar1(0.8, 0.15), "AR(1)");
}

#[test]
fn coastdown_quantised_speed() {
    coastdown_study(SpeedSensor::quantised(0.5), "quantised");
}

#[test]
fn coastdown_wind_on_the_shell_only_is_found_as_its_effective_wind() {
    // The bundled generator's case: the wind meets the shell (C_D 0.108) but
    // not the wheels' rotation drag (0.018). The contract's `wind` acts on the
    // whole drag, so what the data show is the effective wind w·0.108/0.126
    // to first order (1.5 m/s → 1.286 m/s).
    let t = CoastTruth {
        wind_mps: 1.5,
        shell_cd: 0.108,
        ..CoastTruth::CLEAN
    };
    let r = coast(
        t,
        SpeedSensor::white(0.05),
        400_000,
        Some((Effect::Wind, 1.5 * 0.108 / 0.126)),
    );
    assert_found(&r, "coast-down shell-only wind");
}

#[test]
fn coastdown_hidden_grade_is_found() {
    // 0.2 % rise met by the +1 runs: 2 m over a kilometre, a typical "flat" straight.
    let t = CoastTruth {
        grade: 0.002,
        ..CoastTruth::CLEAN
    };
    let r = coast(
        t,
        SpeedSensor::white(0.05),
        500_000,
        Some((Effect::Grade, 0.002)),
    );
    assert_found(&r, "coast-down grade");
}

#[test]
fn coastdown_hidden_speed_linear_is_found() {
    // f_r rising by 0.0001 per m/s: +0.001 at 10 m/s, a third of the constant part.
    let t = CoastTruth {
        f1: 1e-4,
        ..CoastTruth::CLEAN
    };
    let r = coast(
        t,
        SpeedSensor::white(0.05),
        600_000,
        Some((Effect::SpeedLinear, 1e-4)),
    );
    assert_found(&r, "coast-down speed-linear");
}

#[test]
fn coastdown_one_way_wind_and_speed_linear_are_undecidable() {
    // All runs the same way: a head wind adds a term linear in v (and a
    // constant), exactly what a speed-linear rolling resistance adds. The
    // data cannot tell them apart, and the diagnosis must say so instead of
    // guessing: never a guess, undecidable at a 90 % rate (binomial bound).
    let t = CoastTruth {
        wind_mps: 2.0,
        ..CoastTruth::CLEAN
    };
    let seeds = SEEDS as usize;
    let mut undecided = 0;
    for seed in 0..SEEDS {
        let data = coastdown_runs(
            seed_base() + 700_000 + seed,
            &t,
            &[1.0, 1.0, 1.0, 1.0],
            SpeedSensor::white(0.05),
        );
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
    let fewest = fewest_at_rate(seeds, 0.90, ALPHA);
    assert!(
        undecided >= fewest,
        "undecidable in {undecided}/{seeds} (bound {fewest})"
    );
}

#[test]
fn pendulum_trace_clean_data_recovers_f0_and_names_nothing() {
    let clean = study(
        SEEDS,
        seed_base() + 800_000,
        |s| pendulum_traces(s, &PendulumTruth::VERA),
        None,
    );
    assert_clean(&clean, "pendulum trace clean");
    // f0's interval, on a smaller set (each trace fit integrates 36 s at 50 Hz).
    let (seeds, mut covered) = (40, 0);
    for seed in 0..seeds {
        let data = pendulum_traces(seed_base() + 800_000 + seed, &PendulumTruth::VERA);
        let out = diagnose(&data, None).unwrap();
        let ci = out.baseline.ci95(0);
        covered += (ci[0] <= 0.0024 && 0.0024 <= ci[1]) as usize;
    }
    let fewest = fewest_at_rate(seeds as usize, 0.90, ALPHA);
    assert!(
        covered >= fewest,
        "f0 held in {covered}/{seeds} (bound {fewest})"
    );
}

#[test]
fn pendulum_trace_hidden_speed_linear_is_found() {
    // f1 = 0.002 s/m: at the 0.6 m/s peak rolling speed of a 20° swing the
    // hysteresis adds 0.0012 to f0 = 0.0020, the kind of rise the report's
    // wet tests show.
    let hidden = PendulumTruth {
        f0: 0.0020,
        f1: 0.002,
        ..PendulumTruth::VERA
    };
    let r = study(
        SEEDS,
        seed_base() + 900_000,
        |s| pendulum_traces(s, &hidden),
        Some((Effect::SpeedLinear, 0.002)),
    );
    assert_found(&r, "pendulum trace speed-linear");
}

#[test]
fn spindown_ar1_reads_its_rho_and_holds_the_truth_at_one_and_a_half_the_stated_size() {
    // Issue 29 item 4: under AR(1) ρ = 0.8 on the 0.1 km/h display, the
    // noise is read through the fit's projection (AR(1) with a white share):
    // median ρ within 0.05 of 0.8 (the lag-1 correction before read 0.72),
    // and a viscous moment at 1.5× the size the clean data say they would
    // name is held by its interval at a 90 % rate of the seeds that name it.
    let sensor = SpeedSensor::ar1(0.8, 0.1);
    let clean = spindown_clean(sensor);
    assert!(
        (clean.rho_median - 0.8).abs() < 0.05,
        "ρ {}",
        clean.rho_median
    );
    let stated = clean
        .detectable
        .iter()
        .find(|d| d.0 == Effect::SpeedLinear)
        .map(|d| d.1)
        .unwrap();
    let b = 1.5 * stated;
    let hidden = SpinTruth::vera_with_viscous(b);
    let r = study(
        SEEDS,
        seed_base() + 150_000,
        |s| spindown_runs(s, &hidden, 4, sensor),
        Some((Effect::SpeedLinear, b)),
    );
    assert_found(
        &r,
        &format!("spin-down AR(1) speed-linear at 1.5× {stated:.2e}"),
    );
}

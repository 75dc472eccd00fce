//! Synthetic data from known parameters, with noise: each reduction must
//! recover the parameters within its 95 % interval, over many seeds.
//!
//! Coverage criterion, fixed before running: a nominal 95 % interval must
//! cover the truth in at least 90 % of the seeds (with 200 seeds the binomial
//! standard error of the coverage is 1.5 %, so 90 % is more than three
//! standard errors below 95 %), and must not be absurdly wide: the mean
//! half-width may be at most 2.5 times 1.96 × the spread the estimate really
//! has across the seeds (an interval that covers by being huge fails).

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use vera_rig::io::measurements::{CgTest, Condition, Drop};
use vera_rig::io::rigfile::{CgRig, InertiaRig, PendulumRig};
use vera_rig::rig::{cg, inertia, pendulum};
use vera_rig::synthetic::rigs::{drops, pendulum_counts, DropTruth, PendulumTruth};

fn covers(ci: [f64; 2], truth: f64) -> bool {
    ci[0] <= truth && truth <= ci[1]
}

/// Collects estimates and half-widths over the seeds.
#[derive(Default)]
struct Spread {
    values: Vec<f64>,
    half_widths: Vec<f64>,
}

impl Spread {
    fn push(&mut self, ci: [f64; 2], value: f64) {
        self.values.push(value);
        self.half_widths.push((ci[1] - ci[0]) / 2.0);
    }

    /// Mean half-width over 1.96 × the empirical standard deviation.
    fn width_ratio(&self) -> f64 {
        vera_rig::fit::mean(&self.half_widths) / (1.96 * vera_rig::fit::std_dev(&self.values))
    }

    fn assert_honest(&self, name: &str) {
        let r = self.width_ratio();
        eprintln!("{name}: width ratio {r:.2}");
        assert!(
            r <= 2.5,
            "{name}: interval {r:.2} times wider than the estimate's real spread"
        );
    }
}

#[test]
fn cg_recovers_mass_position_and_height() {
    let rig = CgRig {
        wheelbase_m: 1.41,
        raise_m: 0.45,
        loaded_radius_m: 0.236,
        scale_resolution_kg: 0.1,
        length_resolution_m: 0.0,
        shell_front_kg: 0.0,
        shell_rear_kg: 0.0,
        note: None,
    };
    let (m, l_r, h, split_left) = (74.5, 0.93, 0.26, 0.49);
    let (l, p, r) = (rig.wheelbase_m, rig.raise_m, rig.loaded_radius_m);
    let th = (p / l).asin();
    let share_flat = l_r / l;
    let share_raised = (l_r * th.cos() - (h - r) * th.sin()) / (l * th.cos());
    let noise = Normal::new(0.0, 0.15).unwrap();
    let round = |x: f64| (x / 0.1).round() * 0.1;
    let seeds = 200;
    let mut hits = [0usize; 3];
    let mut spread = [Spread::default(), Spread::default(), Spread::default()];
    for seed in 0..seeds {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut tests = Vec::new();
        for (cond, share) in [
            (Condition::Flat, share_flat),
            (Condition::Raised, share_raised),
        ] {
            for i in 0..5 {
                let front = m * share;
                tests.push(CgTest {
                    test: i.to_string(),
                    condition: cond,
                    front_left_kg: round(front * split_left + noise.sample(&mut rng)),
                    front_right_kg: round(front * (1.0 - split_left) + noise.sample(&mut rng)),
                    rear_kg: round(m - front + noise.sample(&mut rng)),
                    line: 0,
                });
            }
        }
        let red = cg::reduce(&tests, &rig);
        hits[0] += covers(red.mass_total_kg.ci95(), m) as usize;
        hits[1] += covers(red.cg_lr_m.ci95(), l_r) as usize;
        hits[2] += covers(red.cg_height_m.ci95(), h) as usize;
        spread[0].push(red.mass_total_kg.ci95(), red.mass_total_kg.value);
        spread[1].push(red.cg_lr_m.ci95(), red.cg_lr_m.value);
        spread[2].push(red.cg_height_m.ci95(), red.cg_height_m.value);
    }
    for (name, h) in ["mass_total", "cg_lr", "cg_height"].iter().zip(hits) {
        let cov = h as f64 / seeds as f64;
        assert!(cov >= 0.90, "{name}: coverage {cov}");
    }
    for (name, sp) in ["mass_total", "cg_lr", "cg_height"].iter().zip(&spread) {
        sp.assert_honest(name);
    }
}

#[test]
fn pendulum_exact_reduction_recovers_f_r_and_linear_one_is_biased() {
    let rig = PendulumRig {
        wheel_radius_m: 0.236,
        cg_below_axle_m: 0.122,
        mass_kg: 39.45,
        inertia_cg_kgm2: Some(0.32),
        g_mps2: 9.81,
        note: None,
    };
    let f_true = 0.0024;
    let truth = PendulumTruth {
        f0: f_true,
        ..PendulumTruth::VERA
    };
    // Test-to-test scatter of the tyre's f_r (surface, temperature): 5 %.
    // The counts come from the independent Newton–Euler generator, not from
    // the reduction's own Eq. 13 (`synthetic::rigs::pendulum_counts`).
    let seeds = 100;
    let (mut hits_exact, mut hits_linear) = (0usize, 0usize);
    let mut bias_sum = 0.0;
    let mut spread = Spread::default();
    for seed in 0..seeds {
        let tests = pendulum_counts(1000 + seed, &truth, 6, 20.0, 10.0, 0.05);
        let red = pendulum::reduce(&tests, &rig);
        let exact = red.rolling_resistance_exact.unwrap();
        hits_exact += covers(exact.ci95(), f_true) as usize;
        spread.push(exact.ci95(), exact.value);
        hits_linear += covers(red.rolling_resistance.ci95(), f_true) as usize;
        bias_sum += red.rolling_resistance.value / f_true - 1.0;
    }
    let cov = hits_exact as f64 / seeds as f64;
    assert!(cov >= 0.90, "exact coverage {cov}");
    spread.assert_honest("rolling_resistance_exact");
    // The linearised Eq. 16 overstates f_r at 20°→10° by about 2–3 %, so its
    // interval covers the truth less often than nominal.
    let bias = bias_sum / seeds as f64;
    assert!(bias > 0.01 && bias < 0.05, "linear bias {bias}");
    assert!(
        hits_linear < hits_exact,
        "linear {hits_linear} vs exact {hits_exact}"
    );
}

/// 48 drops from the independent falling-mass generator (`synthetic::rigs`).
fn synthetic_drops(seed: u64, i_true: f64, tau: f64, sigma_t: f64, rig: &InertiaRig) -> Vec<Drop> {
    let truth = DropTruth {
        inertia_kgm2: i_true,
        radius_m: rig.radius_m,
        friction_nm: tau,
        g_mps2: rig.g_mps2,
    };
    drops(seed, &truth, sigma_t)
}

#[test]
fn inertia_recovers_i_and_finds_no_friction_in_clean_data() {
    let rig = InertiaRig {
        radius_m: 0.2375,
        g_mps2: 9.81,
        note: None,
    };
    let seeds = 200;
    let (mut hit_mean, mut hit_fit, mut false_drag) = (0usize, 0usize, 0usize);
    let (mut sp_mean, mut sp_fit) = (Spread::default(), Spread::default());
    for seed in 0..seeds {
        let drops = synthetic_drops(5000 + seed, 0.0404, 0.0, 0.05, &rig);
        let red = inertia::reduce(&drops, &rig).unwrap();
        hit_mean += covers(red.overall.ci95(), 0.0404) as usize;
        hit_fit += covers(red.fit.inertia_kgm2.ci95(), 0.0404) as usize;
        false_drag += red.fit.significant as usize;
        sp_mean.push(red.overall.ci95(), red.overall.value);
        sp_fit.push(red.fit.inertia_kgm2.ci95(), red.fit.inertia_kgm2.value);
    }
    sp_mean.assert_honest("drop mean");
    sp_fit.assert_honest("friction fit I");
    assert!(
        hit_mean as f64 / seeds as f64 >= 0.90,
        "drop-mean coverage {hit_mean}/{seeds}"
    );
    assert!(
        hit_fit as f64 / seeds as f64 >= 0.90,
        "fit coverage {hit_fit}/{seeds}"
    );
    // A 5 % test: constant-drag must be reported in clean data rarely (≤ 10 %).
    assert!(
        false_drag as f64 / seeds as f64 <= 0.10,
        "false constant-drag {false_drag}/{seeds}"
    );
}

#[test]
fn inertia_finds_hidden_friction_and_recovers_it() {
    let rig = InertiaRig {
        radius_m: 0.2375,
        g_mps2: 9.81,
        note: None,
    };
    // A friction moment of 0.02 N m: a fifth of the 45 g string torque.
    let tau = 0.02;
    let seeds = 100;
    let (mut found, mut hit_tau, mut hit_i) = (0usize, 0usize, 0usize);
    for seed in 0..seeds {
        let drops = synthetic_drops(9000 + seed, 0.0404, tau, 0.02, &rig);
        let red = inertia::reduce(&drops, &rig).unwrap();
        found += red.fit.significant as usize;
        hit_tau += covers(red.fit.friction_nm.ci95(), tau) as usize;
        hit_i += covers(red.wheel_inertia.ci95(), 0.0404) as usize;
        if red.fit.significant {
            assert_eq!(red.choice, inertia::InertiaChoice::FrictionCorrected);
            assert!(red.fit.heldout_extended_rmse_s < red.fit.heldout_baseline_rmse_s);
        }
    }
    assert!(
        found as f64 / seeds as f64 >= 0.9,
        "friction found in {found}/{seeds}"
    );
    assert!(
        hit_tau as f64 / seeds as f64 >= 0.9,
        "tau coverage {hit_tau}/{seeds}"
    );
    assert!(
        hit_i as f64 / seeds as f64 >= 0.90,
        "I coverage {hit_i}/{seeds}"
    );
}

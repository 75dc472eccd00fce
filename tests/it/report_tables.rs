//! Golden tests: the bundled data, transcribed from the Vera report, must
//! reproduce the report's own numbers — or the test names the report's error
//! and the corrected number.

use approx::assert_relative_eq;
use std::path::Path;
use vera_rig::io::{measurements, rigfile};
use vera_rig::rig::{cg, inertia, pendulum};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn pendulum_asphalt_gives_0_00242() {
    let rig: rigfile::PendulumRig = rigfile::read(&root("rigs/pendulum.json")).unwrap();
    let tests = measurements::read_pendulum_counts(&root("data/asphalt.csv")).unwrap();
    let red = pendulum::reduce(&tests, &rig);
    // Appendix 3 per test: 0.00226 (10 periods), 0.00251 (9 periods).
    let per_test: Vec<f64> = red
        .tests
        .iter()
        .map(|t| t.rolling_resistance_linear)
        .collect();
    for (got, want) in per_test
        .iter()
        .zip([0.00226, 0.00251, 0.00251, 0.00251, 0.00251, 0.00226])
    {
        assert_relative_eq!(*got, want, max_relative = 3e-3);
    }
    assert_relative_eq!(red.rolling_resistance.value, 0.00242, max_relative = 2e-3);
    // A Student-t interval with 5 dof: half-width = 2.571·s/√6.
    let sd = vera_rig::fit::std_dev(&per_test);
    let [lo, hi] = red.rolling_resistance.ci95();
    assert_relative_eq!(
        (hi - lo) / 2.0,
        2.570582 * sd / 6f64.sqrt(),
        max_relative = 1e-6
    );
    // The exact equation of motion needs a lower f_r for the same count: the
    // linearisation over 20°→10° overstates f_r by a few per cent.
    let exact = red.rolling_resistance_exact.unwrap();
    assert!(exact.value < red.rolling_resistance.value);
    assert!(red.linearisation_bias.unwrap() > -0.06 && red.linearisation_bias.unwrap() < -0.005);
}

#[test]
fn pendulum_light_gives_0_00161() {
    let rig: rigfile::PendulumRig = rigfile::read(&root("rigs/pendulum-light.json")).unwrap();
    let tests = measurements::read_pendulum_counts(&root("data/asphalt-light.csv")).unwrap();
    let red = pendulum::reduce(&tests, &rig);
    assert_relative_eq!(red.rolling_resistance.value, 0.00161, max_relative = 3e-3);
    // With the report's own K = 651.65 the appendix numbers come out exactly.
    let f: Vec<f64> = tests
        .iter()
        .map(|t| pendulum::linear_rolling_resistance(t.start_deg, t.end_deg, t.periods, 651.65))
        .collect();
    assert_relative_eq!(f[0], 0.001535, max_relative = 1e-3);
    assert_relative_eq!(f[1], 0.001705, max_relative = 1e-3);
    assert_relative_eq!(vera_rig::fit::mean(&f), 0.001608, max_relative = 1e-3);
}

#[test]
fn wet_tests_are_not_0_0006_but_rise_with_start_angle() {
    // The report says the wet tests gave "about 0.0006". Its own counts give
    // 0.00033 (5°), 0.00048 (8°), 0.00056 (10°): only the 10° tests come near,
    // and f_r rising with the release amplitude (i.e. with rolling speed) is
    // what the report's hysteresis argument predicts.
    let rig: rigfile::PendulumRig = rigfile::read(&root("rigs/pendulum.json")).unwrap();
    let tests = measurements::read_pendulum_counts(&root("data/wet.csv")).unwrap();
    let red = pendulum::reduce(&tests, &rig);
    let by: Vec<f64> = red.protocols.iter().map(|p| p.rolling_resistance).collect();
    assert_eq!(red.protocols.len(), 3);
    // We average the per-test values; the report's table divides by the mean
    // count, which differs by the spread of 1/n (0.3 %).
    assert_relative_eq!(by[0], 5.0 / 443.34 / 34.25, max_relative = 5e-3);
    assert_relative_eq!(by[2], 10.0 / 443.34 / 40.5, max_relative = 5e-3);
    assert!(by[0] < by[1] && by[1] < by[2]);
    assert_eq!(red.until_stop_tests, 11);
}

#[test]
fn inertia_appendix_5_reproduced_and_its_interval_is_1_96_not_t() {
    let rig: rigfile::InertiaRig = rigfile::read(&root("rigs/inertia.json")).unwrap();
    let drops = measurements::read_inertia(&root("data/inertia.csv"), rig.g_mps2).unwrap();
    assert_eq!(drops.len(), 48);
    let red = inertia::reduce(&drops, &rig).unwrap();
    // Appendix 5, the inertia column of the first position of each mass.
    let firsts = [(0, 0.03825), (12, 0.03434), (24, 0.03621), (36, 0.04458)];
    for (i, want) in firsts {
        assert_relative_eq!(red.drops[i].inertia_kgm2, want, max_relative = 5e-4);
    }
    // Per-mass means, standard deviations and the report's "95 % CI".
    let want = [
        (0.04047, 0.00479, 0.00271),
        (0.03993, 0.00313, 0.00177),
        (0.04092, 0.00290, 0.00164),
        (0.04012, 0.00288, 0.00163),
    ];
    for (g, (m, s, ci)) in red.by_mass.iter().zip(want) {
        assert_eq!(g.n, 12);
        assert_relative_eq!(g.mean_kgm2, m, max_relative = 5e-4);
        assert_relative_eq!(g.sd_kgm2, s, max_relative = 5e-3);
        // The report's half-width is 1.96·s/√n ...
        assert_relative_eq!(g.report_half_width_1_96, ci, max_relative = 5e-3);
        // ... where Student's t with 11 dof belongs: 2.201·s/√n.
        assert_relative_eq!(
            g.t_half_width / g.report_half_width_1_96,
            2.200985 / 1.96,
            max_relative = 1e-6
        );
    }
    assert_relative_eq!(red.by_mass[0].t_half_width, 0.00304, max_relative = 5e-3);
    // Section C.4: 0.04036 is the mean of the four per-mass means.
    assert_relative_eq!(red.mean_of_mass_means_kgm2, 0.04036, max_relative = 2e-4);
    // The rig's friction is not significant in the report's data, so the
    // drop mean feeds wheel_inertia.
    assert!(!red.fit.significant);
    assert_eq!(red.choice, inertia::InertiaChoice::DropMean);
    assert_relative_eq!(red.wheel_inertia.value, 0.04036, max_relative = 1e-3);
}

#[test]
fn cg_bundled_data_contradict_the_reports_223_mm() {
    let rig: rigfile::CgRig = rigfile::read(&root("rigs/cg.json")).unwrap();
    let tests = measurements::read_cg(&root("data/cg.csv")).unwrap();
    let red = cg::reduce(&tests, &rig);
    // 74.5 kg on the scales plus the 6.1 kg shell: the report's 80.6 kg.
    assert_relative_eq!(red.mass_total_kg.value, 80.6, max_relative = 1e-3);
    // The corrected height formula gives about 255 mm, not 223 mm.
    assert_relative_eq!(red.cg_height_m.value, 0.2549, max_relative = 3e-3);
    // With the shell on the front axle, l_f grows a little from the report's 481 mm.
    assert_relative_eq!(red.cg_lf_m.value, 0.4844, max_relative = 2e-3);
    // README's interval [0.2240, 0.2858] m, pinned to the half millimetre it is stated to.
    let ci = red.cg_height_m.ci95();
    assert!(
        (ci[0] - 0.2240).abs() < 5e-4 && (ci[1] - 0.2858).abs() < 5e-4,
        "{ci:?}"
    );
    // README's "787 mm (33.9°)" for ±10 mm, by hand: θ = asin(0.3/1.41) = 12.2845°;
    // the half-width 30.88 mm scales as 1/tanθ, so tanθ' = tanθ·30.88/10 = 0.67253,
    // θ' = 33.920°, and the raise is 1.41·sin θ' = 0.7868 m.
    let hw = 0.5 * (ci[1] - ci[0]);
    let tilt = ((0.3f64 / 1.41).asin().tan() * hw / 0.010).atan();
    assert_relative_eq!(
        red.raise_for_10mm_m.unwrap(),
        1.41 * tilt.sin(),
        max_relative = 1e-9
    );
    assert!((red.raise_for_10mm_m.unwrap() - 0.787).abs() < 5e-4);
    assert!((red.tilt_for_10mm_deg.unwrap() - 33.9).abs() < 0.05);
}

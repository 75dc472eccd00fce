//! Uncertainty and what-ifs: collapse without intervals, zero share for what
//! the model does not use, the variance accounted for, the paper covers.

use std::path::Path;
use vera_rig::sheet::Sheet;
use vera_rig::sim::race::{Plan, RaceOptions, Strategy};
use vera_rig::uncertainty::{propagate, what_if};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn seed_sheet() -> Sheet {
    Sheet::read(&root("data/vera-data.json")).unwrap()
}

/// The seed sheet with intervals on a few values, and one key the model does not use.
fn sheet_with_intervals() -> Sheet {
    let mut s = seed_sheet();
    for (k, rel) in [
        ("rolling_resistance", 0.03),
        ("drag_coefficient", 0.03),
        ("mass_total", 0.003),
        ("pendulum_rod_mass", 0.05),
    ] {
        let p = s.parameters.get_mut(k).unwrap();
        let h = p.value * rel * 1.96;
        p.ci95 = Some([p.value - h, p.value + h]);
    }
    s
}

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

fn track() -> vera_rig::sim::track::Track {
    vera_rig::io::read_track(&root("data/tracks/lausitz.csv")).unwrap()
}

#[test]
fn without_intervals_the_interval_collapses_to_the_point() {
    let r = propagate(
        &seed_sheet(),
        &track(),
        &Plan::Rule(BAND),
        &RaceOptions::default(),
        20,
        1,
        &|| {},
    )
    .unwrap();
    assert_eq!(r.economy.ci95[0], r.economy.value);
    assert_eq!(r.economy.ci95[1], r.economy.value);
    assert!(r.shares.is_empty());
}

#[test]
fn shares_zero_for_unused_keys_and_the_variance_is_accounted_for() {
    let r = propagate(
        &sheet_with_intervals(),
        &track(),
        &Plan::Rule(BAND),
        &RaceOptions::default(),
        400,
        7,
        &|| {},
    )
    .unwrap();
    let unused = r
        .shares
        .iter()
        .find(|s| s.key == "pendulum_rod_mass")
        .unwrap();
    assert_eq!(unused.share, 0.0, "a key the simulator does not read");
    let sum: f64 = r.shares.iter().map(|s| s.share).sum();
    assert!((sum - 1.0).abs() < 1e-9);
    // The first-order variance explains most of the Monte Carlo variance and
    // does not exceed it beyond Monte Carlo error (400 draws: ±21 % at 3 SE);
    // the rest is the race's discreteness (one burn more or less).
    assert!(
        r.linear_over_mc > 0.5 && r.linear_over_mc < 1.21,
        "{}",
        r.linear_over_mc
    );
    let [lo, hi] = r.economy.ci95;
    assert!(lo < r.economy.value && r.economy.value < hi);
}

#[test]
fn paper_covers_what_if_matches_the_design_study() {
    let base = sheet_with_intervals();
    let mut covered = base.clone();
    covered
        .parameters
        .get_mut("wheel_aero_coefficient")
        .unwrap()
        .value *= 1.0 - 0.6147;
    let s = Plan::Rule(Strategy::Band {
        on_kmh: 25.0,
        off_kmh: 38.0,
    });
    let w = what_if(
        &base,
        &covered,
        &track(),
        &s,
        &RaceOptions::default(),
        60,
        3,
    )
    .unwrap();
    // The simulator's design study (tests/it/simulator.rs) gives about +4 %.
    assert!((w.gain.value - 0.041).abs() < 0.015, "{}", w.gain.value);
    // Both runs under the same draws: the gain's interval is sharper than the
    // difference of two independent km/L intervals would be.
    let u = propagate(&base, &track(), &s, &RaceOptions::default(), 60, 3, &|| {}).unwrap();
    let rel = (u.economy.ci95[1] - u.economy.ci95[0]) / u.economy.value;
    assert!(
        w.gain.ci95[1] - w.gain.ci95[0] < rel * 2f64.sqrt(),
        "{:?} vs {rel}",
        w.gain.ci95
    );
    assert!(w.gain.ci95[0] <= w.gain.value && w.gain.value <= w.gain.ci95[1]);
}

/// Which measured values move km/L (issue 14's "one story"): with only the
/// rolling resistance changed, that key alone carries the whole change, and
/// a higher rolling resistance costs km/L.
#[test]
fn sheet_moves_attribute_the_change_to_the_key() {
    let base = vera_rig::sheet::Sheet::read(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/vera-data.json"),
    )
    .unwrap();
    let mut measured = base.clone();
    measured
        .parameters
        .get_mut("rolling_resistance")
        .unwrap()
        .value = 0.00242;
    let plan = Plan::Rule(BAND);
    let (k0, k1, moves) = vera_rig::uncertainty::sheet_moves(
        &base,
        &measured,
        &track(),
        &plan,
        &RaceOptions::default(),
    )
    .unwrap();
    assert_eq!(moves.len(), 1);
    assert_eq!(moves[0].key, "rolling_resistance");
    assert!(moves[0].km_per_l_change < 0.0);
    assert!((moves[0].km_per_l_change - (k1 - k0)).abs() < 1e-9);
}

#[test]
fn a_found_extension_is_drawn_from_its_interval() {
    // The seed sheet has no intervals: the extension's is the only one, so
    // it carries the whole variance. km/L falls with the drag (a staircase,
    // one burn more or less, monotone to 0.1 %: 1185.7 at 0.30 N, 1186.5 at
    // 0.34 N), so the km/L percentiles are the races at the drag's: the
    // 2.5 % km/L is the race at the drag's 97.5 % (0.7 N). With 200 draws a
    // 2.5 % percentile is known to ±0.4 σ (2 SE), so it lies between the
    // races at 0.7 ∓ 0.04 N.
    let with_drag = |value: f64| {
        let mut s = seed_sheet();
        s.extensions.push(serde_json::json!({
            "effect": "constant-drag", "value": value, "unit": "N", "ci95": [value - 0.2, value + 0.2],
            "source": {"kind": "fitted", "input": "a run", "method": "diagnose"}
        }));
        s
    };
    let race = |value: f64| {
        vera_rig::sim::car_from_sheet(&with_drag(value), "test")
            .unwrap()
            .race_plan(&track(), &Plan::Rule(BAND), &RaceOptions::default())
            .km_per_l
    };
    let r = propagate(
        &with_drag(0.5),
        &track(),
        &Plan::Rule(BAND),
        &RaceOptions::default(),
        200,
        3,
        &|| {},
    )
    .unwrap();
    assert_eq!(r.shares.len(), 1);
    let share = &r.shares[0];
    assert_eq!(
        (share.key.as_str(), share.origin.as_str()),
        ("extension constant-drag", "fitted")
    );
    assert!(share.sensitivity < 0.0, "more drag, fewer km/L: {share:?}");
    let [lo, hi] = r.economy.ci95;
    let within = |x: f64, low: f64, high: f64| 0.999 * low <= x && x <= 1.001 * high;
    assert!(within(lo, race(0.74), race(0.66)), "2.5 %: {lo}");
    assert!(within(hi, race(0.34), race(0.26)), "97.5 %: {hi}");
}

/// Issue 29 item 5: on a fresh template sheet every draw is accounted for
/// (raced or dropped with a reason), no stalled race is counted as 0 km/L,
/// no draw leaves its assumed plausible range (a slip is never negative),
/// and each share is the square of the slope printed beside it.
#[test]
fn template_draws_are_raced_or_dropped_with_a_reason_and_shares_match_their_slopes() {
    let sheet = vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Engine);
    let r = propagate(
        &sheet,
        &track(),
        &Plan::Rule(BAND),
        &RaceOptions {
            laps: 2,
            ..Default::default()
        },
        200,
        3,
        &|| {},
    )
    .unwrap();
    assert_eq!(r.draws + r.dropped.count, 200);
    assert_eq!(r.draws_asked, 200);
    assert!(r.dropped.reasons.iter().all(|d| !d.reason.is_empty()));
    // A slip or an efficiency out of 0–1 would be "cannot be built": none is drawn.
    assert!(
        r.dropped
            .reasons
            .iter()
            .all(|d| !d.reason.contains("cannot be built")),
        "{:?}",
        r.dropped
    );
    assert!(r.economy.ci95[0] > 0.0, "a stalled race counted as 0 km/L");
    let total: f64 = r.shares.iter().map(|s| s.sensitivity.powi(2)).sum();
    for s in &r.shares {
        assert!(
            (s.share - s.sensitivity.powi(2) / total).abs() < 1e-9,
            "{s:?}"
        );
    }
}

/// Issue 29 item 8: after `calibrate --log`, the calibrated
/// `engine_efficiency_peak` follows the assumed engine shape it was fitted
/// through (`conditional_on`), so that `uncertainty` does not count the
/// shape twice. A refit on the same log at a moved shape gives the η the
/// stored slope predicts, and the km/L interval is narrower than with the
/// two drawn independently (printed: before and after).
#[test]
fn a_calibrated_efficiency_follows_the_shape_it_was_fitted_through() {
    use crate::support::Sandbox;
    let sb = Sandbox::new();
    // The measured sheet with the template's assumed ranges on the engine's shape.
    let mut sheet = sb.sheet_json();
    let template = serde_json::to_value(vera_rig::sim::keys::template_sheet(
        vera_rig::sim::PowertrainKind::Engine,
    ))
    .unwrap();
    let shape = [
        "engine_efficiency_rpm",
        "engine_efficiency_rpm_curvature",
        "engine_efficiency_load_curvature",
        "engine_torque_peak_rpm",
    ];
    for k in shape {
        let p = &mut sheet["parameters"][k];
        p["source"] = serde_json::json!({"kind": "assumed", "note": "test: the template's range"});
        p["range"] = template["parameters"][k]["range"].clone();
        assert!(p["range"].is_array(), "{k}");
    }
    sb.write(
        "vera-data.json",
        &serde_json::to_string_pretty(&sheet).unwrap(),
    );
    // A 1 Hz log of the same car with a true peak efficiency of 0.17.
    let mut s = Sheet::read(&sb.sheet()).unwrap();
    s.parameters
        .get_mut("engine_efficiency_peak")
        .unwrap()
        .value = 0.17;
    let truth = vera_rig::sim::car_from_sheet(&s, "truth").unwrap();
    let log = vera_rig::synthetic::race_log(
        &truth,
        &track(),
        &BAND,
        7,
        &vera_rig::synthetic::Logger::gps(7, 0.0),
    );
    let run = sb.write(
        "run.csv",
        &vera_rig::synthetic::to_csv(&log, "SYNTHETIC: test"),
    );
    sb.json(&["calibrate", "--log", run.to_str().unwrap()]);
    let calibrated = Sheet::read(&sb.sheet()).unwrap();
    let eta = calibrated.get("engine_efficiency_peak").unwrap();
    let dep = &eta.extra["conditional_on"];
    let deps = dep["moves_eta_per_sigma"].as_object().unwrap().clone();
    assert!(deps.contains_key("engine_efficiency_rpm"), "{deps:?}");
    assert!(!deps.contains_key("mass_total"), "{deps:?}");
    // The log as `calibrate --log` read it (rounded as written).
    let log = vera_rig::gpslog::read_race_log(&run, None, &truth, || Ok(track()))
        .unwrap()
        .log;
    // Every dependent key moved at once, off the stored grid: the η that
    // `uncertainty` carries against a refit on the same log at that shape.
    let moved_by = |z: f64| {
        let mut moved = calibrated.clone();
        for (i, k) in deps.keys().enumerate() {
            // Each key its own share of z σ (signs alternating), σ from its range.
            let p = moved.parameters.get_mut(k.as_str()).unwrap();
            let r = p.extra["range"].as_array().unwrap();
            let sigma = (r[1].as_f64().unwrap() - r[0].as_f64().unwrap()) / 3.92;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            p.value += sign * z * sigma / (1.0 + i as f64);
        }
        moved
    };
    for z in [0.3, -0.3, 0.6, -0.6] {
        let mut moved = moved_by(z);
        vera_rig::uncertainty::follow_calibrations(&mut moved, &calibrated).unwrap();
        let carried = moved.get("engine_efficiency_peak").unwrap().value;
        let car = vera_rig::sim::car_from_sheet(&moved, "moved").unwrap();
        let refit = vera_rig::sim::calibrate::from_log(&car, &log, None)
            .unwrap_or_else(|e| panic!("z {z}: {e}"))
            .efficiency_peak;
        eprintln!(
            "shape moved {z:+}: η carried {carried:.5}, refitted {refit:.5} (from {:.5})",
            eta.value
        );
        // The bins' 0.5 km/h and the quadrature (trapezoid against the
        // fit's Simpson) are all that part them.
        assert!(
            (carried / refit - 1.0).abs() < 2e-3,
            "z {z}: carried {carried} refit {refit}"
        );
        assert!(
            (refit / eta.value - 1.0).abs() > 0.01,
            "z {z}: the shape hardly moved η"
        );
    }
    // km/L: the shape drawn with η following it, against both drawn independently.
    let opts = RaceOptions::default();
    let width = |s: &Sheet| {
        let r = propagate(s, &track(), &Plan::Rule(BAND), &opts, 300, 4, &|| {}).unwrap();
        (r.economy.ci95[1] - r.economy.ci95[0], r.economy.value)
    };
    let after = width(&calibrated);
    let mut independent = calibrated.clone();
    independent
        .parameters
        .get_mut("engine_efficiency_peak")
        .unwrap()
        .extra
        .remove("conditional_on");
    assert!(independent
        .get("engine_efficiency_peak")
        .unwrap()
        .extra
        .is_empty());
    let before = width(&independent);
    eprintln!(
        "km/L {:.0}: 95 % width {:.1} with η and the shape drawn independently, {:.1} with η following the shape",
        after.1, before.0, after.0
    );
    assert!(after.0 < before.0, "{after:?} against {before:?}");
}

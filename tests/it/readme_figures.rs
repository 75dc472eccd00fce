//! The README's figures on the bundled data, each pinned at the precision
//! the README prints it: a figure written "0.00242" must round to 0.00242
//! (within half a unit of its last digit). A change that moves a published
//! number fails here until the README says the new one.

use serde_json::Value;

use crate::support::bundled_json as run;

/// `got` printed the way `stated` is (same number of decimals, or of
/// significant digits in e-notation) must read `stated`.
fn pin(got: f64, stated: &str, what: &str) {
    let want: f64 = stated.parse().unwrap();
    let half_unit = match stated.split_once(['e', 'E']) {
        Some((mantissa, exp)) => {
            let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len());
            0.5 * 10f64.powi(exp.parse::<i32>().unwrap() - decimals as i32)
        }
        None => {
            let decimals = stated.split_once('.').map_or(0, |(_, d)| d.len());
            0.5 * 10f64.powi(-(decimals as i32))
        }
    };
    assert!(
        (got - want).abs() <= half_unit * (1.0 + 1e-9),
        "{what}: {got} does not read {stated} (README)"
    );
}

fn value(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn pin_interval(p: &Value, stated: [&str; 3], what: &str) {
    pin(value(&p["value"]), stated[0], what);
    pin(value(&p["ci95"][0]), stated[1], what);
    pin(value(&p["ci95"][1]), stated[2], what);
}

#[test]
fn half_unit_pinning_by_hand() {
    pin(0.002424, "0.00242", "rounds down");
    pin(8.649e-4, "8.6e-4", "e-notation");
    let far = std::panic::catch_unwind(|| pin(0.002426, "0.00242", "too far"));
    assert!(far.is_err());
}

#[test]
fn pendulum_asphalt_figures() {
    // "0.00242 [0.00229, 0.00256]"; exact "0.00236 [0.00222, 0.00249], 2.7 % lower".
    let j = run(&["pendulum", "data/asphalt.csv"]);
    let p = &j["parameters"];
    pin_interval(
        &p["rolling_resistance"],
        ["0.00242", "0.00229", "0.00256"],
        "pendulum f_r",
    );
    pin_interval(
        &p["rolling_resistance_exact"],
        ["0.00236", "0.00222", "0.00249"],
        "pendulum exact f_r",
    );
    let lower = 100.0
        * (1.0
            - value(&p["rolling_resistance_exact"]["value"])
                / value(&p["rolling_resistance"]["value"]));
    pin(lower, "2.7", "exact below linear, %");
}

#[test]
fn pendulum_wet_multi_amplitude_figures() {
    // "f1 = 0.012 [0.005, 0.018] s/m", "1.8 periods held out", "misses by ±8 periods".
    let j = run(&["pendulum", "data/wet.csv"]);
    pin_interval(
        &j["parameters"]["rolling_resistance_speed_linear"],
        ["0.012", "0.005", "0.018"],
        "wet f1",
    );
    let held = &j["diagnosis"]["heldout"];
    pin(value(&held["extended_rmse"]), "1.8", "wet held-out periods");
    pin(
        value(&held["baseline_rmse"]),
        "8",
        "Coulomb-only held-out periods",
    );
}

#[test]
fn inertia_figures() {
    // "0.04036 [0.03937, 0.04135] kg m²"; "τ_f = −0.00001 [−0.011, 0.011] N m".
    let j = run(&["inertia"]);
    let p = &j["parameters"];
    pin_interval(
        &p["wheel_inertia"],
        ["0.04036", "0.03937", "0.04135"],
        "wheel inertia",
    );
    pin_interval(
        &p["inertia_rig_friction"],
        ["-0.00001", "-0.011", "0.011"],
        "rig friction",
    );
}

#[test]
fn spindown_free_figures() {
    // "ρ = 0.59", "B = 0.00054 [0.00014, 0.00094] N m", "b ≥ 8.9e-4 N m s".
    let j = run(&["spindown"]);
    pin_interval(
        &j["parameters"]["bearing_moment"],
        ["0.00054", "0.00014", "0.00094"],
        "B",
    );
    let d = &j["diagnosis"];
    pin(value(&d["noise"]["rho"]), "0.59", "spin-down ρ");
    assert_eq!(d["effects"].as_array().unwrap().len(), 0);
    pin(
        value(&d["detectable"][0]["min_value"]),
        "8.9e-4",
        "detectable b",
    );
}

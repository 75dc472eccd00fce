//! `--json` of every bundled command, compared byte for byte with the stored
//! outputs in `tests/golden/` (wall-clock `seconds` masked): the contract
//! other tools read must not move while the code behind it is reorganised
//! (issue 13). A deliberate change of a result regenerates them:
//! `UPDATE_GOLDEN=1 cargo test --test it json_golden`, and the diff is reviewed.

use serde_json::Value;
use std::path::Path;

use crate::support::{bundled_json, ROOT};

const CASES: [(&str, &[&str]); 16] = [
    ("cg", &["cg"]),
    ("pendulum-asphalt", &["pendulum", "data/asphalt.csv"]),
    (
        "pendulum-light",
        &[
            "pendulum",
            "data/asphalt-light.csv",
            "--rig",
            "rigs/pendulum-light.json",
            "--key",
            "rolling_resistance_light",
        ],
    ),
    (
        "pendulum-wet",
        &[
            "pendulum",
            "data/wet.csv",
            "--key",
            "rolling_resistance_wet",
        ],
    ),
    ("pendulum-trace", &["pendulum", "data/pendulum-trace.csv"]),
    ("inertia", &["inertia"]),
    ("spindown", &["spindown"]),
    ("spindown-owc", &["spindown", "--with-owc"]),
    ("coastdown", &["coastdown"]),
    (
        "coastdown-summary",
        &["coastdown", "data/coastdown-summary.csv"],
    ),
    ("sheet", &["sheet"]),
    ("simulate", &["simulate"]),
    ("diagnose", &["diagnose", "data/runs/lausitz-synthetic.csv"]),
    (
        "optimize-dp",
        &[
            "optimize",
            "--method",
            "dp",
            "--laps",
            "2",
            "--step-kmh",
            "2",
        ],
    ),
    ("uncertainty", &["uncertainty", "--draws", "20"]),
    (
        "whatif",
        &["whatif", "--draws", "10", "--set", "mass_total=75"],
    ),
];

/// Wall-clock keys differ from run to run: set to null.
fn mask(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for (k, x) in m.iter_mut() {
                if k == "seconds" {
                    *x = Value::Null;
                } else {
                    mask(x);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(mask),
        _ => {}
    }
}

#[test]
fn json_outputs_are_unchanged() {
    let update = std::env::var("UPDATE_GOLDEN").is_ok();
    let mut moved = Vec::new();
    for (name, args) in CASES {
        let mut v = bundled_json(args);
        mask(&mut v);
        let text = serde_json::to_string_pretty(&v).unwrap() + "\n";
        let path = Path::new(ROOT)
            .join("tests/golden")
            .join(format!("{name}.json"));
        if update {
            std::fs::write(&path, &text).unwrap();
        } else if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            moved.push(name);
        }
    }
    assert!(
        moved.is_empty(),
        "--json changed for {moved:?}: compare with tests/golden/ (UPDATE_GOLDEN=1 if intended)"
    );
}

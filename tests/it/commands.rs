//! Each command called in process: its typed result as `--json` serialises
//! it, what it would write (sheet keys, figures, files) and how its text
//! agrees with its numbers — no binary, no files written.

use crate::support::ROOT;
use std::path::{Path, PathBuf};
use vera_rig::cli::{Common, RaceArgs, StrategyKind};
use vera_rig::commands::{self, Output};
use vera_rig::sheet::Sheet;

fn at(p: &str) -> PathBuf {
    Path::new(ROOT).join(p)
}

fn common() -> Common {
    Common {
        data: at("data/vera-data.json"),
        json: true,
        dry_run: true,
        reports: at("reports"),
        no_timings: false,
    }
}

fn race_args() -> RaceArgs {
    RaceArgs {
        track: Some(at("data/tracks/lausitz.csv")),
        laps: Some(2),
        strategy: StrategyKind::Band,
        on_kmh: 26.0,
        off_kmh: 36.0,
        finish_m: 500.0,
        dt: 0.5,
        strategy_file: None,
        throttle: None,
    }
}

fn figure_names(out: &Output) -> Vec<&str> {
    out.figure_names().map(String::as_str).collect()
}

/// Every key a rig writes is in `parameters` with the same value and interval.
fn updates_match_json(out: &Output) {
    let params = out.json["parameters"].as_object().expect("parameters");
    assert_eq!(params.len(), out.updates.len());
    for (k, p) in &out.updates {
        assert_eq!(params[k]["value"].as_f64(), Some(p.value), "{k}");
        let ci = p.ci95.expect("a measured key has an interval");
        assert!(
            ci[0] <= p.value && p.value <= ci[1],
            "{k}: {} outside {ci:?}",
            p.value
        );
    }
}

#[test]
fn cg_writes_its_keys_and_the_rigs_wheelbase_and_prints_them() {
    let out = commands::cg::run(&at("data/cg.csv"), &at("rigs/cg.json")).unwrap();
    assert_eq!(out.json["command"], "cg");
    let keys: Vec<&str> = out.updates.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        ["mass_total", "cg_lf", "cg_lr", "cg_height", "wheelbase"]
    );
    updates_match_json(&out);
    // l_f + l_r is the wheelbase of the rig file, which it writes too.
    let (lf, lr) = (out.updates["cg_lf"].value, out.updates["cg_lr"].value);
    assert!((lf + lr - 1.41).abs() < 0.02, "{lf} + {lr}");
    assert_eq!(out.updates["wheelbase"].value, 1.41);
    assert!(out.figures.is_empty());
    assert!(out.text.contains("CG"), "{}", out.text);
}

#[test]
fn pendulum_names_its_figure_after_the_file() {
    let out = commands::pendulum::run(
        &at("data/asphalt.csv"),
        &at("rigs/pendulum.json"),
        "rolling_resistance",
    )
    .unwrap();
    assert_eq!(figure_names(&out), ["pendulum-asphalt.svg"]);
    assert!(out.updates.contains_key("rolling_resistance"));
    assert!(out.updates.contains_key("rolling_resistance_exact"));
    updates_match_json(&out);
    assert_eq!(out.json["report"]["asphalt"], 0.00242);
}

#[test]
fn a_pendulum_key_outside_the_family_is_refused_before_reading() {
    let e = commands::pendulum::run(Path::new("no-such.csv"), Path::new("no.json"), "mass_total")
        .err()
        .expect("refused");
    assert!(e.to_string().contains("rolling-resistance family"), "{e}");
}

#[test]
fn spindown_with_the_clutch_differences_the_free_wheel() {
    let sheet = Sheet::read(&at("data/vera-data.json")).unwrap();
    let rig = at("rigs/spindown.json");
    let free =
        commands::spindown::run(&at("data/spindown-free.csv"), &rig, &sheet, false, None).unwrap();
    assert_eq!(free.figures.len(), 4);
    let fw = commands::spindown::free_from_updates(&free.updates, "free").unwrap();
    let (b_free, u_free) = (fw.bearing.value, fw.bearing.std_err);
    let owc = commands::spindown::run(&at("data/spindown-owc.csv"), &rig, &sheet, true, Some(fw))
        .unwrap();
    let m = &owc.json["details"]["owc"]["method2_nm"];
    let constant = owc.json["details"]["method2"]["constant_nm"]["value"]
        .as_f64()
        .unwrap();
    assert_eq!(m["value"].as_f64().unwrap(), constant - b_free);
    assert!(m["std_err"].as_f64().unwrap() >= u_free);
    assert_eq!(owc.updates.keys().collect::<Vec<_>>(), ["owc_moment"]);
}

#[test]
fn coastdown_traces_judge_the_components() {
    let sheet = Sheet::read(&at("data/vera-data.json")).unwrap();
    let out = commands::coastdown::run(&at("data/coastdown.csv"), &sheet, "sheet", &None).unwrap();
    let c = &out.json["details"]["components"];
    for part in ["rolling", "drag"] {
        let (m, p) = (
            c[part]["measured"].as_f64().unwrap(),
            c[part]["components"].as_f64().unwrap(),
        );
        let d = c[part]["difference_percent"].as_f64().unwrap();
        assert!((d - (m - p) / p * 100.0).abs() < 1e-9);
        let verdict = if c[part]["agrees"].as_bool().unwrap() {
            "agrees"
        } else {
            "DISAGREES"
        };
        assert!(out.text.contains(verdict));
    }
    assert_eq!(
        figure_names(&out),
        ["coastdown-force.svg", "coastdown-residuals.svg"]
    );
    assert_eq!(out.json["details"]["kind"], "trace");
    assert!(out.json["diagnosis"].is_object());
}

#[test]
fn simulate_reports_the_race_the_simulator_runs() {
    let out = commands::simulate::run(&common(), &race_args(), None, None, None).unwrap();
    let sheet = Sheet::read(&at("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(&at("data/tracks/lausitz.csv")).unwrap();
    let strategy = vera_rig::sim::race::Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let opts = vera_rig::sim::race::RaceOptions {
        laps: 2,
        ..Default::default()
    };
    let r = car.race(&track, &strategy, &opts);
    assert_eq!(out.json["km_per_l"].as_f64(), Some(r.km_per_l));
    assert_eq!(out.json["laps"], 2);
    assert_eq!(out.json["strategy"]["kind"], "band");
    assert!(out.updates.is_empty() && out.figures.is_empty() && out.race_figures.is_none());
}

#[test]
fn simulate_with_plots_hands_the_race_to_its_figures() {
    let dir = at("target/never-written");
    let out = commands::simulate::run(&common(), &race_args(), None, None, Some(&dir)).unwrap();
    let f = out.race_figures.expect("figures asked for");
    assert_eq!(f.dir, dir);
    assert!(!f.race.history.is_empty(), "the figures need the history");
    assert_eq!(f.track.name, "lausitz");
    // The fuel's energy: 43 MJ/kg × 745 kg/m³ = 32.0 MJ/L.
    assert!(
        (f.fuel_j_per_l - 43.0e6 * 0.745).abs() < 1.0,
        "{}",
        f.fuel_j_per_l
    );
}

#[test]
fn whatif_refuses_an_unknown_key_and_a_value_out_of_range() {
    let sheet = Sheet::read(&at("data/vera-data.json")).unwrap();
    let unknown = commands::whatif::changed_sheet(&sheet, &["wheelbase_mm=1600".into()], &[]);
    assert!(unknown.unwrap_err().to_string().contains("no key"));
    let range = commands::whatif::changed_sheet(&sheet, &["mass_total=-5".into()], &[]);
    assert!(range.unwrap_err().to_string().contains("expected"));
    let ok = commands::whatif::changed_sheet(&sheet, &["mass_total=75".into()], &[]).unwrap();
    assert_eq!(ok.get("mass_total").unwrap().value, 75.0);
}

#[test]
fn sheet_renders_every_key_into_two_files() {
    let out = commands::sheet::run(&at("data/vera-data.json")).unwrap();
    let sheet = Sheet::read(&at("data/vera-data.json")).unwrap();
    assert_eq!(
        out.json["rows"].as_array().unwrap().len(),
        sheet.parameters.len()
    );
    let names: Vec<&str> = out.files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["vera-data.md", "vera-data.csv"]);
    assert_eq!(out.text, out.files[0].1);
}

#[test]
fn race_flags_are_validated_once() {
    let mut a = race_args();
    a.on_kmh = 40.0;
    let e = commands::context::RaceSpec::try_from(&a).unwrap_err();
    assert!(e.to_string().contains("off"), "{e}");
    a.on_kmh = 26.0;
    a.dt = 3.0;
    assert!(commands::context::RaceSpec::try_from(&a).is_err());
}

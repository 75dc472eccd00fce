//! A new team's path (issue 30), item by item: the strategy file's own race,
//! the bundled tracks and the tracked reports kept apart from a team's,
//! `sheet set`, `check`'s template keys, `example`, and the small things a
//! user saw (one driver card, a burn across the line, the grid entry kept,
//! formats named, a missing header asked for).

use crate::support::{Sandbox, ROOT};
use serde_json::Value;
use std::path::Path;

/// `vera-rig ARGS` run in `dir` (not the checkout), with the sandbox's sheet.
fn in_dir(sb: &Sandbox, dir: &Path, args: &[&str]) -> assert_cmd::assert::Assert {
    let mut c = assert_cmd::Command::cargo_bin("vera-rig").unwrap();
    c.current_dir(dir).args(args).arg("--data").arg(sb.sheet());
    c.assert()
}

fn stdout_json(a: assert_cmd::assert::Assert) -> Value {
    serde_json::from_slice(&a.success().get_output().stdout).unwrap()
}

fn stderr(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stderr).to_string()
}

#[test]
fn a_strategy_file_races_on_its_own_track_and_laps_and_another_is_said() {
    let sb = Sandbox::new();
    let dir = sb.dir.path();
    in_dir(
        &sb,
        dir,
        &[
            "optimize",
            "--track",
            "nogaro",
            "--laps",
            "2",
            "--step-kmh",
            "2",
        ],
    )
    .success();
    let file = "reports/strategy.json";
    for cmd in [
        vec!["simulate", "--json", "--dry-run", "--strategy-file", file],
        vec![
            "uncertainty",
            "--json",
            "--dry-run",
            "--draws",
            "10",
            "--strategy-file",
            file,
        ],
    ] {
        let a = in_dir(&sb, dir, &cmd);
        assert!(!stderr(&a).contains("warning"), "{}", stderr(&a));
        let out = stdout_json(a);
        if cmd[0] == "simulate" {
            // Two laps of Nogaro's 3636 m, not seven of Lausitz.
            assert!(
                (out["distance_m"].as_f64().unwrap() - 2.0 * 3636.0).abs() < 100.0,
                "{out}"
            );
        }
    }
    let a = in_dir(
        &sb,
        dir,
        &[
            "simulate",
            "--dry-run",
            "--strategy-file",
            file,
            "--track",
            "lausitz",
            "--laps",
            "3",
        ],
    )
    .success();
    let e = stderr(&a);
    assert!(
        e.contains("was found on `nogaro`; racing it on `lausitz`"),
        "{e}"
    );
    assert!(e.contains("was found for 2 laps; racing 3"), "{e}");
}

#[test]
fn the_bundled_tracks_are_a_list_and_none_is_written_over() {
    assert_eq!(vera_rig::io::BUNDLED_TRACKS, ["ims", "lausitz", "nogaro"]);
    for name in vera_rig::io::BUNDLED_TRACKS {
        assert!(Path::new(ROOT)
            .join(format!("data/tracks/{name}.csv"))
            .is_file());
    }
    let sb = Sandbox::new();
    let before = std::fs::read(Path::new(ROOT).join("data/tracks/ims.csv")).unwrap();
    let a = in_dir(
        &sb,
        sb.dir.path(),
        &[
            "track",
            &format!("{ROOT}/data/centerlines/ims-centerline.csv"),
            "--out",
            &format!("{ROOT}/data/tracks/ims.csv"),
        ],
    )
    .failure();
    assert!(
        stderr(&a).contains("one of the project's bundled tracks"),
        "{}",
        stderr(&a)
    );
    let a = in_dir(
        &sb,
        sb.dir.path(),
        &[
            "simulate",
            "--log",
            &format!("{ROOT}/data/tracks/lausitz.csv"),
        ],
    )
    .failure();
    assert!(stderr(&a).contains("bundled tracks"));
    assert_eq!(
        before,
        std::fs::read(Path::new(ROOT).join("data/tracks/ims.csv")).unwrap()
    );
}

#[test]
fn a_teams_sheet_keeps_its_figures_out_of_the_tracked_reports() {
    // In the checkout, with --reports left to its default: the sandbox's sheet is not Vera's.
    let sb = Sandbox::new();
    // (check writes nothing, so the checkout stays as it is.)
    let a = in_dir(&sb, Path::new(ROOT), &["check"]).success();
    assert!(
        stderr(&a).contains("go to reports/vera-data"),
        "{}",
        stderr(&a)
    );
    // Given, --reports is taken as it is; outside the checkout, reports/ is the team's own.
    let a = in_dir(&sb, sb.dir.path(), &["check"]).success();
    assert!(!stderr(&a).contains("tracked figures"), "{}", stderr(&a));
}

#[test]
fn sheet_set_writes_through_the_lock_and_refuses_what_it_cannot_check() {
    let sb = Sandbox::new();
    let dir = sb.dir.path();
    let out = stdout_json(in_dir(
        &sb,
        dir,
        &[
            "sheet",
            "set",
            "track_width=0.61",
            "--ci95",
            "0.60,0.62",
            "--note",
            "tape",
            "--json",
        ],
    ));
    assert_eq!(out["parameters"]["track_width"]["value"], 0.61);
    let p = &sb.sheet_json()["parameters"]["track_width"];
    assert_eq!(p["source"]["kind"], "measured");
    assert_eq!(p["source"]["note"], "tape");
    assert_eq!(p["ci95"], serde_json::json!([0.6, 0.62]));
    in_dir(
        &sb,
        dir,
        &[
            "sheet",
            "set",
            "wheel_radius=0.25",
            "--assumed",
            "--note",
            "guess",
        ],
    )
    .success();
    assert_eq!(
        sb.sheet_json()["parameters"]["wheel_radius"]["source"]["kind"],
        "assumed"
    );
    let before = sb.sheet_bytes();
    for (args, says) in [
        (
            vec!["trak_width=0.6", "--note", "x"],
            "did you mean track_width",
        ),
        (
            vec!["wheel_radius=250", "--unit", "mm", "--note", "x"],
            "convert the value",
        ),
        (vec!["mass_total=-1", "--note", "x"], "expected a mass"),
        (vec!["mass_total=80"], "--note TEXT is needed"),
        (
            vec!["mass_total=80", "--ci95", "81,82", "--note", "x"],
            "does not hold the value",
        ),
        (
            vec!["resistance_source=sideways"],
            "expected one of components, coastdown",
        ),
        (vec!["powertrain=electric"], "would no longer make a car"),
    ] {
        let mut all = vec!["sheet", "set"];
        all.extend(args);
        let a = in_dir(&sb, dir, &all).failure();
        assert!(stderr(&a).contains(says), "{all:?}: {}", stderr(&a));
    }
    assert_eq!(before, sb.sheet_bytes(), "a refused set wrote the sheet");
}

#[test]
fn check_lists_the_template_keys_and_where_their_range_cannot_race() {
    let sb = Sandbox::new();
    std::fs::remove_file(sb.sheet()).unwrap();
    in_dir(&sb, sb.dir.path(), &["init"]).success();
    let out = stdout_json(in_dir(&sb, sb.dir.path(), &["check", "--json"]));
    let keys = out["template_keys"].as_array().unwrap();
    assert!(keys.len() >= 30, "{}", keys.len());
    // Ranked: a key whose range cannot race comes first.
    assert!(keys[0]["economy"]
        .as_array()
        .unwrap()
        .iter()
        .any(Value::is_null));
    // The track width moves km/L by less than 0.01 % over 0.3–1.5 m (the cornering load only).
    let width = keys.iter().find(|k| k["key"] == "track_width").unwrap();
    let (a, b) = (
        width["economy"][0].as_f64().unwrap(),
        width["economy"][1].as_f64().unwrap(),
    );
    assert!((a / b - 1.0).abs() < 1e-4, "{width}");
    // Ranked by the span: the spans fall down the list (after those that cannot race).
    let spans: Vec<f64> = keys
        .iter()
        .filter_map(|k| Some((k["economy"][0].as_f64()? - k["economy"][1].as_f64()?).abs()))
        .collect();
    assert!(spans.windows(2).all(|w| w[0] >= w[1]), "{spans:?}");
    let warned: Vec<&str> = out["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["key"].as_str().unwrap())
        .collect();
    assert!(warned.contains(&"mass_total"), "{warned:?}");
    // Vera's sheet holds no template values.
    let vera = crate::support::bundled_json(&["check"]);
    assert!(vera["template_keys"].as_array().unwrap().is_empty());
}

#[test]
fn example_writes_synthetic_files_and_never_replaces_one() {
    let sb = Sandbox::new();
    let dir = sb.dir.path();
    let out = stdout_json(in_dir(&sb, dir, &["example", "ex", "--json"]));
    let files = out["files"].as_array().unwrap();
    assert_eq!(files.len(), 14);
    let cg = std::fs::read_to_string(dir.join("ex/cg.csv")).unwrap();
    assert!(cg.starts_with("# SYNTHETIC"));
    let a = in_dir(&sb, dir, &["example", "ex"]).failure();
    assert!(stderr(&a).contains("already there"), "{}", stderr(&a));
    assert_eq!(cg, std::fs::read_to_string(dir.join("ex/cg.csv")).unwrap());
}

#[test]
fn small_things_a_user_saw() {
    let sb = Sandbox::new();
    let dir = sb.dir.path();
    // One driver card with the DP: the burn map's.
    let a = in_dir(
        &sb,
        dir,
        &[
            "optimize",
            "--method",
            "dp",
            "--laps",
            "2",
            "--lap-invariant",
            "--dry-run",
        ],
    )
    .success();
    let text = String::from_utf8_lossy(&a.get_output().stdout).to_string();
    assert_eq!(text.matches("driver card").count(), 1, "{text}");
    // No burn position beyond the lap is printed (a burn across the line stops "of the next lap").
    let lap_m = vera_rig::io::read_track(Path::new("lausitz"))
        .unwrap()
        .lap_m;
    let map = &text[text.find("driver card of the burn map").unwrap()..];
    for pair in map
        .split_whitespace()
        .filter(|w| w.contains('→') && !w.contains('('))
    {
        let stop = pair.split('→').nth(1).unwrap();
        if let Ok(m) = stop.parse::<f64>() {
            assert!(m <= lap_m + 0.5, "{pair} in {map}");
        }
    }
    // The DP's 1 km/h comparison grid does not replace a finer grid run's entry.
    in_dir(&sb, dir, &["optimize", "--laps", "2", "--step-kmh", "0.5"]).success();
    let grid = |d: &Path| -> Value {
        let s: Value =
            serde_json::from_slice(&std::fs::read(d.join("reports/strategy.json")).unwrap())
                .unwrap();
        s["grid"].clone()
    };
    let fine = grid(dir);
    let a = in_dir(&sb, dir, &["optimize", "--method", "dp", "--laps", "2"]).success();
    assert!(String::from_utf8_lossy(&a.get_output().stdout).contains("keeps the grid entry"));
    assert_eq!(fine, grid(dir));
    // A TCX file given to `track` is named as such.
    let tcx = sb.write(
        "ride.tcx",
        "<?xml version=\"1.0\"?>\n<TrainingCenterDatabase></TrainingCenterDatabase>\n",
    );
    let a = in_dir(
        &sb,
        dir,
        &["track", tcx.to_str().unwrap(), "--out", "t.csv"],
    )
    .failure();
    assert!(stderr(&a).contains("a Garmin TCX file"), "{}", stderr(&a));
    // A CSV without its header row is asked about it.
    let runs = sb.write("runs.csv", "1,1,0,36.0\n1,2,1,35.0\n");
    let a = in_dir(&sb, dir, &["spindown", runs.to_str().unwrap()]).failure();
    assert!(stderr(&a).contains("no header row?"), "{}", stderr(&a));
}

//! README's "Your own car" and "Your own track" blocks, run as they are
//! written from a directory outside the checkout (issue 30): every
//! `vera-rig` line succeeds, no file of the checkout's `data/`, `rigs/` and
//! `reports/` changes, and the walkthrough's SYNTHETIC example car is found
//! by its rigs (the truth within 1.5 half-widths of each 95 % interval, one
//! fixed seed; the rigs' coverage over many seeds is the rig power study's).
//! After it, the second car's own JSON: `check` usable, `calibrate --log`
//! within 1 % of the truth, `uncertainty` lists assumed shares, a lighter
//! car goes further, and `diagnose` names nothing on a clean log.

use crate::support::ROOT;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use vera_rig::synthetic::example::ExampleCar;

/// The lines of the first ```sh block after `heading` in README.md.
fn block(readme: &str, heading: &str) -> Vec<String> {
    let from = readme.find(heading).expect("README has the heading");
    let rest = &readme[from..];
    let start = rest
        .find("```sh\n")
        .expect("a sh block follows the heading")
        + 6;
    let end = rest[start..].find("```").expect("the block ends") + start;
    rest[start..end].lines().map(str::to_string).collect()
}

/// A shell line's words: `#` outside quotes ends it, double quotes group.
fn words(line: &str) -> Vec<String> {
    let (mut out, mut word, mut quoted, mut any) = (vec![], String::new(), false, false);
    for c in line.chars() {
        match c {
            '"' => {
                quoted = !quoted;
                any = true;
            }
            '#' if !quoted => break,
            c if c.is_whitespace() && !quoted => {
                if any {
                    out.push(std::mem::take(&mut word));
                    any = false;
                }
            }
            c => {
                word.push(c);
                any = true;
            }
        }
    }
    if any {
        out.push(word);
    }
    out
}

/// Run one README line's command in `dir`: it succeeds, and its text says
/// no NaN, inf or zero-width interval (issue 29 item 6 on generated inputs).
/// Its stdout.
fn run_line(bin: &Path, args: &[String], dir: &Path, line: &str) -> String {
    let out = std::process::Command::new(bin)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "`{line}` failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let said = String::from_utf8_lossy(&out.stdout).to_string();
    if let Some(why) = crate::support::not_a_number(&said, None) {
        panic!("`{line}`: {why}:\n{said}");
    }
    said
}

/// Every file under the checkout's data/, rigs/ and reports/, with a hash of its bytes.
fn checkout_files() -> BTreeMap<PathBuf, u64> {
    use std::hash::{Hash, Hasher};
    fn walk(dir: &Path, out: &mut BTreeMap<PathBuf, u64>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if let Ok(bytes) = std::fs::read(&p) {
                let mut h = std::collections::hash_map::DefaultHasher::new();
                bytes.hash(&mut h);
                out.insert(p, h.finish());
            }
        }
    }
    let mut out = BTreeMap::new();
    for d in ["data", "rigs", "reports"] {
        walk(&Path::new(ROOT).join(d), &mut out);
    }
    out
}

#[test]
fn the_readme_walkthrough_runs_from_another_directory_and_leaves_the_checkout_unchanged() {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    let mut lines = block(&readme, "## Your own car\n");
    lines.extend(block(&readme, "## Your own track\n"));
    let before = checkout_files();
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("our-car");
    std::fs::create_dir_all(&work).unwrap();
    let bin = assert_cmd::cargo::cargo_bin("vera-rig");
    let mut ran = 0;
    for line in &lines {
        let w = words(line);
        match w.first().map(String::as_str) {
            None => continue,
            // Line 0: the build and the move into the team's directory, which this test is.
            Some("cargo") => continue,
            Some("vera-rig") => {}
            Some(other) => panic!("README's walkthrough runs `{other}`: only vera-rig lines"),
        }
        run_line(&bin, &w[1..], &work, line);
        ran += 1;
    }
    assert!(ran >= 15, "the blocks were found: {ran} commands");
    assert_eq!(before, checkout_files(), "a file of the checkout changed");

    let sheet: Value =
        serde_json::from_slice(&std::fs::read(work.join("our-car.json")).unwrap()).unwrap();
    let truth = ExampleCar::WALKTHROUGH;
    for (key, want) in [
        ("mass_total", truth.mass_kg),
        ("cg_lf", truth.cg_lf_m),
        ("cg_height", truth.cg_height_m),
        ("rolling_resistance", truth.rolling_resistance),
        ("wheel_inertia", truth.wheel_inertia_kgm2),
        ("bearing_moment", truth.bearing_moment_nm),
        ("wheel_aero_coefficient", truth.wheel_aero_nms2),
        ("owc_moment", truth.owc_moment_nm),
        (
            "coastdown_rolling_resistance",
            truth.coast_rolling_resistance,
        ),
        ("coastdown_drag_coefficient", truth.coast_drag_coefficient),
    ] {
        let q = &sheet["parameters"][key];
        assert_eq!(q["source"]["kind"], "measured", "{key}");
        let (v, ci) = (q["value"].as_f64().unwrap(), &q["ci95"]);
        let half = 0.5 * (ci[1].as_f64().unwrap() - ci[0].as_f64().unwrap());
        assert!(
            (v - want).abs() <= 1.5 * half,
            "{key}: {v} ± {half} for {want}"
        );
    }
    assert_eq!(sheet["parameters"]["wheelbase"]["value"], truth.wheelbase_m);
    let by_hand = &sheet["parameters"]["track_width"];
    assert_eq!(by_hand["value"], 0.62);
    assert_eq!(by_hand["source"]["method"], "by hand (vera-rig sheet set)");
    let eta = &sheet["parameters"]["engine_efficiency_peak"];
    assert_eq!(eta["source"]["kind"], "fitted");
    // Within 1 % (how well its interval covers is issue 29 item 3's study, not one log's).
    let fitted = eta["value"].as_f64().unwrap();
    assert!(
        (fitted / truth.engine_efficiency_peak - 1.0).abs() < 0.01,
        "{eta}"
    );
    // The figures and the strategy file are the team's, in its own reports/.
    let strategy: Value =
        serde_json::from_slice(&std::fs::read(work.join("reports/strategy.json")).unwrap())
            .unwrap();
    assert_eq!(strategy["track"], "nogaro");

    let json = |args: &[&str]| -> Value {
        let mut all = args.to_vec();
        all.extend(["--data", "our-car.json"]);
        crate::support::dry_json_in(&work, &all)
    };
    let check = json(&["check"]);
    assert_eq!(check["usable"], true);
    assert!(!check["template_keys"].as_array().unwrap().is_empty());
    // The strategy file's track is the race's: 7 laps of Nogaro's 3636 m.
    let race = json(&["simulate", "--strategy-file", "reports/strategy.json"]);
    assert!(
        (race["distance_m"].as_f64().unwrap() / 7.0 - 3636.0).abs() < 50.0,
        "{race}"
    );
    let u = json(&[
        "uncertainty",
        "--laps",
        "3",
        "--draws",
        "20",
        "--strategy-file",
        "reports/strategy.json",
    ]);
    assert!(u["shares"]
        .as_array()
        .unwrap()
        .iter()
        .any(|s| s["origin"] == "assumed" && s["share"].as_f64().unwrap() > 0.01));
    let w = json(&[
        "whatif",
        "--laps",
        "3",
        "--draws",
        "10",
        "--set",
        "mass_total=80",
    ]);
    // On the band rule (a burn map fixed in place drives a lighter car faster, not further).
    assert!(
        w["gain"]["value"].as_f64().unwrap() > 0.0,
        "a lighter car goes further: {w}"
    );
    let d = json(&["diagnose", "example/run.csv"]);
    let named = &d["diagnosis"]["effects"];
    assert_eq!(named.as_array().map(|e| e.len()), Some(0), "{named}");
}

#[test]
fn shell_words_by_hand() {
    assert_eq!(
        words(r#"vera-rig sheet set a=1 --note "tape, two ends" --data x.json  # comment"#),
        [
            "vera-rig",
            "sheet",
            "set",
            "a=1",
            "--note",
            "tape, two ends",
            "--data",
            "x.json"
        ]
    );
    assert!(words("# only a comment").is_empty());
}

#[test]
fn the_electric_export_walkthrough_runs_as_readme_says() {
    // README's "Your logger's own export": `cargo run --release -- …` lines
    // with one shell variable, run in a scratch directory as a new team
    // would; the example's clean export names nothing and the calibration
    // finds the template's idle draw.
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    let lines = block(&readme, "### Your logger's own export\n");
    let dir = tempfile::tempdir().unwrap();
    let bin = assert_cmd::cargo::cargo_bin("vera-rig");
    let mut cols = String::new();
    let mut outputs = Vec::new();
    for line in &lines {
        if let Some(v) = line.strip_prefix("COLS=") {
            cols = v.to_string();
            continue;
        }
        let w = words(line);
        assert_eq!(&w[..3], ["cargo", "run", "--release"], "{line}");
        let args: Vec<String> = w[4..].iter().map(|a| a.replace("$COLS", &cols)).collect();
        outputs.push(run_line(&bin, &args, dir.path(), line));
    }
    assert_eq!(outputs.len(), 5, "{lines:?}");
    let calibrate = &outputs[3];
    assert!(
        calibrate.contains("idle_power 7.") || calibrate.contains("idle_power 8."),
        "{calibrate}"
    );
    let diagnose = &outputs[4];
    assert!(
        diagnose.contains("effects: none") && diagnose.contains("2 sessions"),
        "{diagnose}"
    );
}

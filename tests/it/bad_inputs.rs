//! The corpus of bad (and awkward but good) inputs, for every file kind of
//! the contract: each bad one must fail with one clear message naming the
//! file (and, for a cell, the line and column), never panic, and leave the
//! sheet byte for byte as it was; BOM, CRLF and trailing spaces must work.

use assert_cmd::Command;
use std::path::Path;

use crate::support::{Sandbox, ROOT};

struct Kind {
    name: &'static str,
    /// Command line before the file; the file is inserted after `args[0]` unless `flag` names where it goes.
    args: &'static [&'static str],
    /// The option that takes the file (e.g. "--rig", "--track"), or "" for the positional.
    flag: &'static str,
    /// A required column, renamed by the missing-column case.
    required: &'static str,
    good: String,
}

fn rows(header: &str, body: impl IntoIterator<Item = String>) -> String {
    std::iter::once(header.to_string())
        .chain(body)
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

fn kinds() -> Vec<Kind> {
    let spin: Vec<String> = (0..8)
        .map(|i| format!("1,{i},{:.1}", 40.0 - 0.9 * i as f64))
        .collect();
    // A plausible coast-down (f_r 0.003, C_D·A 0.04 m², 81.5 kg, 1 s Euler
    // steps), so that its reduction lands inside the sheet's ranges.
    let coast_speeds: Vec<f64> = (0..60)
        .scan(10.0f64, |v, _| {
            let now = *v;
            *v -= 0.003 * 9.81 + 0.5 * 1.2 * 0.04 * now * now / 81.5;
            Some(now * 3.6)
        })
        .collect();
    let coast: Vec<String> = coast_speeds
        .iter()
        .enumerate()
        .map(|(i, v)| format!("1,1,{i},{v:.2}"))
        .chain(
            coast_speeds
                .iter()
                .enumerate()
                .map(|(i, v)| format!("2,-1,{i},{v:.2}")),
        )
        .collect();
    let trace: Vec<String> = (0..200)
        .map(|i| {
            format!(
                "{:.2},{:.3}",
                i as f64 * 0.05,
                20.0 * (i as f64 * 0.37).cos()
            )
        })
        .collect();
    let log =
        std::fs::read_to_string(Path::new(ROOT).join("data/runs/lausitz-synthetic.csv")).unwrap();
    vec![
        Kind {
            name: "cg",
            required: "condition",
            args: &["cg"],
            flag: "",
            good: std::fs::read_to_string(Path::new(ROOT).join("data/cg.csv")).unwrap(),
        },
        Kind {
            name: "counts",
            required: "start_deg",
            args: &["pendulum"],
            flag: "",
            good: std::fs::read_to_string(Path::new(ROOT).join("data/asphalt.csv")).unwrap(),
        },
        Kind {
            name: "pendulum-trace",
            required: "angle_deg",
            args: &["pendulum"],
            flag: "",
            good: rows("t_s,angle_deg", trace),
        },
        Kind {
            name: "inertia",
            required: "drop_m",
            args: &["inertia"],
            flag: "",
            good: std::fs::read_to_string(Path::new(ROOT).join("data/inertia.csv")).unwrap(),
        },
        Kind {
            name: "spindown",
            required: "t_s",
            args: &["spindown"],
            flag: "",
            good: rows("run,t_s,speed_kmh", spin),
        },
        Kind {
            name: "coast-summary",
            required: "v_stop_kmh",
            args: &["coastdown"],
            flag: "",
            good: "v_start_kmh,v_stop_kmh,time_s\n50,47,11.6\n33,30,20.4\n16,13,36.0\n".into(),
        },
        Kind {
            name: "coast-trace",
            required: "t_s",
            args: &["coastdown"],
            flag: "",
            good: rows("run,direction,t_s,speed_kmh", coast),
        },
        Kind {
            name: "runlog",
            required: "distance_m",
            args: &["diagnose"],
            flag: "",
            good: log,
        },
        Kind {
            name: "track",
            required: "altitude_m",
            args: &["simulate", "--laps", "1"],
            flag: "--track",
            good: std::fs::read_to_string(Path::new(ROOT).join("data/tracks/lausitz.csv")).unwrap(),
        },
    ]
}

impl Sandbox {
    fn run(&self, k: &Kind, file_name: &str, text: &str) -> std::process::Output {
        let f = self.dir.path().join(file_name);
        std::fs::write(&f, text).unwrap();
        let mut c = Command::cargo_bin("vera-rig").unwrap();
        c.current_dir(ROOT);
        c.arg(k.args[0]);
        if k.flag.is_empty() {
            c.arg(&f);
        } else {
            c.arg(k.flag).arg(&f);
        }
        c.args(&k.args[1..])
            .arg("--data")
            .arg(self.sheet())
            .arg("--reports")
            .arg(self.dir.path().join("reports"));
        c.output().unwrap()
    }
}

/// Mutations of a good file that must fail, with words the message must contain.
fn bad_cases(good: &str, required: &str) -> Vec<(&'static str, String, Vec<&'static str>)> {
    let lines: Vec<&str> = good.lines().collect();
    let hdr = lines
        .iter()
        .position(|l| !l.starts_with('#') && !l.trim().is_empty())
        .unwrap();
    let header = lines[hdr];
    let data: Vec<&str> = lines[hdr + 1..].to_vec();
    let first_cell_col = |f: &dyn Fn(&str) -> String| {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        let cells: Vec<&str> = data[1].split(',').collect();
        let last = cells.len() - 1;
        let mut c: Vec<String> = cells.iter().map(|s| s.to_string()).collect();
        c[last] = f(&c[last]);
        v[hdr + 2] = c.join(",");
        v.join("\n") + "\n"
    };
    vec![
        ("empty", String::new(), vec!["no header row"]),
        ("header only", format!("{header}\n"), vec![]),
        (
            "missing column",
            {
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                v[hdr] = header.replacen(required, "something_else", 1);
                v.join("\n") + "\n"
            },
            vec!["missing column"],
        ),
        (
            "non-numeric",
            first_cell_col(&|_| "abc".into()),
            vec!["line", "column", "`abc`"],
        ),
        (
            "nan",
            first_cell_col(&|_| "NaN".into()),
            vec!["line", "column"],
        ),
        (
            "inf",
            first_cell_col(&|_| "inf".into()),
            vec!["line", "column"],
        ),
        ("single row", format!("{header}\n{}\n", data[0]), vec![]),
        ("semicolons", good.replace(',', ";"), vec!["semicolons"]),
        (
            // A European export: semicolons between cells, commas as decimal marks.
            "semicolons and decimal commas",
            good.replace(',', ";").replace('.', ","),
            vec!["semicolons", "decimal"],
        ),
        (
            "ragged row",
            {
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                v[hdr + 1] = format!("{},extra", data[0]);
                v.join("\n") + "\n"
            },
            vec!["line", "cells"],
        ),
    ]
}

#[test]
fn every_file_kind_refuses_bad_input_clearly_and_keeps_the_sheet() {
    let sb = Sandbox::new();
    let before = std::fs::read(sb.sheet()).unwrap();
    for k in kinds() {
        for (what, text, needles) in bad_cases(&k.good, k.required) {
            let name = format!("{}-{}.csv", k.name, what.replace(' ', "-"));
            let out = sb.run(&k, &name, &text);
            let err = String::from_utf8_lossy(&out.stderr);
            // "single row" is fine for the kinds whose minimum is one row's worth of information.
            if what == "single row" && out.status.success() {
                continue;
            }
            assert!(!out.status.success(), "{} / {what}: accepted", k.name);
            assert!(
                !err.contains("panicked"),
                "{} / {what}: panic: {err}",
                k.name
            );
            assert!(
                err.contains(&name),
                "{} / {what}: the message names no file: {err}",
                k.name
            );
            for n in needles {
                assert!(
                    err.contains(n),
                    "{} / {what}: expected `{n}` in: {err}",
                    k.name
                );
            }
            assert_eq!(
                err.trim().lines().count(),
                1,
                "{} / {what}: not one paragraph: {err}",
                k.name
            );
            assert_eq!(
                std::fs::read(sb.sheet()).unwrap(),
                before,
                "{} / {what}: the sheet changed",
                k.name
            );
        }
    }
}

#[test]
fn bom_crlf_and_trailing_spaces_work() {
    let sb = Sandbox::new();
    for k in kinds() {
        let awkward = format!(
            "\u{feff}{}",
            k.good
                .lines()
                .map(|l| format!("{l}  "))
                .collect::<Vec<_>>()
                .join("\r\n")
        );
        let out = sb.run(&k, &format!("{}-awkward.csv", k.name), &awkward);
        assert!(
            out.status.success(),
            "{}: {}",
            k.name,
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn traces_refuse_time_going_back_and_duplicate_rows() {
    let sb = Sandbox::new();
    for k in kinds().into_iter().filter(|k| {
        matches!(
            k.name,
            "spindown" | "coast-trace" | "pendulum-trace" | "runlog"
        )
    }) {
        let lines: Vec<&str> = k.good.lines().collect();
        let hdr = lines.iter().position(|l| !l.starts_with('#')).unwrap();
        let mut dup: Vec<&str> = lines.clone();
        dup.insert(hdr + 3, lines[hdr + 3]);
        let out = sb.run(&k, &format!("{}-dup.csv", k.name), &(dup.join("\n") + "\n"));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains("must increase") && err.contains("line"),
            "{}: {err}",
            k.name
        );
    }
}

#[test]
fn bad_rig_files_and_sheets() {
    let sb = Sandbox::new();
    let before = std::fs::read(sb.sheet()).unwrap();
    let rig = |cmd: &str, text: &str, needles: &[&str]| {
        let f = sb.dir.path().join(format!("{cmd}-rig.json"));
        std::fs::write(&f, text).unwrap();
        let out = Command::cargo_bin("vera-rig")
            .unwrap()
            .current_dir(ROOT)
            .args([cmd, "--rig"])
            .arg(&f)
            .arg("--data")
            .arg(sb.sheet())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{cmd}: accepted {text}");
        for n in needles {
            assert!(err.contains(n), "{cmd}: expected `{n}` in {err}");
        }
    };
    for cmd in ["cg", "pendulum", "inertia", "spindown"] {
        rig(cmd, "", &["line 1"]);
        rig(cmd, "{\"wheelbase\": 1}", &["unknown field"]);
        rig(cmd, "[1, 2", &["line 1"]);
    }
    rig(
        "inertia",
        r#"{"radius_m": 0, "g_mps2": 9.81}"#,
        &["radius_m"],
    );
    rig(
        "pendulum",
        r#"{"wheel_radius_m": 0.236, "cg_below_axle_m": -0.1, "mass_kg": 39}"#,
        &["cg_below_axle_m"],
    );
    assert_eq!(std::fs::read(sb.sheet()).unwrap(), before);
    // The sheet itself: malformed, newer schema, non-finite values are refused and left alone.
    for (what, text) in [
        (
            "malformed",
            "{\"schema\": 1, \"parameters\": {\n".to_string(),
        ),
        ("newer", "{\"schema\": 2, \"parameters\": {}}".to_string()),
        ("empty", String::new()),
    ] {
        std::fs::write(sb.sheet(), &text).unwrap();
        let out = Command::cargo_bin("vera-rig")
            .unwrap()
            .current_dir(ROOT)
            .args(["pendulum", "--data"])
            .arg(sb.sheet())
            .output()
            .unwrap();
        assert!(!out.status.success(), "{what}");
        assert_eq!(
            std::fs::read_to_string(sb.sheet()).unwrap(),
            text,
            "{what}: overwritten"
        );
    }
}

#[test]
fn eight_reductions_at_once_all_land() {
    let sb = Sandbox::new();
    let jobs: Vec<Vec<&str>> = vec![
        vec!["cg"],
        vec!["pendulum"],
        vec![
            "pendulum",
            "data/asphalt-light.csv",
            "--rig",
            "rigs/pendulum-light.json",
            "--key",
            "rolling_resistance_light",
        ],
        vec![
            "pendulum",
            "data/wet.csv",
            "--key",
            "rolling_resistance_wet",
        ],
        vec!["inertia"],
        vec!["spindown"],
        vec!["coastdown"],
        vec![
            "pendulum",
            "data/pendulum-trace.csv",
            "--key",
            "rolling_resistance_trace",
        ],
    ];
    let children: Vec<_> = jobs
        .iter()
        .map(|args| {
            std::process::Command::new(assert_cmd::cargo::cargo_bin("vera-rig"))
                .current_dir(ROOT)
                .args(args)
                .arg("--data")
                .arg(sb.sheet())
                .arg("--dry-run")
                .arg("--reports")
                .arg(sb.dir.path().join("r"))
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    // Dry runs first, to warm the binary; then the real, concurrent ones.
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let children: Vec<_> = jobs
        .iter()
        .map(|args| {
            std::process::Command::new(assert_cmd::cargo::cargo_bin("vera-rig"))
                .current_dir(ROOT)
                .args(args)
                .arg("--data")
                .arg(sb.sheet())
                .arg("--reports")
                .arg(sb.dir.path().join("r"))
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(sb.sheet()).unwrap()).unwrap();
    for k in [
        "cg_height",
        "rolling_resistance",
        "rolling_resistance_light",
        "rolling_resistance_wet",
        "wheel_inertia",
        "bearing_moment",
        "coastdown_drag_coefficient",
        "rolling_resistance_trace",
    ] {
        assert_eq!(s["parameters"][k]["source"]["kind"], "measured", "{k} lost");
    }
}

#[test]
fn a_writer_killed_mid_write_never_tears_the_sheet() {
    let sb = Sandbox::new();
    let original: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sb.sheet()).unwrap()).unwrap();
    let old = original["parameters"]["wheel_inertia"]["value"]
        .as_f64()
        .unwrap();
    for i in 0..30u64 {
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("vera-rig"))
            .current_dir(ROOT)
            .args(["inertia", "--data"])
            .arg(sb.sheet())
            .arg("--reports")
            .arg(sb.dir.path().join("r"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Kill it at a different moment each time (SIGKILL: no clean-up runs).
        std::thread::sleep(std::time::Duration::from_millis(i * 3 % 40));
        let _ = child.kill();
        let _ = child.wait();
        let text = std::fs::read(sb.sheet()).unwrap();
        let s: serde_json::Value = serde_json::from_slice(&text)
            .unwrap_or_else(|e| panic!("torn sheet after kill {i}: {e}"));
        let v = s["parameters"]["wheel_inertia"]["value"].as_f64().unwrap();
        assert!(
            v == old || (v - 0.04036).abs() < 1e-4,
            "kill {i}: wheel_inertia {v}"
        );
        assert_eq!(
            s["parameters"]["cg_height"],
            original["parameters"]["cg_height"]
        );
    }
}

#[test]
fn a_million_row_trace_is_read_and_fitted_quickly() {
    // A 1 kHz spin-down log: 1,000,000 rows.
    let (i, r, b, c) = (0.0404f64, 0.236f64, 0.00053f64, 1.54e-5f64);
    let k = (c / b).sqrt();
    let w0 = 40.5 / 3.6 / r;
    let mut text = String::from("run,t_s,speed_kmh\n");
    for n in 0..1_000_000u32 {
        let t = n as f64 * 0.0005;
        let w = ((w0 * k).atan() - (b * c).sqrt() * t / i).tan() / k;
        text.push_str(&format!("1,{t:.4},{:.3}\n", w * r * 3.6));
    }
    let sb = Sandbox::new();
    let f = sb.dir.path().join("big.csv");
    std::fs::write(&f, text).unwrap();
    let t0 = std::time::Instant::now();
    let out = Command::cargo_bin("vera-rig")
        .unwrap()
        .current_dir(ROOT)
        .arg("spindown")
        .arg(&f)
        .args(["--dry-run", "--json", "--data"])
        .arg(sb.sheet())
        .output()
        .unwrap();
    let secs = t0.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let bm = j["parameters"]["bearing_moment"]["value"].as_f64().unwrap();
    assert!((bm / b - 1.0).abs() < 0.01, "{bm}");
    assert!(secs < 20.0, "{secs} s");
}

/// Issue 29 item 1: what `check` refuses, no command that builds a car runs
/// on: each refusal (a value relabelled in another unit, a value out of its
/// hard range) through every race command, `diagnose` and `calibrate`, each
/// failing with `check`'s own words for the key, the sheet unchanged.
#[test]
fn every_command_that_builds_a_car_refuses_what_check_refuses() {
    let refusals: [(&str, &str, f64); 4] = [
        ("wheelbase", "mm", 1410.0),
        ("mass_total", "g", 80600.0),
        ("gear_ratio", "1", 0.01),
        ("rolling_resistance", "1", 0.5),
    ];
    for (key, unit, value) in refusals {
        let sb = Sandbox::new();
        let mut sheet = sb.sheet_json();
        sheet["parameters"][key]["unit"] = unit.into();
        sheet["parameters"][key]["value"] = value.into();
        std::fs::write(sb.sheet(), serde_json::to_string_pretty(&sheet).unwrap()).unwrap();
        let before = sb.sheet_bytes();
        let check = sb.fails(&["check"]);
        // check's own words for the key: every command must say the same.
        let line = check
            .lines()
            .find(|l| l.contains(key))
            .unwrap_or_else(|| panic!("check does not name {key}: {check}"));
        let said = line.split_once(": ").map_or(line, |(_, rest)| rest).trim();
        let log = format!("{ROOT}/data/runs/lausitz-synthetic.csv");
        for args in [
            vec!["simulate"],
            vec!["optimize", "--laps", "1", "--step-kmh", "5"],
            vec!["uncertainty", "--draws", "10"],
            vec!["whatif", "--set", "air_density=1.2", "--draws", "2"],
            vec!["diagnose", log.as_str(), "--apply"],
            vec!["calibrate", "--log", log.as_str()],
            vec!["calibrate"],
        ] {
            let e = sb.fails(&args);
            assert!(
                e.contains(said) && e.contains(key),
                "{key} in {unit}, {args:?}: `{said}` not in: {e}"
            );
        }
        assert_eq!(
            before,
            sb.sheet_bytes(),
            "{key}: a refused run wrote the sheet"
        );
    }
}

/// Issue 31 item 8: a negative resistance (here a bearing moment of −0.05 N m,
/// which raced Vera at 75 km/h for 27,495 km/L) is refused by `check` and by
/// every command that builds the car.
#[test]
fn a_negative_resistance_is_no_car() {
    let sb = Sandbox::new();
    let mut sheet = sb.sheet_json();
    sheet["parameters"]["bearing_moment"]["value"] = (-0.05).into();
    std::fs::write(sb.sheet(), serde_json::to_string_pretty(&sheet).unwrap()).unwrap();
    for args in [
        vec!["check"],
        vec!["simulate"],
        vec!["optimize", "--laps", "1"],
    ] {
        let e = sb.fails(&args);
        assert!(
            e.contains("bearing_moment") && e.contains("feed the car energy"),
            "{args:?}: {e}"
        );
    }
}

/// Issue 31 item 9: `calibrate` on a sheet whose car cannot burn the report's
/// strategy-0 fuel blames the sheet, not "report section D.4", and prints no NaN.
#[test]
fn calibrate_blames_the_sheet_not_the_report() {
    let sb = Sandbox::new();
    let mut sheet = sb.sheet_json();
    sheet["parameters"]["drag_coefficient"]["value"] = 2.9.into();
    sheet["parameters"]["rolling_resistance"]["value"] = 0.09.into();
    std::fs::write(sb.sheet(), serde_json::to_string_pretty(&sheet).unwrap()).unwrap();
    let e = sb.fails(&["calibrate"]);
    assert!(
        e.contains("vera-data.json") && e.contains("the sheet's car is not the report's"),
        "{e}"
    );
    assert!(!e.contains("NaN") && !e.contains("D.4"), "{e}");
}

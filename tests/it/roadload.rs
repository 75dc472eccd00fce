//! `roadload` and the readers of real power logs: synthetic rides from the
//! independent generator (`synthetic::powerride`) recovered within their
//! intervals, separability said, a hidden ΔCdA named, the electric car's
//! quirky export read with `--columns`, bad input named, and every real
//! file of `../shared/real/goldencheetah/` reduced without a number that is
//! not one.

use super::support::{Sandbox, ROOT};
use proptest::prelude::*;
use serde_json::Value;
use std::path::PathBuf;
use vera_rig::synthetic::powerride::{
    protocol, quirky_export, ride, tidy_csv, RideTruth, Sensor, QUIRKY_COLUMNS,
};

const TRUTH: RideTruth = RideTruth::STUDY;

const SENSOR: Sensor = Sensor::STUDY;

/// The flags that tell roadload the truth's assumed values (C_rr held at 0.0045: not the truth).
const ASSUMED: [&str; 12] = [
    "--mass-kg",
    "80",
    "--rotating-kg",
    "1.5",
    "--air-density",
    "1.2",
    "--drive-efficiency",
    "0.97",
    "--rolling-resistance",
    "0.0045",
    "--altitude",
    "flat",
];

fn roadload(sb: &Sandbox, files: &[PathBuf], extra: &[&str]) -> Value {
    let mut args: Vec<String> = vec!["roadload".into()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    args.extend(ASSUMED.iter().map(|s| s.to_string()));
    args.extend(extra.iter().map(|s| s.to_string()));
    args.push("--dry-run".into());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    sb.json(&refs)
}

fn holds(v: &Value, truth: f64) -> bool {
    let ci = v["ci95"].as_array().unwrap();
    ci[0].as_f64().unwrap() <= truth && truth <= ci[1].as_f64().unwrap()
}

#[test]
fn a_ride_at_many_speeds_separates_rolling_from_drag_and_covers_both() {
    let sb = Sandbox::new();
    let stretches = protocol(&[4.0, 6.0, 8.0, 10.0, 12.0], 60.0, 20.0);
    let mut covered = 0;
    for seed in 1..=4u64 {
        let f = sb.write(
            &format!("ride{seed}.csv"),
            &tidy_csv(&ride(&TRUTH, &stretches, &SENSOR, seed), "five speeds"),
        );
        let out = roadload(&sb, &[f], &[]);
        assert_eq!(
            out["details"]["separable"], true,
            "{}",
            out["details"]["separability"]
        );
        let p = &out["parameters"];
        let ok = holds(&p["roadload_rolling_resistance"], TRUTH.rolling_resistance)
            && holds(&p["roadload_drag_area"], TRUTH.drag_area_m2);
        covered += usize::from(ok);
        // The coasting pins η: fitted, and within its interval of the truth.
        assert_eq!(out["details"]["drive_efficiency_fitted"], true);
        assert!(
            holds(&p["roadload_drive_efficiency"], TRUTH.efficiency),
            "{}",
            p["roadload_drive_efficiency"]
        );
    }
    assert!(covered >= 3, "C_rr and CdA covered on {covered} of 4 seeds");
}

#[test]
fn one_speed_cannot_separate_them_and_the_drag_area_is_given_at_the_held_rolling_resistance() {
    let sb = Sandbox::new();
    let stretches = protocol(&[10.0], 360.0, 0.0);
    let f = sb.write(
        "steady.csv",
        &tidy_csv(&ride(&TRUTH, &stretches, &SENSOR, 7), "one speed"),
    );
    let out = roadload(&sb, &[f], &[]);
    assert_eq!(out["details"]["separable"], false);
    let p = &out["parameters"];
    assert!(
        p.get("roadload_rolling_resistance").is_none(),
        "not separable: no C_rr written"
    );
    let note = p["roadload_drag_area"]["source"]["note"].as_str().unwrap();
    assert!(
        note.contains("held rolling resistance 0.0045") && note.contains("cannot tell"),
        "{note}"
    );
    // Held 10 % off the truth with a ±25 % assumed range: the interval still holds the truth.
    assert!(
        holds(&p["roadload_drag_area"], TRUTH.drag_area_m2),
        "{}",
        p["roadload_drag_area"]
    );
    let und = out["diagnosis"]["undecidable"].as_array().unwrap();
    assert_eq!(und[0]["effects"][0], "speed-linear");
}

#[test]
fn a_hidden_drag_area_difference_of_a_hundredth_is_named() {
    let sb = Sandbox::new();
    let stretches = protocol(&[8.0, 10.0, 12.0], 200.0, 0.0);
    let mut files = Vec::new();
    for (k, cda) in [0.30, 0.31].iter().enumerate() {
        let t = RideTruth {
            drag_area_m2: *cda,
            ..TRUTH
        };
        files.push(sb.write(
            &format!("config{k}.csv"),
            &tidy_csv(
                &ride(&t, &stretches, &SENSOR, 11 + k as u64),
                "configuration",
            ),
        ));
    }
    let out = roadload(&sb, &files, &["--by", "file", "--labels", "base,wider"]);
    let d = &out["details"]["differences"][0];
    assert_eq!(d["a"], "wider");
    let ci = d["drag_area"]["ci95"].as_array().unwrap();
    let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
    assert!(lo > 0.0, "the difference is named: [{lo}, {hi}]");
    assert!(
        lo <= 0.01 && 0.01 <= hi,
        "and its interval holds 0.01: [{lo}, {hi}]"
    );
    assert_eq!(
        out["details"]["configurations"].as_array().unwrap().len(),
        2
    );
    // The sheet is not written with --by.
    assert!(out["parameters"].as_object().unwrap().is_empty());
}

#[test]
fn the_electric_cars_quirky_export_is_read_with_columns() {
    let sb = Sandbox::new();
    let truth = RideTruth {
        mass_kg: 141.0,
        rotating_kg: 2.0,
        drag_area_m2: 0.25,
        rolling_resistance: 0.004,
        efficiency: 0.8,
        ..TRUTH
    };
    let a = ride(&truth, &protocol(&[6.0, 9.0], 150.0, 0.0), &SENSOR, 3);
    let b = ride(&truth, &protocol(&[7.5, 9.5], 150.0, 0.0), &SENSOR, 4);
    let (text, q) = quirky_export(&[a, b], 37, 5);
    let f = sb.write("car.csv", &text);
    let out = sb.json(&[
        "roadload",
        f.to_str().unwrap(),
        "--columns",
        QUIRKY_COLUMNS,
        "--mass-kg",
        "141",
        "--rotating-kg",
        "2",
        "--air-density",
        "1.2",
        "--drive-efficiency",
        "0.8",
        "--rolling-resistance",
        "0.004",
        "--altitude",
        "flat",
        "--dry-run",
    ]);
    let s = &out["details"]["logs"][0]["summary"];
    assert_eq!(s["rows"], q.rows as u64);
    assert_eq!(s["sessions"], 2, "clock and energy reset: two sessions");
    assert_eq!(
        s["stalls"], q.stalls as u64,
        "each 2 s stale fix is a stall"
    );
    assert_eq!(
        s["samples"].as_u64().unwrap() as usize,
        q.fixes + q.stalls,
        "one sample per fix (and one per stale stretch)"
    );
    assert!(
        s["receive_bursts"].as_u64().unwrap() > 1000,
        "bursts said: {s}"
    );
    assert_eq!(s["clock"], "the logger's clock");
    assert!(
        holds(&out["parameters"]["roadload_drag_area"], 0.25),
        "{}",
        out["parameters"]["roadload_drag_area"]
    );
}

#[test]
fn bad_power_logs_are_named() {
    let sb = Sandbox::new();
    let fail = |args: &[&str]| sb.fails(&[args, &["--dry-run"]].concat());
    let f = sb.write("short.csv", "1,10,200\n2,10,200,9\n");
    let e = fail(&[
        "roadload",
        f.to_str().unwrap(),
        "--columns",
        "t_s,speed_mps,power_w",
    ]);
    assert!(
        e.contains("line 2") && e.contains("4 cells but 3 columns"),
        "{e}"
    );
    let e = fail(&[
        "roadload",
        f.to_str().unwrap(),
        "--columns",
        "t_s,speed,power_w",
    ]);
    assert!(e.contains("`speed`") && e.contains("speed_kmh"), "{e}");
    let f = sb.write("nopower.csv", "t_s,speed_kmh\n1,30\n2,30\n");
    let e = fail(&["roadload", f.to_str().unwrap()]);
    assert!(
        e.contains("no drive power") && e.contains("power_w") && e.contains("current_a"),
        "{e}"
    );
    let f = sb.write(
        "back.csv",
        "t_s,speed_kmh,power_w\n500,30,100\n501,30,100\n499.5,30,100\n",
    );
    let e = fail(&["roadload", f.to_str().unwrap()]);
    assert!(e.contains("line 4") && e.contains("backwards"), "{e}");
    let f = sb.write("noheader.csv", "1,30,100\n2,30,100\n");
    let e = fail(&["roadload", f.to_str().unwrap()]);
    assert!(
        e.contains("No header row?") && e.contains("--columns"),
        "{e}"
    );
}

fn real_dir() -> PathBuf {
    PathBuf::from(ROOT).join("../shared/real/goldencheetah")
}

/// Every number in a JSON value is finite, and every ci95 has width.
fn no_false_numbers(v: &Value, path: &str) {
    match v {
        Value::Object(m) => {
            if let Some(Value::Array(ci)) = m.get("ci95") {
                let (a, b) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
                assert!(b > a, "{path}.ci95 has no width: [{a}, {b}]");
            }
            for (k, x) in m {
                no_false_numbers(x, &format!("{path}.{k}"));
            }
        }
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| no_false_numbers(x, &format!("{path}[{i}]"))),
        Value::Number(n) => assert!(n.as_f64().is_some_and(f64::is_finite), "{path} = {n}"),
        _ => {}
    }
}

#[test]
fn every_real_velodrome_ride_is_read_and_reduced_without_a_false_number() {
    let sb = Sandbox::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(real_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "tcx"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 10);
    for f in &files {
        let out = sb.json(&[
            "roadload",
            f.to_str().unwrap(),
            "--mass-kg",
            "80",
            "--air-density",
            "1.12",
            "--drive-efficiency",
            "0.97",
            "--rolling-resistance",
            "0.004",
            "--altitude",
            "flat",
            "--dry-run",
        ]);
        no_false_numbers(&out, "roadload");
        let cda = out["parameters"]["roadload_drag_area"]["value"]
            .as_f64()
            .unwrap();
        assert!((0.15..0.5).contains(&cda), "{}: CdA {cda}", f.display());
        // The velodrome runs hold one speed: never separable.
        assert_eq!(out["details"]["separable"], false, "{}", f.display());
    }
}

/// A real ride's samples as a tidy CSV (for garbling).
fn real_csv() -> Vec<String> {
    let f = real_dir().join("velodrome-2017-activity_1940614748.tcx");
    let log = vera_rig::powerlog::PowerLog::read(&f, None, 60.0).unwrap();
    log.samples
        .iter()
        .map(|s| {
            format!(
                "{},{},{},{}",
                s.t_s - log.samples[0].t_s,
                s.speed_mps.unwrap_or(0.0),
                s.power_w.unwrap_or(0.0),
                s.lap
            )
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]
    /// Garbled real logs: truncated rows, a column order shuffled (and named
    /// so), a session reset mid-lap. Either a clear error or a result with
    /// no NaN, no infinity and no interval without width.
    #[test]
    fn garbled_real_logs_never_print_a_false_number(cut in 0usize..600, drop_from in 0usize..600, reset_at in 0usize..600, order in 0usize..6) {
        let rows = real_csv();
        let perms = [[0, 1, 2, 3], [1, 0, 2, 3], [2, 1, 0, 3], [3, 2, 1, 0], [0, 2, 1, 3], [1, 2, 3, 0]];
        let names = ["t_s", "speed_mps", "power_w", "lap"];
        let p = perms[order];
        let mut text = String::new();
        for (k, r) in rows.iter().enumerate().take(rows.len().saturating_sub(cut)) {
            let mut cells: Vec<String> = r.split(',').map(str::to_string).collect();
            if k == reset_at {
                // The logger restarts: its clock from 0 again.
                let t: f64 = cells[0].parse().unwrap();
                cells[0] = format!("{}", t - t.floor());
            }
            if k >= reset_at {
                let t: f64 = cells[0].parse().unwrap();
                let t0: f64 = rows[reset_at.min(rows.len() - 1)].split(',').next().unwrap().parse().unwrap();
                cells[0] = format!("{}", t - t0.floor());
            }
            let mut line: Vec<String> = p.iter().map(|&i| cells[i].clone()).collect();
            if k >= drop_from && k % 7 == 0 {
                line.pop(); // a truncated row
            }
            text.push_str(&line.join(","));
            text.push('\n');
        }
        let sb = Sandbox::new();
        let f = sb.write("garbled.csv", &text);
        let columns: Vec<&str> = p.iter().map(|&i| names[i]).collect();
        let out = sb.cmd(&["roadload", f.to_str().unwrap(), "--columns", &columns.join(","), "--mass-kg", "80", "--air-density", "1.12", "--drive-efficiency", "0.97", "--rolling-resistance", "0.004", "--altitude", "flat", "--dry-run", "--json"]).output().unwrap();
        if out.status.success() {
            let v: Value = serde_json::from_slice(&out.stdout).unwrap();
            no_false_numbers(&v, "roadload");
        } else {
            let e = String::from_utf8_lossy(&out.stderr);
            prop_assert!(e.contains("garbled.csv"), "the error names the file: {e}");
        }
    }
}

#[test]
fn diagnose_and_calibrate_read_a_run_log_without_a_header_through_columns() {
    let sb = Sandbox::new();
    let text = std::fs::read_to_string(PathBuf::from(ROOT).join("data/runs/lausitz-synthetic.csv"))
        .unwrap();
    // The same log without its header row, its columns reordered with one skipped.
    let mut out = String::new();
    for l in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let c: Vec<&str> = l.split(',').collect();
        out.push_str(&format!(
            "{},{},x,{},{},{},{}\n",
            c[2], c[0], c[1], c[3], c[4], c[5]
        ));
    }
    let f = sb.write("headerless.csv", &out);
    let cols = "speed_kmh,t_s,-,distance_m,engine,lap,fuel_ml";
    let a = sb.json(&[
        "diagnose",
        f.to_str().unwrap(),
        "--columns",
        cols,
        "--dry-run",
    ]);
    let b = sb.json(&["diagnose", "data/runs/lausitz-synthetic.csv", "--dry-run"]);
    assert_eq!(
        a["diagnosis"], b["diagnosis"],
        "the same diagnosis as the headed log"
    );
    assert_eq!(
        a["details"]["log"]["samples"],
        b["details"]["log"]["samples"]
    );
    let c = sb.json(&[
        "calibrate",
        "--log",
        f.to_str().unwrap(),
        "--columns",
        cols,
        "--dry-run",
    ]);
    assert_eq!(c["details"]["log"]["laps"], 7);
    // A unit this reader does not take is named, with the way to read it.
    let e = sb.fails(&[
        "diagnose",
        f.to_str().unwrap(),
        "--columns",
        "t_s,distance_km,speed_kmh,engine",
        "--dry-run",
    ]);
    assert!(e.contains("`distance_km`") && e.contains("roadload"), "{e}");
    // A row with more cells than named names its line.
    let e = sb.fails(&[
        "diagnose",
        f.to_str().unwrap(),
        "--columns",
        "speed_kmh,t_s,-,distance_m,engine,lap",
        "--dry-run",
    ]);
    assert!(
        e.contains("line 1") && e.contains("--columns names 6"),
        "{e}"
    );
}

#[test]
fn a_gpx_ride_with_power_is_read() {
    let sb = Sandbox::new();
    let samples = ride(
        &TRUTH,
        &protocol(&[7.0, 9.0, 11.0], 120.0, 0.0),
        &SENSOR,
        21,
    );
    let mut gpx = String::from("<?xml version=\"1.0\"?>\n<gpx version=\"1.1\" creator=\"SYNTHETIC\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n<trk><trkseg>\n");
    let mut lat = 45.0;
    for (t, v, p, _) in &samples {
        lat += v / 111_195.0;
        gpx.push_str(&format!(
            "<trkpt lat=\"{lat:.8}\" lon=\"7.0\"><ele>200.0</ele><time>2024-06-01T10:{:02}:{:02}Z</time><extensions><power>{p:.1}</power></extensions></trkpt>\n",
            (*t as u64) / 60,
            (*t as u64) % 60
        ));
    }
    gpx.push_str("</trkseg></trk></gpx>\n");
    let f = sb.write("ride.gpx", &gpx);
    let out = roadload(&sb, &[f], &[]);
    let s = &out["details"]["logs"][0]["summary"];
    assert_eq!(s["format"], "GPX");
    assert_eq!(s["samples"].as_u64().unwrap() as usize, samples.len());
    // Speed from the positions: the drag area is still within its interval of the truth.
    assert!(
        holds(&out["parameters"]["roadload_drag_area"], TRUTH.drag_area_m2),
        "{}",
        out["parameters"]["roadload_drag_area"]
    );
}

//! Race logs from a GPS logger (issue 16): SYNTHETIC races on the study lap
//! (`ArcLap::study`), exported as a GPS logger writes them (latitude and
//! longitude with a consumer receiver's wandering error, Doppler speed),
//! map-matched onto a track built by `vera-rig track` from a noisy GPS
//! walk, and diagnosed. The power study over many seeds is
//! `examples/gps_power.rs` (seeds 1000 and up; these tests use seeds below).

use crate::support::Sandbox;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use vera_rig::diagnose::run::diagnose_run;
use vera_rig::gpslog::{from_export, from_export_with, matching::map_match, SPEED_HALF_WINDOW_S};
use vera_rig::io::measurements::RunLog;
use vera_rig::sim::race::{Car, Strategy};
use vera_rig::sim::track::Track;
use vera_rig::synthetic::gps::{export_csv, gps_export, walked_track, ArcLap, GpsError, GpsLogger};
use vera_rig::synthetic::{race_log, Logger};

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

/// The truth's track (a noise-free walk) and the team's (three GPS laps,
/// consumer receiver), built once, with their files.
struct Tracks {
    truth: Track,
    built: Track,
    built_file: PathBuf,
    _dir: tempfile::TempDir,
}

fn tracks() -> &'static Tracks {
    static T: OnceLock<Tracks> = OnceLock::new();
    T.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("truth"), dir.path().join("built"));
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        let lap = ArcLap::study();
        let exact = GpsError {
            wander_m: 0.0,
            tau_s: 60.0,
            jitter_m: 0.0,
        };
        Tracks {
            truth: walked_track(&lap, 0, &exact, 1.0, &a).unwrap(),
            built: walked_track(&lap, 7, &GpsError::CONSUMER, 3.0, &b).unwrap(),
            built_file: b.join("walked.csv"),
            _dir: dir,
        }
    })
}

fn sheet() -> vera_rig::sheet::Sheet {
    vera_rig::sheet::Sheet::read(&Path::new(crate::support::ROOT).join("data/vera-data.json"))
        .unwrap()
}

fn car(hidden: &[Value]) -> Car {
    let mut s = sheet();
    s.extensions.extend(hidden.iter().cloned());
    vera_rig::sim::car_from_sheet(&s, "car").unwrap()
}

/// A 7-lap race of the car with `hidden`, exactly logged at 1 Hz.
fn exact_race(hidden: &[Value]) -> RunLog {
    race_log(&car(hidden), &tracks().truth, &BAND, 7, &Logger::exact(1.0))
}

fn logger(seed: u64, speed: bool, engine: bool) -> GpsLogger {
    GpsLogger {
        error: GpsError::CONSUMER,
        speed_noise_kmh: speed.then_some(0.2),
        engine,
        fuel: true,
        seed,
    }
}

fn burns(engine: &[bool]) -> usize {
    (0..engine.len())
        .filter(|&i| engine[i] && (i == 0 || !engine[i - 1]))
        .count()
}

fn diagnose_json(sb: &Sandbox, log: &Path, track: &Path) -> Value {
    sb.json(&[
        "diagnose",
        log.to_str().unwrap(),
        "--track",
        track.to_str().unwrap(),
    ])
}

fn named(j: &Value) -> Vec<String> {
    j["diagnosis"]["effects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["effect"].as_str().unwrap().to_string())
        .chain(
            j["diagnosis"]["undecidable"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|u| u["effects"].as_array().unwrap().clone())
                .map(|e| e.as_str().unwrap().to_string()),
        )
        .collect()
}

#[test]
fn a_gps_export_is_matched_onto_the_built_track_and_its_cornering_found() {
    let truth = exact_race(&[json!({"effect": "cornering", "value": 0.3})]);
    let sb = Sandbox::new();
    let g = gps_export(&truth, &tracks().truth, &logger(11, true, true));
    let file = sb.write(
        "gps.csv",
        &export_csv(
            &g,
            "SYNTHETIC: a simulated race, GPS export\nprovenance: synthetic",
        ),
    );
    let j = diagnose_json(&sb, &file, &tracks().built_file);
    let gps = &j["details"]["gps"];
    assert_eq!(gps["matched"], gps["fixes"], "{gps}");
    assert_eq!(gps["laps"], 7);
    assert_eq!(gps["speed"], "logged");
    assert_eq!(gps["engine"], "logged");
    // The receiver's 1.5 m error, and the built track's own.
    assert!(gps["offset_rms_m"].as_f64().unwrap() < 4.0, "{gps}");
    assert_eq!(named(&j), ["cornering"], "{}", j["diagnosis"]);
    // The built track's arcs are within 5 % of the truth's
    // (track_build.rs), and k·a_y² with a_y = v²/R makes k scale as R²:
    // the value is within 10 % of the truth. The track was built from three
    // laps, so its file gives curvature_se, and the interval holds the
    // track's error beside the log's noise (coverage over seeds: gps_power).
    let e = &j["diagnosis"]["effects"][0];
    let k = e["value"].as_f64().unwrap();
    assert!((k / 0.3 - 1.0).abs() < 0.10, "{k}");
    let ci = [
        e["ci95"][0].as_f64().unwrap(),
        e["ci95"][1].as_f64().unwrap(),
    ];
    assert!(ci[0] <= 0.3 && 0.3 <= ci[1], "{ci:?}");
    assert!(
        j["details"]["warnings"]
            .to_string()
            .contains("includes the track's curvature error"),
        "{}",
        j["details"]["warnings"]
    );
    // The extended replay's fuel is the logged fuel within 2 %.
    let km = &j["details"]["replay"]["km_per_l"];
    let (after, measured) = (
        km["after"].as_f64().unwrap(),
        km["measured"].as_f64().unwrap(),
    );
    assert!((after / measured - 1.0).abs() < 0.02, "{km}");
}

#[test]
fn without_an_engine_column_the_burns_are_inferred_from_the_acceleration() {
    let truth = exact_race(&[]);
    let model = car(&[]);
    for (seed, speed) in [(21, true), (22, false)] {
        let g = gps_export(&truth, &tracks().truth, &logger(seed, speed, false));
        let read = from_export(&g, &model, &tracks().built).unwrap();
        let gps = read.gps.unwrap();
        assert_eq!(gps.engine, "inferred");
        assert_eq!(
            gps.burns_inferred,
            Some(burns(&truth.engine)),
            "speed {speed}"
        );
        // Every sample's state but those next to a switch (the switch time
        // is known to its σ, not to the sample).
        let agree = read
            .log
            .engine
            .iter()
            .zip(&truth.engine)
            .filter(|(a, b)| a == b)
            .count();
        let switches = 2 * burns(&truth.engine);
        assert!(
            agree + switches >= truth.engine.len(),
            "speed {speed}: {agree} of {} agree, {switches} switches",
            truth.engine.len()
        );
    }
}

#[test]
fn clean_gps_logs_name_nothing_whatever_the_export_lacks() {
    let truth = exact_race(&[]);
    let sb = Sandbox::new();
    for (seed, speed, engine) in [(31, true, true), (32, true, false), (33, false, false)] {
        let g = gps_export(&truth, &tracks().truth, &logger(seed, speed, engine));
        let file = sb.write(&format!("gps-{seed}.csv"), &export_csv(&g, "SYNTHETIC"));
        let j = diagnose_json(&sb, &file, &tracks().built_file);
        assert!(named(&j).is_empty(), "seed {seed}: {}", j["diagnosis"]);
        let warnings = j["details"]["warnings"].to_string();
        assert_eq!(warnings.contains("burns found"), !engine, "{warnings}");
        assert_eq!(warnings.contains("no logged speed"), !speed, "{warnings}");
    }
}

#[test]
fn the_speed_window_is_chosen_by_the_diagnosis() {
    // Speed from matched positions when the export has none: the centred
    // difference over ±h s. Noise falls with h and the smearing of each
    // burn's kink grows with it. Per h, over 4 clean races (printed with
    // --nocapture): the rms error against the true speed, and the clean
    // logs on which the diagnosis names an effect. The default is the h
    // with the fewest false names (the smallest rms error among ties).
    let truth = exact_race(&[]);
    let model = car(&[]);
    let mut rows = vec![];
    for h in [1.0, 2.0, 3.0] {
        let (mut sq, mut n, mut false_named) = (0.0, 0usize, 0usize);
        for seed in 41..45 {
            let g = gps_export(&truth, &tracks().truth, &logger(seed, false, true));
            let read = from_export_with(&g, &model, &tracks().built, h).unwrap();
            let m = map_match(&g, &tracks().built).unwrap();
            for (k, &j) in m.kept.iter().enumerate() {
                sq += (read.log.speed_mps[k] - truth.speed_mps[j]).powi(2);
                n += 1;
            }
            let d = diagnose_run(&model, &tracks().built, &read.log, "window").unwrap();
            false_named +=
                (!d.diagnosis.effects.is_empty() || !d.diagnosis.undecidable.is_empty()) as usize;
        }
        let rms = (sq / n as f64).sqrt() * 3.6;
        eprintln!("speed from positions, ±{h} s: rms error {rms:.3} km/h, clean logs with an effect named {false_named}/4");
        rows.push((h, rms, false_named));
    }
    let best = rows
        .iter()
        .min_by(|a, b| a.2.cmp(&b.2).then(a.1.total_cmp(&b.1)))
        .unwrap();
    assert_eq!(best.0, SPEED_HALF_WINDOW_S, "{rows:?}");
}

#[test]
fn a_stretch_off_the_track_is_named_and_a_glitch_left_out() {
    let truth = exact_race(&[]);
    let model = car(&[]);
    let mut g = gps_export(&truth, &tracks().truth, &logger(51, true, true));
    // One fix 40 m off: a glitch, left out and counted.
    g.lat_lon_deg[100][0] += 40.0 / 111_195.0;
    let read = from_export(&g, &model, &tracks().built).unwrap();
    assert_eq!(read.gps.unwrap().off_track_dropped, 1);
    // Eight in a row 40 m off: the stretch is named by its lines and times.
    for j in 300..308 {
        g.lat_lon_deg[j][0] += 40.0 / 111_195.0;
    }
    let e = from_export(&g, &model, &tracks().built)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("line {}", g.line[300]))
            && e.contains(&format!("to line {}", g.line[307]))
            && e.contains("8 fixes in a row")
            && e.contains("more than its width of 10 m, assumed"),
        "{e}"
    );
    // The same race logged elsewhere (another venue): the first fixes are named.
    let mut far = gps_export(&truth, &tracks().truth, &logger(52, true, true));
    for p in far.lat_lon_deg.iter_mut() {
        p[1] += 0.01;
    }
    let e = from_export(&far, &model, &tracks().built)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("line {}", far.line[0])), "{e}");
}

#[test]
fn a_gps_log_needs_a_track_built_from_gps_and_degrees() {
    let truth = exact_race(&[]);
    let sb = Sandbox::new();
    let g = gps_export(&truth, &tracks().truth, &logger(61, true, true));
    let file = sb.write("gps.csv", &export_csv(&g, "SYNTHETIC"));
    let f = file.to_str().unwrap();
    for (track, says) in [
        ("lausitz", "has no x_m,y_m columns"),
        ("ims", "centre line's own plane"),
    ] {
        let out = sb.cmd(&["diagnose", f, "--track", track]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(says),
            "{track}: {err}"
        );
    }
    // Metres where degrees belong: the line and the column named.
    let text = std::fs::read_to_string(&file).unwrap();
    let bad = text.replacen("\n0.000,45.", "\n0.000,4500.", 1);
    let bad_file = sb.write("bad.csv", &bad);
    let out = sb
        .cmd(&[
            "diagnose",
            bad_file.to_str().unwrap(),
            "--track",
            tracks().built_file.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("line 3") && err.contains("lat_deg") && err.contains("a latitude in degrees"),
        "{err}"
    );
}

/// A GPS export as GPX 1.0 track points with their times and speeds.
fn gpx_of(g: &vera_rig::gpslog::read::GpsExport) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<gpx version=\"1.0\" creator=\"vera-rig test (SYNTHETIC)\" xmlns=\"http://www.topografix.com/GPX/1/0\">\n<trk><trkseg>\n",
    );
    for i in 0..g.t_s.len() {
        let t = g.t_s[i].round() as u64;
        s.push_str(&format!(
            "<trkpt lat=\"{:.8}\" lon=\"{:.8}\"><time>2026-06-01T{:02}:{:02}:{:02}Z</time><speed>{:.3}</speed></trkpt>\n",
            g.lat_lon_deg[i][0],
            g.lat_lon_deg[i][1],
            10 + t / 3600,
            t / 60 % 60,
            t % 60,
            g.speed_mps.as_ref().unwrap()[i]
        ));
    }
    s.push_str("</trkseg></trk>\n</gpx>\n");
    s
}

#[test]
fn a_gpx_export_and_calibrate_on_a_gps_log() {
    let truth = exact_race(&[]);
    let sb = Sandbox::new();
    let g = gps_export(&truth, &tracks().truth, &logger(71, true, false));
    let gpx = sb.write("race.gpx", &gpx_of(&g));
    let j = diagnose_json(&sb, &gpx, &tracks().built_file);
    let gps = &j["details"]["gps"];
    assert_eq!(gps["format"], "GPX");
    assert_eq!(gps["matched"], gps["fixes"]);
    assert_eq!(gps["speed"], "logged");
    assert_eq!(gps["burns_inferred"], burns(&truth.engine));
    assert!(named(&j).is_empty(), "{}", j["diagnosis"]);
    // calibrate --log on the CSV export with its fuel gives what it gives on
    // the exact log of the same race (the method's own answer without noise)
    // within twice its interval's half-width.
    let exact = vera_rig::sim::calibrate::from_log(&car(&[]), &truth, None).unwrap();
    let csv = sb.write(
        "race.csv",
        &export_csv(
            &gps_export(&truth, &tracks().truth, &logger(72, true, true)),
            "SYNTHETIC",
        ),
    );
    let j = sb.json(&[
        "calibrate",
        "--log",
        csv.to_str().unwrap(),
        "--track",
        tracks().built_file.to_str().unwrap(),
        "--dry-run",
    ]);
    let p = &j["parameters"]["engine_efficiency_peak"];
    let ci = [
        p["ci95"][0].as_f64().unwrap(),
        p["ci95"][1].as_f64().unwrap(),
    ];
    let half = 0.5 * (ci[1] - ci[0]);
    let eta = p["value"].as_f64().unwrap();
    assert!(
        (eta - exact.efficiency_peak).abs() < 2.0 * half,
        "{p} vs {}",
        exact.efficiency_peak
    );
}

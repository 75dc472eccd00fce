//! Tracks built from a centre line or a GPS lap (`vera-rig track`): a lap of
//! known geometry, walked with GPS-like noise, comes back with its length,
//! its arcs' radii and its heading; the bundled IMS oval is built by the
//! command from the shared centre line.

use crate::support::{Sandbox, ROOT};
use std::path::Path;
use vera_rig::synthetic::gps::{ArcLap as Lap, GpsError};
use vera_rig::trackmaker::{build, project, BuildOptions};

/// The lap of the study (`vera_rig::synthetic::gps::ArcLap::study`): 300 m
/// and 150 m straights, arcs of 30, 80, 50 and 60 m (1206 m).
fn generated_lap() -> Lap {
    Lap::study()
}

/// A GPS walk of `lap` (a fix every 2.5 m, `laps` laps and 40 m on): the
/// receiver's error wanders (σ `sigma_slow`, correlation time `tau` s) with 0.3 m jitter.
fn gps_walk(lap: &Lap, seed: u64, sigma_slow: f64, tau: f64, laps: f64) -> Vec<[f64; 2]> {
    let e = GpsError {
        wander_m: sigma_slow,
        tau_s: tau,
        jitter_m: 0.3,
    };
    vera_rig::synthetic::gps::gps_walk(lap, seed, &e, laps)
}

/// Built from one walk: (lap length error, heading turn in degrees, each
/// arc's radius error), errors as fractions. An arc's radius is what the
/// built track holds over its middle half (between the built stations
/// nearest the true points at a quarter and three quarters of it): the
/// length over the heading change, 1/mean κ.
fn errors(lap: &Lap, fixes: &[[f64; 2]], o: &BuildOptions) -> (f64, f64, Vec<f64>) {
    let b = build(fixes, None, o, "generated lap").unwrap();
    let nearest = |q: [f64; 2]| {
        (0..b.xy.len())
            .min_by(|&i, &j| {
                let d = |k: usize| (b.xy[k][0] - q[0]).powi(2) + (b.xy[k][1] - q[1]).powi(2);
                d(i).total_cmp(&d(j))
            })
            .unwrap()
    };
    let mut start = 0.0;
    let mut radii = vec![];
    for &(l, r) in &lap.legs {
        let arc = std::f64::consts::FRAC_PI_2 * r;
        let from = nearest(lap.at(start + l + 0.25 * arc).0);
        let to = nearest(lap.at(start + l + 0.75 * arc).0);
        let kappa = &b.curvature[from..=to];
        radii.push(kappa.len() as f64 / kappa.iter().sum::<f64>() / r - 1.0);
        start += l + arc;
    }
    (b.lap_m / lap.length() - 1.0, b.turn_deg, radii)
}

/// Over 20 walks: (walks with the length within 0.5 %, worst length error,
/// arcs within 5 %, arcs, worst arc error); the heading is ±360° to 1° on every walk.
fn study(sigma_slow: f64, tau: f64, laps: f64) -> (usize, f64, usize, usize, f64) {
    let lap = generated_lap();
    let o = BuildOptions::default();
    let (mut len_ok, mut worst_len, mut arcs_ok, mut arcs, mut worst_arc) =
        (0, 0.0f64, 0, 0, 0.0f64);
    for seed in 0..20 {
        let (len, turn, radii) = errors(&lap, &gps_walk(&lap, seed, sigma_slow, tau, laps), &o);
        assert!((turn - 360.0).abs() < 1.0, "seed {seed}: {turn}°");
        worst_len = worst_len.max(len.abs());
        len_ok += (len.abs() < 0.005) as usize;
        for e in radii {
            arcs += 1;
            arcs_ok += (e.abs() < 0.05) as usize;
            worst_arc = worst_arc.max(e.abs());
        }
    }
    (len_ok, worst_len, arcs_ok, arcs, worst_arc)
}

#[test]
fn a_noisy_gps_lap_comes_back_with_its_length_radii_and_heading() {
    // 300 m and 150 m straights, arcs of 30, 80, 50 and 60 m (a lap of
    // 1206 m), 20 walks each, at the default 40 m smoothing and 5 m rows.
    // The study printed (`cargo test --test it track_build -- --nocapture`):
    // one lap or three, the receiver's error wandering over 10 s or 60 s.
    for (sigma, tau, laps) in [
        (0.0, 60.0, 1.0),
        (1.5, 10.0, 1.0),
        (1.5, 60.0, 1.0),
        (1.5, 10.0, 3.0),
        (1.5, 60.0, 3.0),
    ] {
        let (len_ok, worst_len, arcs_ok, arcs, worst_arc) = study(sigma, tau, laps);
        eprintln!(
            "wander σ {sigma} m, τ {tau} s, {laps} lap(s): length within 0.5 % in {len_ok}/20 (worst {:.2} %), arc radii within 5 % in {arcs_ok}/{arcs} (worst {:.1} %)",
            worst_len * 100.0,
            worst_arc * 100.0
        );
    }
    // The targets, on a GPS drive of three laps with the error
    // wandering over a minute (a consumer receiver): every walk's length
    // within 0.5 %, at least 95 % of the arcs within 5 %, none beyond 10 %.
    let (len_ok, _, arcs_ok, arcs, worst_arc) = study(1.5, 60.0, 3.0);
    assert_eq!(len_ok, 20);
    assert!(arcs_ok as f64 >= 0.95 * arcs as f64, "{arcs_ok}/{arcs}");
    assert!(worst_arc < 0.10, "{worst_arc}");
}

#[test]
fn a_gps_lap_in_degrees_projects_to_the_same_lap() {
    // The same lap (no noise) written as latitude/longitude at 45° N.
    let lap = generated_lap();
    let r_earth = 6_371_008.8f64;
    let deg: Vec<[f64; 2]> = (0..(lap.length() / 2.0) as usize)
        .map(|i| {
            let (p, _) = lap.at(i as f64 * 2.0);
            [
                45.0 + (p[1] / r_earth).to_degrees(),
                7.0 + (p[0] / (r_earth * 45f64.to_radians().cos())).to_degrees(),
            ]
        })
        .collect();
    let b = build(&project(&deg), None, &BuildOptions::default(), "degrees").unwrap();
    assert!((b.lap_m / lap.length() - 1.0).abs() < 0.002, "{}", b.lap_m);
}

/// The note the bundled `data/tracks/ims.csv` was built with (data/README.md).
const IMS_NOTE: &str = "DERIVED, not surveyed: the Indianapolis Motor Speedway oval, centre line from OpenStreetMap via the TUM racetrack-database (tracks/IMS.csv, LGPL-3.0). No altitude (flat assumed) and no banking (the turns' ~9° is not modelled).";

fn vera_rig(sb: &Sandbox, args: &[&str]) -> assert_cmd::assert::Assert {
    sb.cmd(args).assert()
}

/// The JSON a successful `vera-rig ARGS --json` printed.
fn json_of(run: assert_cmd::assert::Assert) -> serde_json::Value {
    serde_json::from_slice(&run.get_output().stdout).expect("stdout is one JSON object")
}

fn data_rows(text: &str) -> Vec<&str> {
    text.lines().filter(|l| !l.starts_with('#')).collect()
}

#[test]
fn the_bundled_ims_oval_is_built_by_the_command_and_races() {
    let sb = Sandbox::new();
    let out = sb.path("ims.csv");
    let o = out.to_str().unwrap();
    let run = vera_rig(
        &sb,
        &[
            "track",
            "data/centerlines/ims-centerline.csv",
            "--out",
            o,
            "--note",
            IMS_NOTE,
            "--json",
        ],
    )
    .success();
    let j = json_of(run);
    // The TUM file's own figure: a 4022 m lap; the oval runs counter-clockwise.
    assert!(
        (j["lap_m"].as_f64().unwrap() / 4022.0 - 1.0).abs() < 0.005,
        "{j}"
    );
    assert!((j["turn_deg"].as_f64().unwrap() - 360.0).abs() < 1.0);
    let built = std::fs::read_to_string(&out).unwrap();
    let bundled = std::fs::read_to_string(Path::new(ROOT).join("data/tracks/ims.csv")).unwrap();
    assert_eq!(
        data_rows(&built),
        data_rows(&bundled),
        "data/tracks/ims.csv is what the command builds"
    );
    // Its four turns: every curved row turns left, at radii of the oval's 250–300 m turns.
    let radii: Vec<f64> = data_rows(&bundled)[1..]
        .iter()
        .map(|l| l.split(',').nth(2).unwrap().parse::<f64>().unwrap())
        .filter(|r| *r != 0.0)
        .collect();
    assert!(
        radii.iter().all(|r| *r > 150.0),
        "all left turns, none tighter than 150 m"
    );
    let mut sorted = radii.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!((240.0..320.0).contains(&median), "{median}");
    let race = vera_rig(&sb, &["simulate", "--track", "ims", "--dry-run", "--json"]).success();
    let r = json_of(race);
    assert_eq!(r["valid"], true, "{r}");
}

/// A GPX file of `fixes` (local metres) placed at 45° N, 7° E.
fn gpx_of(fixes: &[[f64; 2]]) -> String {
    let r_earth = 6_371_008.8f64;
    let mut s = String::from("<?xml version=\"1.0\"?>\n<gpx version=\"1.1\" creator=\"vera-rig test\" xmlns=\"http://www.topografix.com/GPX/1/1\"><trk><trkseg>\n");
    for p in fixes {
        let lat = 45.0 + (p[1] / r_earth).to_degrees();
        let lon = 7.0 + (p[0] / (r_earth * 45f64.to_radians().cos())).to_degrees();
        s.push_str(&format!(
            "<trkpt lat=\"{lat:.8}\" lon=\"{lon:.8}\"><ele>120.0</ele></trkpt>\n"
        ));
    }
    s.push_str("</trkseg></trk></gpx>\n");
    s
}

#[test]
fn a_gpx_walk_becomes_a_track() {
    let sb = Sandbox::new();
    let lap = generated_lap();
    let walk = sb.write("walk.gpx", &gpx_of(&gps_walk(&lap, 3, 1.5, 60.0, 3.0)));
    let out = sb.path("walk.csv");
    let run = vera_rig(
        &sb,
        &[
            "track",
            walk.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ],
    )
    .success();
    let j = json_of(run);
    assert_eq!(j["kind"], "GPS trace");
    assert!(
        (j["lap_m"].as_f64().unwrap() / lap.length() - 1.0).abs() < 0.005,
        "{j}"
    );
    assert!(
        (j["climb_m"].as_f64().unwrap()).abs() < 1e-9,
        "a flat walk climbs nothing"
    );
    // The map and the profile, with their axes labelled in units.
    for (figure, label) in [
        ("track-map.svg", "x [m]"),
        ("track-altitude.svg", "altitude [m]"),
    ] {
        let svg = std::fs::read_to_string(sb.reports().join(figure)).unwrap();
        assert!(svg.contains("<svg") && svg.contains(label), "{figure}");
    }
    let run = vera_rig(
        &sb,
        &[
            "simulate",
            "--track",
            out.to_str().unwrap(),
            "--laps",
            "2",
            "--dry-run",
        ],
    );
    run.success();
}

#[test]
fn bad_traces_are_refused_with_the_file_and_what_was_expected() {
    let sb = Sandbox::new();
    let lap = generated_lap();
    let clean = gps_walk(&lap, 1, 0.0, 60.0, 1.0);
    let csv = |rows: &[[f64; 2]], header: &str| {
        let mut s = format!("{header}\n");
        for p in rows {
            s.push_str(&format!("{},{}\n", p[0], p[1]));
        }
        s
    };
    let fails = |name: &str, text: &str, expect: &str| {
        let file = sb.write(name, text);
        let out = sb.path(&format!("{name}.out.csv"));
        let err = vera_rig(
            &sb,
            &[
                "track",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        )
        .failure()
        .get_output()
        .stderr
        .clone();
        let err = String::from_utf8_lossy(&err).into_owned();
        assert!(err.contains(name) && err.contains(expect), "{name}: {err}");
        assert!(!out.exists(), "{name}: nothing written");
    };
    // Half a lap: the end is far from the start.
    fails(
        "open.csv",
        &csv(&clean[..clean.len() / 2], "x_m,y_m"),
        "does not close",
    );
    // 30 points on a 100 m circle.
    let sparse: Vec<[f64; 2]> = (0..30)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 30.0;
            [100.0 * a.cos(), 100.0 * a.sin()]
        })
        .collect();
    fails("sparse.csv", &csv(&sparse, "x_m,y_m"), "at least 50");
    // Degrees given as metres: a lap a few thousandths of a metre across.
    let degrees: Vec<[f64; 2]> = clean
        .iter()
        .map(|p| [7.0 + p[0] * 1e-5, 45.0 + p[1] * 1e-5])
        .collect();
    fails("degrees.csv", &csv(&degrees, "x_m,y_m"), "degrees");
    // Metres given as degrees.
    fails(
        "metres.csv",
        &csv(&clean, "lat_deg,lon_deg"),
        "a latitude in degrees",
    );
    // A figure of eight (started away from its crossing) turns by 0°.
    let eight: Vec<[f64; 2]> = (0..400)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 400.0 + std::f64::consts::FRAC_PI_2;
            [200.0 * a.sin(), 100.0 * (2.0 * a).sin()]
        })
        .collect();
    fails("eight.csv", &csv(&eight, "x_m,y_m"), "±360°");
    // GPX with waypoints only.
    fails(
        "points.gpx",
        "<?xml version=\"1.0\"?><gpx version=\"1.1\" creator=\"t\" xmlns=\"http://www.topografix.com/GPX/1/1\"><wpt lat=\"45\" lon=\"7\"></wpt></gpx>",
        "no track points",
    );
}

#[test]
fn a_survey_replaces_the_traces_altitude() {
    // The generated lap walked with GPX altitude (a constant 120 m), given
    // Nogaro's surveyed profile: the built track climbs what the survey
    // climbs (its 3636 m scaled onto this 1206 m lap; the rows' linear
    // interpolation sampled every 5 m keeps every rise).
    let sb = Sandbox::new();
    let lap = generated_lap();
    let walk = sb.write("walk.gpx", &gpx_of(&gps_walk(&lap, 4, 1.5, 60.0, 1.0)));
    let out = sb.path("walk.csv");
    let run = vera_rig(
        &sb,
        &[
            "track",
            walk.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--altitude",
            "data/tracks/nogaro.csv",
            "--json",
        ],
    )
    .success();
    let j = json_of(run);
    assert!(
        j["altitude"]
            .as_str()
            .unwrap()
            .starts_with("survey data/tracks/nogaro.csv"),
        "{j}"
    );
    let survey = std::fs::read_to_string(Path::new(ROOT).join("data/tracks/nogaro.csv")).unwrap();
    let alts: Vec<f64> = data_rows(&survey)[1..]
        .iter()
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    let climb: f64 = alts.windows(2).map(|w| (w[1] - w[0]).max(0.0)).sum();
    let built = j["climb_m"].as_f64().unwrap();
    assert!(
        (built / climb - 1.0).abs() < 0.02,
        "{built} m against the survey's {climb}"
    );
}

//! Issue 15's cases, each as a minimal input: the exit code, the culprit
//! named in the message, and the sheet byte for byte unchanged (or, for the
//! write-path cases, written exactly as promised). Exit 1: a refused input;
//! exit 2: a refused flag (clap).

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::support::{Sandbox, ROOT};

impl Sandbox {
    /// A copy of a bundled rig file with `key` set to `value`.
    fn rig_with(&self, rig: &str, key: &str, value: f64) -> PathBuf {
        let text = std::fs::read_to_string(Path::new(ROOT).join("rigs").join(rig)).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v[key] = serde_json::json!(value);
        self.write(rig, &v.to_string())
    }
    /// Run `args` in the sandbox, killed after a minute (a hang fails).
    fn output(&self, args: &[&str]) -> std::process::Output {
        self.cmd(args)
            .timeout(Duration::from_secs(60))
            .output()
            .unwrap()
    }
    /// Run `args`: it must exit with `code` naming every `needle`, and leave the sheet as it was.
    fn refused(&self, args: &[&str], code: i32, needles: &[&str]) {
        let before = std::fs::read(self.sheet()).unwrap();
        let out = self.output(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: expected `{n}` in: {err}");
        }
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(
            std::fs::read(self.sheet()).unwrap(),
            before,
            "{args:?}: the sheet changed"
        );
    }
    /// As [`Sandbox::refused`] where the sheet's path holds no sheet file (exit 1).
    fn refused_without_sheet(&self, args: &[&str], needles: &[&str]) {
        let out = self.output(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: expected `{n}` in: {err}");
        }
    }
    /// Set one sheet value (a hostile sheet), bypassing the tool.
    fn set_sheet_value(&self, key: &str, value: f64) {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(self.sheet()).unwrap()).unwrap();
        v["parameters"][key]["value"] = serde_json::json!(value);
        std::fs::write(self.sheet(), serde_json::to_string_pretty(&v).unwrap()).unwrap();
    }
}

const CG_HEADER: &str = "test,condition,front_left_kg,front_right_kg,rear_kg\n";

fn cg_rows(load: &str) -> String {
    format!("{CG_HEADER}1,flat,24.3,24.8,25.4\n2,flat,{load},24.8,25.4\n3,raised,25.3,25.8,23.4\n4,raised,25.3,25.8,23.4\n")
}

#[test]
fn absurd_numbers_are_refused_with_their_range_before_any_computation() {
    let sb = Sandbox::new();
    // `cg` with a load of 1e100 (was: a panic in the Student t).
    let f = sb.write("huge.csv", &cg_rows("1e100"));
    sb.refused(
        &["cg", f.to_str().unwrap()],
        1,
        &["huge.csv", "line 3", "column 3", "between 0.001 and 1000"],
    );
    // The rig's raise of 1e-308 m (was: the same panic).
    let good = sb.write("good.csv", &cg_rows("24.3"));
    let rig = sb.rig_with("cg.json", "raise_m", 1e-308);
    sb.refused(
        &["cg", good.to_str().unwrap(), "--rig", rig.to_str().unwrap()],
        1,
        &["cg.json", "raise_m"],
    );
    // A coast-down summary starting at 1e200 km/h (was: nalgebra "Singular value was NaN").
    let f = sb.write(
        "summary.csv",
        "v_start_kmh,v_stop_kmh,time_s\n1e200,20,30\n30,20,40\n40,30,35\n",
    );
    sb.refused(
        &["coastdown", f.to_str().unwrap()],
        1,
        &["summary.csv", "line 2", "v_start_kmh"],
    );
    // A pendulum rig of 1e308 kg, or in a gravity of 1e308 (was: a hang).
    let counts = Path::new(ROOT).join("data/asphalt.csv");
    for key in ["mass_kg", "g_mps2"] {
        let rig = sb.rig_with("pendulum.json", key, 1e308);
        sb.refused(
            &[
                "pendulum",
                counts.to_str().unwrap(),
                "--rig",
                rig.to_str().unwrap(),
            ],
            1,
            &["pendulum.json", key],
        );
    }
    // A gravity of 1e-12 in the inertia rig is the rig's fault, not the drops' file.
    let rig = sb.rig_with("inertia.json", "g_mps2", 1e-12);
    sb.refused(
        &["inertia", "--rig", rig.to_str().unwrap()],
        1,
        &["inertia.json", "g_mps2"],
    );
    // A tiny drum radius: named as the rig's key, not as "singular normal equations".
    let rig = sb.rig_with("inertia.json", "radius_m", 1e-9);
    sb.refused(
        &["inertia", "--rig", rig.to_str().unwrap()],
        1,
        &["inertia.json", "radius_m"],
    );
    // A track whose distances are 0, 1e300, 2e300 (was: a hang).
    let t = sb.write(
        "far.csv",
        "distance_m,altitude_m,radius_m,bank_deg\n0,0,0,0\n1e300,0,0,0\n2e300,0,0,0\n",
    );
    sb.refused(
        &["simulate", "--track", t.to_str().unwrap()],
        1,
        &["far.csv", "line 3", "distance_m"],
    );
}

#[test]
fn a_hostile_sheet_value_is_named_by_its_key() {
    let sb = Sandbox::new();
    // rolling_resistance 1.8e19 (was: a panic in the DP).
    sb.set_sheet_value("rolling_resistance", 1.8e19);
    for args in [
        &["optimize", "--method", "dp", "--laps", "1"][..],
        &["simulate"][..],
        &["uncertainty", "--draws", "10"][..],
    ] {
        sb.refused(
            args,
            1,
            &["vera-data.json", "rolling_resistance", "between"],
        );
    }
}

#[test]
fn work_multiplying_flags_are_capped() {
    let sb = Sandbox::new();
    let start = Instant::now();
    sb.refused(
        &["optimize", "--step-kmh", "0.001"],
        2,
        &["--step-kmh", "0.05"],
    );
    sb.refused(
        &["uncertainty", "--draws", "10000000"],
        2,
        &["--draws", "100000"],
    );
    sb.refused(&["simulate", "--dt", "1e-6"], 2, &["--dt", "0.001"]);
    sb.refused(&["simulate", "--laps", "100000"], 2, &["--laps", "1000"]);
    // `optimize --laps 0` exited 0 with 0 km/L while `simulate --laps 0` refused.
    sb.refused(&["optimize", "--laps", "0"], 2, &["--laps"]);
    sb.refused(&["simulate", "--laps", "0"], 2, &["--laps"]);
    assert!(
        start.elapsed() < Duration::from_secs(30),
        "refusals must come before the work"
    );
}

#[test]
fn devices_fifos_and_huge_files_are_refused_without_reading_them() {
    let sb = Sandbox::new();
    for dev in ["/dev/zero", "/dev/urandom"] {
        if Path::new(dev).exists() {
            sb.refused(&["cg", dev], 1, &[dev, "not a regular file"]);
            sb.refused(
                &["simulate", "--track", dev],
                1,
                &[dev, "not a regular file"],
            );
        }
    }
    let fifo = sb.path("pipe.csv");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        sb.refused(
            &["cg", fifo.to_str().unwrap()],
            1,
            &["pipe.csv", "not a regular file"],
        );
    }
    // 65 MiB (sparse): over the 64 MiB cap, refused from its size alone.
    let big = sb.path("big.csv");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(65 * 1024 * 1024)
        .unwrap();
    sb.refused(
        &["cg", big.to_str().unwrap()],
        1,
        &["big.csv", "at most 67108864 bytes"],
    );
}

#[test]
fn no_output_may_be_the_sheet() {
    let sb = Sandbox::new();
    let sheet = sb.sheet();
    // `simulate --log SHEET --data SHEET` overwrote the sheet with the log.
    sb.refused(
        &["simulate", "--log", sheet.to_str().unwrap()],
        1,
        &["--log", "parameter sheet"],
    );
    let lock = sb.path("vera-data.json.lock");
    sb.refused(
        &["simulate", "--log", lock.to_str().unwrap()],
        1,
        &["--log", "parameter sheet"],
    );
    // Spelt another way.
    let other = sb.path("./reports/../vera-data.json");
    std::fs::create_dir_all(sb.path("reports")).unwrap();
    sb.refused(
        &["simulate", "--log", other.to_str().unwrap()],
        1,
        &["--log", "parameter sheet"],
    );
    // `--reports` naming a file: refused at once, not after the work.
    let file = sb.write("notes.txt", "x");
    let out = Command::cargo_bin("vera-rig")
        .unwrap()
        .current_dir(ROOT)
        .args(["cg", "--data"])
        .arg(sb.sheet())
        .arg("--reports")
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a directory"));
}

#[test]
fn pendulum_key_is_only_of_the_rolling_resistance_family() {
    let sb = Sandbox::new();
    let counts = Path::new(ROOT).join("data/asphalt.csv");
    let c = counts.to_str().unwrap();
    sb.refused(
        &["pendulum", c, "--key", "mass_total"],
        1,
        &["--key", "mass_total", "rolling-resistance"],
    );
    sb.refused(
        &["pendulum", c, "--key", ""],
        1,
        &["--key", "rolling-resistance"],
    );
    // A key of the family is written.
    let out = sb.output(&["pendulum", c, "--key", "rolling_resistance_test"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(sb.sheet()).unwrap();
    assert!(text.contains("\"rolling_resistance_test\""));
}

#[test]
fn a_bad_reduction_is_blamed_on_its_input() {
    let sb = Sandbox::new();
    // A coast-down falling linearly by 0.15 km/h per second over 8 s: its fit
    // gives a negative rolling coefficient, refused and blamed on the CSV.
    let rows: String = (0..8)
        .map(|i| format!("1,1,{i},{:.1}\n", 36.0 - 0.15 * i as f64))
        .chain((0..8).map(|i| format!("2,-1,{i},{:.1}\n", 36.0 - 0.15 * i as f64)))
        .collect();
    let f = sb.write(
        "linear.csv",
        &format!("run,direction,t_s,speed_kmh\n{rows}"),
    );
    sb.refused(
        &["coastdown", f.to_str().unwrap()],
        1,
        &[
            "linear.csv",
            "coastdown_rolling_resistance",
            "check this input",
        ],
    );
}

#[cfg(unix)]
#[test]
fn the_sheet_path_is_safe_links_permissions_and_stale_temporaries() {
    use std::os::unix::fs::PermissionsExt;
    let cg = Path::new(ROOT).join("data/cg.csv");
    let cg = cg.to_str().unwrap();

    // A symlinked --data: the target is updated and the link kept.
    let sb = Sandbox::new();
    let link = sb.path("link.json");
    std::os::unix::fs::symlink(sb.sheet(), &link).unwrap();
    let before = std::fs::read(sb.sheet()).unwrap();
    let out = Command::cargo_bin("vera-rig")
        .unwrap()
        .current_dir(ROOT)
        .args(["cg", cg, "--data"])
        .arg(&link)
        .arg("--reports")
        .arg(sb.path("reports"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_ne!(
        std::fs::read(sb.sheet()).unwrap(),
        before,
        "the target was not updated"
    );
    assert!(
        !sb.path("link.json.lock").exists(),
        "the lock must be the target's"
    );

    // A read-only sheet is refused, and stays read-only.
    let sb = Sandbox::new();
    std::fs::set_permissions(sb.sheet(), std::fs::Permissions::from_mode(0o444)).unwrap();
    sb.refused(&["cg", cg], 1, &["vera-data.json", "read-only"]);
    let mode = std::fs::metadata(sb.sheet()).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o444);

    // A rewritten sheet keeps its permissions; a killed writer's temporary is removed.
    let sb = Sandbox::new();
    std::fs::set_permissions(sb.sheet(), std::fs::Permissions::from_mode(0o600)).unwrap();
    let stale = sb.write(".vera-data.json.tmp.999999", "half a sheet");
    let out = sb.output(&["cg", cg]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mode = std::fs::metadata(sb.sheet()).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    assert!(!stale.exists(), "the stale temporary is still there");
}

#[test]
fn strategy_and_design_flags_are_in_range() {
    let sb = Sandbox::new();
    sb.refused(
        &["simulate", "--on-kmh", "1e300"],
        2,
        &["--on-kmh", "between 0 and 300"],
    );
    sb.refused(&["simulate", "--finish-m=-5"], 2, &["--finish-m"]);
    sb.refused(&["optimize", "--margin-kmh", "1e300"], 2, &["--margin-kmh"]);
    sb.refused(
        &["whatif", "--set", "mass_total=1e300", "--draws", "5"],
        1,
        &["--set mass_total=1e300", "between 1 and 2000"],
    );
}

/// Issue 29 item 6: no command's text says NaN or inf on the bundled inputs,
/// and a quantity that cannot be computed is said so in words (a pendulum's
/// residual tests with one count per test; an inertia group of one drop).
#[test]
fn texts_say_not_computable_instead_of_nan() {
    let sb = Sandbox::new();
    let runs: [&[&str]; 16] = [
        &["cg"],
        &["pendulum", "data/asphalt.csv"],
        &["pendulum", "data/pendulum-trace.csv"],
        &["inertia"],
        &["spindown"],
        &["spindown", "--with-owc"],
        &["coastdown"],
        &["simulate"],
        &["diagnose"],
        &["check"],
        &["calibrate"],
        &["uncertainty", "--draws", "20"],
        &["whatif", "--set", "mass_total=80", "--draws", "20"],
        &["optimize", "--laps", "2", "--step-kmh", "2"],
        &["sheet"],
        &[
            "track",
            "data/centerlines/ims-centerline.csv",
            "--out",
            "ims.csv",
        ],
    ];
    for args in runs {
        let run = |json: bool| {
            let mut c = sb.cmd(args);
            c.arg("--dry-run");
            if json {
                c.arg("--json");
            }
            let out = c.assert().success().get_output().stdout.clone();
            String::from_utf8(out).unwrap()
        };
        let text = run(false);
        let json: serde_json::Value = serde_json::from_str(&run(true)).unwrap();
        if let Some(why) = crate::support::not_a_number(&text, Some(&json)) {
            panic!("{args:?}: {why}:\n{text}");
        }
    }
    let out = sb
        .cmd(&["pendulum", "data/asphalt.csv", "--dry-run"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert!(String::from_utf8(out)
        .unwrap()
        .contains("not computable (no run has two residuals"));
    // An inertia file whose 90° group has one drop.
    let text = std::fs::read_to_string(Path::new(ROOT).join("data/inertia.csv")).unwrap();
    let mut kept = String::new();
    let mut ninety = 0;
    for l in text.lines() {
        if l.ends_with(",90") {
            ninety += 1;
            if ninety > 1 {
                continue;
            }
        }
        kept.push_str(l);
        kept.push('\n');
    }
    let f = sb.write("inertia-one.csv", &kept);
    let out = sb
        .cmd(&["inertia", f.to_str().unwrap(), "--dry-run"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let t = String::from_utf8(out).unwrap();
    assert!(
        crate::support::not_a_number(&t, None).is_none() && t.contains("not computable (n = 1)"),
        "{t}"
    );
    assert!(
        !t.contains("0.00000   0.00000"),
        "no zero standing for unknown:\n{t}"
    );
}

/// Issue 31 item 4: a hard link to the sheet is the sheet. `simulate --log`
/// onto it is refused and the sheet stays byte for byte.
#[test]
fn a_hard_link_to_the_sheet_is_refused_as_an_output() {
    let sb = Sandbox::new();
    let before = sb.sheet_bytes();
    let link = sb.path("t.json");
    std::fs::hard_link(sb.sheet(), &link).unwrap();
    let out = sb
        .cmd(&["simulate", "--log", link.to_str().unwrap()])
        .assert()
        .failure()
        .get_output()
        .stderr
        .clone();
    let e = String::from_utf8(out).unwrap();
    assert!(e.contains("that is the parameter sheet"), "{e}");
    assert_eq!(sb.sheet_bytes(), before, "the sheet is untouched");
}

/// Issue 31 item 5: no command writes over a file it reads.
#[test]
fn a_command_does_not_write_over_its_own_input() {
    let sb = Sandbox::new();
    let track = sb.path("track.csv");
    std::fs::copy(Path::new(ROOT).join("data/tracks/nogaro.csv"), &track).unwrap();
    let before = std::fs::read(&track).unwrap();
    let t = track.to_str().unwrap();
    let e = sb.fails(&["simulate", "--track", t, "--log", t]);
    assert!(e.contains("reads as --track"), "{e}");
    let centre = sb.write("centre.csv", "x_m,y_m\n0,0\n100,0\n100,100\n0,100\n");
    let c = centre.to_str().unwrap();
    let e = sb.fails(&["track", c, "--out", c]);
    assert!(e.contains("reads as the trace"), "{e}");
    assert_eq!(std::fs::read(&track).unwrap(), before);
    assert!(std::fs::read_to_string(&centre)
        .unwrap()
        .starts_with("x_m,y_m"));
}

/// Issue 31 item 1: a GPX `<ele>` of NaN, 1e309 or 1e12 is refused by its
/// range (it panicked in the altitude figure), for `track` and `roadload` alike.
#[test]
fn gpx_elevations_out_of_range_are_refused_not_drawn() {
    let sb = Sandbox::new();
    for ele in ["NaN", "1e309", "-1e309", "1e12"] {
        let mut gpx = String::from("<?xml version=\"1.0\"?>\n<gpx version=\"1.1\" creator=\"test\" xmlns=\"http://www.topografix.com/GPX/1/1\"><trk><trkseg>\n");
        for k in 0..40 {
            let a = k as f64 / 40.0 * std::f64::consts::TAU;
            let e = if k == 7 {
                ele.to_string()
            } else {
                "120.0".to_string()
            };
            gpx.push_str(&format!(
                "<trkpt lat=\"{:.7}\" lon=\"{:.7}\"><ele>{e}</ele><time>2024-06-01T10:00:{:02}Z</time><extensions><power>150</power></extensions></trkpt>\n",
                45.0 + 0.002 * a.sin(),
                7.0 + 0.003 * a.cos(),
                k
            ));
        }
        gpx.push_str("</trkseg></trk></gpx>\n");
        let f = sb.write("lap.gpx", &gpx);
        let out = sb.path("lap.csv");
        let e = sb.fails(&["track", f.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(
            e.contains("track point 8") && e.contains("<ele>") && !e.contains("panicked"),
            "{ele}: {e}"
        );
        let e = sb.fails(&["roadload", f.to_str().unwrap(), "--dry-run"]);
        assert!(e.contains("<ele>") && !e.contains("panicked"), "{ele}: {e}");
    }
}

/// Issue 31 item 2: the products of flags that ran for minutes or hours are
/// refused up front with the figure; a duplicated effect, a negative cornering
/// extension and a FIFO as an output are refused.
#[test]
fn round_three_work_and_meaning_are_bounded() {
    let sb = Sandbox::new();
    let start = Instant::now();
    // ≈ 4 min and ≈ 8 h before.
    sb.refused(
        &["simulate", "--laps", "1000", "--dt", "0.001"],
        1,
        &["integration steps", "one command may take"],
    );
    sb.refused(
        &["uncertainty", "--draws", "100000", "--laps", "1000"],
        1,
        &["integration steps"],
    );
    assert!(
        start.elapsed() < Duration::from_secs(20),
        "refused before the work"
    );
    let coast = format!("{ROOT}/data/coastdown.csv");
    sb.refused(
        &["coastdown", &coast, "--effects", "wind,wind"],
        1,
        &["`wind` is named twice"],
    );
    // A negative cornering k made optimize run for minutes while check said "usable".
    let mut sheet = sb.sheet_json();
    sheet["extensions"] = serde_json::json!([{"effect": "cornering", "value": -0.5,
        "source": {"kind": "fitted"}}]);
    std::fs::write(sb.sheet(), serde_json::to_string_pretty(&sheet).unwrap()).unwrap();
    sb.refused(&["check"], 1, &["cornering", "expected 0 to 2"]);
    sb.refused(
        &["optimize", "--laps", "1"],
        1,
        &["cornering", "expected 0 to 2"],
    );
    // A centre line of 400 points in scrambled order took 13.9 s to build and
    // refuse. Twenty scrambles (Fisher–Yates on a fixed LCG): each refused
    // at once, those whose lap closes late as "out of order" before the
    // smoothing, the others for the few points their early closure leaves.
    let centre =
        std::fs::read_to_string(format!("{ROOT}/data/centerlines/ims-centerline.csv")).unwrap();
    let (head, rows): (Vec<&str>, Vec<&str>) = centre
        .lines()
        .partition(|l| !l.starts_with(|c: char| c.is_ascii_digit() || c == '-'));
    let start = Instant::now();
    let mut out_of_order = 0;
    for seed in 0..20u64 {
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut pts: Vec<&str> = rows[..400].to_vec();
        for i in (1..pts.len()).rev() {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            pts.swap(i, (state >> 33) as usize % (i + 1));
        }
        let path = sb.write(
            "scrambled.csv",
            &format!("{}\n{}\n", head.join("\n"), pts.join("\n")),
        );
        let out = sb.output(&[
            "track",
            path.to_str().unwrap(),
            "--out",
            sb.path("s.csv").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("scrambled.csv"), "{err}");
        out_of_order += err.contains("out of order") as usize;
    }
    assert!(
        out_of_order > 0,
        "no scramble reached the out-of-order check"
    );
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "{:?}",
        start.elapsed()
    );
    let fifo = sb.path("out.fifo");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        let sb = Sandbox::new();
        sb.refused(
            &["simulate", "--log", fifo.to_str().unwrap()],
            1,
            &["not a regular file"],
        );
    }
}

/// Issue 31 items 6 and 7: outputs go through a temporary file and a rename
/// (a killed run's temporary is removed by the next); `track` reads its
/// track back before writing it, and `--note` cannot inject a directive.
#[test]
fn outputs_are_whole_and_tracks_are_readable() {
    let sb = Sandbox::new();
    // A temporary of a process that no longer exists (PID 4194304 is above Linux's maximum).
    let log = sb.path("run.csv");
    let stale = sb.path(".run.csv.tmp.4194304");
    std::fs::write(&stale, "half a log").unwrap();
    let out = sb.output(&["simulate", "--laps", "1", "--log", log.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(std::fs::read_to_string(&log)
        .unwrap()
        .contains("t_s,distance_m"));
    if Path::new("/proc/self").exists() {
        assert!(!stale.exists(), "a dead run's temporary is left");
    }
    let leftovers: Vec<_> = std::fs::read_dir(sb.dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let centre = format!("{ROOT}/data/centerlines/ims-centerline.csv");
    let out_track = sb.path("ims.csv");
    sb.refused(
        &[
            "track",
            &centre,
            "--out",
            out_track.to_str().unwrap(),
            "--note",
            "rules: min_mean_kmh=5",
        ],
        1,
        &["--note", "directive"],
    );
    assert!(!out_track.exists());
}

/// Issue 31 items 3 and 9: a run log too long for memory is refused with its
/// figure; errors name the input at fault and say why.
#[test]
fn round_three_errors_name_what_is_at_fault() {
    let sb = Sandbox::new();
    let log = sb.path("run.csv");
    sb.refused(
        &[
            "simulate",
            "--laps",
            "1000",
            "--log-hz",
            "1000",
            "--log",
            log.to_str().unwrap(),
        ],
        1,
        &["--log-hz 1000", "rows", "at most"],
    );
    assert!(!log.exists());
    // A run log longer than a diagnosis takes: refused with its figure, at once.
    let mut rows = String::from("t_s,distance_m,speed_kmh,engine,lap\n");
    for k in 0..50_001u32 {
        let t = k as f64 * 0.1;
        let d = t * 30.0 / 3.6;
        rows += &format!("{t:.1},{d:.2},30.0,0,{}\n", (d / 3200.0).floor() as u32 + 1);
    }
    let long = sb.write("long.csv", &rows);
    let start = Instant::now();
    sb.refused(
        &["diagnose", long.to_str().unwrap()],
        1,
        &["long.csv", "50001 samples", "at most 50000"],
    );
    assert!(start.elapsed() < Duration::from_secs(10));
    // A schedule with no burns is the plan's fault, not the sheet's.
    let plan = sb.path("plan.json");
    std::fs::write(&plan, r#"{"kind": "schedule", "on_intervals": []}"#).unwrap();
    for cmd in ["simulate", "uncertainty", "whatif"] {
        let mut args = vec![cmd, "--strategy-file", plan.to_str().unwrap()];
        if cmd == "whatif" {
            args.extend(["--set", "mass_total=80"]);
        }
        sb.refused(&args, 1, &["plan.json", "no burns"]);
    }
    // Not UTF-8: the byte and its line.
    let latin1 = sb.path("cg.csv");
    std::fs::write(
        &latin1,
        b"test,condition,front_left_kg,front_right_kg,rear_kg\n1,flat,20,20,40 \xe9\n",
    )
    .unwrap();
    sb.refused(
        &["cg", latin1.to_str().unwrap()],
        1,
        &["cg.csv", "not UTF-8", "line 2"],
    );
    // XML that is not well formed: where; nested far deeper than GPX: refused before the GPX reader.
    let bad = sb.path("bad.gpx");
    std::fs::write(
        &bad,
        "<gpx><trk><trkseg>\n<trkpt lat=\"1\" lon=\"2\"></trk></gpx>\n",
    )
    .unwrap();
    sb.refused(
        &["track", bad.to_str().unwrap()],
        1,
        &["bad.gpx", "not well-formed XML", "2:"],
    );
    let deep = sb.path("deep.gpx");
    let n = 5000;
    std::fs::write(
        &deep,
        format!("<gpx>{}{}</gpx>", "<a>".repeat(n), "</a>".repeat(n)),
    )
    .unwrap();
    let start = Instant::now();
    sb.refused(
        &["track", deep.to_str().unwrap()],
        1,
        &["deep.gpx", "levels deep"],
    );
    assert!(start.elapsed() < Duration::from_secs(5));
    // init names what stands at the path.
    let sb2 = Sandbox::new();
    std::fs::remove_file(sb2.sheet()).unwrap();
    std::os::unix::fs::symlink(sb2.path("nowhere.json"), sb2.sheet()).unwrap();
    sb2.refused_without_sheet(&["init"], &["symbolic link", "does not exist"]);
    std::fs::remove_file(sb2.sheet()).unwrap();
    std::fs::create_dir(sb2.sheet()).unwrap();
    sb2.refused_without_sheet(&["init"], &["a directory"]);
}

#[test]
fn a_strategy_that_stops_burning_is_blamed_not_the_sheet() {
    // Issue 31 item 9: a strategy with no burns after the first 10 m was
    // blamed on "the sheet's engine and resistance keys"; a strategy file's
    // plan without a `kind` said only serde's "untagged enum Plan".
    let sb = Sandbox::new();
    let tiny = sb.write(
        "tiny.json",
        r#"{"kind": "schedule", "on_intervals": [[0, 10]]}"#,
    );
    let j = sb.json(&["simulate", "--strategy-file", tiny.to_str().unwrap()]);
    let why = j["invalid"].as_str().unwrap();
    assert!(why.contains("with the drive off: the strategy"), "{why}");
    let u = sb.json(&[
        "uncertainty",
        "--strategy-file",
        tiny.to_str().unwrap(),
        "--draws",
        "10",
    ]);
    let reasons = u["dropped"]["reasons"].to_string();
    assert!(
        reasons.contains("the strategy's burns end too soon"),
        "{reasons}"
    );
    assert!(!reasons.contains("resistance keys"), "{reasons}");
    let no_kind = sb.write(
        "nokind.json",
        r#"{"schema": 1, "command": "optimize", "track": "lausitz", "laps": 2, "use": "dp", "grid": null, "dp": {"burns": []}}"#,
    );
    let m = sb.fails(&["simulate", "--strategy-file", no_kind.to_str().unwrap()]);
    assert!(
        m.contains("`dp`: no `kind`") && !m.contains("untagged"),
        "{m}"
    );
}

//! The command line as a user runs it: success, JSON shape, sheet updates
//! that touch only their own keys, and every failure message — with the sheet
//! left byte-for-byte unchanged.

use clap::CommandFactory;
use serde_json::Value;
use std::path::Path;

use crate::support::{Sandbox, ROOT};

#[test]
fn cli_definition_is_consistent() {
    vera_rig::cli::Cli::command().debug_assert();
}

fn assert_param(out: &Value, key: &str, value: f64, rel: f64) {
    let p = &out["parameters"][key];
    let v = p["value"]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {out}"));
    assert!(
        (v - value).abs() <= rel * value.abs(),
        "{key} = {v}, expected {value}"
    );
    let ci = p["ci95"].as_array().expect("an interval");
    let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
    assert!(lo < v && v < hi, "{key}: {v} outside [{lo}, {hi}]");
    assert!(p["unit"].is_string());
}

/// Every key except `own` is unchanged between the two sheets.
fn assert_only_own_keys_changed(before: &Value, after: &Value, own: &[&str]) {
    let (b, a) = (
        before["parameters"].as_object().unwrap(),
        after["parameters"].as_object().unwrap(),
    );
    for (k, v) in b {
        if !own.contains(&k.as_str()) {
            assert_eq!(a.get(k), Some(v), "{k} was changed");
        }
    }
    for k in a.keys() {
        assert!(
            b.contains_key(k) || own.contains(&k.as_str()),
            "{k} appeared"
        );
    }
    assert_eq!(before["extensions"], after["extensions"]);
}

#[test]
fn pendulum_asphalt_writes_0_00242_with_t_interval() {
    let sb = Sandbox::new();
    let before = sb.sheet_json();
    let out = sb.json(&["pendulum", "data/asphalt.csv"]);
    assert_eq!(out["command"], "pendulum");
    assert_param(&out, "rolling_resistance", 0.00242, 2e-3);
    let after = sb.sheet_json();
    let p = &after["parameters"]["rolling_resistance"];
    assert_eq!(p["source"]["kind"], "measured");
    assert_eq!(p["source"]["rig"], "pendulum");
    assert_eq!(p["source"]["method"], "coulomb-decrement");
    assert_eq!(p["source"]["n"], 6);
    assert_only_own_keys_changed(
        &before,
        &after,
        &["rolling_resistance", "rolling_resistance_exact"],
    );
    assert!(sb.reports().join("pendulum-asphalt.svg").exists());
}

#[test]
fn inertia_and_cg_print_their_keys_and_touch_only_them() {
    let sb = Sandbox::new();
    let before = sb.sheet_json();
    let out = sb.json(&["inertia"]);
    assert_param(&out, "wheel_inertia", 0.04036, 1e-3);
    assert!(out["parameters"]["inertia_rig_friction"]["ci95"].is_array());
    assert_eq!(
        out["diagnosis"]["effects"].as_array().unwrap().len(),
        0,
        "no friction in the report's drops"
    );
    assert!(out["diagnosis"]["heldout"]["baseline_rmse"].is_number());
    let mid = sb.sheet_json();
    assert_only_own_keys_changed(&before, &mid, &["wheel_inertia", "inertia_rig_friction"]);
    assert!(sb.reports().join("inertia-drops.svg").exists());
    assert!(sb.reports().join("inertia-torque.svg").exists());

    let out = sb.json(&["cg"]);
    for (k, v) in [
        ("mass_total", 80.6),
        ("cg_lf", 0.4844),
        ("cg_lr", 0.9256),
        ("cg_height", 0.2549),
    ] {
        assert_param(&out, k, v, 3e-3);
    }
    assert_eq!(out["report"]["cg_height"]["value"], 0.223);
    let after = sb.sheet_json();
    assert_only_own_keys_changed(
        &mid,
        &after,
        &["mass_total", "cg_lf", "cg_lr", "cg_height", "wheelbase"],
    );
}

#[test]
fn dry_run_writes_nothing() {
    let sb = Sandbox::new();
    let before = sb.sheet_bytes();
    let out = sb.json(&["inertia", "--dry-run"]);
    assert_eq!(out["dry_run"], true);
    assert_eq!(sb.sheet_bytes(), before);
    assert!(!sb.reports().exists());
}

#[test]
fn text_output_names_the_reports_value() {
    let sb = Sandbox::new();
    let out = sb
        .cmd(&["cg", "--dry-run"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.contains("cg_height") && text.contains("0.2230"),
        "{text}"
    );
    assert!(text.contains("±10 mm"), "{text}");
}

#[test]
fn sheet_writes_markdown_and_csv_with_report_values() {
    let sb = Sandbox::new();
    sb.cmd(&["pendulum"]).assert().success();
    sb.cmd(&["sheet"]).assert().success();
    let md = std::fs::read_to_string(sb.reports().join("vera-data.md")).unwrap();
    let csv = std::fs::read_to_string(sb.reports().join("vera-data.csv")).unwrap();
    // The measured 0.00242 beside the report's model value 0.0019: +27 %.
    let line = md
        .lines()
        .find(|l| l.starts_with("| `rolling_resistance` "))
        .unwrap();
    assert!(
        line.contains("0.002423") && line.contains("0.001900") && line.contains("+27.5"),
        "{line}"
    );
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .starts_with("key,value,unit,ci95_low,ci95_high,source,report_value,diff_percent"));
    let n_params = sb.sheet_json()["parameters"].as_object().unwrap().len();
    assert_eq!(csv.lines().count(), n_params + 1);
}

#[test]
fn concurrent_runs_all_land() {
    let sb = Sandbox::new();
    let children: Vec<_> = [vec!["cg"], vec!["pendulum"], vec!["inertia"]]
        .into_iter()
        .map(|args| {
            std::process::Command::new(assert_cmd::cargo::cargo_bin("vera-rig"))
                .current_dir(ROOT)
                .args(&args)
                .arg("--data")
                .arg(sb.sheet())
                .arg("--reports")
                .arg(sb.reports())
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let s = sb.sheet_json();
    for k in ["cg_height", "rolling_resistance", "wheel_inertia"] {
        assert_eq!(s["parameters"][k]["source"]["kind"], "measured", "{k} lost");
    }
}

/// Run a failing command; the message must contain every `needle`, and the sheet must be unchanged.
fn fails_with(sb: &Sandbox, args: &[&str], needles: &[&str]) {
    let before = sb.sheet_bytes();
    let out = sb.cmd(args).assert().failure().get_output().clone();
    let err = String::from_utf8(out.stderr).unwrap();
    for n in needles {
        assert!(err.contains(n), "expected `{n}` in: {err}");
    }
    assert!(out.stdout.is_empty() || !args.contains(&"--json"));
    assert_eq!(sb.sheet_bytes(), before, "the sheet changed");
}

#[test]
fn bad_inputs_fail_clearly_and_keep_the_sheet() {
    let sb = Sandbox::new();
    let hdr = "test,start_deg,end_deg,periods,time_s\n";
    let f = sb.write("nine.csv", &format!("{hdr}1,20,10,nine,8.4\n2,20,10,9,8\n"));
    fails_with(
        &sb,
        &["pendulum", f.to_str().unwrap()],
        &["nine.csv", "line 2", "column 4", "`periods`", "nine"],
    );
    let f = sb.write("nan.csv", &format!("{hdr}1,20,10,9,8\n2,20,10,9,NaN\n"));
    fails_with(
        &sb,
        &["pendulum", f.to_str().unwrap(), "--json"],
        &["nan.csv", "line 3", "column 5", "finite"],
    );
    let f = sb.write("one.csv", &format!("{hdr}1,20,10,9,8\n"));
    fails_with(
        &sb,
        &["pendulum", f.to_str().unwrap()],
        &["one.csv", "at least 2"],
    );
    let f = sb.write("nocol.csv", "test,start_deg,periods,time_s\n1,20,9,8\n");
    fails_with(
        &sb,
        &["pendulum", f.to_str().unwrap()],
        &["nocol.csv", "line 1", "missing column `end_deg`"],
    );
    fails_with(
        &sb,
        &["pendulum", "/no/such/file.csv"],
        &["/no/such/file.csv", "cannot read"],
    );

    let hdr = "test,condition,front_left_kg,front_right_kg,rear_kg\n";
    let f = sb.write(
        "cond.csv",
        &format!("{hdr}1,flat,24,24,25\n2,level,24,24,25\n"),
    );
    fails_with(
        &sb,
        &["cg", f.to_str().unwrap()],
        &["cond.csv", "line 3", "column 2", "`flat` or `raised`"],
    );
    let f = sb.write(
        "neg.csv",
        &format!("{hdr}1,flat,24,24,25\n2,flat,24,-24,25\n3,raised,24,24,25\n4,raised,24,24,25\n"),
    );
    fails_with(
        &sb,
        &["cg", f.to_str().unwrap()],
        &["neg.csv", "line 3", "column 4", "between 0.001 and 1000"],
    );

    let f = sb.write(
        "t.csv",
        "mass_kg,drop_m,time_s\n0.045,1,1.8\n0.045,1,-1.9\n0.045,1,1.7\n",
    );
    fails_with(
        &sb,
        &["inertia", f.to_str().unwrap()],
        &["t.csv", "line 3", "column 3"],
    );
    let f = sb.write(
        "m.csv",
        "mass_kg,drop_m,time_s\n-0.045,1,1.8\n0.045,1,1.9\n0.045,1,1.7\n",
    );
    fails_with(
        &sb,
        &["inertia", f.to_str().unwrap()],
        &["m.csv", "line 2", "column 1", "between 0.001 and 100"],
    );
    let f = sb.write(
        "few.csv",
        "mass_kg,drop_m,time_s\n0.045,1,1.8\n0.075,1.1,1.5\n",
    );
    fails_with(
        &sb,
        &["inertia", f.to_str().unwrap()],
        &["few.csv", "at least 3"],
    );

    let r = sb.write("rig.json", "{\"radius_m\": 0.2375, \"gravity\": 9.81}");
    fails_with(
        &sb,
        &["inertia", "--rig", r.to_str().unwrap()],
        &["rig.json", "line 1", "unknown field `gravity`"],
    );
}

#[test]
fn broken_sheet_is_reported_and_left_alone() {
    let sb = Sandbox::new();
    std::fs::write(sb.sheet(), "{\"schema\": 1,\n \"parameters\": [\n").unwrap();
    fails_with(&sb, &["pendulum"], &["vera-data.json", "line 2"]);
    // Nothing else was written either: the sheet is checked before the plots.
    assert!(!sb.reports().exists());
}

#[test]
fn report_writes_everything_and_leaves_the_sheet() {
    let sb = Sandbox::new();
    let before = sb.sheet_bytes();
    let out = sb.json(&["report"]);
    assert_eq!(out["command"], "report");
    assert_param(&out, "rolling_resistance", 0.00242, 2e-3);
    assert_param(&out, "rolling_resistance_light", 0.00161, 3e-3);
    assert_param(&out, "wheel_inertia", 0.04036, 1e-3);
    assert_param(&out, "cg_height", 0.2549, 3e-3);
    assert_eq!(sb.sheet_bytes(), before, "report must not change the sheet");
    for f in [
        "README.md",
        "vera-data.md",
        "vera-data.csv",
        "pendulum-asphalt.svg",
        "pendulum-asphalt-light.svg",
        "pendulum-wet.svg",
        "inertia-drops.svg",
        "inertia-torque.svg",
    ] {
        assert!(sb.reports().join(f).exists(), "{f} not written");
    }
    let md = std::fs::read_to_string(sb.reports().join("vera-data.md")).unwrap();
    assert!(md.contains("| `cg_height` | 0.2549 |"), "{md}");
    figures_are_titled_with_unit_axes(&sb.reports(), 32);
    // Each figure the report draws is shown in its README.
    let readme = std::fs::read_to_string(sb.reports().join("README.md")).unwrap();
    for f in [
        "sim-energy-flow.svg",
        "sim-track-map.svg",
        "optimize-dp-map.svg",
        "diagnose-laps.svg",
        "diagnose-where.svg",
        "whatif-energy-flow.svg",
    ] {
        assert!(
            readme.contains(&format!("({f})")),
            "{f} not in reports/README.md"
        );
    }
}

/// Every SVG in `dir` (at least `at_least` of them) parses as XML with an
/// `svg` root, has a title (a text of at least 12 characters in its top
/// 60 px), a y-axis title (a rotated text) and an axis titled with its unit
/// (a text holding `[unit]`).
fn figures_are_titled_with_unit_axes(dir: &Path, at_least: usize) {
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "svg") {
            continue;
        }
        n += 1;
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let file = std::fs::File::open(&path).unwrap();
        let mut root = None;
        // (text, rotated, y) of every <text>.
        let mut texts: Vec<(String, bool, f64)> = vec![];
        let mut open: Option<(bool, f64)> = None;
        for ev in xml::reader::EventReader::new(std::io::BufReader::new(file)) {
            match ev.unwrap_or_else(|e| panic!("{name}: not XML: {e}")) {
                xml::reader::XmlEvent::StartElement {
                    name: el,
                    attributes,
                    ..
                } => {
                    root.get_or_insert(el.local_name.clone());
                    if el.local_name == "text" {
                        let attr = |k: &str| {
                            attributes
                                .iter()
                                .find(|a| a.name.local_name == k)
                                .map(|a| a.value.clone())
                        };
                        let rotated = attr("transform").is_some_and(|t| t.contains("rotate"));
                        let y = attr("y")
                            .and_then(|y| y.parse().ok())
                            .unwrap_or(f64::INFINITY);
                        open = Some((rotated, y));
                    }
                }
                xml::reader::XmlEvent::Characters(c) => {
                    if let Some((rotated, y)) = open.take() {
                        texts.push((c.trim().to_string(), rotated, y));
                    }
                }
                xml::reader::XmlEvent::EndElement { .. } => open = None,
                _ => {}
            }
        }
        assert_eq!(root.as_deref(), Some("svg"), "{name}");
        assert!(
            texts
                .iter()
                .any(|t| t.2 < 60.0 && t.0.chars().count() >= 12),
            "{name}: no title: {texts:?}"
        );
        assert!(
            texts.iter().any(|t| t.1 && !t.0.is_empty()),
            "{name}: no y-axis title"
        );
        let unit = |t: &str| {
            t.find('[')
                .is_some_and(|a| t[a..].find(']').is_some_and(|b| b > 1))
        };
        assert!(
            texts.iter().any(|t| unit(&t.0)),
            "{name}: no axis titled with a unit"
        );
    }
    assert!(n >= at_least, "{n} figures, expected at least {at_least}");
}

#[test]
fn seed_sheet_has_every_contract_key_and_the_reports_values() {
    let sheet = vera_rig::sheet::Sheet::read(&Path::new(ROOT).join("data/vera-data.json")).unwrap();
    for k in [
        "mass_total",
        "wheelbase",
        "track_width",
        "cg_lf",
        "cg_lr",
        "cg_height",
        "pressure_centre_height",
        "wheel_radius",
        "wheel_mass",
        "wheel_inertia",
        "rolling_resistance",
        "bearing_moment",
        "wheel_aero_coefficient",
        "owc_moment",
        "drag_coefficient",
        "frontal_area",
        "air_density",
        "gear_ratio",
        "transmission_efficiency",
        "coastdown_drag_coefficient",
        "coastdown_rolling_resistance",
        "inertia_rig_friction",
    ] {
        assert!(
            sheet.get(k).is_some(),
            "contract key {k} missing from the seed"
        );
    }
    for (k, p) in &sheet.parameters {
        use vera_rig::sheet::SourceKind;
        match p.source.kind {
            SourceKind::Report => {
                let r =
                    vera_rig::paper::paper_value(k).unwrap_or_else(|| panic!("{k}: no reference"));
                assert_eq!(p.value, r.value, "{k}");
                assert_eq!(p.source.where_.as_deref(), Some(r.where_), "{k}");
            }
            SourceKind::Assumed => assert!(p.source.note.is_some(), "{k}: assumed without a note"),
            // The engine's one calibrated constant (vera-rig calibrate).
            SourceKind::Fitted if k == "engine_efficiency_peak" => {}
            other => panic!("{k}: the seed holds only report and assumed values, found {other:?}"),
        }
    }
    // Where the appendices disagree, the model's value is kept and the other noted.
    let rr = sheet.get("rolling_resistance").unwrap();
    assert_eq!(rr.value, 0.0019);
    assert!(rr.source.note.as_deref().unwrap().contains("0.0024"));
    let fuel = sheet.get("engine_start_fuel_l").unwrap();
    assert!(fuel.source.note.as_deref().unwrap().contains("2.7e-6"));
}

#[test]
fn spindown_free_then_with_owc_by_both_methods() {
    let sb = Sandbox::new();
    let before = sb.sheet_json();
    let out = sb.json(&["spindown"]);
    // Reconstructed from C ≈ 1.53–1.57e-5 and B = 0.00053 (examples/reconstruct_spindown.rs).
    assert_param(&out, "wheel_aero_coefficient", 1.55e-5, 0.03);
    assert_param(&out, "bearing_moment", 0.00053, 0.3);
    let d = &out["details"];
    for m in ["method1", "method2"] {
        assert!(
            d[m]["wheel_aero_coefficient"]["ci95"].is_array(),
            "{m} has no C interval"
        );
        assert!(
            d[m]["constant_nm"]["ci95"].is_array(),
            "{m} has no B interval"
        );
    }
    assert_eq!(d["energy_split"].as_array().unwrap().len(), 3);
    assert!(d["skf"]["moment_nm"].as_f64().unwrap() > 0.0);
    assert!(out["diagnosis"]["effects"].is_array());
    let mid = sb.sheet_json();
    assert_only_own_keys_changed(&before, &mid, &["wheel_aero_coefficient", "bearing_moment"]);
    // The bundled logs declare themselves reconstructed, and the sheet says so.
    assert_eq!(
        mid["parameters"]["bearing_moment"]["source"]["provenance"],
        "reconstructed"
    );
    // B and C come from one fit: their correlation is stored for the uncertainty draws.
    let rho = mid["parameters"]["bearing_moment"]["correlation"]["wheel_aero_coefficient"]
        .as_f64()
        .unwrap();
    assert!(rho < -0.5 && rho > -1.0, "{rho}");

    let out = sb.json(&["spindown", "--with-owc"]);
    assert_param(&out, "owc_moment", 0.00342, 0.1);
    let owc = &out["details"]["owc"];
    assert!(owc["method1_nm"]["ci95"].is_array() && owc["method2_nm"]["ci95"].is_array());
    let split = &out["details"]["energy_split"][0];
    let sum = ["aero_j", "bearing_j", "owc_j", "speed_linear_j"]
        .iter()
        .map(|k| split[k].as_f64().unwrap())
        .sum::<f64>();
    assert!(
        (sum - split["kinetic_drop_j"].as_f64().unwrap()).abs() < 1e-6 * sum,
        "energy split does not close"
    );
    assert_only_own_keys_changed(&mid, &sb.sheet_json(), &["owc_moment"]);

    // --free FILE gives the same OWC moment as the sheet's free result.
    let again = sb.json(&[
        "spindown",
        "--with-owc",
        "--free",
        "data/spindown-free.csv",
        "--dry-run",
    ]);
    let a = out["parameters"]["owc_moment"]["value"].as_f64().unwrap();
    let b = again["parameters"]["owc_moment"]["value"].as_f64().unwrap();
    assert!((a - b).abs() < 1e-9, "{a} vs {b}");
}

#[test]
fn coastdown_trace_and_summary() {
    let sb = Sandbox::new();
    let before = sb.sheet_json();
    let out = sb.json(&["coastdown"]);
    assert!(out["parameters"]["coastdown_drag_coefficient"]["ci95"].is_array());
    assert!(out["parameters"]["coastdown_rolling_resistance"]["ci95"].is_array());
    assert!(out["details"]["components"]["rolling"]["agrees"].is_boolean());
    assert_eq!(out["details"]["pairs"].as_array().unwrap().len(), 2);
    assert_only_own_keys_changed(
        &before,
        &sb.sheet_json(),
        &["coastdown_drag_coefficient", "coastdown_rolling_resistance"],
    );
    let out = sb.json(&["coastdown", "data/coastdown-summary.csv", "--dry-run"]);
    assert_eq!(out["details"]["kind"], "two-speed summary");
    assert!(out["details"]["summary"]["bosch_drag_coefficient"].is_number());
}

#[test]
fn pendulum_trace_and_wet_counts() {
    let sb = Sandbox::new();
    let out = sb.json(&["pendulum", "data/pendulum-trace.csv", "--dry-run"]);
    assert_param(&out, "rolling_resistance", 0.0020, 0.05);
    assert_eq!(out["diagnosis"]["effects"][0]["effect"], "speed-linear");
    // Wet counts: periods do not grow in proportion to the amplitude, so the
    // Coulomb-only model is rejected in favour of a speed-linear part.
    let out = sb.json(&["pendulum", "data/wet.csv", "--dry-run"]);
    assert_eq!(out["diagnosis"]["effects"][0]["effect"], "speed-linear");
    assert!(out["parameters"]["rolling_resistance_speed_linear"]["ci95"].is_array());
    // Dry asphalt from one amplitude: no effect can be named.
    let out = sb.json(&["pendulum", "--dry-run"]);
    assert_eq!(out["diagnosis"]["effects"].as_array().unwrap().len(), 0);
}

#[test]
fn trace_bad_inputs_fail_clearly_and_keep_the_sheet() {
    let sb = Sandbox::new();
    let rows = |body: &str| format!("run,t_s,speed_kmh\n{body}");
    let f = sb.write(
        "back.csv",
        &rows("1,0,40\n1,1,39.5\n1,1,39.0\n1,3,38.5\n1,4,38\n"),
    );
    fails_with(
        &sb,
        &["spindown", f.to_str().unwrap()],
        &["back.csv", "line 4", "column 2", "times must increase"],
    );
    let f = sb.write(
        "rise.csv",
        &rows("1,0,40\n1,1,39.5\n1,2,41\n1,3,38.5\n1,4,38\n"),
    );
    fails_with(
        &sb,
        &["spindown", f.to_str().unwrap()],
        &["rise.csv", "line 4", "column 3", "falling speed"],
    );
    let f = sb.write("short.csv", &rows("1,0,40\n1,1,39.5\n1,2,39\n"));
    fails_with(
        &sb,
        &["spindown", f.to_str().unwrap()],
        &["short.csv", "at least 5"],
    );
    let f = sb.write(
        "oneway.csv",
        "run,direction,t_s,speed_kmh\n1,1,0,40\n1,1,1,39.9\n1,1,2,39.8\n1,1,3,39.7\n1,1,4,39.6\n",
    );
    fails_with(
        &sb,
        &["coastdown", f.to_str().unwrap()],
        &["oneway.csv", "each direction"],
    );
    let f = sb.write(
        "nodir.csv",
        &rows("1,0,40\n1,1,39.9\n1,2,39.8\n1,3,39.7\n1,4,39.6\n1,5,39.5\n"),
    );
    fails_with(
        &sb,
        &["coastdown", f.to_str().unwrap(), "--effects", "wind"],
        &["nodir.csv", "direction"],
    );
    let f = sb.write("sum.csv", "v_start_kmh,v_stop_kmh,time_s\n50,47,11\n");
    fails_with(
        &sb,
        &["coastdown", f.to_str().unwrap()],
        &["sum.csv", "two rows"],
    );
    let f = sb.write(
        "sumup.csv",
        "v_start_kmh,v_stop_kmh,time_s\n50,47,11\n15,18,30\n",
    );
    fails_with(
        &sb,
        &["coastdown", f.to_str().unwrap()],
        &["sumup.csv", "line 3", "column 2", "slow down"],
    );
    let f = sb.write("angle.csv", "t_s,angle_deg\n0,20\n0.02,19.9\n");
    fails_with(
        &sb,
        &["pendulum", f.to_str().unwrap()],
        &["angle.csv", "at least 20"],
    );
}

#[test]
fn simulate_prints_the_contract_fields_and_writes_log_and_plots() {
    let sb = Sandbox::new();
    let before = sb.sheet_bytes();
    let log = sb.dir.path().join("run.csv");
    let plots = sb.dir.path().join("figs");
    let out = sb.json(&[
        "simulate",
        "--strategy",
        "band",
        "--on-kmh",
        "26",
        "--off-kmh",
        "36",
        "--log",
        log.to_str().unwrap(),
        "--plots",
        plots.to_str().unwrap(),
    ]);
    // The report's recommended band: about 1300 km/L at 30.6 km/h.
    let kml = out["km_per_l"].as_f64().unwrap();
    assert!((kml / 1300.0 - 1.0).abs() < 0.08, "{kml}");
    assert!((out["mean_speed_kmh"].as_f64().unwrap() - 30.6).abs() < 1.0);
    assert_eq!(out["valid"], true);
    let e = &out["energy"];
    for k in [
        "shell_aero",
        "wheel_aero",
        "rolling",
        "bearing",
        "owc",
        "steering",
        "transmission",
        "slip",
    ] {
        assert!(e["losses"][k].is_number(), "no loss {k}");
    }
    let sum: f64 = e["losses"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_f64().unwrap())
        .sum::<f64>()
        + e["kinetic_final_j"].as_f64().unwrap()
        + e["potential_j"].as_f64().unwrap();
    assert!((sum / e["engine_j"].as_f64().unwrap() - 1.0).abs() < 1e-3);
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.starts_with("# SYNTHETIC"));
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert!(header.starts_with("t_s,distance_m,speed_kmh,engine,lap"));
    assert!(text.lines().count() > 1000);
    for f in [
        "sim-speed.svg",
        "sim-fuel.svg",
        "sim-moments.svg",
        "sim-aero.svg",
        "sim-losses.svg",
    ] {
        assert!(plots.join(f).exists(), "{f}");
    }
    assert_eq!(
        sb.sheet_bytes(),
        before,
        "simulate must not change the sheet"
    );
}

#[test]
fn simulate_bad_inputs() {
    let sb = Sandbox::new();
    fails_with(
        &sb,
        &["simulate", "--on-kmh", "36", "--off-kmh", "26"],
        &["off speed", "above its on speed"],
    );
    let t = sb.write(
        "t.csv",
        "distance_m,altitude_m,radius_m,bank_deg\n0,0,0,0\n100,0,0,0\n100,0,0,0\n300,0,0,0\n",
    );
    fails_with(
        &sb,
        &["simulate", "--track", t.to_str().unwrap()],
        &["t.csv", "line 4", "does not increase"],
    );
    let mut s = sb.sheet_json();
    s["parameters"].as_object_mut().unwrap().remove("cg_height");
    std::fs::write(sb.sheet(), serde_json::to_string(&s).unwrap()).unwrap();
    fails_with(
        &sb,
        &["simulate"],
        &["vera-data.json", "cg_height: missing"],
    );
}

#[test]
fn diagnose_names_the_bundled_runs_effect_and_apply_feeds_simulate() {
    let sb = Sandbox::new();
    let out = sb.json(&["diagnose", "data/runs/lausitz-synthetic.csv"]);
    let e = &out["diagnosis"]["effects"];
    assert_eq!(e.as_array().unwrap().len(), 1, "{e}");
    assert_eq!(e[0]["effect"], "wind");
    assert!(e[0]["ci95"].is_array() && e[0]["from_deg"].is_number());
    let h = &out["diagnosis"]["heldout"];
    assert!(h["extended_rmse"].as_f64().unwrap() < h["baseline_rmse"].as_f64().unwrap());
    let r = &out["details"]["replay"];
    assert!(
        r["speed_rmse_kmh"]["after"].as_f64().unwrap()
            < r["speed_rmse_kmh"]["before"].as_f64().unwrap()
    );
    // The replay closes on the logged fuel (the wind barely changes the burns' fuel).
    let (fa, fm) = (
        r["fuel_l"]["after"].as_f64().unwrap(),
        r["fuel_l"]["measured"].as_f64().unwrap(),
    );
    assert!((fa / fm - 1.0).abs() < 0.005, "{fa} vs {fm}");
    for k in ["before", "after", "measured"] {
        assert!(r["km_per_l"][k].as_f64().unwrap() > 1000.0);
    }
    assert!(sb.reports().join("diagnose-speed.svg").exists());
    // Without --apply the sheet keeps no extension; with it, simulate feels the wind.
    assert_eq!(sb.sheet_json()["extensions"].as_array().unwrap().len(), 0);
    let base = sb.json(&["simulate", "--dry-run"]);
    sb.cmd(&["diagnose", "data/runs/lausitz-synthetic.csv", "--apply"])
        .assert()
        .success();
    let ext = sb.sheet_json()["extensions"].clone();
    assert_eq!(ext[0]["effect"], "wind");
    assert_eq!(ext[0]["source"]["kind"], "fitted");
    let with = sb.json(&["simulate", "--dry-run"]);
    assert!(with["energy"]["losses"]["wind"].as_f64().unwrap() > 0.0);
    assert!(base["energy"]["losses"].get("wind").is_none());
    // Applying again replaces, not duplicates.
    sb.cmd(&["diagnose", "data/runs/lausitz-synthetic.csv", "--apply"])
        .assert()
        .success();
    assert_eq!(sb.sheet_json()["extensions"].as_array().unwrap().len(), 1);
}

/// `simulate --log` writes what `diagnose` reads, at the simulator's own
/// steps and at 1 Hz, and the sheet's model explains its own run.
#[test]
fn simulate_log_round_trips_through_diagnose() {
    let sb = Sandbox::new();
    for (name, hz) in [
        ("native.csv", None),
        ("1hz.csv", Some("1")),
        ("half.csv", Some("0.5")),
        ("10hz.csv", Some("10")),
    ] {
        let f = sb.dir.path().join(name);
        let mut args = vec![
            "simulate",
            "--track",
            "data/tracks/nogaro.csv",
            "--log",
            f.to_str().unwrap(),
        ];
        if let Some(hz) = hz {
            args.extend(["--log-hz", hz]);
        }
        sb.cmd(&args).assert().success();
        let out = sb.json(&[
            "diagnose",
            f.to_str().unwrap(),
            "--track",
            "data/tracks/nogaro.csv",
            "--dry-run",
        ]);
        let g = &out["diagnosis"];
        assert!(
            g["effects"].as_array().unwrap().is_empty(),
            "{name}: {}",
            g["effects"]
        );
        assert!(
            g["undecidable"].as_array().unwrap().is_empty(),
            "{name}: {}",
            g["undecidable"]
        );
        let r = &out["details"]["replay"]["fuel_l"];
        let (a, m) = (
            r["after"].as_f64().unwrap(),
            r["measured"].as_f64().unwrap(),
        );
        assert!(
            (a / m - 1.0).abs() < 0.003,
            "{name}: replay {a} L, logged {m} L"
        );
        let cannot: Vec<&str> = out["details"]["cannot_show"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["effect"].as_str().unwrap())
            .collect();
        assert_eq!(
            cannot,
            ["cornering", "wind"],
            "{name}: Nogaro has no curve radii"
        );
    }
}

#[test]
fn diagnose_bad_logs() {
    let sb = Sandbox::new();
    let body =
        std::fs::read_to_string(Path::new(ROOT).join("data/runs/lausitz-synthetic.csv")).unwrap();
    fails_with(
        &sb,
        &[
            "diagnose",
            "data/runs/lausitz-synthetic.csv",
            "--track",
            "data/tracks/nogaro.csv",
        ],
        &["lap 1", "right track"],
    );
    let lines: Vec<&str> = body.lines().collect();
    let hdr = lines.iter().position(|l| l.starts_with("t_s")).unwrap();
    let mut bad = lines.clone();
    let row = bad[hdr + 50]
        .replacen(",1,", ",2,", 1)
        .replacen(",0,", ",2,", 1);
    bad[hdr + 50] = &row;
    let f = sb.write("engine.csv", &bad.join("\n"));
    fails_with(
        &sb,
        &["diagnose", f.to_str().unwrap()],
        &[
            "engine.csv",
            &format!("line {}", hdr + 51),
            "0 (engine off) or 1",
        ],
    );
    let mut back = lines.clone();
    back.swap(hdr + 10, hdr + 11);
    let f = sb.write("back.csv", &back.join("\n"));
    fails_with(
        &sb,
        &["diagnose", f.to_str().unwrap()],
        &["back.csv", "times must increase"],
    );
    // A GPS dropout: one row's speed jumps to 60 km/h. Excluded, counted, said.
    let mut spike: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let cells: Vec<&str> = lines[hdr + 100].split(',').collect();
    spike[hdr + 100] = format!("{},{},60.0,{}", cells[0], cells[1], cells[3..].join(","));
    let f = sb.write("spike.csv", &spike.join("\n"));
    let out = sb.json(&["diagnose", f.to_str().unwrap(), "--dry-run"]);
    let w = out["details"]["warnings"][0].as_str().unwrap();
    assert!(w.contains("1 rows left out"), "{w}");
    // The logger's fuel runs backwards on one row: the line is named.
    let mut fuel: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let cells: Vec<&str> = lines[hdr + 200].split(',').collect();
    fuel[hdr + 200] = format!("{},0.0", cells[..5].join(","));
    let f = sb.write("fuel.csv", &fuel.join("\n"));
    fails_with(
        &sb,
        &["diagnose", f.to_str().unwrap()],
        &[
            "fuel.csv",
            &format!("line {}", hdr + 201),
            "never decreases",
        ],
    );
    // Shorter than one lap: a diagnosis that says it is partial.
    let f = sb.write("short.csv", &lines[..hdr + 300].join("\n"));
    let out = sb.json(&["diagnose", f.to_str().unwrap(), "--dry-run"]);
    let w = out["details"]["warnings"].to_string();
    assert!(w.contains("partial"), "{w}");
    // An engine that never switches (always off): the drivetrain cannot be seen, and says so.
    let off: Vec<String> = lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i <= hdr {
                return l.to_string();
            }
            let mut c: Vec<&str> = l.split(',').collect();
            c[3] = "0";
            c.join(",")
        })
        .collect();
    let f = sb.write("off.csv", &off.join("\n"));
    let out = sb.json(&["diagnose", f.to_str().unwrap(), "--dry-run"]);
    let c = out["details"]["cannot_show"].to_string();
    assert!(c.contains("drivetrain"), "{c}");
}

#[test]
fn optimize_grid_prints_the_contract_fields() {
    let sb = Sandbox::new();
    let out = sb.json(&[
        "optimize",
        "--method",
        "grid",
        "--step-kmh",
        "2",
        "--dry-run",
    ]);
    assert_eq!(out["method"], "grid");
    assert!(out["evaluated"].as_u64().unwrap() > 10);
    assert!(out["seconds"].as_f64().unwrap() > 0.0);
    let b = &out["best"];
    assert_eq!(b["valid"], true);
    assert!(b["mean_speed_kmh"].as_f64().unwrap() >= 30.3);
    assert!(b["km_per_l"].as_f64().unwrap() > 1000.0);
    assert!(b["strategy"]["kind"].is_string());
    assert!(out["robustness"].as_array().unwrap().len() >= 5);
}

#[test]
fn optimize_dp_returns_a_valid_burn_map_as_good_as_the_grid() {
    let sb = Sandbox::new();
    let out = sb.json(&["optimize", "--method", "dp", "--dry-run"]);
    assert_eq!(out["method"], "dp");
    let b = &out["best"];
    assert_eq!(b["valid"], true);
    assert!(b["mean_speed_kmh"].as_f64().unwrap() >= 30.3);
    assert_eq!(b["strategy"]["kind"], "burn-map");
    assert!(b["strategy"]["burns"].as_array().unwrap().len() > 20);
    // Within 0.1 % of the best band (tests/it/optimize.rs says why not above it).
    assert!(b["gain_over_best_grid"].as_f64().unwrap() >= -1e-3);
    assert!(out["recommendation"]["label"].is_string());
}

#[test]
fn uncertainty_and_whatif_print_their_fields() {
    let sb = Sandbox::new();
    let u = sb.json(&["uncertainty", "--draws", "20", "--dry-run"]);
    assert_eq!(u["draws"], 20);
    assert!(u["km_per_l"]["value"].is_number());
    // The bundled sheet's values carry no intervals: nothing is drawn, and
    // no interval is known (null, not a zero-width one: issue 29 item 6).
    assert!(u["shares"].as_array().unwrap().is_empty());
    assert!(u["km_per_l"]["ci95"].is_null() && u["mean_speed_kmh"]["ci95"].is_null());
    let w = sb.json(&[
        "whatif",
        "--set",
        "transmission_efficiency=0.98",
        "--draws",
        "10",
        "--dry-run",
    ]);
    assert!(w["km_per_l"].as_f64().unwrap() > w["km_per_l_base"].as_f64().unwrap());
    assert!(w["gain"]["value"].as_f64().unwrap() > 0.1);
    assert!(w["gain"]["ci95"].is_null());
    // Run for real, whatif draws the sheet's energy flow beside the change's.
    let w = sb.json(&[
        "whatif",
        "--set",
        "transmission_efficiency=0.98",
        "--draws",
        "10",
    ]);
    assert!(
        w["written"].to_string().contains("whatif-energy-flow.svg"),
        "{w}"
    );
    figures_are_titled_with_unit_axes(&sb.reports(), 1);
    let svg = std::fs::read_to_string(sb.reports().join("whatif-energy-flow.svg")).unwrap();
    assert!(svg.contains("The sheet") && svg.contains("With transmission_efficiency=0.98"));
    fails_with(
        &sb,
        &["whatif", "--set", "no_such_key=1"],
        &["no key `no_such_key`"],
    );
    fails_with(
        &sb,
        &["whatif", "--set", "transmission_efficiency"],
        &["KEY=VALUE"],
    );
}

/// A second car starts with `init` (issue 14): the template is a usable
/// sheet, `check` passes it and `simulate` races it; `init` refuses an
/// existing sheet and leaves it byte for byte; `check` names the key of a
/// sheet in the wrong unit and one whose CG does not fit its wheelbase.
#[test]
fn init_check_and_race_a_new_car() {
    let sb = Sandbox::new();
    let bundled = sb.sheet_bytes();
    let refused = sb.fails(&["init"]);
    assert!(refused.contains("already there"));
    assert_eq!(
        sb.sheet_bytes(),
        bundled,
        "init left the existing sheet alone"
    );
    std::fs::remove_file(sb.sheet()).unwrap();
    let made = sb.json(&["init"]);
    assert_eq!(made["keys"], 35);
    assert_eq!(made["assumed"], 35);
    let sheet = sb.sheet_json();
    let wheelbase = &sheet["parameters"]["wheelbase"];
    assert_eq!(wheelbase["source"]["kind"], "assumed");
    assert!(wheelbase["source"]["note"]
        .as_str()
        .unwrap()
        .contains("measure"));
    assert_eq!(sb.json(&["check"])["usable"], true);
    let race = sb.json(&["simulate", "--dry-run"]);
    assert!(race["km_per_l"].as_f64().unwrap() > 100.0, "{race}");
    // Faults, each named by its key, the sheet unchanged.
    let mut bad = sheet.clone();
    bad["parameters"]["wheelbase"]["value"] = 1600.0.into();
    bad["parameters"]["wheelbase"]["unit"] = "mm".into();
    std::fs::write(sb.sheet(), serde_json::to_string(&bad).unwrap()).unwrap();
    let before = sb.sheet_bytes();
    let err = sb.fails(&["check"]);

    assert!(err.contains("wheelbase: in `mm`; expected `m`"), "{err}");
    assert_eq!(sb.sheet_bytes(), before);
    let mut bad = sheet.clone();
    bad["parameters"]["wheelbase"]["value"] = 1.41.into();
    std::fs::write(sb.sheet(), serde_json::to_string(&bad).unwrap()).unwrap();
    let err = sb.fails(&["check"]);
    assert!(err.contains("cg_lf + cg_lr = 1.5000 m"));
}

/// `optimize` hands its answer on (issue 14): `<reports>/strategy.json`
/// holds the grid's winner, and `simulate --strategy-file` races exactly
/// it; a broken strategy file is refused with its line and column, and a
/// typo in an effect name is an error, not "+0.00 %".
#[test]
fn the_strategy_file_carries_the_optimum_to_the_next_command() {
    let sb = Sandbox::new();
    let found = sb.json(&["optimize", "--step-kmh", "2"]);
    let file = sb.reports().join("strategy.json");
    let text = std::fs::read_to_string(&file).expect("optimize wrote strategy.json");
    let saved: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(saved["use"], "grid");
    assert_eq!(saved["grid"], found["best"]["strategy"]);
    let race = sb.json(&[
        "simulate",
        "--dry-run",
        "--strategy-file",
        file.to_str().unwrap(),
    ]);
    assert_eq!(race["strategy"], found["best"]["strategy"]);
    assert_eq!(race["km_per_l"], found["best"]["km_per_l"]);
    let broken = sb.write("broken.json", "{\n  \"kind\": \"band\",\n  \"on_kmh\": \n}");
    let err = sb.fails(&["simulate", "--strategy-file", broken.to_str().unwrap()]);

    assert!(err.contains("broken.json, line 4"), "{err}");
    let typo = sb.fails(&[
        "whatif",
        "--draws",
        "10",
        "--extension",
        r#"{"effect":"constant_drag","value":5}"#,
    ]);
    assert!(typo.contains("expected one of speed-linear"));
}

/// A bundled track is named from any directory (issue 14): `--track nogaro`
/// from a temporary directory races Nogaro; a name that is neither a file
/// nor a bundled track lists the bundled ones.
#[test]
fn bundled_tracks_by_name_from_anywhere() {
    let sb = Sandbox::new();
    let run = |track: &str| {
        let mut c = assert_cmd::Command::cargo_bin("vera-rig").unwrap();
        c.current_dir(sb.dir.path())
            .args([
                "simulate",
                "--json",
                "--dry-run",
                "--track",
                track,
                "--data",
            ])
            .arg(sb.sheet());
        c.assert()
    };
    let out = run("nogaro").success().get_output().stdout.clone();
    let race: Value = serde_json::from_slice(&out).unwrap();
    assert!(
        (race["distance_m"].as_f64().unwrap() / 7.0 - 3636.0).abs() < 50.0,
        "{race}"
    );
    let err = run("nogar").failure().get_output().stderr.clone();
    assert!(String::from_utf8_lossy(&err).contains("bundled: ims, lausitz, nogaro"));
}

//! Running a command: load and validate the inputs, reduce, render, and —
//! unless `--dry-run` — write the plots and merge the results into the sheet.
//! The sheet is written last, so a run that fails anywhere leaves it as it was.

use crate::cli::{Cli, Command, Common};
use crate::diagnosis::{Diagnosis, Effect, FitSummary, FoundEffect, Heldout};
use crate::fit::Estimate;
use crate::io::{measurements, rigfile};
use crate::reference::{report_value, results};
use crate::report::{plots, table, text};
use crate::rig::{cg, inertia, pendulum};
use crate::sheet::{self, Parameter, Sheet, Source};
use anyhow::{bail, Context, Result};
use indexmap::IndexMap;
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// Draws one plot into the given file.
pub type PlotDrawer = Box<dyn Fn(&Path) -> Result<(), String>>;

/// Writes files of its own choosing; returns what it wrote.
pub type Writer = Box<dyn Fn() -> Result<Vec<PathBuf>, String>>;

/// What a command produced, before anything is written.
pub struct Outcome {
    pub json: Value,
    pub text: String,
    /// Keys to merge into the sheet.
    pub updates: IndexMap<String, Parameter>,
    /// Plots to draw into the reports directory: file name and drawer.
    pub plots: Vec<(String, PlotDrawer)>,
    /// Text files to write into the reports directory.
    pub files: Vec<(String, String)>,
    /// Other outputs (figures into a directory the user named).
    pub writers: Vec<Writer>,
    /// Extensions to put into the sheet (replacing those from the same input).
    pub extensions: Option<(String, Vec<Value>)>,
}

fn parameter(e: &Estimate, unit: &str, source: Source) -> Parameter {
    let mut extra = Map::new();
    extra.insert("std_uncertainty".into(), json!(e.std_err));
    if e.dof.is_finite() {
        extra.insert("dof".into(), json!(e.dof));
    }
    Parameter {
        value: e.value,
        unit: unit.into(),
        ci95: Some(e.ci95()),
        source,
        extra,
    }
}

fn parameters_json(updates: &IndexMap<String, Parameter>) -> Value {
    let mut m = Map::new();
    for (k, p) in updates {
        m.insert(
            k.clone(),
            json!({"value": p.value, "unit": p.unit, "ci95": p.ci95, "source": p.source}),
        );
    }
    Value::Object(m)
}

fn report_json(keys: impl Iterator<Item = String>) -> Value {
    let mut m = Map::new();
    for k in keys {
        if let Some(r) = report_value(&k) {
            m.insert(k, json!({"value": r.value, "where": r.where_}));
        }
    }
    Value::Object(m)
}

fn display(p: &Path) -> String {
    p.display().to_string()
}

pub fn run_cg(file: &Path, rig_path: &Path) -> Result<Outcome> {
    let rig: rigfile::CgRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let tests = measurements::read_cg(file)?;
    let red = cg::reduce(&tests, &rig);
    let input = display(file);
    let n_flat = red.flat.n;
    let n_all = red.flat.n + red.raised.n;
    let src = |method: &str, n| Source::measured("cg", &input, method, n);
    let mut up = IndexMap::new();
    up.insert(
        "mass_total".into(),
        parameter(
            &red.mass_total_kg,
            "kg",
            src("sum of the flat axle loads plus the shell", n_flat),
        ),
    );
    up.insert(
        "cg_lf".into(),
        parameter(
            &red.cg_lf_m,
            "m",
            src("flat moment balance l_f = W_r·L/W", n_flat),
        ),
    );
    up.insert(
        "cg_lr".into(),
        parameter(
            &red.cg_lr_m,
            "m",
            src("flat moment balance l_r = W_f·L/W", n_flat),
        ),
    );
    up.insert(
        "cg_height".into(),
        parameter(
            &red.cg_height_m,
            "m",
            src("axle tilt h = R + L(φ − φ*)/tanθ", n_all),
        ),
    );
    let json = json!({
        "command": "cg",
        "input": input,
        "rig": display(rig_path),
        "parameters": parameters_json(&up),
        "report": report_json(up.keys().cloned()),
        "uncertainty_method": "linear propagation (GUM) with Welch–Satterthwaite degrees of freedom",
        "details": red,
    });
    Ok(Outcome {
        text: text::cg(&red, &input),
        json,
        updates: up,
        plots: vec![],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

pub fn run_pendulum(file: &Path, rig_path: &Path, key: &str) -> Result<Outcome> {
    if !key.starts_with("rolling_resistance") {
        bail!(
            "--key `{key}`: the pendulum measures a rolling coefficient; expected a key of the rolling-resistance family (rolling_resistance, rolling_resistance_light, rolling_resistance_wet, …)"
        );
    }
    let rig: rigfile::PendulumRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let table = crate::io::Table::read(
        file,
        "test,start_deg,end_deg,periods,time_s or t_s,angle_deg",
    )?;
    if measurements::is_pendulum_trace(&table) {
        return run_pendulum_trace(file, &table, rig_path, rig, key);
    }
    let tests = measurements::parse_pendulum_counts(&table)?;
    let red = pendulum::reduce(&tests, &rig);
    let input = display(file);
    let n = red.tests.len();
    // The counts as a model: Coulomb alone, or Coulomb plus a speed-linear part.
    let counts = crate::rig::pendulum_trace::PendulumCounts {
        tests: tests.clone(),
        rig: rig.clone(),
    };
    let diag = crate::diagnose::diagnose(&counts, None)
        .with_context(|| format!("fitting the counts of {input}"))?;
    let mut up = IndexMap::new();
    let speed_linear = diag.extended.index_of(0);
    if let Some(i) = speed_linear {
        let ext = &diag.extended;
        let est = |k: usize| Estimate {
            value: ext.params[k],
            std_err: ext.std_err(k),
            dof: ext.dof() as f64,
        };
        up.insert(
            key.to_string(),
            parameter(
                &est(0),
                "1",
                Source::measured(
                    "pendulum",
                    &input,
                    "counts from several amplitudes, Coulomb + speed-linear (f0)",
                    n,
                ),
            ),
        );
        up.insert(
            format!("{key}_speed_linear"),
            parameter(
                &est(i),
                "s/m",
                Source::measured(
                    "pendulum",
                    &input,
                    "counts from several amplitudes, Coulomb + speed-linear (f1)",
                    n,
                ),
            ),
        );
    } else {
        up.insert(
            key.to_string(),
            parameter(
                &red.rolling_resistance,
                "1",
                Source::measured("pendulum", &input, "coulomb-decrement", n),
            ),
        );
    }
    if let Some(e) = &red.rolling_resistance_exact {
        up.insert(
            format!("{key}_exact"),
            parameter(
                e,
                "1",
                Source::measured(
                    "pendulum",
                    &input,
                    "exact equation of motion (report Eq. 13)",
                    n,
                ),
            ),
        );
    }
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "pendulum".into());
    let title = format!("Pendulum rolling resistance per test — {input}");
    let red_plot = red.clone();
    let json = json!({
        "command": "pendulum",
        "input": input,
        "rig": display(rig_path),
        "parameters": parameters_json(&up),
        "report": {"asphalt": results::PENDULUM_ASPHALT, "asphalt_light": results::PENDULUM_ASPHALT_LIGHT},
        "diagnosis": diagnosis_json(&diag),
        "details": red,
    });
    let mut text = text::pendulum(&red, &input, key);
    text.push_str("  counts as a model (periods from A0 to A1, linearised energy balance):\n");
    // Per protocol: observed mean count against the Coulomb-only and the extended model.
    let predict = |f: &crate::diagnose::ModelFit, p: &pendulum::ProtocolSummary| {
        let members: Vec<&measurements::PendulumCount> = tests
            .iter()
            .filter(|t| t.start_deg == p.start_deg && t.end_deg == p.end_deg)
            .collect();
        let f1 = f.index_of(0).map(|i| f.params[i]).unwrap_or(0.0);
        let n: Vec<f64> = members
            .iter()
            .map(|t| {
                let omega = 2.0 * std::f64::consts::PI * t.periods / t.time_s;
                counts.periods(
                    t.start_deg.to_radians(),
                    t.end_deg.to_radians(),
                    f.params[0],
                    f1,
                    omega,
                )
            })
            .collect();
        let obs: Vec<f64> = members.iter().map(|t| t.periods).collect();
        (crate::fit::mean(&obs), crate::fit::mean(&n))
    };
    for p in &red.protocols {
        let (obs, coulomb) = predict(&diag.baseline, p);
        let (_, ext) = predict(&diag.extended, p);
        text.push_str(&format!(
            "    {}°→{}°: {:.2} periods observed ({:.2} per degree); Coulomb-only fit {:.2}; {} {:.2}\n",
            p.start_deg,
            p.end_deg,
            obs,
            obs / (p.start_deg - p.end_deg),
            coulomb,
            if speed_linear.is_some() { "Coulomb + speed-linear" } else { "extended (= baseline)" },
            ext
        ));
    }
    text.push_str(&text::diagnosis(&diag, "periods"));
    if speed_linear.is_some() {
        text.push_str(&format!(
            "  written: {key} = f0 = {}, {key}_speed_linear = f1 = {} s/m (Coulomb alone does not fit these counts)\n",
            crate::report::with_interval(up[key].value, up[key].ci95, 3),
            crate::report::with_interval(up[&format!("{key}_speed_linear")].value, up[&format!("{key}_speed_linear")].ci95, 3)
        ));
    }
    Ok(Outcome {
        text,
        json,
        updates: up,
        plots: vec![(
            format!("pendulum-{stem}.svg"),
            Box::new(move |p: &Path| plots::pendulum(&red_plot, &title, p)),
        )],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

fn run_pendulum_trace(
    file: &Path,
    table: &crate::io::Table,
    rig_path: &Path,
    rig: rigfile::PendulumRig,
    key: &str,
) -> Result<Outcome> {
    use crate::rig::pendulum_trace::{AngleRun, PendulumTraces};
    let input = display(file);
    let runs: Vec<AngleRun> = measurements::parse_angle_trace(table)?
        .into_iter()
        .map(|(test, t_s, theta_rad)| AngleRun {
            test,
            t_s,
            theta_rad,
        })
        .collect();
    let inertia_start = rig
        .inertia_cg_kgm2
        .or_else(|| PendulumTraces::inertia_from_crossings(&runs, &rig))
        .with_context(|| format!("{input}: the first test does not swing through zero three times; cannot start the fit"))?;
    let model = PendulumTraces {
        runs,
        rig,
        inertia_start,
    };
    let diag =
        crate::diagnose::diagnose(&model, None).with_context(|| format!("fitting {input}"))?;
    let ext = &diag.extended;
    let est = |k: usize| Estimate {
        value: ext.params[k],
        std_err: ext.std_err(k),
        dof: ext.dof() as f64,
    };
    let n = model.runs.len();
    let mut up = IndexMap::new();
    let method = if ext.active.is_empty() {
        "pendulum trace, exact Eq. 13 fitted for f0 and the inertia"
    } else {
        "pendulum trace, exact Eq. 13 with f0 + f1·|rθ̇| fitted"
    };
    up.insert(
        key.to_string(),
        parameter(
            &est(0),
            "1",
            Source::measured("pendulum", &input, method, n),
        ),
    );
    if let Some(i) = ext.index_of(0) {
        up.insert(
            format!("{key}_speed_linear"),
            parameter(
                &est(i),
                "s/m",
                Source::measured("pendulum", &input, method, n),
            ),
        );
    }
    let json = json!({
        "command": "pendulum",
        "input": input,
        "rig": display(rig_path),
        "parameters": parameters_json(&up),
        "diagnosis": diagnosis_json(&diag),
        "details": {"kind": "trace", "tests": n, "inertia_cg_kgm2": est(1), "rmse_rad": ext.rmse()},
    });
    let mut text = format!(
        "Pendulum trace — {input}\n  exact Eq. 13 fit over {n} test(s): f0 = {}, I_cg = {} kg m²\n",
        crate::report::with_interval(est(0).value, Some(est(0).ci95()), 3),
        crate::report::with_interval(est(1).value, Some(est(1).ci95()), 3)
    );
    text.push_str(&text::diagnosis(&diag, "rad"));
    let (d1, m1) = (diag.clone(), model.clone());
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "trace".into());
    Ok(Outcome {
        text,
        json,
        updates: up,
        plots: vec![(
            format!("pendulum-{stem}-residuals.svg"),
            Box::new(move |p: &Path| {
                let times: Vec<Vec<f64>> = m1.runs.iter().map(|r| r.t_s.clone()).collect();
                let speeds: Vec<Vec<f64>> = (0..m1.runs.len())
                    .map(|k| crate::diagnose::TraceModel::run_speed(&m1, k))
                    .collect();
                plots::residuals(
                    &d1,
                    &times,
                    &speeds,
                    "θ residual [rad]",
                    "rolling speed r|θ̇| [m/s]",
                    p,
                )
            }),
        )],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

pub fn run_inertia(file: &Path, rig_path: &Path) -> Result<Outcome> {
    let rig: rigfile::InertiaRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let drops = measurements::read_inertia(file, rig.g_mps2)?;
    let red =
        inertia::reduce(&drops, &rig).with_context(|| format!("reducing {}", display(file)))?;
    let input = display(file);
    let n = red.drops.len();
    let mut up = IndexMap::new();
    let method = match red.choice {
        inertia::InertiaChoice::DropMean => {
            "falling mass, mean of the per-drop I = m(g/a − 1)r² (friction not significant)"
        }
        inertia::InertiaChoice::FrictionCorrected => {
            "falling mass, friction-corrected fit m(g − a)r = I·α + τ_f"
        }
    };
    up.insert(
        "wheel_inertia".into(),
        parameter(
            &red.wheel_inertia,
            "kg m2",
            Source::measured("inertia", &input, method, n),
        ),
    );
    up.insert(
        "inertia_rig_friction".into(),
        parameter(
            &red.fit.friction_nm,
            "N m",
            Source::measured(
                "inertia",
                &input,
                "friction-corrected fit m(g − a)r = I·α + τ_f",
                n,
            ),
        ),
    );
    let f = &red.fit;
    let effects = if f.significant {
        vec![FoundEffect {
            effect: Effect::ConstantDrag,
            value: f.friction_nm.value,
            unit: "N m".into(),
            ci95: Some(f.friction_nm.ci95()),
            delta_aicc: f.aicc - f.baseline_aicc,
            p_value: f.friction_p_value,
            from_deg: None,
            from_m: None,
            to_m: None,
        }]
    } else {
        vec![]
    };
    let baseline = FitSummary {
        terms: vec!["inertia".into()],
        rmse: f.baseline_rmse_s,
        aicc: f.baseline_aicc,
    };
    let extended = if f.significant {
        FitSummary {
            terms: vec!["inertia".into(), "constant-drag".into()],
            rmse: f.rmse_s,
            aicc: f.aicc,
        }
    } else {
        baseline.clone()
    };
    let diagnosis = Diagnosis {
        baseline,
        effects,
        undecidable: vec![],
        extended,
        heldout: Heldout {
            baseline_rmse: f.heldout_baseline_rmse_s,
            extended_rmse: if f.significant {
                f.heldout_extended_rmse_s
            } else {
                f.heldout_baseline_rmse_s
            },
            scheme: "leave one drop out, drop time in s".into(),
        },
        detectable: vec![],
        noise: None,
    };
    let (r1, r2) = (red.clone(), red.clone());
    let json = json!({
        "command": "inertia",
        "input": input,
        "rig": display(rig_path),
        "parameters": parameters_json(&up),
        "report": {"wheel_inertia_front": results::WHEEL_INERTIA_FRONT, "interval_45g_1_96": results::INERTIA_45G_HALF_WIDTH},
        "diagnosis": diagnosis,
        "details": red,
    });
    Ok(Outcome {
        text: text::inertia(&red, &input),
        json,
        updates: up,
        plots: vec![
            (
                "inertia-drops.svg".into(),
                Box::new(move |p: &Path| plots::inertia_drops(&r1, p)),
            ),
            (
                "inertia-torque.svg".into(),
                Box::new(move |p: &Path| plots::inertia_torque(&r2, p)),
            ),
        ],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

/// A sheet value as an estimate: its stored standard uncertainty and dof, or
/// the interval's half-width over 1.96, or no uncertainty when it has none.
pub fn sheet_estimate(sheet: &Sheet, key: &str) -> Option<Estimate> {
    sheet.get(key).map(estimate_of)
}

/// A parameter as an estimate (no uncertainty where none is known).
fn estimate_of(p: &Parameter) -> Estimate {
    Estimate {
        value: p.value,
        std_err: p.standard_uncertainty().unwrap_or(0.0),
        dof: p.dof(),
    }
}

/// Combine an estimate with a relative type-B uncertainty (e.g. from the inertia).
fn with_relative(e: Estimate, rel: f64, rel_dof: f64) -> Estimate {
    let extra = e.value.abs() * rel;
    let u = e.std_err.hypot(extra);
    Estimate {
        value: e.value,
        std_err: u,
        dof: crate::fit::welch_satterthwaite(&[(e.std_err, e.dof), (extra, rel_dof)]),
    }
}

/// The free-wheel result an OWC reduction differences against.
pub struct FreeWheel {
    pub bearing: Estimate,
    pub aero: Estimate,
    pub from: String,
}

fn diagnosis_json(out: &crate::diagnose::Outcome) -> Value {
    let mut d = serde_json::to_value(&out.diagnosis).expect("serialisable");
    if let Value::Object(m) = &mut d {
        m.insert(
            "residual_tests".into(),
            json!({"baseline": out.baseline_tests, "extended": out.extended_tests}),
        );
        m.insert("trials".into(), json!(out.trials));
    }
    d
}

/// Reduce a spin-down file. `free` is required with `with_owc`.
pub fn run_spindown(
    file: &Path,
    rig_path: &Path,
    sheet: &Sheet,
    with_owc: bool,
    free: Option<FreeWheel>,
) -> Result<Outcome> {
    use crate::rig::spindown as sd;
    let rig: rigfile::SpindownRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let trace = measurements::read_speed_trace(file, true)?;
    let input = display(file);
    let inertia = match rig.wheel_inertia_kgm2 {
        Some(i) => Estimate {
            value: i,
            std_err: 0.0,
            dof: f64::INFINITY,
        },
        None => sheet_estimate(sheet, "wheel_inertia").with_context(|| {
            format!(
                "{}: no wheel_inertia_kgm2 in the rig and no wheel_inertia in the sheet",
                display(rig_path)
            )
        })?,
    };
    let rel_i = inertia.std_err / inertia.value;
    let mut runs: Vec<measurements::TraceRun> = trace
        .runs
        .iter()
        .map(|r| measurements::decimate(r, measurements::MAX_FIT_SAMPLES))
        .collect();
    if trace.unit != measurements::SpeedUnit::RadPerS {
        for r in &mut runs {
            for v in &mut r.value {
                *v /= rig.wheel_radius_m;
            }
        }
    }
    let data = sd::SpinData {
        runs,
        inertia_kgm2: inertia.value,
    };
    let diag =
        crate::diagnose::diagnose(&data, None).with_context(|| format!("fitting {input}"))?;
    let ext = &diag.extended;
    let cov_est = |i: usize| Estimate {
        value: ext.params[i],
        std_err: ext.std_err(i),
        dof: ext.dof() as f64,
    };
    // B and C scale with the inertia: its uncertainty adds as a relative term.
    let constant = with_relative(cov_est(0), rel_i, inertia.dof);
    let aero = with_relative(cov_est(1), rel_i, inertia.dof);
    let linear = ext
        .index_of(0)
        .map(|i| with_relative(cov_est(i), rel_i, inertia.dof));
    let method1 = sd::energy_method(&data, constant.value)
        .with_context(|| format!("energy method on {input}"))?;
    let n = data.runs.len();
    let mut up = IndexMap::new();
    let (bearing_for_split, owc_value) = match (&free, with_owc) {
        (Some(fw), true) => (fw.bearing.value, constant.value - fw.bearing.value),
        _ => (constant.value, 0.0),
    };
    let splits: Vec<sd::EnergySplit> = data
        .runs
        .iter()
        .zip(&ext.nuisance)
        .map(|(r, nu)| {
            sd::energy_split(
                r,
                nu[0],
                inertia.value,
                bearing_for_split,
                owc_value,
                aero.value,
                linear.map(|l| l.value).unwrap_or(0.0),
            )
        })
        .collect();
    let method2_name = if linear.is_some() {
        "spin-down, integrated fit of I·dω/dt = −(B + b·ω + C·ω²) (speed-linear found)"
    } else {
        "spin-down, integrated fit of I·dω/dt = −(B + C·ω²)"
    };
    let mut details = json!({
        "inertia_kgm2": inertia,
        "method2": {"constant_nm": constant, "wheel_aero_coefficient": aero, "speed_linear_nms": linear,
                    "rmse_radps": ext.rmse(), "runs": n},
        "method1": method1,
        "energy_split": splits,
    });
    let owc_estimate;
    if with_owc {
        let fw = free.context("--with-owc needs the free-wheel result: run `vera-rig spindown` first, or pass --free FILE")?;
        let m = constant.value - fw.bearing.value;
        let u = constant.std_err.hypot(fw.bearing.std_err);
        let dof = crate::fit::welch_satterthwaite(&[
            (constant.std_err, constant.dof),
            (fw.bearing.std_err, fw.bearing.dof),
        ]);
        let owc = Estimate {
            value: m,
            std_err: u,
            dof,
        };
        owc_estimate = Some(owc);
        let per_run = sd::energy_owc_per_run(&data, fw.bearing.value, fw.aero.value);
        details["owc"] = json!({
            "method2_nm": owc,
            "method1_per_run_nm": per_run,
            "method1_nm": sd::owc_energy_estimate(&per_run),
            "free_from": fw.from,
            "free_bearing_nm": fw.bearing,
            "free_wheel_aero_coefficient": fw.aero,
            "aero_with_owc_vs_free": (aero.value - fw.aero.value) / fw.aero.value,
            "report": {"method1": 0.00361, "method2": 0.00335},
        });
        up.insert(
            "owc_moment".into(),
            parameter(
                &owc,
                "N m",
                Source::measured(
                    "spindown",
                    &input,
                    "spin-down with OWC minus free wheel, integrated fits (method 2)",
                    n,
                ),
            ),
        );
    } else {
        owc_estimate = None;
        let load = rig
            .bearing_load_n
            .or_else(|| {
                sheet
                    .get("wheel_mass")
                    .map(|p| p.value * crate::units::G_MPS2)
            })
            .unwrap_or(0.0);
        let skf = sd::skf_moment(rig.bearing_mu, rig.bearing_bore_m, load);
        details["skf"] = json!({"mu": rig.bearing_mu, "bore_m": rig.bearing_bore_m, "radial_load_n": load,
                                "moment_nm": skf, "measured_over_skf": constant.value / skf});
        up.insert(
            "bearing_moment".into(),
            parameter(
                &constant,
                "N m",
                Source::measured("spindown", &input, method2_name, n),
            ),
        );
        up.insert(
            "wheel_aero_coefficient".into(),
            parameter(
                &aero,
                "N m s2",
                Source::measured("spindown", &input, method2_name, n),
            ),
        );
        // B and C come from one fit: store their correlation for the uncertainty draws.
        let rho = ext.covariance[(0, 1)] / (ext.std_err(0) * ext.std_err(1));
        if rho.is_finite() {
            if let Some(p) = up.get_mut("bearing_moment") {
                p.extra.insert(
                    "correlation".into(),
                    json!({ "wheel_aero_coefficient": rho }),
                );
            }
        }
    }
    let json = json!({
        "command": "spindown",
        "input": input,
        "rig": display(rig_path),
        "with_owc": with_owc,
        "parameters": parameters_json(&up),
        "report": report_json(up.keys().cloned()),
        "diagnosis": diagnosis_json(&diag),
        "details": details,
    });
    let text = text::spindown(&json, &diag, with_owc, owc_estimate.as_ref());
    let stem = if with_owc {
        "spindown-owc"
    } else {
        "spindown-free"
    };
    let (d1, diag1) = (data.clone(), diag.clone());
    let m1 = (
        method1.constant_nm.value,
        method1.wheel_aero_coefficient.value,
    );
    let (d2, diag2, d3, diag3) = (data.clone(), diag.clone(), data.clone(), diag.clone());
    let splits2 = splits.clone();
    Ok(Outcome {
        text,
        json,
        updates: up,
        plots: vec![
            (
                format!("{stem}-omega.svg"),
                Box::new(move |p: &Path| plots::spindown_omega(&d1, &diag1, m1, p)),
            ),
            (
                format!("{stem}-moment.svg"),
                Box::new(move |p: &Path| plots::spindown_moment(&d2, &diag2, p)),
            ),
            (
                format!("{stem}-energy.svg"),
                Box::new(move |p: &Path| plots::energy_bars(&splits2, p)),
            ),
            (
                format!("{stem}-residuals.svg"),
                Box::new(move |p: &Path| {
                    let times: Vec<Vec<f64>> = d3.runs.iter().map(|r| r.t_s.clone()).collect();
                    let speeds: Vec<Vec<f64>> = d3.runs.iter().map(|r| r.value.clone()).collect();
                    plots::residuals(
                        &diag3,
                        &times,
                        &speeds,
                        "ω residual [rad/s]",
                        "ω [rad/s]",
                        p,
                    )
                }),
            ),
        ],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

fn sheet_value(sheet: &Sheet, key: &str, data: &str) -> Result<f64> {
    sheet
        .get(key)
        .map(|p| p.value)
        .with_context(|| format!("{data}: the sheet has no `{key}`, which this reduction needs"))
}

/// Resolve `--effects` names against the model's candidates.
fn allowed_candidates(
    names: &Option<Vec<String>>,
    cands: &[crate::diagnose::Candidate],
    file: &str,
    has_direction: bool,
) -> Result<Option<Vec<usize>>> {
    let Some(names) = names else { return Ok(None) };
    let mut idx = Vec::new();
    for n in names {
        let n = n.trim();
        match cands.iter().position(|c| crate::diagnose::effect_name(c.effect) == n) {
            Some(i) => idx.push(i),
            None if (n == "wind" || n == "grade") && !has_direction => anyhow::bail!(
                "{file}, line 1: the effect `{n}` needs the column `direction` (+1 / -1 for the way each run goes), which the file does not have"
            ),
            None => anyhow::bail!(
                "--effects: `{n}` is not a candidate for this data; expected any of {}",
                cands.iter().map(|c| crate::diagnose::effect_name(c.effect)).collect::<Vec<_>>().join(", ")
            ),
        }
    }
    Ok(Some(idx))
}

/// Uncertainty of a sheet value, 0 where none is known.
fn sheet_u(sheet: &Sheet, key: &str) -> f64 {
    sheet_estimate(sheet, key).map(|e| e.std_err).unwrap_or(0.0)
}

pub fn run_coastdown(
    file: &Path,
    sheet: &Sheet,
    data: &str,
    effects: &Option<Vec<String>>,
) -> Result<Outcome> {
    use crate::rig::coastdown as cd;
    let input = display(file);
    let veh = cd::Vehicle::new(
        sheet_value(sheet, "mass_total", data)?,
        sheet_value(sheet, "wheel_inertia", data)?,
        sheet_value(sheet, "wheel_radius", data)?,
        3.0,
        sheet_value(sheet, "frontal_area", data)?,
        sheet_value(sheet, "air_density", data)?,
    );
    let radius = sheet_value(sheet, "wheel_radius", data)?;
    let pred = cd::component_prediction(
        &veh,
        sheet_value(sheet, "rolling_resistance", data)?,
        sheet_value(sheet, "bearing_moment", data)?,
        sheet_value(sheet, "owc_moment", data)?,
        sheet_value(sheet, "drag_coefficient", data)?,
        sheet_value(sheet, "wheel_aero_coefficient", data)?,
        radius,
    );
    // Standard uncertainty of each prediction from the components' intervals.
    let per_force = 1.0 / (radius * veh.mass_kg * veh.g_mps2);
    let u_roll = sheet_u(sheet, "rolling_resistance")
        .hypot(3.0 * sheet_u(sheet, "bearing_moment") * per_force)
        .hypot(sheet_u(sheet, "owc_moment") * per_force);
    let u_drag = sheet_u(sheet, "drag_coefficient").hypot(
        6.0 * sheet_u(sheet, "wheel_aero_coefficient")
            / (veh.air_density * radius.powi(3) * veh.frontal_area_m2),
    );
    let table = crate::io::Table::read(file, "v_start_kmh,v_stop_kmh,time_s or run,t_s,speed_kmh")?;
    let mut up = IndexMap::new();
    let (fr, cdv, n, method, mut details, diagnosis, diag_out) =
        if measurements::is_coastdown_summary(&table) {
            let rows: Vec<cd::SummaryRow> = measurements::parse_coastdown_summary(&table)?
                .into_iter()
                .map(|(a, b, t)| cd::SummaryRow {
                    v_start_kmh: a,
                    v_stop_kmh: b,
                    time_s: t,
                })
                .collect();
            let red =
                cd::reduce_summary(&rows, &veh).with_context(|| format!("reducing {input}"))?;
            let d = json!({"kind": "two-speed summary", "summary": red, "vehicle": veh});
            (
                red.rolling_resistance,
                red.drag_coefficient,
                rows.len(),
                "coast-down two-speed least squares with m_eff (Bosch form)",
                d,
                None,
                None,
            )
        } else {
            let trace = measurements::parse_speed_trace(
                &table,
                false,
                "run,t_s,speed_kmh (or speed_mps), optional direction",
            )?;
            if trace.has_direction {
                let ways: Vec<f64> = trace.runs.iter().filter_map(|r| r.direction).collect();
                if !(ways.contains(&1.0) && ways.contains(&-1.0)) {
                    anyhow::bail!(
                    "{input}: every run goes the same way; pairing needs at least one run in each direction (`direction` +1 and -1), or drop the `direction` column"
                );
                }
            }
            let model = cd::CoastData {
                runs: trace.runs.clone(),
                vehicle: veh,
            };
            let allowed = allowed_candidates(
                effects,
                &crate::diagnose::TraceModel::candidates(&model),
                &input,
                trace.has_direction,
            )?;
            let out = crate::diagnose::diagnose(&model, allowed.as_deref())
                .with_context(|| format!("fitting {input}"))?;
            let ext = &out.extended;
            let est = |i: usize| Estimate {
                value: ext.params[i],
                std_err: ext.std_err(i),
                dof: ext.dof() as f64,
            };
            // The standards' pairing: each (+1, −1) pair fitted alone, baseline only.
            let plus: Vec<usize> = (0..model.runs.len())
                .filter(|&i| model.runs[i].direction == Some(1.0))
                .collect();
            let minus: Vec<usize> = (0..model.runs.len())
                .filter(|&i| model.runs[i].direction == Some(-1.0))
                .collect();
            let mut pairs = Vec::new();
            for (a, b) in plus.iter().zip(&minus) {
                if let Ok(f) = crate::diagnose::fit(&model, &[], &[*a, *b]) {
                    pairs.push(json!({"runs": [model.runs[*a].run, model.runs[*b].run],
                                  "rolling_resistance": f.params[0], "drag_coefficient": f.params[1]}));
                }
            }
            let pair_mean = |k: &str| {
                let v: Vec<f64> = pairs.iter().filter_map(|p| p[k].as_f64()).collect();
                (v.len() >= 2).then(|| crate::fit::mean_estimate(&v))
            };
            let d = json!({"kind": "trace", "runs": model.runs.len(), "vehicle": veh,
                       "pairs": pairs, "pair_mean": {"rolling_resistance": pair_mean("rolling_resistance"), "drag_coefficient": pair_mean("drag_coefficient")},
                       "rmse_mps": ext.rmse()});
            let method = if ext.active.is_empty() {
                "coast-down traces, integrated fit of m_eff·dv/dt = −(f_r·m·g + ½ρC_D·A·v²)"
            } else {
                "coast-down traces, integrated fit with the effects the diagnosis found"
            };
            let n = model.runs.len();
            (
                est(0),
                est(1),
                n,
                method,
                d,
                Some(diagnosis_json(&out)),
                Some((out, model)),
            )
        };
    // A part agrees when the difference lies within the combined 95 % half-width
    // (the measurement's t half-width and 1.96 × the components' uncertainty).
    let verdict = |name: &str, m: &Estimate, p: f64, u_p: f64| {
        let diff = m.value - p;
        let half = m.half_width().hypot(1.96 * u_p);
        let agrees = diff.abs() <= half;
        json!({"part": name, "measured": m.value, "measured_ci95": m.ci95(), "components": p,
               "difference_percent": diff / p * 100.0, "agrees": agrees})
    };
    details["components"] = json!({
        "prediction": pred,
        "rolling": verdict("rolling (tyres + bearings + one-way clutch)", &fr, pred.rolling_resistance, u_roll),
        "drag": verdict("aerodynamic (shell + wheel rotation)", &cdv, pred.drag_coefficient, u_drag),
    });
    let src = |m: &str| Source::measured("coastdown", &input, m, n);
    up.insert(
        "coastdown_rolling_resistance".into(),
        parameter(&fr, "1", src(method)),
    );
    up.insert(
        "coastdown_drag_coefficient".into(),
        parameter(&cdv, "1", src(method)),
    );
    let mut j = json!({
        "command": "coastdown",
        "input": input,
        "parameters": parameters_json(&up),
        "details": details,
    });
    if let Some(d) = diagnosis {
        j["diagnosis"] = d;
    }
    j["provenance"] = json!(crate::io::provenance_of(file));
    let text = text::coastdown(&j, diag_out.as_ref().map(|(o, _)| o));
    let mut plot_list: Vec<(String, PlotDrawer)> = Vec::new();
    if let Some((out, model)) = diag_out {
        let (o1, m1, o2, m2) = (out.clone(), model.clone(), out, model);
        plot_list.push((
            "coastdown-force.svg".into(),
            Box::new(move |p: &Path| plots::coastdown_force(&m1, &o1, p)),
        ));
        plot_list.push((
            "coastdown-residuals.svg".into(),
            Box::new(move |p: &Path| {
                let times: Vec<Vec<f64>> = m2.runs.iter().map(|r| r.t_s.clone()).collect();
                let speeds: Vec<Vec<f64>> = m2.runs.iter().map(|r| r.value.clone()).collect();
                plots::residuals(&o2, &times, &speeds, "v residual [m/s]", "v [m/s]", p)
            }),
        ));
    }
    Ok(Outcome {
        text,
        json: j,
        updates: up,
        plots: plot_list,
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

/// The strategy the race flags describe.
pub fn strategy_of(a: &crate::cli::RaceArgs) -> Result<crate::sim::race::Strategy> {
    use crate::cli::StrategyKind;
    use crate::sim::race::Strategy;
    let s = match a.strategy {
        StrategyKind::Band => Strategy::Band {
            on_kmh: a.on_kmh,
            off_kmh: a.off_kmh,
        },
        StrategyKind::Finish => Strategy::Finish {
            on_kmh: a.on_kmh,
            off_kmh: a.off_kmh,
            finish_m: a.finish_m,
        },
        StrategyKind::Corner => Strategy::Corner {
            on_kmh: a.on_kmh,
            off_kmh: a.off_kmh,
        },
    };
    s.validate().map_err(anyhow::Error::msg)?;
    if a.laps == 0 {
        anyhow::bail!("--laps 0: a race needs at least one lap");
    }
    if !(a.dt > 0.0 && a.dt <= 2.0) {
        anyhow::bail!("--dt {}: expected a step between 0 and 2 s", a.dt);
    }
    Ok(s)
}

/// The JSON of a race result (INTERFACE.md, `simulate --json`).
pub fn race_json(r: &crate::sim::race::RaceResult) -> Value {
    json!({
        "km_per_l": r.km_per_l,
        "fuel_l": r.fuel_l,
        "mean_speed_kmh": r.mean_speed_kmh,
        "time_s": r.time_s,
        "distance_m": r.distance_m,
        "engine_starts": r.engine_starts,
        "engine_on_s": r.engine_on_s,
        "final_speed_kmh": r.final_speed_kmh,
        "max_speed_kmh": r.max_speed_kmh,
        "valid": r.valid,
        "invalid": r.invalid,
        "energy": r.energy,
    })
}

pub fn run_simulate(
    common: &Common,
    a: &crate::cli::RaceArgs,
    log: &Option<PathBuf>,
    log_hz: Option<f64>,
    plot_dir: &Option<PathBuf>,
) -> Result<Outcome> {
    let strategy = strategy_of(a)?;
    let sheet = Sheet::read(&common.data)?;
    let car = crate::sim::car_from_sheet(&sheet, &display(&common.data))?;
    let track = crate::io::read_track(&a.track)?;
    if let Some(hz) = log_hz {
        if !(hz.is_finite() && hz > 0.0 && hz <= 1000.0) {
            anyhow::bail!("--log-hz {hz}: expected a rate above 0 and at most 1000 Hz");
        }
    }
    let opts = crate::sim::race::RaceOptions {
        laps: a.laps,
        dt_s: a.dt,
        history: log.is_some() || plot_dir.is_some(),
        ..Default::default()
    };
    let r = car.race(&track, &strategy, &opts);
    let mut j = race_json(&r);
    j["command"] = json!("simulate");
    j["track"] = json!(display(&a.track));
    j["laps"] = json!(a.laps);
    j["strategy"] = json!(strategy);
    let mut files = Vec::new();
    if let Some(path) = log {
        let s = match log_hz {
            Some(hz) => crate::synthetic::csv_with(
                &crate::synthetic::log_of(&r, &track, &crate::synthetic::Logger::exact(hz)),
                &format!("SYNTHETIC: vera-rig simulate, sampled at {hz} Hz\nprovenance: synthetic"),
                4,
            ),
            None => {
                let mut s = String::from(
                    "# SYNTHETIC: vera-rig simulate, one row per simulator step\n# provenance: synthetic\nt_s,distance_m,speed_kmh,engine,lap,fuel_ml\n",
                );
                // An event shortens a step to almost nothing: keep one row per written time.
                let mut last = f64::NEG_INFINITY;
                for h in &r.history {
                    let t = (h.t_s * 1e3).round() / 1e3;
                    if t <= last {
                        continue;
                    }
                    last = t;
                    s.push_str(&format!(
                        "{:.3},{:.3},{:.4},{},{},{:.6}\n",
                        t, h.distance_m, h.speed_kmh, h.engine as u8, h.lap, h.fuel_ml
                    ));
                }
                s
            }
        };
        files.push((path.display().to_string(), s));
    }
    let text = text::simulate(&r, &display(&a.track), a.laps, &strategy);
    let mut writers: Vec<Writer> = Vec::new();
    if let Some(dir) = plot_dir {
        let (dir, r2) = (dir.clone(), r.clone());
        writers.push(Box::new(move || {
            crate::report::sim_plots::figures(&r2, &dir)
        }));
    }
    Ok(Outcome {
        json: j,
        text,
        updates: IndexMap::new(),
        plots: vec![],
        files,
        writers,
        extensions: None,
    })
}

pub fn run_calibrate(common: &Common, track_path: &Path) -> Result<Outcome> {
    let sheet = Sheet::read(&common.data)?;
    let car = crate::sim::car_from_sheet(&sheet, &display(&common.data))?;
    let track = crate::io::read_track(track_path)?;
    let c = crate::sim::calibrate::calibrate(&car, &track, &Default::default());
    let mut up = IndexMap::new();
    let mut source = Source::measured("calibrate", "report section D.4 strategy-0 table", "", 7);
    source.kind = crate::sheet::SourceKind::Fitted;
    source.rig = None;
    source.method = Some(format!(
        "vera-rig calibrate: secant fit of the mean log km/L ratio over the seven rows, {}, 7 laps",
        display(track_path)
    ));
    source.note = Some("The one calibrated constant of the assumed engine model; the report does not describe its engine model.".into());
    up.insert(
        "engine_efficiency_peak".to_string(),
        Parameter {
            value: (c.efficiency_peak * 1e6).round() / 1e6,
            unit: "1".into(),
            ci95: None,
            source,
            extra: Map::new(),
        },
    );
    let mut text = format!(
        "Calibration of engine_efficiency_peak on the report's strategy-0 table ({}):\n",
        display(track_path)
    );
    text.push_str(&format!(
        "  engine_efficiency_peak = {:.6}\n",
        c.efficiency_peak
    ));
    text.push_str(&text::calibration_table(&c.rows));
    text.push_str(&format!(
        "  worst: km/L {:.1} %, mean speed {:.2} km/h\n",
        c.worst_km_per_l * 100.0,
        c.worst_mean_speed_kmh
    ));
    Ok(Outcome {
        json: json!({"command": "calibrate", "parameters": parameters_json(&up), "calibration": c}),
        text,
        updates: up,
        plots: vec![],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

pub fn run_diagnose(
    common: &Common,
    file: &Path,
    track_path: &Path,
    apply: bool,
) -> Result<Outcome> {
    use crate::diagnose::run as dr;
    let input = display(file);
    let mut sheet = Sheet::read(&common.data)?;
    // Diagnose against the model without what an earlier run of this log added:
    // `--apply` replaces those extensions, it does not stack on them.
    sheet.extensions.retain(|e| {
        e.get("source")
            .and_then(|s| s.get("input"))
            .and_then(|i| i.as_str())
            != Some(input.as_str())
    });
    let car = crate::sim::car_from_sheet(&sheet, &display(&common.data))?;
    let track = crate::io::read_track(track_path)?;
    let table = crate::io::Table::read(file, "t_s,distance_m,speed_kmh,engine")?;
    let log = measurements::parse_run_log(&table)?;
    let d = dr::diagnose_run(&car, &track, &log, &input)
        .map_err(|e| anyhow::anyhow!("{input}: {e}"))?;
    // Free replays with the fitted switch times: the sheet's model and the extended one.
    let before = dr::replay(&car, &track, &log, &d.alignment, Some(&d.switch_times));
    let after = dr::replay(
        &d.extended_car,
        &track,
        &log,
        &d.alignment,
        Some(&d.switch_times),
    );
    let n = log.t_s.len();
    let measured = log.fuel_ml.as_ref().map(|f| {
        let fuel_l = (f[n - 1] - f[0]) / 1000.0;
        (
            fuel_l,
            (d.alignment.x[n - 1] - d.alignment.x[0]) / 1000.0 / fuel_l,
        )
    });
    let dist_km = (d.alignment.x[n - 1] - d.alignment.x[0]) / 1000.0;
    let km_fitted = |fuel: f64| if fuel > 0.0 { dist_km / fuel } else { 0.0 };
    let mut warnings = d.warnings.clone();
    if log.spikes_excluded > 0 {
        warnings.push(format!(
            "{} rows left out as GPS speed spikes (> {} m/s² between samples)",
            log.spikes_excluded,
            measurements::MAX_LOG_ACCEL_MPS2
        ));
    }
    if !log.gaps.is_empty() {
        warnings.push(format!(
            "{} time gaps over {} s: no arc spans them",
            log.gaps.len(),
            measurements::MAX_LOG_GAP_S
        ));
    }
    // The race under the band the log was driven with, plain and extended.
    let band = dr::inferred_band(&log, &d.switch_times);
    let race = band.and_then(|(on, off)| {
        let strategy = crate::sim::race::Strategy::Band {
            on_kmh: on,
            off_kmh: off,
        };
        strategy.validate().ok()?;
        let laps = d.alignment.laps.max(1) as u32;
        let opts = crate::sim::race::RaceOptions {
            laps,
            ..Default::default()
        };
        let b = car.race(&track, &strategy, &opts);
        let a = d.extended_car.race(&track, &strategy, &opts);
        Some(json!({"band_kmh": [on, off], "laps": laps,
                    "km_per_l": {"before": b.km_per_l, "after": a.km_per_l},
                    "note": "simulate with the band inferred from the log (median logged speed at the fitted starts and stops)"}))
    });
    let details = json!({
        "method": "multiple shooting: every logged sample, arcs of about 20 s from fitted start speeds, switch times fitted inside their logged second",
        "alignment": d.alignment,
        "arcs": d.arcs,
        "samples": d.samples,
        "mean_speed_kmh": d.mean_speed_mps * 3.6,
        "residual_rmse_kmh": d.residual_rmse_kmh,
        "warnings": warnings,
        "cannot_show": d.cannot_show,
        "replay": {
            "speed_rmse_kmh": {"before": before.speed_rmse_kmh, "after": after.speed_rmse_kmh},
            "per_lap_rmse_kmh": {"before": before.per_lap_rmse_kmh, "after": after.per_lap_rmse_kmh},
            "method": "the fuel the fitted arcs burn (every arc from its fitted start speed, switches at their fitted times); free_laps: every lap replayed freely from its logged start",
            "km_per_l": {"before": km_fitted(d.fuel_fitted_l[0]), "after": km_fitted(d.fuel_fitted_l[1]), "measured": measured.map(|m| m.1)},
            "fuel_l": {"before": d.fuel_fitted_l[0], "after": d.fuel_fitted_l[1], "measured": measured.map(|m| m.0)},
            "free_laps": {"km_per_l": {"before": before.km_per_l, "after": after.km_per_l}, "fuel_l": {"before": before.fuel_l, "after": after.fuel_l}},
        },
        "race": race,
        "residual_speed_by_position_kmh": d.residual_by_position,
        "trials": d.trials,
        "extensions": d.extensions,
    });
    let j = json!({
        "command": "diagnose",
        "input": input,
        "track": display(track_path),
        "parameters": {},
        "diagnosis": d.diagnosis,
        "details": details,
    });
    let text = text::diagnose_run(&j);
    let (r1, r2, log1, al1, res_pos) = (
        before.clone(),
        after.clone(),
        log.clone(),
        d.alignment.clone(),
        d.residual_by_position.clone(),
    );
    Ok(Outcome {
        json: j,
        text,
        updates: IndexMap::new(),
        plots: vec![
            (
                "diagnose-speed.svg".into(),
                Box::new(move |p: &Path| plots::diagnose_speed(&log1, &al1, &r1, &r2, p)),
            ),
            (
                "diagnose-residual.svg".into(),
                Box::new(move |p: &Path| plots::diagnose_residual(&res_pos, p)),
            ),
        ],
        files: vec![],
        writers: vec![],
        extensions: apply.then(|| (input.clone(), d.extensions.clone())),
    })
}

pub fn run_optimize(
    common: &Common,
    dp: bool,
    track_path: &Path,
    laps: u32,
    margin: f64,
    step: f64,
) -> Result<Outcome> {
    use crate::optimize::{self as opt, Plan};
    if !(step > 0.0 && step <= 5.0) {
        anyhow::bail!("--step-kmh {step}: expected a step between 0 and 5 km/h");
    }
    if !(0.0..=10.0).contains(&margin) {
        anyhow::bail!("--margin-kmh {margin}: expected a margin between 0 and 10 km/h");
    }
    let t0 = std::time::Instant::now();
    let sheet = Sheet::read(&common.data)?;
    let car = crate::sim::car_from_sheet(&sheet, &display(&common.data))?;
    let track = crate::io::read_track(track_path)?;
    // The grid: the method itself, or (with dp) the 1 km/h comparison.
    let grid = opt::Grid {
        step_kmh: if dp { step.max(1.0) } else { step },
        ..Default::default()
    };
    let bar = indicatif::ProgressBar::new(grid.strategies().len() as u64);
    if common.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let tick = || bar.inc(1);
    let g = opt::grid(&car, &track, &grid, laps, margin, &tick);
    bar.finish_and_clear();
    let dpr = if dp {
        Some(
            opt::dp::optimize(
                &car,
                &track,
                &opt::dp::DpOptions {
                    laps,
                    margin_kmh: margin,
                    ..Default::default()
                },
            )
            .map_err(|e| anyhow::anyhow!("{}: {e}", display(&common.data)))?,
        )
    } else {
        None
    };
    let hist = crate::sim::race::RaceOptions {
        laps,
        history: true,
        ..Default::default()
    };
    let burns = dpr.as_ref().map(|d| {
        let race = car.race_schedule(&track, &d.schedule, &hist);
        (opt::dp::burn_map(&d.schedule, &track, &race), race)
    });
    // Comparison on the same model.
    let mut rows = opt::compare(&car, &track, laps, margin, g.best.as_ref());
    if let Some(d) = &dpr {
        rows.push(("dp: optimal on/off schedule".into(), d.full.clone()));
    }
    let best_kml = rows
        .iter()
        .filter(|r| r.1.admissible)
        .map(|r| r.1.km_per_l)
        .fold(0.0, f64::max);
    let cmp: Vec<Value> = rows
        .iter()
        .map(|(l, e)| {
            json!({"strategy": l, "km_per_l": e.km_per_l, "mean_speed_kmh": e.mean_speed_kmh, "valid": e.valid,
                   "admissible": e.admissible, "gain_of_best": best_kml / e.km_per_l - 1.0})
        })
        .collect();
    // Robustness: late and misread.
    let mut rob: Vec<opt::Robustness> = opt::REPORT_STRATEGIES
        .iter()
        .map(|(l, s)| opt::robustness(&car, &track, laps, l, &Plan::Rule(*s)))
        .collect();
    for e in g.ranking.iter().take(5) {
        rob.push(opt::robustness(
            &car,
            &track,
            laps,
            &format!("grid: {}", text::strategy_label(&e.strategy)),
            &Plan::Rule(e.strategy),
        ));
    }
    if let Some(d) = &dpr {
        rob.push(opt::robustness(
            &car,
            &track,
            laps,
            "dp: optimal schedule",
            &Plan::Schedule(&d.schedule),
        ));
    }
    let rec = opt::recommend(&rob).cloned();
    let best = match (&dpr, &burns) {
        (Some(d), Some((b, _))) => {
            json!({"km_per_l": d.full.km_per_l, "mean_speed_kmh": d.full.mean_speed_kmh,
            "valid": d.full.valid, "admissible": d.full.admissible,
            "strategy": {"kind": "burn-map", "burns": b, "lambda_l_per_s": d.lambda},
            "reduced_km_per_l": d.reduced_km_per_l,
            "gain_over_best_grid": g.best.as_ref().map(|b| d.full.km_per_l / b.km_per_l - 1.0)})
        }
        _ => json!(g.best),
    };
    let evaluated = g.evaluated + dpr.as_ref().map(|d| d.evaluated).unwrap_or(0);
    let j = json!({
        "command": "optimize",
        "method": if dp { "dp" } else { "grid" },
        "track": display(track_path),
        "laps": laps,
        "evaluated": evaluated,
        "seconds": t0.elapsed().as_secs_f64(),
        "margin_kmh": margin,
        "best": best,
        "grid_best": g.best,
        "ranking": g.ranking.iter().take(20).collect::<Vec<_>>(),
        "compare": cmp,
        "robustness": rob,
        "recommendation": rec,
    });
    let mut text = text::optimize(&g, &rows);
    text.push_str(&text::robustness(&rob, rec.as_ref()));
    if let (Some(d), Some((b, _))) = (&dpr, &burns) {
        text.push_str(&text::burn_map(d, b, g.best.as_ref()));
    }
    let bands = g.bands.clone();
    let gbest = g.best.clone();
    let mut plot_list: Vec<(String, PlotDrawer)> = vec![(
        "optimize-grid.svg".into(),
        Box::new(move |p: &Path| plots::optimize_grid(&bands, gbest.as_ref(), p)),
    )];
    if let (Some((_, dp_race)), Some(gb)) = (burns, g.best.clone()) {
        let band_race = car.race(&track, &gb.strategy, &hist);
        let label = text::strategy_label(&gb.strategy);
        plot_list.push((
            "optimize-dp-speed.svg".into(),
            Box::new(move |p: &Path| plots::dp_speed(&dp_race, &band_race, &label, p)),
        ));
    }
    Ok(Outcome {
        json: j,
        text,
        updates: IndexMap::new(),
        plots: plot_list,
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

pub fn run_uncertainty(
    common: &Common,
    a: &crate::cli::RaceArgs,
    draws: usize,
    seed: u64,
) -> Result<Outcome> {
    let strategy = strategy_of(a)?;
    if draws < 10 {
        anyhow::bail!("--draws {draws}: at least 10 are needed for an interval");
    }
    let sheet = Sheet::read(&common.data)?;
    crate::sim::car_from_sheet(&sheet, &display(&common.data))?;
    let track = crate::io::read_track(&a.track)?;
    let opts = crate::sim::race::RaceOptions {
        laps: a.laps,
        dt_s: a.dt,
        ..Default::default()
    };
    let bar = indicatif::ProgressBar::new(draws as u64);
    if common.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let tick = || bar.inc(1);
    let r = crate::uncertainty::propagate(&sheet, &track, &strategy, &opts, draws, seed, &tick)
        .map_err(anyhow::Error::msg)?;
    bar.finish_and_clear();
    let mut j = serde_json::to_value(&r)?;
    j["command"] = json!("uncertainty");
    j["strategy"] = json!(strategy);
    let text = text::uncertainty(&r, &strategy);
    let shares = r.shares.clone();
    Ok(Outcome {
        json: j,
        text,
        updates: IndexMap::new(),
        plots: vec![(
            "uncertainty-tornado.svg".into(),
            Box::new(move |p: &Path| plots::tornado(&shares, p)),
        )],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

/// The sheet with `--set` and `--extension` applied.
pub fn changed_sheet(sheet: &Sheet, sets: &[String], exts: &[String]) -> Result<Sheet> {
    let mut c = sheet.clone();
    for s in sets {
        let (k, v) = s
            .split_once('=')
            .with_context(|| format!("--set {s}: expected KEY=VALUE"))?;
        let v: f64 = v
            .trim()
            .parse()
            .ok()
            .filter(|x: &f64| x.is_finite())
            .with_context(|| format!("--set {s}: `{v}` is not a finite number"))?;
        let p = c
            .parameters
            .get_mut(k.trim())
            .with_context(|| format!("--set {s}: the sheet has no key `{k}`"))?;
        if let Some(r) = crate::io::ranges::outside_sheet_range(k.trim(), &p.unit, v) {
            bail!("--set {s}: expected {}", r.expected());
        }
        p.value = v;
    }
    for e in exts {
        let v: Value =
            serde_json::from_str(e).with_context(|| format!("--extension {e}: not JSON"))?;
        c.extensions.push(v);
    }
    Ok(c)
}

pub fn run_whatif(
    common: &Common,
    a: &crate::cli::RaceArgs,
    sets: &[String],
    exts: &[String],
    draws: usize,
    seed: u64,
) -> Result<Outcome> {
    let strategy = strategy_of(a)?;
    let sheet = Sheet::read(&common.data)?;
    let changed = changed_sheet(&sheet, sets, exts)?;
    crate::sim::car_from_sheet(&changed, "the changed sheet")?;
    let track = crate::io::read_track(&a.track)?;
    let opts = crate::sim::race::RaceOptions {
        laps: a.laps,
        dt_s: a.dt,
        ..Default::default()
    };
    let w = crate::uncertainty::what_if(
        &sheet,
        &changed,
        &track,
        &strategy,
        &opts,
        draws.max(10),
        seed,
    )
    .map_err(anyhow::Error::msg)?;
    let mut j = serde_json::to_value(&w)?;
    j["command"] = json!("whatif");
    j["set"] = json!(sets);
    j["extension"] = json!(exts);
    j["strategy"] = json!(strategy);
    let text = format!(
        "What if {}{}: {:.0} → {:.0} km/L, gain {:+.2} % [{:+.2}, {:+.2}] % over {} paired draws ({})\n",
        sets.join(", "),
        if exts.is_empty() { String::new() } else { format!(" + {}", exts.join(", ")) },
        w.km_per_l_base,
        w.km_per_l,
        w.gain.value * 100.0,
        w.gain.ci95[0] * 100.0,
        w.gain.ci95[1] * 100.0,
        w.draws,
        text::strategy_label(&strategy)
    );
    Ok(Outcome {
        json: j,
        text,
        updates: IndexMap::new(),
        plots: vec![],
        files: vec![],
        writers: vec![],
        extensions: None,
    })
}

pub fn run_sheet(data: &Path) -> Result<Outcome> {
    let sheet = Sheet::read(data)?;
    let path = display(data);
    let md = table::markdown(
        &sheet,
        &format!("Generated by `vera-rig sheet` from `{path}`."),
    );
    let csv = table::csv(&sheet);
    let rows = table::rows(&sheet);
    Ok(Outcome {
        json: json!({"command": "sheet", "input": path, "rows": rows, "written": ["vera-data.md", "vera-data.csv"]}),
        text: md.clone(),
        updates: IndexMap::new(),
        plots: vec![],
        files: vec![("vera-data.md".into(), md), ("vera-data.csv".into(), csv)],
        writers: vec![],
        extensions: None,
    })
}

fn free_from_updates(up: &IndexMap<String, Parameter>, from: &str) -> Result<FreeWheel> {
    let est = |k: &str| -> Result<Estimate> {
        up.get(k)
            .map(estimate_of)
            .with_context(|| format!("{from}: the free-wheel reduction gave no {k}"))
    };
    Ok(FreeWheel {
        bearing: est("bearing_moment")?,
        aero: est("wheel_aero_coefficient")?,
        from: from.into(),
    })
}

fn free_from_sheet(sheet: &Sheet, from: &str) -> Result<FreeWheel> {
    let get = |k: &str| {
        sheet_estimate(sheet, k).with_context(|| format!("{from}: no {k} in the sheet; run `vera-rig spindown` on free-wheel runs first, or pass --free FILE"))
    };
    let measured = |k: &str| {
        sheet
            .get(k)
            .map(|p| p.source.kind == crate::sheet::SourceKind::Measured)
            .unwrap_or(false)
    };
    let note = if measured("bearing_moment") && measured("wheel_aero_coefficient") {
        "(sheet)"
    } else {
        "(sheet; NOT a measured free-wheel result: run `vera-rig spindown` on the free runs first)"
    };
    Ok(FreeWheel {
        bearing: get("bearing_moment")?,
        aero: get("wheel_aero_coefficient")?,
        from: format!("{from} {note}"),
    })
}

/// Everything bundled, into `reports/`: each rig reduction in turn, merged
/// into an in-memory copy of the sheet so later reductions use earlier
/// results (the spin-down uses the measured inertia, the OWC the free wheel,
/// the coast-down comparison all components) — the sheet file is not changed.
/// Writes the plots, the sheet tables and `reports/README.md` with each
/// reduction's text.
pub fn run_report(data: &Path, reports: &Path) -> Result<Outcome> {
    let p = |s: &str| PathBuf::from(s);
    let original = Sheet::read(data)?;
    let mut sheet = original.clone();
    let data_label = display(data);
    let mut readme = String::from(
        "# vera-rig report\n\nGenerated by `vera-rig report` from the bundled data and the sheet; the sheet file itself \
         is not changed (run the rig commands to update it). `vera-data.md` / `vera-data.csv` show the sheet with \
         these results merged in. Data from the Vera report are transcribed; the spin-down logs are reconstructed \
         from its figures; the coast-downs and the pendulum trace are synthetic (see `data/README.md`).\n",
    );
    let mut plots = Vec::new();
    let mut all = IndexMap::new();
    let mut json_runs = Vec::new();
    let mut stage = 0;
    let mut add = |title: &str, out: Outcome, merge: bool, sheet: &mut Sheet| {
        stage += 1;
        eprintln!("report [{stage:>2}] {title}");
        readme.push_str(&format!("\n## {title}\n\n```text\n{}```\n", out.text));
        for (name, _) in &out.plots {
            readme.push_str(&format!("\n![{name}]({name})\n"));
        }
        if merge {
            sheet.merge(&out.updates);
            all.extend(out.updates.clone());
        }
        plots.extend(out.plots);
        json_runs.push(out.json);
    };
    add(
        "CG by axle tilt",
        run_cg(&p("data/cg.csv"), &p("rigs/cg.json"))?,
        true,
        &mut sheet,
    );
    add(
        "Rolling resistance, dry asphalt",
        run_pendulum(
            &p("data/asphalt.csv"),
            &p("rigs/pendulum.json"),
            "rolling_resistance",
        )?,
        true,
        &mut sheet,
    );
    add(
        "Rolling resistance, lower bar removed",
        run_pendulum(
            &p("data/asphalt-light.csv"),
            &p("rigs/pendulum-light.json"),
            "rolling_resistance_light",
        )?,
        true,
        &mut sheet,
    );
    add(
        "Rolling resistance, wet, until stop, three amplitudes",
        run_pendulum(
            &p("data/wet.csv"),
            &p("rigs/pendulum.json"),
            "rolling_resistance_wet",
        )?,
        true,
        &mut sheet,
    );
    add(
        "Rolling resistance from a pendulum trace (synthetic)",
        run_pendulum(
            &p("data/pendulum-trace.csv"),
            &p("rigs/pendulum.json"),
            "rolling_resistance_trace",
        )?,
        true,
        &mut sheet,
    );
    add(
        "Wheel inertia",
        run_inertia(&p("data/inertia.csv"), &p("rigs/inertia.json"))?,
        true,
        &mut sheet,
    );
    let free = run_spindown(
        &p("data/spindown-free.csv"),
        &p("rigs/spindown.json"),
        &sheet,
        false,
        None,
    )?;
    let free_wheel = free_from_updates(&free.updates, "data/spindown-free.csv")?;
    add(
        "Spin-down, free wheel (reconstructed logs)",
        free,
        true,
        &mut sheet,
    );
    let owc = run_spindown(
        &p("data/spindown-owc.csv"),
        &p("rigs/spindown.json"),
        &sheet,
        true,
        Some(free_wheel),
    )?;
    add(
        "Spin-down with the one-way clutch (reconstructed logs)",
        owc,
        true,
        &mut sheet,
    );
    let trace = run_coastdown(&p("data/coastdown.csv"), &sheet, &data_label, &None)?;
    add("Coast-down traces (synthetic)", trace, true, &mut sheet);
    let summary = run_coastdown(&p("data/coastdown-summary.csv"), &sheet, &data_label, &None)?;
    add(
        "Coast-down two-speed summary (synthetic; not merged: the traces are)",
        summary,
        false,
        &mut sheet,
    );
    // The race, with the sheet as it is on disk (the calibration's sheet), not the merged one.
    let car = crate::sim::car_from_sheet(&original, &data_label)?;
    let track = crate::io::read_track(&p("data/tracks/lausitz.csv"))?;
    let calib = crate::sim::calibrate::table(&car, &track, &Default::default());
    let ctext = text::calibration_table(&calib);
    readme.push_str(&format!(
        "\n## The report's strategy-0 table, simulated (Lausitz approximation, 7 laps, the sheet as it is)\n\n```text\n{ctext}```\n"
    ));
    let strategy = crate::sim::race::Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let race = car.race(
        &track,
        &strategy,
        &crate::sim::race::RaceOptions {
            history: true,
            ..Default::default()
        },
    );
    readme.push_str(&format!(
        "\n## Race simulation: band 26–36 km/h (the report's recommendation)\n\n```text\n{}```\n",
        text::simulate(&race, "data/tracks/lausitz.csv", 7, &strategy)
    ));
    for f in [
        "sim-speed.svg",
        "sim-fuel.svg",
        "sim-moments.svg",
        "sim-aero.svg",
        "sim-losses.svg",
    ] {
        readme.push_str(&format!("\n![{f}]({f})\n"));
    }
    let dir = reports.to_path_buf();
    let sim_writer: Writer = Box::new(move || crate::report::sim_plots::figures(&race, &dir));
    eprintln!("report [..] race simulation and the strategy-0 table");
    // A quick strategy search (1 km/h grid) on the same model.
    let quick = Common {
        data: data.to_path_buf(),
        json: true,
        dry_run: true,
        reports: reports.to_path_buf(),
    };
    let opt = run_optimize(&quick, true, &p("data/tracks/lausitz.csv"), 7, 0.3, 1.0)?;
    eprintln!("report [..] strategy grid search");
    readme.push_str(&format!(
        "\n## Strategy optimization (grid at 1 km/h and dynamic programming; admissible = mean speed ≥ 30.3 km/h)\n\n```text\n{}```\n",
        opt.text
    ));
    for (name, _) in &opt.plots {
        readme.push_str(&format!("\n![{name}]({name})\n"));
    }
    plots.extend(opt.plots);
    // Uncertainty of the race with the measured intervals (the merged sheet), and
    // the report's section-E design changes ranked by their gain.
    {
        let strategy = crate::sim::race::Strategy::Band {
            on_kmh: 26.0,
            off_kmh: 36.0,
        };
        let opts = crate::sim::race::RaceOptions::default();
        let u = crate::uncertainty::propagate(&sheet, &track, &strategy, &opts, 300, 2010, &|| {})
            .map_err(anyhow::Error::msg)?;
        eprintln!("report [..] uncertainty");
        readme.push_str(&format!(
            "\n## Uncertainty of km/L (the sheet with the measured intervals, 300 draws)\n\n```text\n{}```\n\n![uncertainty-tornado.svg](uncertainty-tornado.svg)\n",
            text::uncertainty(&u, &strategy)
        ));
        let shares = u.shares.clone();
        plots.push((
            "uncertainty-tornado.svg".into(),
            Box::new(move |p: &Path| plots::tornado(&shares, p)),
        ));
        let changes: [(&str, &str, f64, bool); 4] = [
            ("paper-covered wheel spokes (E.1: wheel aero −61.47 %)", "wheel_aero_coefficient", 1.0 - 0.6147, true),
            ("toothed belt instead of the chain (E.3: 98 %)", "transmission_efficiency", 0.98, false),
            ("tubeless tyres (E.4; ASSUMED −20 % rolling resistance, the report gives no number)", "rolling_resistance", 0.8, true),
            ("sealed wheel-house gaps (E.5; ASSUMED −5 % shell drag, the report gives no number)", "drag_coefficient", 0.95, true),
        ];
        let mut ranked = Vec::new();
        for (label, key, x, relative) in changes {
            let mut c = sheet.clone();
            if let Some(p) = c.parameters.get_mut(key) {
                p.value = if relative { p.value * x } else { x };
            }
            let w = crate::uncertainty::what_if(&sheet, &c, &track, &strategy, &opts, 100, 2010)
                .map_err(anyhow::Error::msg)?;
            ranked.push((label, w));
        }
        ranked.sort_by(|a, b| b.1.gain.value.total_cmp(&a.1.gain.value));
        let mut t = String::from("  design change                                                        km/L    gain [95 %]\n");
        for (label, w) in &ranked {
            t.push_str(&format!(
                "  {:<68} {:>5.0}  {:+.1} % [{:+.1}, {:+.1}]\n",
                label,
                w.km_per_l,
                w.gain.value * 100.0,
                w.gain.ci95[0] * 100.0,
                w.gain.ci95[1] * 100.0
            ));
        }
        eprintln!("report [..] design what-ifs");
        readme.push_str(&format!(
            "\n## Design changes of the report's section E, ranked (band 26–36, paired draws of the measured intervals)\n\n```text\n{t}```\n"
        ));
    }
    // The bundled run log, diagnosed against the sheet on disk.
    let common = Common {
        data: data.to_path_buf(),
        json: false,
        dry_run: true,
        reports: reports.to_path_buf(),
    };
    let diag = run_diagnose(
        &common,
        &p("data/runs/lausitz-synthetic.csv"),
        &p("data/tracks/lausitz.csv"),
        false,
    )?;
    eprintln!("report [..] diagnosis of the bundled run");
    readme.push_str(&format!(
        "\n## Diagnosis of a run log (synthetic, `data/runs/lausitz-synthetic.csv`)\n\nWhat the sheet's model gets wrong on this run, \
         the effect that explains it, and the gain on laps the fit did not see.\n\n```text\n{}```\n",
        diag.text
    ));
    for (name, _) in &diag.plots {
        readme.push_str(&format!("\n![{name}]({name})\n"));
    }
    plots.extend(diag.plots);
    let origin = format!(
        "Generated by `vera-rig report` from `{}` with the bundled reductions merged in (the file itself unchanged).",
        display(data)
    );
    let md = table::markdown(&sheet, &origin);
    let csv = table::csv(&sheet);
    readme.push_str("\n## The parameter sheet, with these results\n");
    readme.push_str(md.trim_start_matches("# Vera parameter sheet\n"));
    Ok(Outcome {
        json: json!({"command": "report", "input": display(data), "parameters": parameters_json(&all), "runs": json_runs}),
        text: readme.clone(),
        updates: IndexMap::new(),
        plots,
        files: vec![
            ("README.md".into(), readme),
            ("vera-data.md".into(), md),
            ("vera-data.csv".into(), csv),
        ],
        writers: vec![sim_writer],
        extensions: None,
    })
}

/// An output path that is the sheet (or its lock, or a link to either) is refused.
fn refuse_sheet_path(p: &Path, sheet_path: &Path, what: &str) -> Result<()> {
    if sheet::is_sheet_or_lock(p, sheet_path) {
        bail!(
            "{what} {}: that is the parameter sheet (or its lock); the sheet is written only by the rigs, through its lock (refused, nothing written)",
            display(p)
        );
    }
    Ok(())
}

fn write_outputs(common: &Common, out: &Outcome, sheet_changes: bool) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (name, _) in &out.plots {
        refuse_sheet_path(&common.reports.join(name), &common.data, "an output")?;
    }
    for (name, _) in &out.files {
        let p = if Path::new(name).components().count() > 1 {
            PathBuf::from(name)
        } else {
            common.reports.join(name)
        };
        refuse_sheet_path(&p, &common.data, "an output")?;
    }
    if !out.plots.is_empty() || !out.files.is_empty() {
        std::fs::create_dir_all(&common.reports)
            .with_context(|| format!("creating {}", display(&common.reports)))?;
    }
    for (name, draw) in &out.plots {
        let p = common.reports.join(name);
        draw(&p).map_err(anyhow::Error::msg)?;
        written.push(p);
    }
    for (name, body) in &out.files {
        // A bare name goes into the reports directory; a path is written where it says.
        let p = if Path::new(name).components().count() > 1 {
            PathBuf::from(name)
        } else {
            common.reports.join(name)
        };
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", display(dir)))?;
        }
        std::fs::write(&p, body).with_context(|| format!("writing {}", display(&p)))?;
        written.push(p);
    }
    for w in &out.writers {
        written.extend(w().map_err(anyhow::Error::msg)?);
    }
    if sheet_changes {
        sheet::update(&common.data, &out.updates)?;
        written.push(common.data.clone());
    }
    if let Some((input, ext)) = &out.extensions {
        sheet::update_extensions(&common.data, input, ext)?;
        written.push(common.data.clone());
    }
    Ok(written)
}

/// Run one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    let common = cli.common.clone();
    // Refused before any work: a reports path that is a file, and any
    // output path that is the sheet or its lock.
    if !common.dry_run && common.reports.exists() && !common.reports.is_dir() {
        bail!(
            "--reports {}: not a directory (plots and tables go into a directory)",
            display(&common.reports)
        );
    }
    if let Command::Simulate { log: Some(log), .. } = &cli.command {
        refuse_sheet_path(log, &common.data, "--log")?;
    }
    if sheet::is_sheet_or_lock(&common.reports, &common.data) {
        bail!(
            "--reports {} is the parameter sheet (refused)",
            display(&common.reports)
        );
    }
    let outcome = match &cli.command {
        Command::Cg { file, rig } => run_cg(file, rig),
        Command::Pendulum { file, rig, key } => run_pendulum(file, rig, key),
        Command::Inertia { file, rig } => run_inertia(file, rig),
        Command::Spindown {
            file,
            rig,
            with_owc,
            free,
        } => {
            let sheet = Sheet::read(&common.data)?;
            let default = if *with_owc {
                "data/spindown-owc.csv"
            } else {
                "data/spindown-free.csv"
            };
            let file = file.clone().unwrap_or_else(|| PathBuf::from(default));
            let free_wheel = if *with_owc {
                Some(match free {
                    Some(f) => {
                        let out = run_spindown(f, rig, &sheet, false, None)?;
                        free_from_updates(&out.updates, &display(f))?
                    }
                    None => free_from_sheet(&sheet, &display(&common.data))?,
                })
            } else {
                None
            };
            run_spindown(&file, rig, &sheet, *with_owc, free_wheel)
        }
        Command::Coastdown { file, effects } => {
            let sheet = Sheet::read(&common.data)?;
            run_coastdown(file, &sheet, &display(&common.data), effects)
        }
        Command::Simulate {
            race,
            log,
            log_hz,
            plots,
        } => run_simulate(&common, race, log, *log_hz, plots),
        Command::Calibrate { track } => run_calibrate(&common, track),
        Command::Uncertainty { race, draws, seed } => run_uncertainty(&common, race, *draws, *seed),
        Command::Whatif {
            race,
            set,
            extension,
            draws,
            seed,
        } => run_whatif(&common, race, set, extension, *draws, *seed),
        Command::Optimize {
            method,
            track,
            laps,
            margin_kmh,
            step_kmh,
        } => run_optimize(
            &common,
            *method == crate::cli::OptimizeMethod::Dp,
            track,
            *laps,
            *margin_kmh,
            *step_kmh,
        ),
        Command::Diagnose { file, track, apply } => run_diagnose(&common, file, track, *apply),
        Command::Sheet => run_sheet(&common.data),
        Command::Report => run_report(&common.data, &common.reports),
    }?;
    let changes_sheet = !outcome.updates.is_empty() || outcome.extensions.is_some();
    if changes_sheet && !common.dry_run {
        // Fail before printing or plotting if the sheet cannot be read: then nothing is written.
        Sheet::read(&common.data)?;
    }
    let written = if common.dry_run {
        vec![]
    } else {
        write_outputs(&common, &outcome, !outcome.updates.is_empty())?
    };
    let mut text = String::new();
    if common.json {
        let mut j = outcome.json;
        if let Value::Object(m) = &mut j {
            m.insert("dry_run".into(), json!(common.dry_run));
            m.insert(
                "written".into(),
                json!(written.iter().map(|p| display(p)).collect::<Vec<_>>()),
            );
        }
        text.push_str(&serde_json::to_string_pretty(&j)?);
        text.push('\n');
    } else {
        text.push_str(&outcome.text);
        if common.dry_run {
            text.push_str("(dry run: nothing written)\n");
        } else {
            for p in &written {
                text.push_str(&format!("wrote {}\n", display(p)));
            }
        }
    }
    // A closed pipe (`| head`) is not an error of ours: stop quietly.
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => return Err(e.into()),
        _ => {}
    }
    Ok(())
}

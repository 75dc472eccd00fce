//! `vera-rig pendulum`: rolling resistance by the rolling pendulum (report
//! section C.3), from counted periods or from a logged angle trace.

use super::context::{display, parameter, parameters_json, DiagnosisJson, Parameters};
use super::Output;
use crate::diagnose::{ModelFit, TraceModel};
use crate::fit::Estimate;
use crate::io::{measurements, rigfile, Table};
use crate::paper::results;
use crate::render::plot::Figure;
use crate::render::text;
use crate::rig::pendulum::{self, PendulumReduction};
use crate::rig::pendulum_trace::{AngleRun, PendulumCounts, PendulumTraces, StartError};
use crate::sheet::Source;
use anyhow::{bail, Context, Result};
use indexmap::IndexMap;
use serde::Serialize;
use std::path::Path;

/// The paper's two dry-asphalt coefficients, beside ours.
#[derive(Debug, Serialize)]
pub struct PendulumPaper {
    pub asphalt: f64,
    pub asphalt_light: f64,
}

/// `pendulum --json` on counted periods.
#[derive(Debug, Serialize)]
pub struct PendulumResult {
    pub command: &'static str,
    pub input: String,
    pub rig: String,
    pub parameters: Parameters,
    pub report: PendulumPaper,
    pub diagnosis: DiagnosisJson,
    pub details: PendulumReduction,
}

/// What a trace fit adds beside the parameters.
#[derive(Debug, Serialize)]
pub struct TraceDetails {
    pub kind: &'static str,
    pub tests: usize,
    pub inertia_cg_kgm2: Estimate,
    pub rmse_rad: f64,
}

/// `pendulum --json` on an angle trace.
#[derive(Debug, Serialize)]
pub struct PendulumTraceResult {
    pub command: &'static str,
    pub input: String,
    pub rig: String,
    pub parameters: Parameters,
    pub diagnosis: DiagnosisJson,
    pub details: TraceDetails,
}

pub use crate::details::pendulum::*;

fn stem_of(file: &Path, fallback: &str) -> String {
    file.file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| fallback.into())
}

/// Reduce counted pendulum tests (or an angle trace) of `file` under the sheet key `key` (the rolling-resistance family).
pub fn run(file: &Path, rig_path: &Path, key: &str) -> Result<Output> {
    if !key.starts_with("rolling_resistance") {
        bail!(
            "--key `{key}`: the pendulum measures a rolling coefficient; expected a key of the rolling-resistance family (rolling_resistance, rolling_resistance_light, rolling_resistance_wet, …)"
        );
    }
    let rig: rigfile::PendulumRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let table = Table::read(
        file,
        "test,start_deg,end_deg,periods,time_s or t_s,angle_deg",
    )?;
    if measurements::is_pendulum_trace(&table) {
        return run_trace(file, &table, rig_path, rig, key);
    }
    let tests = measurements::parse_pendulum_counts(&table)?;
    let red = pendulum::reduce(&tests, &rig);
    let input = display(file);
    // The counts as a model: Coulomb alone, or Coulomb plus a speed-linear part.
    let counts = PendulumCounts { tests, rig };
    let diag = crate::diagnose::diagnose(&counts, None)
        .with_context(|| format!("fitting the counts of {input}"))?;
    let up = counts_updates(key, &red, &diag, &input);
    let speed_linear = diag.extended.index_of(0);
    let protocols = protocol_counts(&counts, &red, &diag);
    let mut text = text::pendulum(&red, &input, key, crate::io::from_the_report(file));
    text.push_str(&text::pendulum_counts_model(
        &protocols,
        speed_linear.is_some(),
    ));
    text.push_str(&text::diagnosis(&diag, "periods"));
    if speed_linear.is_some() {
        text.push_str(&text::pendulum_written(key, &up));
    }
    let figure = Figure::Pendulum {
        reduction: red.clone(),
        title: format!("Pendulum rolling resistance per test — {input}"),
    };
    let name = format!("pendulum-{}.svg", stem_of(file, "pendulum"));
    let result = PendulumResult {
        command: "pendulum",
        input,
        rig: display(rig_path),
        parameters: parameters_json(&up),
        report: PendulumPaper {
            asphalt: results::PENDULUM_ASPHALT,
            asphalt_light: results::PENDULUM_ASPHALT_LIGHT,
        },
        diagnosis: DiagnosisJson::from(&diag),
        details: red,
    };
    Ok(Output::new(&result, text)?
        .with_updates(up)
        .with_figures(vec![(name, figure)]))
}

/// The keys counted tests write: f0 and f1 when Coulomb alone does not fit
/// the counts, else the linearised mean; and the exact-model value.
fn counts_updates(
    key: &str,
    red: &PendulumReduction,
    diag: &crate::diagnose::TraceDiagnosis,
    input: &str,
) -> IndexMap<String, crate::sheet::Parameter> {
    let n = red.tests.len();
    let src = |method: &str| Source::measured("pendulum", input, method, n);
    let mut up = IndexMap::new();
    if let Some(i) = diag.extended.index_of(0) {
        let ext = &diag.extended;
        let m = "counts from several amplitudes, Coulomb + speed-linear";
        up.insert(
            key.to_string(),
            parameter(&ext.estimate(0), "1", src(&format!("{m} (f0)"))),
        );
        let f1 = parameter(&ext.estimate(i), "s/m", src(&format!("{m} (f1)")));
        up.insert(format!("{key}_speed_linear"), f1);
    } else {
        let p = parameter(&red.rolling_resistance, "1", src("coulomb-decrement"));
        up.insert(key.to_string(), p);
    }
    if let Some(e) = &red.rolling_resistance_exact {
        let p = parameter(e, "1", src("exact equation of motion (report Eq. 13)"));
        up.insert(format!("{key}_exact"), p);
    }
    up
}

/// Per protocol: the mean count observed, the Coulomb-only fit's and the extended fit's.
fn protocol_counts(
    counts: &PendulumCounts,
    red: &PendulumReduction,
    diag: &crate::diagnose::TraceDiagnosis,
) -> Vec<ProtocolCounts> {
    let f1_of = |f: &ModelFit| f.index_of(0).map(|i| f.params[i]).unwrap_or(0.0);
    red.protocols
        .iter()
        .map(|p| {
            let (b, e) = (&diag.baseline, &diag.extended);
            let (observed, coulomb) =
                counts.mean_counts(p.start_deg, p.end_deg, b.params[0], f1_of(b));
            let (_, extended) = counts.mean_counts(p.start_deg, p.end_deg, e.params[0], f1_of(e));
            ProtocolCounts {
                start_deg: p.start_deg,
                end_deg: p.end_deg,
                observed,
                coulomb,
                extended,
            }
        })
        .collect()
}

/// A logged angle trace: the exact Eq. 13 fitted for f0 and the inertia.
fn run_trace(
    file: &Path,
    table: &Table,
    rig_path: &Path,
    rig: rigfile::PendulumRig,
    key: &str,
) -> Result<Output> {
    let input = display(file);
    let runs: Vec<AngleRun> = measurements::parse_angle_trace(table)?
        .into_iter()
        .map(|(test, t_s, theta_rad)| AngleRun {
            test,
            t_s,
            theta_rad,
        })
        .collect();
    let inertia_start = match rig.inertia_cg_kgm2 {
        Some(i) => i,
        None => match PendulumTraces::inertia_start(&runs, &rig) {
            Ok(i) => i,
            Err(StartError::TooFewCrossings) => bail!(
                "{input}: the first test does not swing through zero three times; cannot start the fit"
            ),
            Err(StartError::NoInertia { period_s, inertia }) => bail!(
                "{}: its mass_kg {} kg, wheel_radius_m {} m and cg_below_axle_m {} m cannot swing with the period {period_s:.3} s of {input}'s first test: the inertia about the CG would be {inertia:.3} kg m² (I = m·g·h·(T/2π)² − m(r − h)²); is cg_below_axle_m right?",
                display(rig_path),
                rig.mass_kg,
                rig.wheel_radius_m,
                rig.cg_below_axle_m
            ),
        },
    };
    let model = PendulumTraces {
        runs,
        rig,
        inertia_start,
    };
    let diag =
        crate::diagnose::diagnose(&model, None).with_context(|| format!("fitting {input}"))?;
    let ext = &diag.extended;
    let n = model.runs.len();
    let method = if ext.active.is_empty() {
        "pendulum trace, exact Eq. 13 fitted for f0 and the inertia"
    } else {
        "pendulum trace, exact Eq. 13 with f0 + f1·|rθ̇| fitted"
    };
    let src = || Source::measured("pendulum", &input, method, n);
    let mut up = IndexMap::new();
    up.insert(key.to_string(), parameter(&ext.estimate(0), "1", src()));
    if let Some(i) = ext.index_of(0) {
        up.insert(
            format!("{key}_speed_linear"),
            parameter(&ext.estimate(i), "s/m", src()),
        );
    }
    let (f0, inertia) = (ext.estimate(0), ext.estimate(1));
    let mut text = text::pendulum_trace(&input, n, &f0, &inertia);
    text.push_str(&text::diagnosis(&diag, "rad"));
    let figure = Figure::Residuals {
        diagnosis: diag.clone(),
        times: model.runs.iter().map(|r| r.t_s.clone()).collect(),
        speeds: (0..n).map(|k| model.run_speed(k)).collect(),
        y_label: "θ residual [rad]",
        speed_label: "rolling speed r|θ̇| [m/s]",
    };
    let name = format!("pendulum-{}-residuals.svg", stem_of(file, "trace"));
    let result = PendulumTraceResult {
        command: "pendulum",
        input,
        rig: display(rig_path),
        parameters: parameters_json(&up),
        diagnosis: DiagnosisJson::from(&diag),
        details: TraceDetails {
            kind: "trace",
            tests: n,
            inertia_cg_kgm2: inertia,
            rmse_rad: ext.rmse(),
        },
    };
    Ok(Output::new(&result, text)?
        .with_updates(up)
        .with_figures(vec![(name, figure)]))
}

//! `vera-rig coastdown`: the whole car's rolling and drag coefficients by
//! coast-down (report section C.2), from a two-speed summary or from traces,
//! compared with what the sheet's components predict.

use super::context::{display, parameter, parameters_json, sheet_estimate, sheet_value};
use super::context::{DiagnosisJson, Parameters};
use super::Output;
use crate::cli::Common;
use crate::diagnose::{Candidate, TraceDiagnosis, TraceModel};
use crate::fit::Estimate;
use crate::io::{measurements, Table};
use crate::render::plot::Figure;
use crate::rig::coastdown::{self as cd, CoastData, CoastVehicle};
use crate::rig::coastdown::{PairFit, SummaryReduction};
use crate::sheet::{Sheet, Source};
use anyhow::{bail, Context, Result};
use indexmap::IndexMap;
use serde::Serialize;
use std::path::Path;

pub use crate::details::coastdown::*;

/// `coastdown --json`.
#[derive(Debug, Serialize)]
pub struct CoastdownResult {
    pub command: &'static str,
    pub input: String,
    pub parameters: Parameters,
    pub details: CoastDetails,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diagnosis: Option<DiagnosisJson>,
    pub provenance: Option<String>,
}

/// A reduction before the comparison: f_r, C_D, the runs and how; a summary
/// has its reduction, traces their fit and the direction pairs.
struct Reduced {
    rolling: Estimate,
    drag: Estimate,
    n: usize,
    method: &'static str,
    summary: Option<SummaryReduction>,
    fit: Option<(TraceDiagnosis, CoastData)>,
    pairs: Vec<PairFit>,
}

impl Reduced {
    fn details(&self, vehicle: CoastVehicle, components: Components) -> CoastDetails {
        let traces = self.fit.as_ref();
        CoastDetails {
            kind: if traces.is_some() {
                "trace"
            } else {
                "two-speed summary"
            },
            summary: self.summary.clone(),
            runs: traces.map(|(_, m)| m.runs.len()),
            vehicle,
            pairs: traces.map(|_| self.pairs.clone()),
            pair_mean: traces.map(|_| cd::pair_mean(&self.pairs)),
            rmse_mps: traces.map(|(o, _)| o.extended.rmse()),
            components,
        }
    }
}

/// The command as typed: the sheet from `--data`.
pub(crate) fn run_command(
    common: &Common,
    file: &Path,
    effects: &Option<Vec<String>>,
) -> Result<Output> {
    let sheet = Sheet::read(&common.data)?;
    run(file, &sheet, &display(&common.data), effects)
}

/// Reduce a coast-down summary or traces against the sheet's components (`data` names the sheet in errors).
pub fn run(
    file: &Path,
    sheet: &Sheet,
    data: &str,
    effects: &Option<Vec<String>>,
) -> Result<Output> {
    let input = display(file);
    let value = |k: &str| sheet_value(sheet, k, data);
    let radius = value("wheel_radius")?;
    let veh = CoastVehicle::new(
        value("mass_total")?,
        value("wheel_inertia")?,
        radius,
        cd::WHEELS,
        value("frontal_area")?,
        value("air_density")?,
    );
    let pred = cd::component_prediction(
        &veh,
        value("rolling_resistance")?,
        value("bearing_moment")?,
        value("owc_moment")?,
        value("drag_coefficient")?,
        value("wheel_aero_coefficient")?,
        radius,
    );
    let table = Table::read(file, "v_start_kmh,v_stop_kmh,time_s or run,t_s,speed_kmh")?;
    let r = if measurements::is_coastdown_summary(&table) {
        reduce_summary(&table, &veh, &input)?
    } else {
        reduce_traces(&table, &veh, &input, effects)?
    };
    let u = |k: &str| sheet_estimate(sheet, k).map(|e| e.std_err).unwrap_or(0.0);
    let uncertainty = cd::ComponentUncertainty {
        tyre: u("rolling_resistance"),
        bearing_nm: u("bearing_moment"),
        owc_nm: u("owc_moment"),
        shell_cd: u("drag_coefficient"),
        wheel_aero: u("wheel_aero_coefficient"),
    };
    let (u_roll, u_drag) = cd::prediction_uncertainty(&veh, &uncertainty, radius);
    let components = Components {
        rolling: cd::agreement(ROLLING, &r.rolling, pred.rolling_resistance, u_roll),
        drag: cd::agreement(DRAG, &r.drag, pred.drag_coefficient, u_drag),
        prediction: pred,
    };
    let details = r.details(veh, components);
    let src = || Source::measured("coastdown", &input, r.method, r.n);
    let mut up = IndexMap::new();
    up.insert(
        "coastdown_rolling_resistance".into(),
        parameter(&r.rolling, "1", src()),
    );
    up.insert(
        "coastdown_drag_coefficient".into(),
        parameter(&r.drag, "1", src()),
    );
    let provenance = crate::io::provenance_of(file);
    let diagnosis = r.fit.as_ref().map(|(o, _)| o);
    let text =
        crate::render::text::coastdown(&input, &details, &up, provenance.as_deref(), diagnosis);
    let figures = r.fit.as_ref().map(figures).unwrap_or_default();
    let result = CoastdownResult {
        command: "coastdown",
        input,
        parameters: parameters_json(&up),
        diagnosis: diagnosis.map(DiagnosisJson::from),
        details,
        provenance,
    };
    Ok(Output::new(&result, text)?
        .with_updates(up)
        .with_figures(figures))
}

const ROLLING: &str = "rolling (tyres + bearings + one-way clutch)";
const DRAG: &str = "aerodynamic (shell + wheel rotation)";

fn reduce_summary(table: &Table, veh: &CoastVehicle, input: &str) -> Result<Reduced> {
    let rows: Vec<cd::SummaryRow> = measurements::parse_coastdown_summary(table)?
        .into_iter()
        .map(|(a, b, t)| cd::SummaryRow {
            v_start_kmh: a,
            v_stop_kmh: b,
            time_s: t,
        })
        .collect();
    let red = cd::reduce_summary(&rows, veh).with_context(|| format!("reducing {input}"))?;
    Ok(Reduced {
        rolling: red.rolling_resistance,
        drag: red.drag_coefficient,
        n: rows.len(),
        method: "coast-down two-speed least squares with m_eff (Bosch form)",
        summary: Some(red),
        fit: None,
        pairs: vec![],
    })
}

fn reduce_traces(
    table: &Table,
    veh: &CoastVehicle,
    input: &str,
    effects: &Option<Vec<String>>,
) -> Result<Reduced> {
    let expected = "run,t_s,speed_kmh (or speed_mps), optional direction";
    let trace = measurements::parse_speed_trace(table, false, expected)?;
    if trace.has_direction {
        let ways: Vec<f64> = trace.runs.iter().filter_map(|r| r.direction).collect();
        if !(ways.contains(&1.0) && ways.contains(&-1.0)) {
            bail!(
                "{input}: every run goes the same way; pairing needs at least one run in each direction (`direction` +1 and -1), or drop the `direction` column"
            );
        }
    }
    let model = CoastData {
        runs: trace.runs,
        vehicle: *veh,
    };
    let allowed = allowed_candidates(effects, &model.candidates(), input, trace.has_direction)?;
    let out = crate::diagnose::diagnose(&model, allowed.as_deref())
        .with_context(|| format!("fitting {input}"))?;
    let ext = &out.extended;
    let method = if ext.active.is_empty() {
        "coast-down traces, integrated fit of m_eff·dv/dt = −(f_r·m·g + ½ρC_D·A·v²)"
    } else {
        "coast-down traces, integrated fit with the effects the diagnosis found"
    };
    Ok(Reduced {
        rolling: ext.estimate(0),
        drag: ext.estimate(1),
        n: model.runs.len(),
        method,
        summary: None,
        pairs: cd::direction_pairs(&model),
        fit: Some((out, model)),
    })
}

/// Resolve `--effects` names against the model's candidates.
fn allowed_candidates(
    names: &Option<Vec<String>>,
    cands: &[Candidate],
    file: &str,
    has_direction: bool,
) -> Result<Option<Vec<usize>>> {
    let Some(names) = names else { return Ok(None) };
    let name_of = |c: &Candidate| crate::diagnose::effect_name(c.effect);
    let mut idx = Vec::new();
    for n in names.iter().map(|n| n.trim()) {
        match cands.iter().position(|c| name_of(c) == n) {
            Some(i) if idx.contains(&i) => bail!(
                "--effects: `{n}` is named twice (each candidate is tested once)"
            ),
            Some(i) => idx.push(i),
            None if (n == "wind" || n == "grade") && !has_direction => bail!(
                "{file}, line 1: the effect `{n}` needs the column `direction` (+1 / -1 for the way each run goes), which the file does not have"
            ),
            None => bail!(
                "--effects: `{n}` is not a candidate for this data; expected any of {}",
                cands.iter().map(name_of).collect::<Vec<_>>().join(", ")
            ),
        }
    }
    Ok(Some(idx))
}

fn figures((out, model): &(TraceDiagnosis, CoastData)) -> Vec<(String, Figure)> {
    let force = Figure::CoastdownForce {
        model: model.clone(),
        diagnosis: out.clone(),
    };
    let residuals = Figure::Residuals {
        diagnosis: out.clone(),
        times: model.runs.iter().map(|r| r.t_s.clone()).collect(),
        speeds: model.runs.iter().map(|r| r.value.clone()).collect(),
        y_label: "v residual [m/s]",
        speed_label: "v [m/s]",
    };
    vec![
        ("coastdown-force.svg".into(), force),
        ("coastdown-residuals.svg".into(), residuals),
    ]
}

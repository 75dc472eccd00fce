//! `vera-rig roadload FILE… [--by file|lap|parity] [--labels A,B,…]`: the
//! field road-load test on logs with measured drive power (a power meter's
//! ride, an electric car's battery power): C_rr and drag area, η where the
//! logs coast, the trace diagnosis, configurations compared.

use super::context::{
    display, parameter, parameters_json, sheet_estimate, DiagnosisJson, Parameters,
};
use super::Output;
use crate::cli::{AltitudeUse, Grouping, RoadloadArgs};
use crate::powerlog::{PowerLog, POWER_COLUMNS};
use crate::render::plot::Figure;
use crate::rig::roadload::reduce::{reduce, Assumed, Assumptions, Reduction};
use crate::rig::roadload::{Held, RoadArc, RoadLoadData, RoadVehicle};
use crate::sheet::{Sheet, Source};
use anyhow::{bail, Context, Result};
use indexmap::IndexMap;
use serde::Serialize;

pub use crate::details::roadload::*;

/// `roadload --json`.
#[derive(Debug, Serialize)]
pub struct RoadloadResult {
    pub command: &'static str,
    pub input: String,
    pub parameters: Parameters,
    pub diagnosis: DiagnosisJson,
    pub details: RoadloadDetails,
}

/// The logs, read and cleaned, and the arcs they give, grouped as `--by` says.
pub struct Loaded {
    pub logs: Vec<PowerLog>,
    pub arcs: Vec<RoadArc>,
    pub labels: Vec<String>,
    pub inputs: Vec<String>,
}

/// Read every file and cut it into arcs; configurations as `by` groups them.
pub fn load(args: &RoadloadArgs) -> Result<Loaded> {
    let columns = args
        .columns
        .as_deref()
        .map(crate::powerlog::read::parse_columns)
        .transpose()?;
    let mut logs = Vec::new();
    for f in &args.files {
        let log = PowerLog::read(f, columns.as_deref(), args.arc_s)?;
        if !log.has_power() {
            bail!(
                "{}: no drive power in the log; roadload needs {POWER_COLUMNS}",
                display(f)
            );
        }
        if log.arcs.is_empty() {
            bail!(
                "{}: no stretch of at least {} moving samples with power between stops, gaps, stalls and laps ({}); nothing to fit",
                display(f),
                crate::powerlog::clean::MIN_ARC_SAMPLES,
                log.summary.line(&display(f))
            );
        }
        logs.push(log);
    }
    let mut keys: Vec<(usize, usize)> = Vec::new();
    let mut arcs = Vec::new();
    for (fi, log) in logs.iter().enumerate() {
        for a in &log.arcs {
            let s = &log.samples[a.start..a.end];
            let key = match args.by {
                None => (0, 0),
                Some(Grouping::File) => (fi, 0),
                Some(Grouping::Lap) => (fi, a.lap),
                Some(Grouping::Parity) => (0, (a.lap + 1) % 2),
            };
            let config = keys.iter().position(|k| *k == key).unwrap_or_else(|| {
                keys.push(key);
                keys.len() - 1
            });
            let altitude = match args.altitude {
                AltitudeUse::Flat => None,
                AltitudeUse::Logged => s.iter().map(|x| x.altitude_m).collect::<Option<Vec<f64>>>(),
            };
            arcs.push(RoadArc {
                t_s: s.iter().map(|x| x.t_s).collect(),
                v_mps: s.iter().map(|x| x.speed_mps.expect("moving")).collect(),
                power_w: s.iter().map(|x| x.power_w.expect("powered")).collect(),
                altitude_m: altitude,
                config,
                file: fi,
                lap: a.lap,
                line: s[0].line,
            });
        }
    }
    let inputs: Vec<String> = args.files.iter().map(|f| display(f)).collect();
    let default_label = |(fi, lap): (usize, usize)| -> String {
        let stem = args.files[fi]
            .file_stem()
            .map_or_else(|| inputs[fi].clone(), |s| s.to_string_lossy().into_owned());
        match args.by {
            None => "all".into(),
            Some(Grouping::File) => stem,
            Some(Grouping::Lap) if args.files.len() == 1 => format!("lap {lap}"),
            Some(Grouping::Lap) => format!("{stem} lap {lap}"),
            Some(Grouping::Parity) => if lap == 0 { "odd laps" } else { "even laps" }.into(),
        }
    };
    let labels = match &args.labels {
        Some(l) if l.len() != keys.len() => bail!(
            "--labels: {} labels for {} configurations ({})",
            l.len(),
            keys.len(),
            keys.iter()
                .map(|k| default_label(*k))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Some(l) => l.clone(),
        None => keys.iter().map(|k| default_label(*k)).collect(),
    };
    Ok(Loaded {
        logs,
        arcs,
        labels,
        inputs,
    })
}

/// The assumed values: flags first, else the sheet's keys (with their ci95).
pub fn assumptions(args: &RoadloadArgs, sheet: Option<&Sheet>, data: &str) -> Result<Assumptions> {
    let from =
        |key: &'static str, flag: Option<f64>, flag_name: &str, rel: f64| -> Result<Assumed> {
            if let Some(v) = flag {
                return Ok(Assumed {
                    key,
                    value: v,
                    std_uncertainty: rel * v.abs(),
                    source: format!("{flag_name} {v}, assumed ±{:.0} % (1σ)", rel * 100.0),
                });
            }
            let e = sheet
                .and_then(|s| sheet_estimate(s, key))
                .with_context(|| format!("{data}: the sheet has no `{key}`; give {flag_name}"))?;
            let (u, how) = if e.std_err > 0.0 {
                (e.std_err, "its ci95")
            } else {
                (rel * e.value.abs(), "no ci95: assumed")
            };
            Ok(Assumed {
                key,
                value: e.value,
                std_uncertainty: u,
                source: format!(
                    "the sheet's {key} ({how}, 1σ = {})",
                    crate::render::sig(u, 2)
                ),
            })
        };
    let mass = from("mass_total", args.mass_kg, "--mass-kg", MASS_REL)?;
    let rotating_kg = match (args.rotating_kg, args.mass_kg, sheet) {
        (Some(r), ..) => r,
        (None, None, Some(s)) => {
            let v = |k| sheet_estimate(s, k).map(|e| e.value);
            match (v("wheel_inertia"), v("wheel_radius")) {
                (Some(j), Some(r)) => crate::rig::coastdown::WHEELS * j / (r * r),
                _ => 0.0,
            }
        }
        _ => 0.0,
    };
    Ok(Assumptions {
        mass,
        rotating_kg,
        air_density: from(
            "air_density",
            args.air_density,
            "--air-density",
            AIR_DENSITY_REL,
        )?,
        rolling: from(
            "rolling_resistance",
            args.rolling_resistance,
            "--rolling-resistance",
            ROLLING_REL,
        )?,
        efficiency: from(
            "transmission_efficiency",
            args.drive_efficiency,
            "--drive-efficiency",
            EFFICIENCY_REL,
        )?,
    })
}

/// The command as typed.
pub fn run(common: &crate::cli::Common, args: &RoadloadArgs) -> Result<Output> {
    let needs_sheet = args.mass_kg.is_none()
        || args.air_density.is_none()
        || args.rolling_resistance.is_none()
        || args.drive_efficiency.is_none();
    let sheet = if needs_sheet {
        Some(Sheet::read(&common.data)?)
    } else {
        None
    };
    let loaded = load(args)?;
    let a = assumptions(args, sheet.as_ref(), &display(&common.data))?;
    let data = RoadLoadData {
        arcs: loaded.arcs.clone(),
        vehicle: RoadVehicle {
            mass_kg: a.mass.value,
            rotating_kg: a.rotating_kg,
            air_density: a.air_density.value,
        },
        configs: loaded.labels.len(),
        rolling: Held::Free,
        efficiency: Held::Free,
        profile_rho: 0.0,
    };
    let input = loaded.inputs.join(", ");
    let red = reduce(&data, &a).map_err(|e| {
        anyhow::anyhow!("{input}: the road load cannot be identified from these logs: {e}")
    })?;
    check_finite(&red, &input)?;
    let details = details(&red, &loaded, args);
    let updates = if args.by.is_some() {
        IndexMap::new()
    } else {
        sheet_updates(&red, &input, &details)
    };
    let text = crate::render::text::roadload(&red, &details, &updates);
    let figures = figures(&red);
    let result = RoadloadResult {
        command: "roadload",
        input,
        parameters: parameters_json(&updates),
        diagnosis: DiagnosisJson::from(&red.diagnosis),
        details,
    };
    Ok(Output::new(&result, text)?
        .with_updates(updates)
        .with_figures(figures))
}

/// A reduction that produced a number that is not one is refused, not printed.
fn check_finite(red: &Reduction, input: &str) -> Result<()> {
    let all = red
        .drag_areas
        .iter()
        .chain(&red.differences)
        .chain([&red.rolling, &red.efficiency]);
    for e in all {
        let [lo, hi] = e.ci95();
        if !(e.value.is_finite() && lo.is_finite() && hi.is_finite()) || hi <= lo {
            bail!("{input}: the road load cannot be identified from these logs: the fit gives no finite interval (value {}, ci95 [{lo}, {hi}])", e.value);
        }
    }
    Ok(())
}

fn details(red: &Reduction, loaded: &Loaded, args: &RoadloadArgs) -> RoadloadDetails {
    let configurations = if args.by.is_some() {
        loaded
            .labels
            .iter()
            .enumerate()
            .map(|(k, label)| {
                let files: Vec<usize> = {
                    let mut f: Vec<usize> = red
                        .model
                        .arcs
                        .iter()
                        .filter(|a| a.config == k)
                        .map(|a| a.file)
                        .collect();
                    f.dedup();
                    f
                };
                Configuration {
                    label: label.clone(),
                    input: files
                        .iter()
                        .map(|&f| loaded.inputs[f].clone())
                        .collect::<Vec<_>>()
                        .join(", "),
                    arcs: red.model.arcs.iter().filter(|a| a.config == k).count(),
                    drag_area: (&red.drag_areas[k]).into(),
                    rolling_resistance: (&red.rolling).into(),
                }
            })
            .collect()
    } else {
        vec![]
    };
    let differences = red
        .differences
        .iter()
        .enumerate()
        .map(|(k, d)| Difference {
            a: loaded.labels[k + 1].clone(),
            b: loaded.labels[0].clone(),
            drag_area: d.into(),
        })
        .collect();
    RoadloadDetails {
        separable: red.separability.separable,
        separability: red.separability.clone(),
        drive_efficiency_fitted: red.efficiency_fitted,
        drive_efficiency_note: red.efficiency_reason.clone(),
        robust_intervals: red.robust_intervals,
        logs: loaded
            .logs
            .iter()
            .map(|l| LogRead {
                input: l.input.clone(),
                summary: l.summary.clone(),
            })
            .collect(),
        vehicle: red.model.vehicle,
        altitude: match args.altitude {
            AltitudeUse::Logged => "logged (where every sample of an arc has one)",
            AltitudeUse::Flat => "flat (--altitude flat)",
        },
        assumptions: red.assumptions.clone(),
        contributions: red.contributions.clone(),
        by: args.by.map(|b| match b {
            Grouping::File => "file",
            Grouping::Lap => "lap",
            Grouping::Parity => "parity",
        }),
        configurations,
        differences,
        rmse_mps: red.diagnosis.extended.rmse(),
    }
}

fn sheet_updates(
    red: &Reduction,
    input: &str,
    d: &RoadloadDetails,
) -> IndexMap<String, crate::sheet::Parameter> {
    let n = red.model.arcs.len();
    let method = "output-error fit of the speed trace driven by the measured power (each arc's start speed a nuisance), AR(1) whitened";
    let mut up = IndexMap::new();
    let src = || {
        let mut s = Source::measured("roadload", input, method, n);
        s.note = Some(format!(
            "assumed: {}",
            d.assumptions
                .iter()
                .map(|a| format!("{} {}", a.key, a.source))
                .collect::<Vec<_>>()
                .join("; ")
        ));
        s
    };
    if red.separability.separable {
        up.insert(
            "roadload_rolling_resistance".into(),
            parameter(&red.rolling, "1", src()),
        );
        up.insert(
            "roadload_drag_area".into(),
            parameter(&red.drag_areas[0], "m2", src()),
        );
    } else {
        let mut s = src();
        s.note = Some(format!(
            "given at the held rolling resistance {} ({}): the runs cannot tell rolling resistance from drag area ({}); {}",
            red.rolling.value,
            d.assumptions[2].source,
            red.separability.reason,
            s.note.unwrap_or_default()
        ));
        up.insert(
            "roadload_drag_area".into(),
            parameter(&red.drag_areas[0], "m2", s),
        );
    }
    if red.efficiency_fitted {
        up.insert(
            "roadload_drive_efficiency".into(),
            parameter(&red.efficiency, "1", src()),
        );
    }
    up
}

fn figures(red: &Reduction) -> Vec<(String, Figure)> {
    let m = &red.model;
    let ext = &red.diagnosis.extended;
    let effects = ext.effects(&crate::diagnose::TraceModel::candidates(m));
    let ve = Figure::VirtualElevation {
        times: m.arcs.iter().map(|a| a.t_s.clone()).collect(),
        logged: m.arcs.iter().map(|a| a.altitude_m.clone()).collect(),
        virtual_m: (0..m.arcs.len())
            .map(|k| m.virtual_elevation(k, ext.baseline(), &effects))
            .collect(),
    };
    let residuals = Figure::Residuals {
        diagnosis: red.diagnosis.clone(),
        times: m.arcs.iter().map(|a| a.t_s.clone()).collect(),
        speeds: m.arcs.iter().map(|a| a.v_mps.clone()).collect(),
        y_label: "v residual [m/s]",
        speed_label: "v [m/s]",
    };
    vec![
        ("roadload-virtual-elevation.svg".into(), ve),
        ("roadload-residuals.svg".into(), residuals),
    ]
}

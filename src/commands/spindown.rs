//! `vera-rig spindown [--with-owc]`: wheel bearing, aero and one-way clutch
//! moments by spin-down (report section C.5, both of its methods).

use super::context::{
    display, estimate_of, paper_json, parameter, parameters_json, sheet_estimate, DiagnosisJson,
    PaperJson, Parameters,
};
use super::Output;
use crate::cli::Common;
use crate::diagnose::TraceDiagnosis;
use crate::fit::Estimate;
use crate::io::{measurements, rigfile};
use crate::render::plot::Figure;
use crate::rig::spindown::{self as sd, EnergySplit, SpinData};
use crate::sheet::{Parameter, Sheet, Source, SourceKind};
use anyhow::{Context, Result};
use indexmap::IndexMap;
use serde::Serialize;
use serde_json::json;
use std::path::{Path, PathBuf};

pub use crate::details::spindown::*;

/// `spindown --json`.
#[derive(Debug, Serialize)]
pub struct SpindownResult {
    pub command: &'static str,
    pub input: String,
    pub rig: String,
    pub with_owc: bool,
    pub parameters: Parameters,
    pub report: IndexMap<String, PaperJson>,
    pub diagnosis: DiagnosisJson,
    pub details: SpindownDetails,
}

/// The command as typed: the default file for the mode, and the free wheel
/// from `--free FILE` (reduced first) or from the sheet.
pub(crate) fn run_command(
    common: &Common,
    file: Option<&Path>,
    rig: &Path,
    with_owc: bool,
    free: Option<&Path>,
) -> Result<Output> {
    let sheet = Sheet::read(&common.data)?;
    let default = if with_owc {
        "data/spindown-owc.csv"
    } else {
        "data/spindown-free.csv"
    };
    let file = file
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(default));
    let free_wheel = match (with_owc, free) {
        (false, _) => None,
        (true, Some(f)) => {
            let out = run(f, rig, &sheet, false, None)?;
            Some(free_from_updates(&out.updates, &display(f))?)
        }
        (true, None) => Some(free_from_sheet(&sheet, &display(&common.data))?),
    };
    run(&file, rig, &sheet, with_owc, free_wheel)
}

/// The wheel inertia: the rig's, or the sheet's with its uncertainty.
fn inertia_of(rig: &rigfile::SpindownRig, sheet: &Sheet, rig_path: &Path) -> Result<Estimate> {
    match rig.wheel_inertia_kgm2 {
        Some(value) => Ok(Estimate {
            value,
            std_err: 0.0,
            dof: f64::INFINITY,
        }),
        None => sheet_estimate(sheet, "wheel_inertia").with_context(|| {
            format!(
                "{}: no wheel_inertia_kgm2 in the rig and no wheel_inertia in the sheet",
                display(rig_path)
            )
        }),
    }
}

/// The runs as wheel speeds in rad/s, decimated for the fit.
fn spin_data(trace: &measurements::SpeedTrace, radius_m: f64, inertia_kgm2: f64) -> SpinData {
    let mut runs: Vec<measurements::TraceRun> = trace
        .runs
        .iter()
        .map(|r| measurements::decimate(r, measurements::MAX_FIT_SAMPLES))
        .collect();
    if trace.unit != measurements::SpeedUnit::RadPerS {
        for v in runs.iter_mut().flat_map(|r| r.value.iter_mut()) {
            *v /= radius_m;
        }
    }
    SpinData { runs, inertia_kgm2 }
}

/// Reduce a spin-down file. `free` is required with `with_owc`.
pub fn run(
    file: &Path,
    rig_path: &Path,
    sheet: &Sheet,
    with_owc: bool,
    free: Option<FreeWheel>,
) -> Result<Output> {
    let rig: rigfile::SpindownRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let trace = measurements::read_speed_trace(file, true)?;
    let input = display(file);
    let inertia = inertia_of(&rig, sheet, rig_path)?;
    let data = spin_data(&trace, rig.wheel_radius_m, inertia.value);
    let diag =
        crate::diagnose::diagnose(&data, None).with_context(|| format!("fitting {input}"))?;
    let method2 = method2_of(&diag, &inertia, data.runs.len());
    let method1 = sd::energy_method(&data, method2.constant_nm.value)
        .with_context(|| format!("energy method on {input}"))?;
    let free = match (with_owc, free) {
        (true, None) => anyhow::bail!("--with-owc needs the free-wheel result: run `vera-rig spindown` first, or pass --free FILE"),
        (true, f) => f,
        (false, _) => None,
    };
    let energy_split = energy_splits(&data, &diag, &method2, free.as_ref());
    let n = data.runs.len();
    let src = |m: &str| Source::measured("spindown", &input, m, n);
    let mut up = IndexMap::new();
    let (owc, skf) = match &free {
        Some(fw) => {
            let o = owc_details(&data, &method2, fw);
            let m = "spin-down with OWC minus free wheel, integrated fits (method 2)";
            up.insert("owc_moment".into(), parameter(&o.method2_nm, "N m", src(m)));
            (Some(o), None)
        }
        None => {
            let k = skf_details(&rig, sheet, &method2);
            free_wheel_updates(&mut up, &method2, &diag, src(method2_name(&method2)));
            (None, Some(k))
        }
    };
    let details = SpindownDetails {
        inertia_kgm2: inertia,
        method2,
        method1,
        energy_split,
        owc,
        skf,
    };
    let paper = crate::io::from_the_report(file);
    let text = crate::render::text::spindown(&input, &details, &diag, with_owc, paper);
    let figures = figures(&data, &diag, &details, with_owc);
    let result = SpindownResult {
        command: "spindown",
        input,
        rig: display(rig_path),
        with_owc,
        parameters: parameters_json(&up),
        report: paper_json(up.keys()),
        diagnosis: DiagnosisJson::from(&diag),
        details,
    };
    Ok(Output::new(&result, text)?
        .with_updates(up)
        .with_figures(figures))
}

/// Method 2's moments. B and C scale with the inertia: its uncertainty adds
/// as a relative term.
fn method2_of(diag: &TraceDiagnosis, inertia: &Estimate, runs: usize) -> Method2 {
    let ext = &diag.extended;
    let rel_i = inertia.std_err / inertia.value;
    let scaled = |i: usize| ext.estimate(i).with_relative(rel_i, inertia.dof);
    Method2 {
        constant_nm: scaled(0),
        wheel_aero_coefficient: scaled(1),
        speed_linear_nms: ext.index_of(0).map(scaled),
        rmse_radps: ext.rmse(),
        runs,
    }
}

fn method2_name(m: &Method2) -> &'static str {
    if m.speed_linear_nms.is_some() {
        "spin-down, integrated fit of I·dω/dt = −(B + b·ω + C·ω²) (speed-linear found)"
    } else {
        "spin-down, integrated fit of I·dω/dt = −(B + C·ω²)"
    }
}

/// Each run's energy along its fitted trajectory; with the clutch the
/// constant moment splits into the free wheel's B and the OWC moment.
fn energy_splits(
    data: &SpinData,
    diag: &TraceDiagnosis,
    m: &Method2,
    free: Option<&FreeWheel>,
) -> Vec<EnergySplit> {
    let b = m.constant_nm.value;
    let (bearing, owc) = match free {
        Some(fw) => (fw.bearing.value, b - fw.bearing.value),
        None => (b, 0.0),
    };
    let linear = m.speed_linear_nms.map(|l| l.value).unwrap_or(0.0);
    let aero = m.wheel_aero_coefficient.value;
    data.runs
        .iter()
        .zip(&diag.extended.nuisance)
        .map(|(r, nu)| sd::energy_split(r, nu[0], data.inertia_kgm2, bearing, owc, aero, linear))
        .collect()
}

fn owc_details(data: &SpinData, m: &Method2, fw: &FreeWheel) -> OwcDetails {
    let per_run = sd::energy_owc_per_run(data, fw.bearing.value, fw.aero.value);
    let aero = m.wheel_aero_coefficient.value;
    OwcDetails {
        method2_nm: m.constant_nm.minus(&fw.bearing),
        method1_nm: sd::owc_energy_estimate(&per_run),
        method1_per_run_nm: per_run,
        free_from: fw.from.clone(),
        free_bearing_nm: fw.bearing,
        free_wheel_aero_coefficient: fw.aero,
        aero_with_owc_vs_free: (aero - fw.aero.value) / fw.aero.value,
        report: OwcPaper {
            method1: crate::paper::results::OWC_METHOD1,
            method2: crate::paper::results::OWC_METHOD2,
        },
    }
}

fn skf_details(rig: &rigfile::SpindownRig, sheet: &Sheet, m: &Method2) -> SkfDetails {
    let load = rig
        .bearing_load_n
        .or_else(|| {
            sheet
                .get("wheel_mass")
                .map(|p| p.value * crate::units::G_MPS2)
        })
        .unwrap_or(0.0);
    let moment = sd::skf_moment(rig.bearing_mu, rig.bearing_bore_m, load);
    SkfDetails {
        mu: rig.bearing_mu,
        bore_m: rig.bearing_bore_m,
        radial_load_n: load,
        moment_nm: moment,
        measured_over_skf: m.constant_nm.value / moment,
    }
}

/// B and C of a free-wheel run, with their correlation from the one fit
/// (for the uncertainty draws).
fn free_wheel_updates(
    up: &mut IndexMap<String, Parameter>,
    m: &Method2,
    diag: &TraceDiagnosis,
    source: Source,
) {
    let mut bearing = parameter(&m.constant_nm, "N m", source.clone());
    let ext = &diag.extended;
    let rho = ext.covariance[(0, 1)] / (ext.std_err(0) * ext.std_err(1));
    if rho.is_finite() {
        let c = json!({ "wheel_aero_coefficient": rho });
        bearing.extra.insert("correlation".into(), c);
    }
    up.insert("bearing_moment".into(), bearing);
    let aero = parameter(&m.wheel_aero_coefficient, "N m s2", source);
    up.insert("wheel_aero_coefficient".into(), aero);
}

fn figures(
    data: &SpinData,
    diag: &TraceDiagnosis,
    d: &SpindownDetails,
    with_owc: bool,
) -> Vec<(String, Figure)> {
    let stem = if with_owc {
        "spindown-owc"
    } else {
        "spindown-free"
    };
    let method1 = (
        d.method1.constant_nm.value,
        d.method1.wheel_aero_coefficient.value,
    );
    let omega = Figure::SpindownOmega {
        data: data.clone(),
        diagnosis: diag.clone(),
        method1,
    };
    let moment = Figure::SpindownMoment {
        data: data.clone(),
        diagnosis: diag.clone(),
    };
    let residuals = Figure::Residuals {
        diagnosis: diag.clone(),
        times: data.runs.iter().map(|r| r.t_s.clone()).collect(),
        speeds: data.runs.iter().map(|r| r.value.clone()).collect(),
        y_label: "ω residual [rad/s]",
        speed_label: "ω [rad/s]",
    };
    vec![
        (format!("{stem}-omega.svg"), omega),
        (format!("{stem}-moment.svg"), moment),
        (
            format!("{stem}-energy.svg"),
            Figure::EnergyBars(d.energy_split.clone()),
        ),
        (format!("{stem}-residuals.svg"), residuals),
    ]
}

/// The free wheel from a reduction just made.
pub fn free_from_updates(up: &IndexMap<String, Parameter>, from: &str) -> Result<FreeWheel> {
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

/// The free wheel from the sheet, marked when it is not a measured result.
fn free_from_sheet(sheet: &Sheet, from: &str) -> Result<FreeWheel> {
    let get = |k: &str| {
        sheet_estimate(sheet, k).with_context(|| format!("{from}: no {k} in the sheet; run `vera-rig spindown` on free-wheel runs first, or pass --free FILE"))
    };
    let measured = |k: &str| {
        sheet
            .get(k)
            .map(|p| p.source.kind == SourceKind::Measured)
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

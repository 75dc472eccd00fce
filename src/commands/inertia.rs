//! `vera-rig inertia`: wheel inertia by the falling mass (report section C.4),
//! with the rig's friction moment.

use super::context::{display, parameter, parameters_json, Parameters};
use super::Output;
use crate::diagnose::Diagnosis;
use crate::io::{measurements, rigfile};
use crate::paper::results;
use crate::render::plot::Figure;
use crate::rig::inertia::{self, InertiaChoice, InertiaReduction};
use crate::sheet::Source;
use anyhow::{Context, Result};
use indexmap::IndexMap;
use serde::Serialize;
use std::path::Path;

/// The paper's front-wheel inertia and its 45 g interval (1.96·s/√n).
#[derive(Debug, Serialize)]
pub struct InertiaPaper {
    pub wheel_inertia_front: f64,
    pub interval_45g_1_96: f64,
}

/// `inertia --json`.
#[derive(Debug, Serialize)]
pub struct InertiaResult {
    pub command: &'static str,
    pub input: String,
    pub rig: String,
    pub parameters: Parameters,
    pub report: InertiaPaper,
    pub diagnosis: Diagnosis,
    pub details: InertiaReduction,
}

/// Reduce the falling-mass drops of `file` with the rig `rig_path`.
pub fn run(file: &Path, rig_path: &Path) -> Result<Output> {
    let rig: rigfile::InertiaRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let drops = measurements::read_inertia(file, rig.g_mps2)?;
    let red =
        inertia::reduce(&drops, &rig).with_context(|| format!("reducing {}", display(file)))?;
    let input = display(file);
    let n = red.drops.len();
    let fitted = "friction-corrected fit m(g − a)r = I·α + τ_f";
    let method = match red.choice {
        InertiaChoice::DropMean => {
            "falling mass, mean of the per-drop I = m(g/a − 1)r² (friction not significant)"
        }
        InertiaChoice::FrictionCorrected => {
            "falling mass, friction-corrected fit m(g − a)r = I·α + τ_f"
        }
    };
    let src = |m: &str| Source::measured("inertia", &input, m, n);
    let mut up = IndexMap::new();
    up.insert(
        "wheel_inertia".into(),
        parameter(&red.wheel_inertia, "kg m2", src(method)),
    );
    up.insert(
        "inertia_rig_friction".into(),
        parameter(&red.fit.friction_nm, "N m", src(fitted)),
    );
    let text = crate::render::text::inertia(&red, &input, crate::io::from_the_report(file));
    let figures = vec![
        (
            "inertia-drops.svg".into(),
            Figure::InertiaDrops(red.clone()),
        ),
        (
            "inertia-torque.svg".into(),
            Figure::InertiaTorque(red.clone()),
        ),
    ];
    let result = InertiaResult {
        command: "inertia",
        input,
        rig: display(rig_path),
        parameters: parameters_json(&up),
        report: InertiaPaper {
            wheel_inertia_front: results::WHEEL_INERTIA_FRONT,
            interval_45g_1_96: results::INERTIA_45G_HALF_WIDTH,
        },
        diagnosis: inertia::diagnosis(&red),
        details: red,
    };
    Ok(Output::new(&result, text)?
        .with_updates(up)
        .with_figures(figures))
}

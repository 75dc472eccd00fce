//! `vera-rig cg`: centre of gravity by axle tilt (report section B.1).

use super::context::{display, paper_json, parameter, parameters_json, PaperJson, Parameters};
use super::Output;
use crate::io::{measurements, rigfile};
use crate::rig::cg::{self, CgReduction};
use crate::sheet::Source;
use anyhow::Result;
use indexmap::IndexMap;
use serde::Serialize;
use std::path::Path;

/// `cg --json` (INTERFACE.md).
#[derive(Debug, Serialize)]
pub struct CgResult {
    pub command: &'static str,
    pub input: String,
    pub rig: String,
    pub parameters: Parameters,
    pub report: IndexMap<String, PaperJson>,
    pub uncertainty_method: &'static str,
    pub details: CgReduction,
}

/// Reduce the CG scale readings of `file` with the rig `rig_path`.
pub fn run(file: &Path, rig_path: &Path) -> Result<Output> {
    let rig: rigfile::CgRig = rigfile::read(rig_path)?;
    rig.validate(&display(rig_path))?;
    let tests = measurements::read_cg(file)?;
    let red = cg::reduce(&tests, &rig);
    let input = display(file);
    let (n_flat, n_all) = (red.flat.n, red.flat.n + red.raised.n);
    let src = |method: &str, n| Source::measured("cg", &input, method, n);
    let mut up = IndexMap::new();
    let rows = [
        (
            "mass_total",
            &red.mass_total_kg,
            "kg",
            "sum of the flat axle loads plus the shell",
            n_flat,
        ),
        (
            "cg_lf",
            &red.cg_lf_m,
            "m",
            "flat moment balance l_f = W_r·L/W",
            n_flat,
        ),
        (
            "cg_lr",
            &red.cg_lr_m,
            "m",
            "flat moment balance l_r = W_f·L/W",
            n_flat,
        ),
        (
            "cg_height",
            &red.cg_height_m,
            "m",
            "axle tilt h = R + L(φ − φ*)/tanθ",
            n_all,
        ),
    ];
    for (key, est, unit, method, n) in rows {
        up.insert(key.to_string(), parameter(est, unit, src(method, n)));
    }
    // The wheelbase the reduction stands on, measured on the rig with its
    // ruler (uniform within ±resolution/2): l_f + l_r = L holds in the sheet.
    let wheelbase = crate::fit::Estimate {
        value: rig.wheelbase_m,
        std_err: rig.length_resolution_m / 12f64.sqrt(),
        dof: f64::INFINITY,
    };
    let ruler = Source::measured("cg", &display(rig_path), "the rig's wheelbase, ruler", 1);
    up.insert("wheelbase".into(), parameter(&wheelbase, "m", ruler));
    let text = crate::render::text::cg(&red, &input, crate::io::from_the_report(file));
    let result = CgResult {
        command: "cg",
        input,
        rig: display(rig_path),
        parameters: parameters_json(&up),
        report: paper_json(up.keys()),
        uncertainty_method: "linear propagation (GUM) with Welch–Satterthwaite degrees of freedom",
        details: red,
    };
    Ok(Output::new(&result, text)?.with_updates(up))
}

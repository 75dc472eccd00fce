//! `vera-rig whatif`: the km/L change of a design change (`--set`,
//! `--extension`) against the current sheet, from paired Monte Carlo draws.

use super::context::RaceSpec;
use super::Output;
use crate::cli::{Common, RaceArgs};
use crate::sheet::Sheet;
use crate::sim::race::Plan;
use crate::uncertainty::WhatIf;
use anyhow::{bail, Context, Result};
use serde::Serialize;
use serde_json::Value;

/// `whatif --json`: the paired comparison, then what was changed and raced.
#[derive(Debug, Serialize)]
pub struct WhatIfOutput<'a> {
    #[serde(flatten)]
    pub result: &'a WhatIf,
    pub command: &'static str,
    pub set: &'a [String],
    pub extension: &'a [String],
    pub strategy: Plan,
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
        if let Some(r) = crate::ranges::outside_sheet_range(k.trim(), &p.unit, v) {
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

/// The energy flow of the sheet's nominal race beside the changed sheet's
/// (`whatif-energy-flow.svg`), `change` naming what was changed.
pub fn energy_flow(
    sheet: &Sheet,
    changed: &Sheet,
    change: &str,
    track: &crate::sim::track::Track,
    plan: &Plan,
    opts: &crate::sim::race::RaceOptions,
) -> Result<crate::render::plot::Figure> {
    let base_car =
        crate::sim::check::checked_car(sheet, "the sheet").map_err(anyhow::Error::msg)?;
    let changed_car =
        crate::sim::check::checked_car(changed, "the changed sheet").map_err(anyhow::Error::msg)?;
    Ok(crate::render::plot::Figure::EnergyFlow {
        races: vec![
            (
                "The sheet".to_string(),
                base_car.race_plan(track, plan, opts),
            ),
            (
                format!("With {change}"),
                changed_car.race_plan(track, plan, opts),
            ),
        ],
        fuel_j_per_l: crate::render::plot::race::fuel_j_per_l(&base_car),
    })
}

/// The paired km/L change of `sets` and `exts` against the sheet.
pub fn run(
    common: &Common,
    args: &RaceArgs,
    sets: &[String],
    exts: &[String],
    draws: usize,
    seed: u64,
) -> Result<Output> {
    let spec = RaceSpec::try_from(args)?;
    let sheet = Sheet::read(&common.data)?;
    let file = super::context::display(&common.data);
    // A sheet unusable before any change is the file's fault, named as such.
    crate::sim::check::checked_car(&sheet, &file).map_err(anyhow::Error::msg)?;
    let changed = changed_sheet(&sheet, sets, exts)?;
    let car = crate::sim::check::checked_car(
        &changed,
        &format!("the changed sheet ({file} with the --set and --extension changes)"),
    )
    .map_err(anyhow::Error::msg)?;
    super::context::plan_throttles_fit(&car, &spec.strategy).map_err(anyhow::Error::msg)?;
    car.with_throttle(spec.throttle)
        .map_err(anyhow::Error::msg)?;
    let track = spec.read_track()?;
    let opts = spec.options(false);
    let draws = draws.max(10);
    super::context::refuse_over_budget("whatif", &track, spec.laps, spec.dt_s, 2 * draws + 2)?;
    let w =
        crate::uncertainty::what_if(&sheet, &changed, &track, &spec.strategy, &opts, draws, seed)
            .map_err(anyhow::Error::msg)?;
    let text = crate::render::text::whatif(&w, sets, exts, &spec.strategy);
    let change = sets
        .iter()
        .chain(exts)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    let flow = energy_flow(&sheet, &changed, &change, &track, &spec.strategy, &opts)?;
    let result = WhatIfOutput {
        result: &w,
        command: "whatif",
        set: sets,
        extension: exts,
        strategy: spec.strategy,
    };
    Ok(Output::new(&result, text)?.with_figures(vec![("whatif-energy-flow.svg".into(), flow)]))
}

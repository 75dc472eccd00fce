//! `vera-rig uncertainty`: the sheet's intervals propagated through the
//! simulator by Monte Carlo — km/L with its interval and what contributes.

use super::context::{progress, Loaded, RaceSpec};
use super::Output;
use crate::cli::{Common, RaceArgs};
use crate::render::plot::Figure;
use crate::sim::race::Plan;
use crate::uncertainty::UncertaintyResult;
use anyhow::{bail, Result};
use serde::Serialize;

/// `uncertainty --json`: the propagation, then what was raced.
#[derive(Debug, Serialize)]
pub struct UncertaintyOutput<'a> {
    #[serde(flatten)]
    pub result: &'a UncertaintyResult,
    pub command: &'static str,
    pub strategy: Plan,
}

/// Propagate the sheet's intervals through `draws` races (seeded with `seed`).
pub fn run(common: &Common, args: &RaceArgs, draws: usize, seed: u64) -> Result<Output> {
    let spec = RaceSpec::try_from(args)?;
    if draws < 10 {
        bail!("--draws {draws}: at least 10 are needed for an interval");
    }
    let Loaded { sheet, track, .. } = Loaded::for_race(common, &spec)?;
    // The draws, and two races per uncertain value for the sensitivities.
    let races = draws + 2 * crate::uncertainty::uncertain_parameters(&sheet).len() + 1;
    super::context::refuse_over_budget("uncertainty", &track, spec.laps, spec.dt_s, races)?;
    let bar = progress(common, draws);
    let tick = || bar.inc(1);
    let opts = spec.options(false);
    let r =
        crate::uncertainty::propagate(&sheet, &track, &spec.strategy, &opts, draws, seed, &tick)
            .map_err(|e| blame_the_sheet_file(e, &common.data))?;
    bar.finish_and_clear();
    let text = crate::render::text::uncertainty(&r, &spec.strategy);
    let figure = Figure::Tornado(r.shares.clone(), r.unit);
    let result = UncertaintyOutput {
        result: &r,
        command: "uncertainty",
        strategy: spec.strategy,
    };
    Ok(Output::new(&result, text)?.with_figures(vec![("uncertainty-tornado.svg".into(), figure)]))
}

/// An error that sends the user to the sheet's keys names the sheet's file.
pub(crate) fn blame_the_sheet_file(e: String, data: &std::path::Path) -> anyhow::Error {
    if e.contains("check the sheet's") {
        anyhow::anyhow!("{}: {e}", super::context::display(data))
    } else {
        anyhow::Error::msg(e)
    }
}

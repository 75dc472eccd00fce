//! `vera-rig simulate`: one race with the sheet's car (report section D):
//! km/L, mean speed and where the energy goes; optionally its run log and
//! the five simulator figures.

use super::context::{display, Loaded, RaceSpec};
use super::Output;
use crate::cli::{Common, RaceArgs};
use crate::sim::race::{Plan, RaceResult};
use crate::synthetic::{csv_with, electric_log_csv, history_log_csv, log_of, Logger};
use anyhow::{bail, Result};
use serde::Serialize;
use std::path::Path;

/// `simulate --json` (INTERFACE.md): the race, then what was raced.
#[derive(Debug, Serialize)]
pub struct SimulateResult<'a> {
    #[serde(flatten)]
    pub race: &'a RaceResult,
    pub command: &'static str,
    pub track: String,
    pub laps: u32,
    pub strategy: Plan,
}

/// The most rows a run log (or a race's history) may hold: 2 million, about
/// 100 MB of CSV and 200 MB of history in memory (issue 31 item 3: `--laps
/// 1000 --log-hz 1000` built 8 GB per 100 laps).
pub(crate) const LOG_ROWS_MAX: f64 = 2e6;

/// Refuse, before the race, a history of more than [`LOG_ROWS_MAX`] rows: the
/// race's time counted at the rules' least mean speed (at least 20 km/h).
fn refuse_long_history(track: &crate::sim::track::Track, laps: u32, hz: f64) -> Result<()> {
    let rows = RaceResult::time_bound_s(track, laps) * hz;
    if rows > LOG_ROWS_MAX {
        bail!(
            "--log-hz {hz}: about {rows:.1e} rows ({laps} laps of {:.0} m); a run log holds at most {LOG_ROWS_MAX:.0e} (about 100 MB): ask for fewer laps or a lower rate",
            track.lap_m
        );
    }
    Ok(())
}

/// Race the sheet's car; optionally write its run log (`log`, sampled at `log_hz`) and its figures (`plot_dir`).
pub fn run(
    common: &Common,
    args: &RaceArgs,
    log: Option<&Path>,
    log_hz: Option<f64>,
    plot_dir: Option<&Path>,
) -> Result<Output> {
    let spec = RaceSpec::try_from(args)?;
    let Loaded { car, track, .. } = Loaded::for_race(common, &spec)?;
    super::context::refuse_over_budget("simulate", &track, spec.laps, spec.dt_s, 1)?;
    if let Some(hz) = log_hz {
        if !(hz.is_finite() && hz > 0.0 && hz <= 1000.0) {
            bail!("--log-hz {hz}: expected a rate above 0 and at most 1000 Hz");
        }
    }
    if let Some(hz) = log_hz.filter(|_| log.is_some() || plot_dir.is_some()) {
        refuse_long_history(&track, spec.laps, hz)?;
    }
    let mut opts = spec.options(log.is_some() || plot_dir.is_some());
    if let Some(hz) = log_hz {
        // The history at the logger's instants, each integrated to exactly.
        opts.sample_s = 1.0 / hz;
    }
    let r = car.race_plan(&track, &spec.strategy, &opts);
    let mut files = Vec::new();
    if let Some(path) = log {
        let body = match log_hz {
            _ if car.electric().is_some() => {
                let every = log_hz.map(|hz| 1.0 / hz);
                let comment = match log_hz {
                    Some(hz) => format!("SYNTHETIC: vera-rig simulate of an electric car, sampled at {hz} Hz\nprovenance: synthetic"),
                    None => "SYNTHETIC: vera-rig simulate of an electric car, one row per 0.5 s and per throttle change\nprovenance: synthetic".into(),
                };
                electric_log_csv(&r, &comment, every)
            }
            Some(hz) => {
                let comment = format!(
                    "SYNTHETIC: vera-rig simulate, sampled at {hz} Hz\nprovenance: synthetic"
                );
                csv_with(&log_of(&r, &track, &Logger::exact(hz)), &comment, 4)
            }
            None => history_log_csv(&r),
        };
        files.push((display(path), body));
    }
    let track_name = display(&spec.track);
    let text = crate::render::text::simulate(&r, &track_name, spec.laps, &spec.strategy);
    let result = SimulateResult {
        race: &r,
        command: "simulate",
        track: track_name,
        laps: spec.laps,
        strategy: spec.strategy,
    };
    let mut out = Output::new(&result, text)?;
    out.files = files;
    out.race_figures =
        plot_dir.map(|dir| crate::render::plot::race::RaceFigures::new(r, &car, &track, dir));
    Ok(out)
}

//! What the commands share: the inputs they load (sheet, car, track, race
//! flags validated once), sheet values as estimates, and the contract's JSON
//! shapes for parameters, the paper's values and a rig's diagnosis.

use crate::cli::{Common, RaceArgs, StrategyKind};
use crate::diagnose::{Diagnosis, ResidualTests, TraceDiagnosis, Trial};
use crate::fit::Estimate;
use crate::paper::paper_value;
use crate::sheet::{Parameter, Sheet, Source};
use crate::sim::race::Car;
use crate::sim::race::{Plan, RaceOptions, Strategy};
use crate::sim::track::Track;
use anyhow::{bail, Context, Result};
use indexmap::IndexMap;
use serde::Serialize;
use serde_json::{json, Map};
use std::path::Path;

/// A path as the outputs print it.
pub fn display(p: &Path) -> String {
    p.display().to_string()
}

/// A reduction's estimate as a sheet parameter: value, interval, standard
/// uncertainty and degrees of freedom (for later propagation), provenance.
pub fn parameter(e: &Estimate, unit: &str, source: Source) -> Parameter {
    let mut extra = Map::new();
    extra.insert("std_uncertainty".into(), json!(e.std_err));
    if e.dof.is_finite() {
        extra.insert("dof".into(), json!(e.dof));
    }
    Parameter {
        value: e.value,
        unit: unit.into(),
        // No uncertainty (a value fitted exactly, or taken as exact): no interval, not a zero-width one.
        ci95: (e.std_err > 0.0).then(|| e.ci95()),
        source,
        extra,
    }
}

/// A parameter as `--json` prints it (INTERFACE.md, "parameters").
#[derive(Debug, Clone, Serialize)]
pub struct ParameterJson {
    pub value: f64,
    pub unit: String,
    pub ci95: Option<[f64; 2]>,
    pub source: Source,
}

/// The keys a command writes, as `--json` prints them.
pub type Parameters = IndexMap<String, ParameterJson>;

/// The updates as `--json` prints them (no standard uncertainty, dof or correlation).
pub(crate) fn parameters_json(updates: &IndexMap<String, Parameter>) -> Parameters {
    updates
        .iter()
        .map(|(k, p)| {
            let j = ParameterJson {
                value: p.value,
                unit: p.unit.clone(),
                ci95: p.ci95,
                source: p.source.clone(),
            };
            (k.clone(), j)
        })
        .collect()
}

/// The paper's value of a key and where the paper gives it.
#[derive(Debug, Clone, Serialize)]
pub struct PaperJson {
    pub value: f64,
    #[serde(rename = "where")]
    pub where_: &'static str,
}

/// The paper's values of the keys that have one.
pub(crate) fn paper_json<'a>(
    keys: impl Iterator<Item = &'a String>,
) -> IndexMap<String, PaperJson> {
    keys.filter_map(|k| {
        paper_value(k).map(|r| {
            let j = PaperJson {
                value: r.value,
                where_: r.where_,
            };
            (k.clone(), j)
        })
    })
    .collect()
}

/// A sheet value as an estimate: its stored standard uncertainty and dof, or
/// the interval's half-width over 1.96, or no uncertainty when it has none.
pub(crate) fn sheet_estimate(sheet: &Sheet, key: &str) -> Option<Estimate> {
    sheet.get(key).map(estimate_of)
}

/// A parameter as an estimate (no uncertainty where none is known).
pub(crate) fn estimate_of(p: &Parameter) -> Estimate {
    Estimate {
        value: p.value,
        std_err: p.standard_uncertainty().unwrap_or(0.0),
        dof: p.dof(),
    }
}

/// A value the reduction needs from the sheet, or an error naming the key.
pub(crate) fn sheet_value(sheet: &Sheet, key: &str, data: &str) -> Result<f64> {
    sheet
        .get(key)
        .map(|p| p.value)
        .with_context(|| format!("{data}: the sheet has no `{key}`, which this reduction needs"))
}

/// A rig's diagnosis as `--json` prints it: the contract's block, then the
/// residual tests of both fits and every candidate tried.
#[derive(Debug, Clone, Serialize)]
pub struct DiagnosisJson {
    #[serde(flatten)]
    pub diagnosis: Diagnosis,
    pub residual_tests: ResidualTestsJson,
    pub trials: Vec<Trial>,
}

#[derive(Debug, Clone, Serialize)]
/// The residual tests of the baseline and the extended fit.
pub struct ResidualTestsJson {
    pub baseline: ResidualTests,
    pub extended: ResidualTests,
}

impl From<&TraceDiagnosis> for DiagnosisJson {
    fn from(out: &TraceDiagnosis) -> DiagnosisJson {
        DiagnosisJson {
            diagnosis: out.diagnosis.clone(),
            residual_tests: ResidualTestsJson {
                baseline: out.baseline_tests.clone(),
                extended: out.extended_tests.clone(),
            },
            trials: out.trials.clone(),
        }
    }
}

/// A progress bar on stderr, hidden under `--json`.
pub(crate) fn progress(common: &Common, n: usize) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(n as u64);
    if common.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}

/// The race the flags describe, validated once.
#[derive(Debug, Clone)]
pub struct RaceSpec {
    pub track: std::path::PathBuf,
    pub laps: u32,
    /// The strategy flags' rule, or the plan of `--strategy-file`.
    pub strategy: Plan,
    pub dt_s: f64,
    /// An electric car's throttle while driving, 0–1.
    pub throttle: f64,
    /// The strategy file that named the track, where no `--track` did (its
    /// errors then name the file too).
    pub track_named_by: Option<std::path::PathBuf>,
}

impl TryFrom<&RaceArgs> for RaceSpec {
    type Error = anyhow::Error;
    fn try_from(a: &RaceArgs) -> Result<RaceSpec> {
        let (on_kmh, off_kmh) = (a.on_kmh, a.off_kmh);
        let strategy = match a.strategy {
            StrategyKind::Band => Strategy::Band { on_kmh, off_kmh },
            StrategyKind::Finish => Strategy::Finish {
                on_kmh,
                off_kmh,
                finish_m: a.finish_m,
            },
            StrategyKind::Corner => Strategy::Corner { on_kmh, off_kmh },
        };
        strategy.validate().map_err(anyhow::Error::msg)?;
        let file = match &a.strategy_file {
            Some(path) => Some((
                path,
                crate::io::strategy_file::read_plan_file(path).map_err(anyhow::Error::msg)?,
            )),
            None => None,
        };
        let (track, laps) = race_of_plan_file(a, file.as_ref());
        let track_named_by = match (&a.track, &file) {
            (None, Some((path, f))) if f.track.is_some() => Some(path.to_path_buf()),
            _ => None,
        };
        if laps == 0 {
            bail!("--laps 0: a race needs at least one lap");
        }
        if !(a.dt > 0.0 && a.dt <= 2.0) {
            bail!("--dt {}: expected a step between 0 and 2 s", a.dt);
        }
        let (strategy, file_throttle) = match file {
            Some((_, f)) => (f.plan, f.throttle_pct),
            None => (Plan::Rule(strategy), None),
        };
        Ok(RaceSpec {
            track,
            laps,
            strategy,
            dt_s: a.dt,
            // The flag, else the plan's own, else full.
            throttle: a.throttle.or(file_throttle).unwrap_or(100.0) / 100.0,
            track_named_by,
        })
    }
}

/// The track and laps of a race: the flags', else the strategy file's (the
/// race its plan was found for), else Lausitz and 7. A flag that races a plan
/// on another track or over other laps than it was found for is said on stderr.
fn race_of_plan_file(
    a: &RaceArgs,
    file: Option<&(&std::path::PathBuf, crate::io::strategy_file::PlanFile)>,
) -> (std::path::PathBuf, u32) {
    let recorded = file.map(|(path, f)| (path, f.track.clone(), f.laps));
    if let Some((path, track, laps)) = &recorded {
        let path = display(path);
        if let (Some(given), Some(found)) = (&a.track, track) {
            if !same_track(given, Path::new(found)) {
                eprintln!(
                    "warning: {path} was found on `{found}`; racing it on `{}` as --track says",
                    display(given)
                );
            }
        }
        if let (Some(given), Some(found)) = (a.laps, laps) {
            if given != *found {
                eprintln!(
                    "warning: {path} was found for {found} laps; racing {given} as --laps says"
                );
            }
        }
    }
    let (file_track, file_laps) = match recorded {
        Some((_, track, laps)) => (track.map(std::path::PathBuf::from), laps),
        None => (None, None),
    };
    let track = a
        .track
        .clone()
        .or(file_track)
        .unwrap_or_else(|| crate::cli::DEFAULT_TRACK.into());
    let laps = a.laps.or(file_laps).unwrap_or(crate::cli::DEFAULT_LAPS);
    (track, laps)
}

/// Whether two track arguments name one track (the same file, or the same bundled name).
fn same_track(a: &Path, b: &Path) -> bool {
    match (crate::io::resolve_track(a), crate::io::resolve_track(b)) {
        (Ok(a), Ok(b)) => a == b || crate::sheet::is_same_file(&a, &b),
        _ => a == b,
    }
}

impl RaceSpec {
    /// The race's track, read; a track the strategy file named is blamed on that file too.
    pub(crate) fn read_track(&self) -> Result<Track> {
        crate::io::read_track(&self.track).map_err(|e| match &self.track_named_by {
            Some(plan) => anyhow::anyhow!(
                "the track `{}` that {} names: {e}",
                display(&self.track),
                display(plan)
            ),
            None => e.into(),
        })
    }

    /// The simulator's options for this race, with or without the history.
    pub(crate) fn options(&self, history: bool) -> RaceOptions {
        RaceOptions {
            laps: self.laps,
            dt_s: self.dt_s,
            history,
            throttle: Some(self.throttle),
            ..Default::default()
        }
    }
}

/// A schedule's own throttles held to the car as strictly as `--throttle` is
/// (an engine car runs at full load only).
pub(crate) fn plan_throttles_fit(car: &Car, plan: &Plan) -> Result<(), String> {
    if let Plan::Schedule(sch) = plan {
        for u in sch.throttle_pct.iter().flatten() {
            car.clone()
                .with_throttle(u / 100.0)
                .map_err(|e| format!("the schedule's {e}"))?;
        }
    }
    Ok(())
}

/// The most integration steps one command may take (issue 31 item 2): about
/// two minutes of one core here (a step costs about 0.7 µs), so that no
/// product of flags (`--laps 1000 --dt 0.001`, `--draws 100000 --laps 1000`)
/// runs for hours unasked.
pub(crate) const STEP_BUDGET: f64 = 2e8;

/// Refuse, before any work, a command whose `races` races of `laps` laps at
/// step `dt_s` would take more than [`STEP_BUDGET`] steps (each race counted
/// at the rules' least mean speed, at least 20 km/h), with the figure.
pub(crate) fn refuse_over_budget(
    what: &str,
    track: &Track,
    laps: u32,
    dt_s: f64,
    races: usize,
) -> Result<()> {
    let steps = crate::sim::race::RaceResult::time_bound_s(track, laps) / dt_s * races as f64;
    if steps > STEP_BUDGET {
        bail!(
            "{what}: about {steps:.1e} integration steps ({races} race(s) of {laps} laps of {:.0} m at --dt {dt_s} s); one command may take {STEP_BUDGET:.0e} (a few minutes): ask for fewer laps or draws, or a larger --dt",
            track.lap_m
        );
    }
    Ok(())
}

/// The sheet, the car built from it and a track, loaded once.
pub struct Loaded {
    pub sheet: Sheet,
    pub car: Car,
    pub track: Track,
}

impl Loaded {
    /// Read the sheet of `--data`, build its car, read `track`.
    pub fn new(common: &Common, track: &Path) -> Result<Loaded> {
        Loaded::reading(common, || Ok(crate::io::read_track(track)?))
    }

    /// The sheet and its car, then the track `read_track` reads (the sheet's
    /// faults are said first).
    fn reading(common: &Common, read_track: impl FnOnce() -> Result<Track>) -> Result<Loaded> {
        let sheet = Sheet::read(&common.data)?;
        let car = crate::sim::check::checked_car(&sheet, &display(&common.data))
            .map_err(anyhow::Error::msg)?;
        let track = read_track()?;
        Ok(Loaded { sheet, car, track })
    }

    /// As [`Loaded::new`] for the race `spec` describes: its track, and its
    /// throttle refused for an engine car.
    pub fn for_race(common: &Common, spec: &RaceSpec) -> Result<Loaded> {
        let l = Loaded::reading(common, || spec.read_track())?;
        l.car
            .clone()
            .with_throttle(spec.throttle)
            .map_err(|e| anyhow::anyhow!("{}: {e}", display(&common.data)))?;
        plan_throttles_fit(&l.car, &spec.strategy)
            .map_err(|e| anyhow::anyhow!("{}: {e}", display(&common.data)))?;
        Ok(l)
    }
}

/// An engine sheet against a log with the battery's power: say which car the log is.
/// A `--columns` list names only run-log columns here: an electric
/// logger's (`current_ma`, `clock_ms`, …) are refused with that reason.
pub(crate) fn refuse_electric_log(
    common: &Common,
    log: &Path,
    columns: Option<&[String]>,
) -> Result<()> {
    if let Some(c) = columns {
        crate::gpslog::engine_log_columns(c).map_err(anyhow::Error::msg)?;
    }
    let text = crate::io::read_text(log)?;
    let header = text
        .lines()
        .find(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .unwrap_or("");
    let named = |n: &str| match columns {
        Some(c) => c.iter().any(|x| x == n),
        None => header.split(',').any(|c| c.trim() == n),
    };
    if named("power_w") {
        anyhow::bail!(
            "{}: the log has `power_w` (and a throttle): it looks like an electric car's, but {} describes an engine car (`\"powertrain\": \"electric\"` for an electric one)",
            display(log),
            display(&common.data)
        );
    }
    Ok(())
}

//! `vera-rig optimize`: strategy search — a parallel grid over band and
//! finish strategies, or dynamic programming of the on/off control — with
//! the report's strategies beside it and each one's robustness to the driver.

use super::context::{display, progress, Loaded};
use super::Output;
use crate::cli::Common;
use crate::io::strategy_file::StrategyFile;
use crate::optimize::dp::{self, Burn, DpOptions, DpResult};
use crate::optimize::{self as opt, CompareRow, Evaluated, GridResult, Robustness};
use crate::render::plot::Figure;
use crate::render::text::{self, strategy_label};
use crate::sim::race::{Car, Plan, RaceOptions, RaceResult};
use crate::sim::track::Track;
use anyhow::{bail, Result};
use serde::Serialize;
use std::path::PathBuf;

/// The search the flags describe.
#[derive(Debug, Clone)]
pub struct OptimizeSpec {
    pub dp: bool,
    pub track: PathBuf,
    pub laps: u32,
    pub margin_kmh: f64,
    pub step_kmh: f64,
    /// A plan to race beside the search's (robustness).
    pub strategy_file: Option<PathBuf>,
    /// The DP's shortest burn, m.
    pub min_burn_m: f64,
    /// The DP drives the same burn positions every lap after the first.
    pub lap_invariant: bool,
    /// An electric car's throttle while it drives, 0–1 (1 for an engine car).
    pub throttle: f64,
}

impl OptimizeSpec {
    fn validate(&self) -> Result<()> {
        let (step, margin) = (self.step_kmh, self.margin_kmh);
        if !(step > 0.0 && step <= 5.0) {
            bail!("--step-kmh {step}: expected a step between 0 and 5 km/h");
        }
        if !(0.0..=10.0).contains(&margin) {
            bail!("--margin-kmh {margin}: expected a margin between 0 and 10 km/h");
        }
        if !self.dp && (self.lap_invariant || self.min_burn_m > 0.0) {
            bail!("--lap-invariant and --min-burn-m shape the DP's schedule: add --method dp");
        }
        Ok(())
    }
}

/// The burn map as a strategy.
#[derive(Debug, Clone, Serialize)]
pub struct BurnMapStrategy {
    pub kind: &'static str,
    pub burns: Vec<Burn>,
    pub lambda_l_per_s: f64,
}

/// The DP's best, raced in the full simulator.
#[derive(Debug, Clone, Serialize)]
pub struct DpBest {
    pub km_per_l: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<f64>,
    pub mean_speed_kmh: f64,
    pub valid: bool,
    pub admissible: bool,
    pub strategy: BurnMapStrategy,
    pub reduced_km_per_l: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reduced_km_per_kwh: Option<f64>,
    pub gain_over_best_grid: Option<f64>,
    /// With `--lap-invariant`: the lap driven on every lap after the first.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lap_pattern: Option<dp::LapPattern>,
}

/// The best strategy: the DP's burn map, or the grid's best.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Best {
    Dp(DpBest),
    Grid(Option<Evaluated>),
}

/// `optimize --json`.
#[derive(Debug, Serialize)]
pub struct OptimizeResult {
    pub command: &'static str,
    pub method: &'static str,
    pub track: String,
    pub laps: u32,
    pub evaluated: usize,
    pub seconds: f64,
    pub margin_kmh: f64,
    pub best: Best,
    pub grid_best: Option<Evaluated>,
    pub ranking: Vec<Evaluated>,
    pub compare: Vec<CompareRow>,
    pub robustness: Vec<Robustness>,
    pub recommendation: Option<Robustness>,
}

/// The DP's schedule raced with history, and its burns.
struct DpRun {
    result: DpResult,
    burns: Vec<Burn>,
    race: RaceResult,
}

fn history(laps: u32) -> RaceOptions {
    RaceOptions {
        laps,
        history: true,
        ..Default::default()
    }
}

/// Search strategies as `spec` says, on the sheet's car.
pub fn run(common: &Common, spec: &OptimizeSpec) -> Result<Output> {
    let Loaded { car, track, .. } = Loaded::new(common, &spec.track)?;
    let grid_races = opt::Grid {
        step_kmh: grid_step_kmh(spec),
        ..Default::default()
    }
    .strategies()
    .len();
    super::context::refuse_over_budget("optimize", &track, spec.laps, 0.5, grid_races)?;
    let car = car
        .with_throttle(spec.throttle)
        .map_err(|e| anyhow::anyhow!("{}: {e}", display(&common.data)))?;
    run_with(common, spec, &car, &track)
}

/// The search for a car already built (`report` builds it from the merged
/// sheet); `common.data` only names the sheet in messages.
pub fn run_with(common: &Common, spec: &OptimizeSpec, car: &Car, track: &Track) -> Result<Output> {
    spec.validate()?;
    let t0 = std::time::Instant::now();
    let mut g = grid(common, car, track, spec);
    let mut dpr = match spec.dp {
        true => Some(dynamic_programming(common, car, track, spec)?),
        false => None,
    };
    if common.no_timings {
        g.seconds = f64::NAN;
        if let Some(d) = dpr.as_mut() {
            d.result.seconds = f64::NAN;
        }
    }
    let mut rows = opt::compare(car, track, spec.laps, spec.margin_kmh, g.best.as_ref());
    if let Some(d) = &dpr {
        rows.push(("dp: optimal on/off schedule".into(), d.result.full.clone()));
    }
    let given = match &spec.strategy_file {
        Some(path) => Some(crate::io::strategy_file::read(path).map_err(anyhow::Error::msg)?),
        None => None,
    };
    let mut rob = robustness(car, track, spec.laps, &g, dpr.as_ref());
    if let Some(plan) = &given {
        let label = format!("file: {}", text::plan_label(plan));
        rob.push(opt::robustness(car, track, spec.laps, &label, plan));
    }
    let rec = opt::recommend(&rob).cloned();
    let mut text = text::optimize(&g, &rows);
    // With the DP, its burn map is the driver card: the grid's comparison gets none.
    if let (Some(b), None) = (&g.best, &dpr) {
        text.push_str(&text::driver_card(
            &b.strategy,
            car.electric().map(|e| e.throttle),
        ));
    }
    text.push_str(&text::robustness(&rob, rec.as_ref()));
    if let Some(d) = &dpr {
        text.push_str(&text::burn_map(
            &d.result,
            &d.burns,
            g.best.as_ref(),
            track.lap_m,
        ));
    }
    let mut figures = vec![(
        "optimize-grid.svg".to_string(),
        Figure::OptimizeGrid {
            bands: g.bands.clone(),
            best: g.best.clone(),
        },
    )];
    if let (Some(d), Some(gb)) = (&dpr, &g.best) {
        let band = car.race(track, &gb.strategy, &history(spec.laps));
        let dp_speed = Figure::DpSpeed {
            dp: d.race.clone(),
            band,
            band_label: strategy_label(&gb.strategy),
        };
        figures.push(("optimize-dp-speed.svg".into(), dp_speed));
        figures.push((
            "optimize-dp-map.svg".into(),
            Figure::RaceMap {
                track: track.clone(),
                race: d.race.clone(),
                title: format!("The DP's burn map on {}", track.name),
            },
        ));
    }
    let best = match &dpr {
        Some(d) => Best::Dp(dp_best(d, g.best.as_ref())),
        None => Best::Grid(g.best.clone()),
    };
    let result = OptimizeResult {
        command: "optimize",
        method: if spec.dp { "dp" } else { "grid" },
        track: display(&spec.track),
        laps: spec.laps,
        evaluated: g.evaluated + dpr.as_ref().map(|d| d.result.evaluated).unwrap_or(0),
        seconds: t0.elapsed().as_secs_f64(),
        margin_kmh: spec.margin_kmh,
        best,
        grid_best: g.best.clone(),
        ranking: g.ranking.iter().take(20).cloned().collect(),
        compare: opt::compare_rows(&rows),
        robustness: rob,
        recommendation: rec,
    };
    let throttle_pct = car.electric().map(|e| e.throttle * 100.0);
    let mut file = strategy_file(spec, g.best.as_ref(), dpr.as_ref(), throttle_pct);
    if let Some(kept) = finer_grid_entry(common, &file) {
        text.push_str(&format!(
            "  strategy.json keeps the grid entry of the earlier {} km/h grid run ({}); the DP's own {} km/h comparison grid does not replace it
",
            kept.1,
            strategy_label(&kept.0),
            file.grid_step_kmh.unwrap_or(f64::NAN)
        ));
        file.grid = Some(kept.0);
        file.grid_step_kmh = Some(kept.1);
    }
    let mut out = Output::new(&result, text)?.with_figures(figures);
    out.files.push((
        "strategy.json".into(),
        serde_json::to_string_pretty(&file)? + "\n",
    ));
    Ok(out)
}

/// With the DP, the grid entry of an earlier, finer grid run of the same race
/// in `<reports>/strategy.json` (its strategy and step): the DP's coarse
/// comparison grid does not overwrite it (issue 30 item 7).
fn finer_grid_entry(
    common: &Common,
    new: &StrategyFile,
) -> Option<(crate::sim::race::Strategy, f64)> {
    if new.use_ != "dp" {
        return None;
    }
    let path = common.reports.join("strategy.json");
    let text = std::fs::read_to_string(path).ok()?;
    let old: StrategyFile = serde_json::from_str(&text).ok()?;
    let same_race =
        old.track == new.track && old.laps == new.laps && old.throttle_pct == new.throttle_pct;
    let (grid, step) = (old.grid?, old.grid_step_kmh?);
    (same_race && grid.validate().is_ok() && step < new.grid_step_kmh?).then_some((grid, step))
}

/// What `--strategy-file` reads back: the grid's best, the DP's burn map,
/// and which one to follow (the DP's when it ran).
fn strategy_file(
    spec: &OptimizeSpec,
    grid_best: Option<&Evaluated>,
    dpr: Option<&DpRun>,
    throttle_pct: Option<f64>,
) -> StrategyFile {
    StrategyFile {
        schema: 1,
        command: "optimize".into(),
        track: display(&spec.track),
        laps: spec.laps,
        use_: if dpr.is_some() { "dp" } else { "grid" }.into(),
        grid: grid_best.map(|e| e.strategy),
        grid_step_kmh: grid_best.map(|_| grid_step_kmh(spec)),
        dp: dpr.map(|d| d.result.plan()),
        throttle_pct,
    }
}

/// The grid's step: `--step-kmh`, or (with dp) at least 1 km/h for the comparison.
fn grid_step_kmh(spec: &OptimizeSpec) -> f64 {
    if spec.dp {
        spec.step_kmh.max(1.0)
    } else {
        spec.step_kmh
    }
}

/// The grid: the method itself, or (with dp) the 1 km/h comparison.
fn grid(common: &Common, car: &Car, track: &Track, spec: &OptimizeSpec) -> GridResult {
    let grid = opt::Grid {
        step_kmh: grid_step_kmh(spec),
        ..Default::default()
    };
    let bar = progress(common, grid.strategies().len());
    let tick = || bar.inc(1);
    let g = opt::grid(car, track, &grid, spec.laps, spec.margin_kmh, &tick);
    bar.finish_and_clear();
    g
}

fn dynamic_programming(
    common: &Common,
    car: &Car,
    track: &Track,
    spec: &OptimizeSpec,
) -> Result<DpRun> {
    // An electric car's DP chooses off, its own throttle and a second level:
    // full, or half when its own is full.
    let second_throttle = car
        .electric()
        .map(|e| if e.throttle < 1.0 { 1.0 } else { 0.5 });
    let opts = DpOptions {
        laps: spec.laps,
        margin_kmh: spec.margin_kmh,
        min_burn_m: spec.min_burn_m,
        lap_invariant: spec.lap_invariant,
        second_throttle,
        ..Default::default()
    };
    let result = dp::optimize(car, track, &opts)
        .map_err(|e| anyhow::anyhow!("{}: {e}", display(&common.data)))?;
    let race = car.race_plan(track, &result.plan(), &history(spec.laps));
    let burns = dp::burn_map(
        &result.schedule,
        result.throttle_pct.as_deref(),
        track,
        &race,
    );
    Ok(DpRun {
        result,
        burns,
        race,
    })
}

/// The report's strategies, the grid's five best and the DP's schedule, each
/// raced late and misread.
fn robustness(
    car: &Car,
    track: &Track,
    laps: u32,
    g: &GridResult,
    dpr: Option<&DpRun>,
) -> Vec<Robustness> {
    let mut rob: Vec<Robustness> = opt::REPORT_STRATEGIES
        .iter()
        .map(|(l, s)| opt::robustness(car, track, laps, l, &Plan::Rule(*s)))
        .collect();
    for e in g.ranking.iter().take(5) {
        let label = format!("grid: {}", strategy_label(&e.strategy));
        rob.push(opt::robustness(
            car,
            track,
            laps,
            &label,
            &Plan::Rule(e.strategy),
        ));
    }
    if let Some(d) = dpr {
        let plan = d.result.plan();
        rob.push(opt::robustness(
            car,
            track,
            laps,
            "dp: optimal schedule",
            &plan,
        ));
    }
    rob
}

fn dp_best(d: &DpRun, grid_best: Option<&Evaluated>) -> DpBest {
    let full = &d.result.full;
    DpBest {
        km_per_l: full.km_per_l,
        km_per_kwh: full.km_per_kwh,
        mean_speed_kmh: full.mean_speed_kmh,
        valid: full.valid,
        admissible: full.admissible,
        strategy: BurnMapStrategy {
            kind: "burn-map",
            burns: d.burns.clone(),
            lambda_l_per_s: d.result.lambda,
        },
        reduced_km_per_l: d.result.reduced_km_per_l,
        reduced_km_per_kwh: d.result.reduced_km_per_kwh,
        gain_over_best_grid: grid_best.map(|b| full.economy / b.economy - 1.0),
        lap_pattern: d.result.lap_pattern.clone(),
    }
}

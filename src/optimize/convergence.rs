//! The step-size study of the race integrator (issue 12): every strategy of
//! a grid at one step against a converged reference, with the knife-edge
//! strategies (whose converged answer a 0.001 km/h change of the band moves
//! by more than the tolerance) counted apart, since no step can be judged by them.

use super::{band_sensitivity, Grid};
use crate::sim::race::{Car, RaceOptions, RaceResult, Strategy};
use crate::sim::track::Track;
use rayon::prelude::*;

/// The targets of issue 12: 0.01 % at the 99th percentile, 0.1 % at most.
pub const P99_TOLERANCE: f64 = 1e-4;
pub const MAX_TOLERANCE: f64 = 1e-3;
/// The band change that tells a knife edge, km/h (far below a driver's reading).
pub const KNIFE_EDGE_DELTA_KMH: f64 = 1e-3;
/// A strategy is admissible with a margin: mean speed at least this, km/h.
const ADMISSIBLE_KMH: f64 = 30.3;

/// One step size against the reference.
#[derive(Debug, Clone)]
pub struct StepStudy {
    pub dt_s: f64,
    /// The coasting step as a multiple of `dt_s`.
    pub coast_step_factor: f64,
    /// 99th percentile and largest relative economy error (km/L, an
    /// electric car's km/kWh) of the races that finish, the knife edges
    /// left out of the largest.
    pub p99: f64,
    pub max: f64,
    /// Strategies over [`MAX_TOLERANCE`] that are not knife edges.
    pub over: usize,
    /// (strategy, its error, its band sensitivity at the reference step).
    pub knife_edges: Vec<(Strategy, f64, f64)>,
    /// Strategies whose admissibility differs from the reference's.
    pub flips: usize,
    /// Races per second of the sweep at this step.
    pub races_per_s: f64,
    /// The ten strategies with the largest errors, largest first (knife edges included).
    pub worst: Vec<(Strategy, f64)>,
    /// Strategies whose reference race does not finish (judged by `flips` only).
    pub stalled: usize,
}

/// The grid raced at the reference step (the same step coasting).
pub fn reference(car: &Car, track: &Track, grid: &Grid, dt_s: f64) -> Vec<(Strategy, RaceResult)> {
    grid.race_all(car, track, &at(dt_s), &|| {})
}

/// The options of a reference race: `dt_s` throughout, coasting too, and
/// the clutch's take-up in ten steps (none longer than `dt_s`).
pub fn at(dt_s: f64) -> RaceOptions {
    RaceOptions {
        dt_s,
        coast_step_factor: 1.0,
        take_up_steps: 10,
        electric_drive_step_factor: 1.0,
        ..RaceOptions::default()
    }
}

fn admissible(r: &RaceResult) -> bool {
    r.valid && r.mean_speed_kmh >= ADMISSIBLE_KMH
}

/// The grid raced with `opts` (its steps) against `reference` (raced at
/// `reference_dt_s`). The economy is judged over the strategies whose
/// reference race finishes: a race that stalls (a finish-line coast that
/// rolls to rest short of the line) has no economy to be judged by, only
/// its admissibility (counted in `flips`). Its figure would measure the
/// stall rule instead: the race ends after 10 s at rest, counted in whole
/// steps, and an electric car's idle draw runs on through them (with 3 s
/// coasting steps the electric template's stalled finish variants differ by
/// 0.01 % from the reference for that alone).
pub fn study(
    car: &Car,
    track: &Track,
    grid: &Grid,
    opts: &RaceOptions,
    reference: &[(Strategy, RaceResult)],
    reference_dt_s: f64,
) -> StepStudy {
    let t0 = std::time::Instant::now();
    let races = grid.race_all(car, track, opts, &|| {});
    let races_per_s = races.len() as f64 / t0.elapsed().as_secs_f64();
    let laps = opts.laps;
    let judged: Vec<(Strategy, f64)> = races
        .iter()
        .zip(reference)
        .filter(|(_, (_, b))| b.finished(track, laps))
        .map(|((s, a), (_, b))| (*s, (a.economy() / b.economy() - 1.0).abs()))
        .collect();
    let stalled = races.len() - judged.len();
    let flips = races
        .iter()
        .zip(reference)
        .filter(|((_, a), (_, b))| admissible(a) != admissible(b))
        .count();
    let mut sorted: Vec<f64> = judged.iter().map(|j| j.1).collect();
    sorted.sort_by(f64::total_cmp);
    let p99 = sorted.get(sorted.len() * 99 / 100).copied().unwrap_or(0.0);
    // Only the outliers are examined for knife edges (four reference races each).
    let outliers: Vec<(Strategy, f64, f64)> = judged
        .par_iter()
        .filter(|(_, e)| *e > MAX_TOLERANCE)
        .map(|(s, e)| {
            let sens = band_sensitivity(car, track, s, &at(reference_dt_s), KNIFE_EDGE_DELTA_KMH);
            (*s, *e, sens)
        })
        .collect();
    let (knife_edges, real): (Vec<_>, Vec<_>) =
        outliers.into_iter().partition(|o| o.2 > MAX_TOLERANCE);
    let max = judged
        .iter()
        .filter(|(s, _)| !knife_edges.iter().any(|k| k.0 == *s))
        .map(|(_, e)| *e)
        .fold(0.0, f64::max);
    let mut worst = judged;
    worst.sort_by(|a, b| b.1.total_cmp(&a.1));
    worst.truncate(10);
    StepStudy {
        worst,
        stalled,
        dt_s: opts.dt_s,
        coast_step_factor: opts.coast_step_factor,
        p99,
        max,
        over: real.len(),
        knife_edges,
        flips,
        races_per_s,
    }
}

//! Strategy optimization beyond the report's fifteen hand-picked runs.
//!
//! `grid`: every band (on, off) on a 0.5 km/h grid and every finish-line
//! distance of the `finish` strategy, each race simulated in full, in
//! parallel (rayon). A run counts only when its mean speed is at least
//! 30 km/h plus the safety margin; the best is the one with the most km/L.

pub mod convergence;
pub mod dp;

use crate::sim::race::{Car, Plan, RaceOptions, RaceResult, Strategy};
use crate::sim::track::Track;
use rayon::prelude::*;
use serde::Serialize;

/// The grid to sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Grid {
    pub on_kmh: (f64, f64),
    pub off_kmh: (f64, f64),
    pub step_kmh: f64,
    /// Smallest band width off − on, km/h.
    pub min_band_kmh: f64,
    /// Finish-line distances for the `finish` strategy, m (0 = the plain band).
    pub finish_m: Vec<f64>,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            on_kmh: (20.0, 30.0),
            off_kmh: (28.0, 42.0),
            step_kmh: 0.5,
            min_band_kmh: 4.0,
            finish_m: vec![0.0, 250.0, 500.0, 750.0, 1000.0, 1500.0],
        }
    }
}

impl Grid {
    /// Every strategy of the grid raced (in parallel), in the order of
    /// [`Grid::strategies`]. Each band is raced once; its finish-distance
    /// variants resume from the band's state where they first differ
    /// (bit-identical to racing each alone, issue 12). `progress` is told
    /// after each race.
    pub fn race_all(
        &self,
        car: &Car,
        track: &Track,
        opts: &RaceOptions,
        progress: &(dyn Fn() + Sync),
    ) -> Vec<(Strategy, RaceResult)> {
        let per_band = self.finish_m.len().max(1);
        self.strategies()
            .par_chunks(per_band)
            .flat_map_iter(|band| {
                let races = car.race_finish_variants(track, band[0].band(), &self.finish_m, opts);
                races.iter().for_each(|_| progress());
                band.iter().copied().zip(races).collect::<Vec<_>>()
            })
            .collect()
    }

    /// Every strategy of the grid: bands at least `min_band_kmh` wide, each with every finish distance.
    pub fn strategies(&self) -> Vec<Strategy> {
        let mut out = Vec::new();
        let steps = |(a, b): (f64, f64)| ((b - a) / self.step_kmh).round() as usize;
        for i in 0..=steps(self.on_kmh) {
            let on = self.on_kmh.0 + i as f64 * self.step_kmh;
            for j in 0..=steps(self.off_kmh) {
                let off = self.off_kmh.0 + j as f64 * self.step_kmh;
                if off - on < self.min_band_kmh - 1e-9 {
                    continue;
                }
                for &f in &self.finish_m {
                    out.push(if f == 0.0 {
                        Strategy::Band {
                            on_kmh: on,
                            off_kmh: off,
                        }
                    } else {
                        Strategy::Finish {
                            on_kmh: on,
                            off_kmh: off,
                            finish_m: f,
                        }
                    });
                }
            }
        }
        out
    }
}

/// How far a strategy's converged km/L moves when its band moves by
/// `delta_kmh` (on and off speed each up and down: four races): the largest
/// relative change. Where it exceeds the integrator's tolerance the strategy
/// is a *knife edge* (the engine's equilibrium speed within a hair of the
/// off speed, a last burn that a millimetre decides): its answer is not
/// defined to that tolerance by a band a driver could ever hold, so no step
/// size can be judged by it.
pub fn band_sensitivity(
    car: &Car,
    track: &Track,
    strategy: &Strategy,
    opts: &RaceOptions,
    delta_kmh: f64,
) -> f64 {
    let base = car.race(track, strategy, opts).economy();
    let shifts = [
        (delta_kmh, 0.0),
        (-delta_kmh, 0.0),
        (0.0, delta_kmh),
        (0.0, -delta_kmh),
    ];
    shifts
        .iter()
        .map(|&(d_on, d_off)| {
            let shifted = strategy.with_band_shift(d_on, d_off);
            (car.race(track, &shifted, opts).economy() / base - 1.0).abs()
        })
        .fold(0.0, f64::max)
}

/// One evaluated strategy.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluated {
    pub strategy: Strategy,
    /// km/L (null for an electric car).
    pub km_per_l: f64,
    /// An electric car's km/kWh.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<f64>,
    /// What the search ranks by: km/kWh for an electric car, km/L otherwise.
    #[serde(skip)]
    pub economy: f64,
    pub mean_speed_kmh: f64,
    pub valid: bool,
    /// Valid with the margin: mean speed ≥ 30 km/h + margin.
    pub admissible: bool,
}

impl Evaluated {
    /// The unit of `economy`.
    pub fn unit(&self) -> &'static str {
        crate::sim::race::economy_unit(self.km_per_kwh.is_some())
    }
}

#[derive(Debug, Clone, Serialize)]
/// What the grid sweep found.
pub struct GridResult {
    pub evaluated: usize,
    pub seconds: f64,
    pub margin_kmh: f64,
    /// The event's least mean speed, km/h (the track's rule).
    pub min_mean_kmh: f64,
    pub best: Option<Evaluated>,
    /// Admissible runs, best first.
    pub ranking: Vec<Evaluated>,
    /// Every run of the grid (bands and each finish distance), for the (on, off) plot.
    #[serde(skip)]
    pub bands: Vec<Evaluated>,
}

fn evaluate(car: &Car, track: &Track, s: &Strategy, laps: u32, margin: f64) -> Evaluated {
    let opts = RaceOptions {
        laps,
        ..RaceOptions::default()
    };
    evaluated(s, &car.race(track, s, &opts), margin)
}

/// A race's result as the sweep ranks it.
fn evaluated(s: &Strategy, r: &RaceResult, margin: f64) -> Evaluated {
    Evaluated {
        strategy: *s,
        km_per_l: r.km_per_l,
        km_per_kwh: r.km_per_kwh,
        economy: r.economy(),
        mean_speed_kmh: r.mean_speed_kmh,
        valid: r.valid,
        admissible: r.valid && r.mean_speed_kmh >= r.min_mean_kmh + margin,
    }
}

/// Sweep the grid. `progress` is told after each race.
pub fn grid(
    car: &Car,
    track: &Track,
    grid: &Grid,
    laps: u32,
    margin_kmh: f64,
    progress: &(dyn Fn() + Sync),
) -> GridResult {
    let t0 = std::time::Instant::now();
    let opts = RaceOptions {
        laps,
        ..RaceOptions::default()
    };
    let all: Vec<Evaluated> = grid
        .race_all(car, track, &opts, progress)
        .iter()
        .map(|(s, r)| evaluated(s, r, margin_kmh))
        .collect();
    let mut ranking: Vec<Evaluated> = all.iter().filter(|e| e.admissible).cloned().collect();
    ranking.sort_by(|a, b| b.economy.total_cmp(&a.economy));
    GridResult {
        min_mean_kmh: track.min_mean_kmh,
        evaluated: all.len(),
        seconds: t0.elapsed().as_secs_f64(),
        margin_kmh,
        best: ranking.first().cloned(),
        bands: all,
        ranking,
    }
}

/// The report's best strategies (section D.4), for the comparison table.
pub const REPORT_STRATEGIES: [(&str, Strategy); 4] = [
    (
        "report: band 26–36 (recommended)",
        Strategy::Band {
            on_kmh: 26.0,
            off_kmh: 36.0,
        },
    ),
    (
        "report: band 25–36 (best strategy 0)",
        Strategy::Band {
            on_kmh: 25.0,
            off_kmh: 36.0,
        },
    ),
    (
        "report: finish 26–36, 500 m",
        Strategy::Finish {
            on_kmh: 26.0,
            off_kmh: 36.0,
            finish_m: 500.0,
        },
    ),
    (
        "report: finish 25–36, 500 m",
        Strategy::Finish {
            on_kmh: 25.0,
            off_kmh: 36.0,
            finish_m: 500.0,
        },
    ),
];

/// The comparison rows: (label, evaluated).
pub fn compare(
    car: &Car,
    track: &Track,
    laps: u32,
    margin: f64,
    best: Option<&Evaluated>,
) -> Vec<(String, Evaluated)> {
    let mut rows: Vec<(String, Evaluated)> = REPORT_STRATEGIES
        .iter()
        .map(|(l, s)| (l.to_string(), evaluate(car, track, s, laps, margin)))
        .collect();
    if let Some(b) = best {
        rows.push(("grid: best admissible".into(), b.clone()));
    }
    rows
}

/// A comparison row as `optimize --json` prints it: how far it is below the best admissible.
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    pub strategy: String,
    pub km_per_l: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<f64>,
    pub mean_speed_kmh: f64,
    pub valid: bool,
    pub admissible: bool,
    /// best admissible km/L over this row's, minus 1.
    pub gain_of_best: f64,
}

/// The comparison rows with the best admissible one's gain over each.
pub(crate) fn compare_rows(rows: &[(String, Evaluated)]) -> Vec<CompareRow> {
    let best = rows
        .iter()
        .filter(|r| r.1.admissible)
        .map(|r| r.1.economy)
        .fold(0.0, f64::max);
    rows.iter()
        .map(|(label, e)| CompareRow {
            strategy: label.clone(),
            km_per_l: e.km_per_l,
            km_per_kwh: e.km_per_kwh,
            mean_speed_kmh: e.mean_speed_kmh,
            valid: e.valid,
            admissible: e.admissible,
            gain_of_best: best / e.economy - 1.0,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_respects_the_minimum_band() {
        let g = Grid {
            on_kmh: (24.0, 25.0),
            off_kmh: (28.0, 30.0),
            step_kmh: 1.0,
            min_band_kmh: 4.0,
            finish_m: vec![0.0],
        };
        let s = g.strategies();
        // on 24: off 28, 29, 30; on 25: off 29, 30.
        assert_eq!(s.len(), 5);
        assert!(s.iter().all(|s| s.band().1 - s.band().0 >= 4.0));
    }
}

/// What a strategy is worth when the driver is not perfect.
#[derive(Debug, Clone, Serialize)]
pub struct Robustness {
    pub label: String,
    pub km_per_l: f64,
    pub mean_speed_kmh: f64,
    /// The worst of: 0.5 s late with the speed read 1 km/h high, and with it read 1 km/h low.
    pub worst_km_per_l: f64,
    /// An electric car's km/kWh, nominal and worst.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub worst_km_per_kwh: Option<f64>,
    /// The economy (km/kWh or km/L), nominal and worst, as ranked.
    #[serde(skip)]
    pub economy: f64,
    #[serde(skip)]
    pub worst_economy: f64,
    pub worst_mean_speed_kmh: f64,
    /// (nominal − worst)/nominal; none where the plan covers nothing
    /// nominally (nothing to lose: JSON null).
    pub loss: Option<f64>,
    /// Still valid (≥ 30 km/h mean) in the worst case.
    pub robust: bool,
}

/// Race `plan` nominally and with a driver 0.5 s late reading ±1 km/h off.
pub fn robustness(car: &Car, track: &Track, laps: u32, label: &str, plan: &Plan) -> Robustness {
    let run = |reaction_s: f64, bias: f64| {
        let o = RaceOptions {
            laps,
            reaction_s,
            speed_bias_kmh: bias,
            ..RaceOptions::default()
        };
        car.race_plan(track, plan, &o)
    };
    let nominal = run(0.0, 0.0);
    let cases = [run(0.5, 1.0), run(0.5, -1.0)];
    let worst = cases
        .iter()
        .min_by(|a, b| a.economy().total_cmp(&b.economy()))
        .expect("two cases");
    let worst_v = cases
        .iter()
        .map(|r| r.mean_speed_kmh)
        .fold(f64::INFINITY, f64::min);
    let (economy, worst_economy) = (nominal.economy(), worst.economy());
    Robustness {
        label: label.into(),
        km_per_l: nominal.km_per_l,
        mean_speed_kmh: nominal.mean_speed_kmh,
        worst_km_per_l: worst.km_per_l,
        km_per_kwh: nominal.km_per_kwh,
        worst_km_per_kwh: worst.km_per_kwh,
        economy,
        worst_economy,
        worst_mean_speed_kmh: worst_v,
        loss: (economy > 0.0).then(|| (economy - worst_economy) / economy),
        robust: cases.iter().all(|r| r.valid),
    }
}

/// The recommendation: the best worst-case km/L among the robust plans.
pub(crate) fn recommend(rows: &[Robustness]) -> Option<&Robustness> {
    rows.iter()
        .filter(|r| r.robust)
        .max_by(|a, b| a.worst_economy.total_cmp(&b.worst_economy))
}

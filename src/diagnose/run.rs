//! Diagnosis of a measured run (a race log) against the simulator.
//!
//! 1. **Align**: each lap's logged distance is scaled to the track's lap
//!    length (a wheel circumference 1 % off drifts the odometer); a complete
//!    lap more than 2 % off means the wrong track and is an error.
//! 2. **Fit every sample** by multiple shooting ([`super::shooting`]): arcs
//!    of about 20 s, each integrated by the simulator from its own start
//!    speed, with every engine start and stop a nuisance time inside its
//!    logged second; the residuals are the logged speeds minus the model's.
//! 3. **Candidates**, the contract's vocabulary, each a force in the
//!    simulator's own extensions: `speed-linear` f1·v on the rolling
//!    resistance, `constant-drag` F, `quadratic-drag` ½ρ·ΔCdA·v², `wind`
//!    (w from φ on the shell, through the track's heading), `grade` (m·g·s
//!    on a lap stretch, located by scanning 25 m bins over 50–400 m),
//!    `cornering` k·m·a_y²/g and `drivetrain` (the efficiency while the
//!    engine drives). A track without curve radii cannot show `cornering` or
//!    a heading-dependent `wind`: they are not tested, and the output says so.
//! 4. **Selection** by the engine the trace rigs use ([`crate::fit::f_test_p`],
//!    [`super::F_TEST_ALPHA`], AICc): the candidate lowers AICc, the nested
//!    F-test rejects the smaller model at p < 0.001 (divided by the number
//!    of stretches scanned, for `grade`), its interval excludes zero, and the
//!    laps left out one at a time are predicted better with it than without
//!    (a held-out test, fair to an effect seen only on part of a lap).
//!    Forward selection, refitting everything after each addition, then one
//!    backward check. Within the speed family (speed-linear, constant-drag,
//!    quadratic-drag) a member that the data cannot rule out beside the
//!    chosen one (adding the chosen one to it is not significant) makes the
//!    group `undecidable`; the chosen member — the one that lowers AICc most —
//!    carries the group's combined force in the extended model and is
//!    written with `form_undecidable`.
//! 5. **Gain**: the leave-one-lap-out prediction of the speeds, and a free
//!    replay of every lap from its logged start speed with the fitted switch
//!    times, with and without the found effects.

use super::shooting::{
    self, extended_car, least_squares, leave_one_lap_out, term_offsets, Linear, Problem, Samples,
    State, Term, BIN_M, C_BIN0, C_CONST, C_CORNER, C_DRIVE, C_QUAD, C_SPEED,
};
use super::F_TEST_ALPHA;
use crate::diagnose::{
    Detectable, Diagnosis, Effect, FitSummary, FoundEffect, Heldout, NoiseModel, Undecidable,
};
use crate::fit::{aicc, f_test_p, t_quantile, LEVEL};
use crate::io::measurements::RunLog;
use crate::sim::race::Car;
use crate::sim::track::Track;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// A hill's rise and its fall each cover 50–300 m (2–12 bins of 25 m).
const HILL_MIN_BINS: usize = 2;
const HILL_MAX_BINS: usize = 12;
/// Below this speed the standing start is left out of the fit, m/s.
const FIT_FROM_MPS: f64 = 3.0;
/// How far a logged distance may be off the true one at a lap change, m
/// (3σ of a GPS logger's 0.5 m jitter; an assumed value).
const CROSSING_SLACK_M: f64 = 1.5;
/// The least residual noise the tests assume, m/s (0.01 km/h): the
/// simulator's own numerical error at its default step (an engine-off
/// event overshoots by 0.002–0.04 km/h, issue 12) and a log's 4th decimal.
/// A noise-free log of the simulator is judged as if logged this finely.
const NOISE_FLOOR_MPS: f64 = 0.01 / 3.6;
/// A trial's note when it passes against the model selected so far.
const PASSES: &str = "passes against the model so far";
/// Below this lag-1 correlation the speed noise is taken as white.
const RHO_MIN: f64 = 0.05;
/// Gauss–Newton iterations at most per fit.
const MAX_ITER: usize = 8;

/// The lap alignment.
#[derive(Debug, Clone, Serialize)]
pub struct Alignment {
    pub laps: usize,
    /// The odometer scale's bounds from the logged lap changes (track m per logged m).
    pub scale_bounds: [f64; 2],
    /// Logged distance of each complete lap, m.
    pub lap_m_logged: Vec<f64>,
    /// Track lap length over logged lap length, per lap.
    pub scale: Vec<f64>,
    #[serde(skip)]
    pub x: Vec<f64>,
    #[serde(skip)]
    pub lap_of: Vec<usize>,
    #[serde(skip)]
    pub starts: Vec<usize>,
}

pub fn align(log: &RunLog, track: &Track) -> Result<Alignment, String> {
    let n = log.t_s.len();
    let d = &log.distance_m;
    let total = d[n - 1] - d[0];
    let starts: Vec<usize> =
        match &log.lap {
            Some(laps) => std::iter::once(0)
                .chain((1..n).filter(|&i| laps[i] != laps[i - 1]))
                .collect(),
            None => {
                let lm = total / (total / track.lap_m).round().max(1.0);
                std::iter::once(0)
                    .chain((1..n).filter(|&i| {
                        ((d[i] - d[0]) / lm).floor() > ((d[i - 1] - d[0]) / lm).floor()
                    }))
                    .collect()
            }
        };
    let complete: Vec<f64> = starts.windows(2).map(|w| d[w[1]] - d[w[0]]).collect();
    for (k, l) in complete.iter().enumerate() {
        let off = l / track.lap_m - 1.0;
        if off.abs() > 0.02 {
            return Err(format!(
                "lap {} is {:.0} m by the log, {:+.1} % from the track's {:.0} m (more than 2 %): is this the right track?",
                k + 1,
                l,
                off * 100.0,
                track.lap_m
            ));
        }
    }
    // One odometer scale c for the whole log (a wheel circumference is one
    // number): x_i = c·(d_i − d_0). Each logged lap change at sample i says
    // the crossing of K laps lies between samples i − 1 and i, so
    // c ∈ [K·L/(d_i − d_0), K·L/(d_{i−1} − d_0)); the intersection over all
    // crossings is narrow (a sample's distance over the race's), and c is
    // taken inside it closest to the speed integral ∫v dt / (d_n − d_0),
    // which alone fixes c when the log has no lap column.
    let by_speed = {
        let integral: f64 = (1..n)
            .map(|i| {
                0.5 * (log.speed_mps[i] + log.speed_mps[i - 1]) * (log.t_s[i] - log.t_s[i - 1])
            })
            .sum();
        if total > 0.0 {
            integral / total
        } else {
            1.0
        }
    };
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    if log.lap.is_some() {
        for (k, &i) in starts.iter().enumerate().skip(1) {
            let laps_done = k as f64 * track.lap_m;
            // A logged distance may be off by GPS jitter: the crossing is
            // allowed CROSSING_SLACK_M beyond the two samples around it.
            let (da, db) = (
                d[i - 1] - d[0] - CROSSING_SLACK_M,
                d[i] - d[0] + CROSSING_SLACK_M,
            );
            if db > 0.0 {
                lo = lo.max(laps_done / db);
            }
            if da > 0.0 {
                hi = hi.min(laps_done / da);
            }
        }
    }
    // Inconsistent crossings (a lap column that is not the track's): the speed integral.
    // Without lap changes the speed integral fixes c to about ±3e-4
    // (0.2 km/h noise over a race); the fit may move it within that.
    let (lo, hi) = if lo <= hi && hi.is_finite() {
        (lo, hi)
    } else {
        (by_speed * (1.0 - 3e-4), by_speed * (1.0 + 3e-4))
    };
    let c = by_speed.clamp(lo, hi);
    let scale: Vec<f64> = vec![c; starts.len()];
    let x: Vec<f64> = d.iter().map(|di| c * (di - d[0])).collect();
    let lap_of: Vec<usize> = x
        .iter()
        .map(|xi| {
            ((xi / track.lap_m).floor().max(0.0) as usize).min(starts.len().saturating_sub(1))
        })
        .collect();
    Ok(Alignment {
        laps: starts.len(),
        scale_bounds: [lo, hi],
        lap_m_logged: complete,
        scale,
        x,
        lap_of,
        starts,
    })
}

/// How one candidate fared.
#[derive(Debug, Clone, Serialize)]
pub struct RunTrial {
    pub effect: Effect,
    pub value: Option<f64>,
    pub ci95: Option<[f64; 2]>,
    pub delta_aicc: Option<f64>,
    pub p_value: Option<f64>,
    pub p_threshold: f64,
    /// Laps left out one at a time are predicted better with it (None: fewer than two laps).
    pub heldout_better: Option<bool>,
    pub passed: bool,
    pub note: String,
}

/// What the track or the log cannot show.
#[derive(Debug, Clone, Serialize)]
pub struct CannotShow {
    pub effect: Effect,
    pub why: String,
}

/// The whole run diagnosis.
#[derive(Debug, Clone)]
pub struct RunDiagnosis {
    pub alignment: Alignment,
    pub arcs: usize,
    pub samples: usize,
    pub trials: Vec<RunTrial>,
    pub diagnosis: Diagnosis,
    /// The found effects (and each undecidable group's representative) as sheet extensions.
    pub extensions: Vec<serde_json::Value>,
    pub cannot_show: Vec<CannotShow>,
    pub warnings: Vec<String>,
    /// Mean baseline speed residual per 100 m of the lap, km/h, for plots.
    pub residual_by_position: Vec<(f64, f64)>,
    pub mean_speed_mps: f64,
    /// The sheet's car with the found effects.
    pub extended_car: Car,
    /// Fitted switch times, per sample index (meaningful where the logged state changes).
    pub switch_times: Vec<f64>,
    /// Speed residual RMSE of the extended fit, km/h (the logger's noise if the model is right).
    pub residual_rmse_kmh: f64,
    /// Lag-1 correlation of the speed noise the fit assumed (0: white).
    pub rho: f64,
    /// Fuel of the whole log as the fitted arcs burn it, L: the sheet's model
    /// and the extended one (the standing start replayed from rest).
    pub fuel_fitted_l: [f64; 2],
}

/// Lag-1 correlation of `e` within the arcs, with the small-sample bias of
/// the estimator (−(1 + 3ρ)/n per arc of n samples) added back. Only
/// positive correlation is modelled (a filtering sensor); callers clamp.
pub fn arc_lag1(lin: &Linear, e: &nalgebra::DVector<f64>) -> f64 {
    let groups: Vec<&[f64]> = lin
        .blocks
        .iter()
        .map(|b| &e.as_slice()[b.row..b.row + b.len])
        .collect();
    super::lag1_bias_corrected(&groups).unwrap_or(0.0)
}

/// The AR(1) coefficient ρ for which whitening with `rho0` leaves a lag-1
/// correlation `r_w`: u_i = e_i − ρ₀e_{i−1} has lag-1
/// (ρ − ρ₀)(1 − ρρ₀) / (1 + ρ₀² − 2ρρ₀); solved by bisection on [0, 0.95].
pub fn rho_from_whitened(rho0: f64, r_w: f64) -> f64 {
    let f = |rho: f64| (rho - rho0) * (1.0 - rho * rho0) / (1.0 + rho0 * rho0 - 2.0 * rho * rho0);
    let (mut lo, mut hi) = (0.0f64, 0.95f64);
    if f(lo) >= r_w {
        return lo;
    }
    if f(hi) <= r_w {
        return hi;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < r_w {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// One candidate's test against the current model.
struct Test {
    values: Vec<f64>,
    cov: DMatrix<f64>,
    p: f64,
    delta_aicc: f64,
    heldout_better: Option<bool>,
    dof: usize,
}

fn join(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
    m.columns_mut(0, a.ncols()).copy_from(a);
    m.columns_mut(a.ncols(), b.ncols()).copy_from(b);
    m
}

/// Test adding the columns `cand` to the model whose projected columns are
/// `cur`, at the linearisation `lin` of that model's converged fit.
fn test_add(
    lin: &Linear,
    cur: &DMatrix<f64>,
    cand: &DMatrix<f64>,
    laps: usize,
    floor: f64,
) -> Option<Test> {
    test_add_to(lin, &lin.rt, cur, cand, laps, floor)
}

/// As [`test_add`], for the residual `y` of another model at the same linearisation.
fn test_add_to(
    lin: &Linear,
    y: &DVector<f64>,
    cur: &DMatrix<f64>,
    cand: &DMatrix<f64>,
    laps: usize,
    floor: f64,
) -> Option<Test> {
    let n = lin.rows();
    let small = least_squares(cur, y)?;
    let z = join(cur, cand);
    let big = least_squares(&z, y)?;
    let (p0, q) = (cur.ncols(), cand.ncols());
    let (k0, k1) = (lin.n_nuisance + p0, lin.n_nuisance + p0 + q);
    let dof = n.saturating_sub(k1).max(1);
    // The residual variance is at least the floor's: below it the model's own
    // numerics, not the car, make the difference.
    let sse_big = big.sse.max(dof as f64 * floor * floor);
    let s2 = sse_big / dof as f64;
    let heldout_better = (laps >= 2).then(|| {
        match (
            leave_one_lap_out(cur, y, &lin.lap),
            leave_one_lap_out(&z, y, &lin.lap),
        ) {
            (Some(a), Some(b)) => b < a,
            _ => false,
        }
    });
    Some(Test {
        values: (p0..p0 + q).map(|i| big.beta[i]).collect(),
        cov: big.cov.view((p0, p0), (q, q)).clone_owned() * s2,
        p: f_test_p(sse_big + (small.sse - big.sse).max(0.0), sse_big, q, dof),
        delta_aicc: aicc(big.sse, n, k1) - aicc(small.sse, n, k0),
        heldout_better,
        dof,
    })
}

fn direction_deg(wx: f64, wy: f64) -> f64 {
    wy.atan2(wx).to_degrees().rem_euclid(360.0)
}

/// |w| and its interval from (w_x, w_y) and their covariance (delta method).
fn wind_speed(wx: f64, wy: f64, c: &DMatrix<f64>, dof: usize) -> (f64, [f64; 2]) {
    let w = wx.hypot(wy);
    let var = if w > 0.0 {
        (wx * wx * c[(0, 0)] + 2.0 * wx * wy * c[(0, 1)] + wy * wy * c[(1, 1)]) / (w * w)
    } else {
        c[(0, 0)]
    };
    let h = t_quantile(dof as f64, LEVEL) * var.max(0.0).sqrt();
    (w, [w - h, w + h])
}

fn unit_of(e: Effect) -> &'static str {
    match e {
        Effect::SpeedLinear => "s/m",
        Effect::ConstantDrag => "N",
        Effect::QuadraticDrag => "m2",
        Effect::Wind => "m/s",
        Effect::Grade | Effect::Cornering | Effect::Drivetrain => "1",
    }
}

fn in_speed_family(t: &Term) -> bool {
    matches!(
        t,
        Term::Linear(
            Effect::SpeedLinear | Effect::ConstantDrag | Effect::QuadraticDrag,
            _
        )
    )
}

/// The extra force of a speed-family term with coefficient `p` at speed v, N.
fn family_force(car: &Car, t: &Term, p: f64, v: f64) -> f64 {
    let veh = &car.vehicle;
    match t {
        Term::Linear(Effect::SpeedLinear, _) => p * veh.mass_kg * veh.g_mps2 * v,
        Term::Linear(Effect::ConstantDrag, _) => p,
        Term::Linear(Effect::QuadraticDrag, _) => 0.5 * veh.air_density * p * v * v,
        _ => 0.0,
    }
}

/// The best closed hill not overlapping `taken`, by the reduction of the
/// squared residual, and the number of hills scanned. With B the bin columns
/// projected off the current model's, G = BᵀB and h = Bᵀr, a hill's column
/// is c = Σ_up B − k·Σ_down B (k = up/down), so cᵀr and cᵀc are block sums
/// of h and G, read from prefix sums over the wrapped bins.
fn scan_hill(
    lin: &Linear,
    cur: &DMatrix<f64>,
    n_bins: usize,
    taken: &[Term],
) -> Option<(Term, usize)> {
    let bins = lin.xt.columns(C_BIN0, n_bins).clone_owned();
    let bins = if cur.ncols() > 0 {
        let g = cur.transpose() * cur;
        let inv = g.try_inverse()?;
        &bins - cur * (inv * (cur.transpose() * &bins))
    } else {
        bins
    };
    let gram = bins.transpose() * &bins;
    let h = bins.transpose() * &lin.rt;
    let m = 2 * n_bins + 1;
    // P[i][j] = Σ_{a<i, b<j} G[a mod n][b mod n]; Hp[i] = Σ_{a<i} h[a mod n].
    let mut pg = vec![0.0; m * m];
    for i in 1..m {
        for j in 1..m {
            pg[i * m + j] = gram[((i - 1) % n_bins, (j - 1) % n_bins)]
                + pg[(i - 1) * m + j]
                + pg[i * m + j - 1]
                - pg[(i - 1) * m + j - 1];
        }
    }
    let mut hp = vec![0.0; m];
    for i in 1..m {
        hp[i] = hp[i - 1] + h[(i - 1) % n_bins];
    }
    let block = |a0: usize, a1: usize, b0: usize, b1: usize| {
        pg[a1 * m + b1] - pg[a0 * m + b1] - pg[a1 * m + b0] + pg[a0 * m + b0]
    };
    let taken_bins: Vec<usize> = taken.iter().flat_map(|t| t.bins(n_bins)).collect();
    let mut best: Option<(f64, Term)> = None;
    let mut count = 0;
    for from in 0..n_bins {
        for up in HILL_MIN_BINS..=HILL_MAX_BINS {
            for down in HILL_MIN_BINS..=HILL_MAX_BINS {
                count += 1;
                let (a0, a1, d1) = (from, from + up, from + up + down);
                if d1 > 2 * n_bins || up + down > n_bins {
                    continue;
                }
                let term = Term::Hill { from, up, down };
                if !taken_bins.is_empty()
                    && term.bins(n_bins).iter().any(|b| taken_bins.contains(b))
                {
                    continue;
                }
                let k = up as f64 / down as f64;
                let cr = (hp[a1] - hp[a0]) - k * (hp[d1] - hp[a1]);
                let cc = block(a0, a1, a0, a1) - 2.0 * k * block(a0, a1, a1, d1)
                    + k * k * block(a1, d1, a1, d1);
                if cc <= 0.0 {
                    continue;
                }
                let gain = cr * cr / cc;
                if best.as_ref().is_none_or(|(g, _)| gain > *g) {
                    best = Some((gain, term));
                }
            }
        }
    }
    best.map(|(_, t)| (t, count))
}

/// An undecidable group of the speed family, carried by `representative`.
struct Group {
    members: Vec<Effect>,
    representative: Term,
    why: String,
}

pub fn diagnose_run(
    car: &Car,
    track: &Track,
    log: &RunLog,
    input: &str,
) -> Result<RunDiagnosis, String> {
    let al = align(log, track)?;
    let n = log.t_s.len();
    let n_bins = (track.lap_m / BIN_M).ceil() as usize;
    let s = Samples {
        t: &log.t_s,
        x: &al.x,
        v: &log.speed_mps,
        engine: &log.engine,
        lap: &al.lap_of,
    };
    let start = (0..n)
        .find(|&i| log.speed_mps[i] >= FIT_FROM_MPS)
        .ok_or_else(|| {
            format!(
                "the log is never faster than {:.0} km/h: nothing to fit",
                FIT_FROM_MPS * 3.6
            )
        })?;
    let arcs = shooting::arcs(&s, &log.gaps, start);
    let rows: usize = arcs.iter().map(|a| a.end - a.first).sum();
    if arcs.len() < 3 || rows < 60 {
        return Err(format!(
            "only {} logged samples in {} arcs above {:.0} km/h; a run diagnosis needs at least 60 in 3",
            rows,
            arcs.len(),
            FIT_FROM_MPS * 3.6
        ));
    }
    let laps = al.laps;
    // The floor is per second of log: the model's numerical error is
    // correlated over about a second, so faster samples do not average it out.
    let rate_hz = {
        let mut dt: Vec<f64> = log.t_s.windows(2).map(|w| w[1] - w[0]).collect();
        dt.sort_by(f64::total_cmp);
        1.0 / dt[dt.len() / 2].max(1e-6)
    };
    let floor = NOISE_FLOOR_MPS * rate_hz.max(1.0).sqrt();
    let mut warnings = Vec::new();
    if al.lap_m_logged.is_empty() {
        warnings.push(format!(
            "partial: the log holds no complete lap of the track's {:.0} m; no lap can be left out, and grades are located on the part driven",
            track.lap_m
        ));
    } else if laps < 2 {
        warnings.push("partial: one lap only, so no lap can be left out".into());
    }
    let mut prob = Problem {
        car,
        track,
        s,
        arcs,
        n_bins,
        t_start: log.engine[0].then_some(log.t_s[0]),
        odo_bounds: (
            al.scale_bounds[0] / al.scale[0] - 1.0,
            al.scale_bounds[1] / al.scale[0] - 1.0,
        ),
        rho: 0.0,
    };
    let fitted_on = prob
        .arcs
        .iter()
        .any(|a| (a.first..a.end).any(|i| log.engine[i]));
    let switches = (1..n).any(|i| log.engine[i] != log.engine[i - 1]);
    let has_curves = track.radius_m.iter().any(|&r| r != 0.0);
    let mut cannot_show = Vec::new();
    if !has_curves {
        for e in [Effect::Cornering, Effect::Wind] {
            cannot_show.push(CannotShow {
                effect: e,
                why: "the track has no curve radii: no lateral acceleration, and its heading never changes, so a wind would look like a speed-family force; not tested".into(),
            });
        }
    }
    if !fitted_on {
        cannot_show.push(CannotShow {
            effect: Effect::Drivetrain,
            why: "the engine is never on in the fitted part of the log: the drive's efficiency cannot be seen; not tested".into(),
        });
    } else if !switches {
        warnings.push("the engine never switches: arcs start from the logged speed only, and a drivetrain effect cannot be told from a drag while it is always on".into());
    }
    let mut pool = vec![
        Term::Linear(Effect::SpeedLinear, C_SPEED),
        Term::Linear(Effect::ConstantDrag, C_CONST),
        Term::Linear(Effect::QuadraticDrag, C_QUAD),
    ];
    if has_curves {
        pool.push(Term::Linear(Effect::Cornering, C_CORNER));
    }
    if fitted_on {
        pool.push(Term::Linear(Effect::Drivetrain, C_DRIVE));
    }
    if has_curves {
        pool.push(Term::Wind);
    }

    let (mut base_state, mut base_lin) = prob.fit(prob.initial_state(&[], &[]), MAX_ITER);
    // The noise model: the lag-1 correlation of what every single-force
    // candidate together leaves (so that a missing force does not pass for
    // correlated noise), within arcs, corrected for the arcs' fitted start
    // speeds and switch times (the lag-1 estimator's bias −(1 + 3ρ)/n).
    // Then refined: what the whitened fit leaves should be white; if its
    // lag-1 is still r_w, the ρ that makes an AR(1) whitened with ρ₀ show r_w
    // is taken (two rounds).
    let leftover = |lin: &Linear| {
        let full = lin.model_matrix(&pool, n_bins);
        let e = match least_squares(&full, &lin.rt) {
            Some(f) => &lin.rt - &full * f.beta,
            None => lin.rt.clone(),
        };
        arc_lag1(lin, &e)
    };
    let mut rho = leftover(&base_lin).clamp(0.0, 0.95);
    for _ in 0..2 {
        if rho <= RHO_MIN {
            break;
        }
        prob.rho = rho;
        let (s2, l2) = prob.fit(base_state.clone(), MAX_ITER);
        base_state = s2;
        base_lin = l2;
        let r_w = leftover(&base_lin);
        let next = rho_from_whitened(rho, r_w);
        if (next - rho).abs() < 0.01 {
            break;
        }
        rho = next;
    }
    if prob.rho > 0.0 && (rho - prob.rho).abs() >= 0.01 {
        prob.rho = rho;
        let (s2, l2) = prob.fit(base_state.clone(), MAX_ITER);
        base_state = s2;
        base_lin = l2;
    }
    let (mut st, mut lin) = (base_state.clone(), base_lin.clone());
    let mut trials: Vec<RunTrial> = Vec::new();
    let mut chosen_trials: Vec<RunTrial> = Vec::new();
    let mut groups: Vec<Group> = Vec::new();
    let mut first_round = true;
    loop {
        let cur = lin.model_matrix(&st.terms, n_bins);
        let mut candidates: Vec<(Term, f64)> = pool
            .iter()
            .copied()
            .filter(|t| !st.terms.contains(t))
            .map(|t| (t, F_TEST_ALPHA))
            .collect();
        let hills = st
            .terms
            .iter()
            .filter(|t| matches!(t, Term::Hill { .. }))
            .count();
        if hills < 2 {
            if let Some((g, count)) = scan_hill(&lin, &cur, n_bins, &st.terms) {
                candidates.push((g, F_TEST_ALPHA / count as f64));
            }
        }
        let mut round: Vec<(Term, RunTrial, Test)> = Vec::new();
        for (t, thr) in candidates {
            let cols = lin.term_matrix(&[t], n_bins);
            let Some(test) = test_add(&lin, &cur, &cols, laps, floor) else {
                trials.push(RunTrial {
                    effect: t.effect(),
                    value: None,
                    ci95: None,
                    delta_aicc: None,
                    p_value: None,
                    p_threshold: thr,
                    heldout_better: None,
                    passed: false,
                    note: "cannot be identified from this run (its columns are dependent)".into(),
                });
                continue;
            };
            let tq = t_quantile(test.dof as f64, LEVEL);
            let (value, ci) = if t == Term::Wind {
                wind_speed(test.values[0], test.values[1], &test.cov, test.dof)
            } else {
                let h = tq * test.cov[(0, 0)].max(0.0).sqrt();
                (test.values[0], [test.values[0] - h, test.values[0] + h])
            };
            let excludes_zero = ci[0] > 0.0 || ci[1] < 0.0;
            let passed = test.delta_aicc < 0.0
                && test.p < thr
                && excludes_zero
                && test.heldout_better != Some(false);
            let note = if passed {
                PASSES.to_string()
            } else if test.delta_aicc >= 0.0 {
                "AICc does not fall".into()
            } else if test.p >= thr {
                format!("F-test p = {:.1e} ≥ {thr:.1e}", test.p)
            } else if !excludes_zero {
                "its interval includes zero".into()
            } else {
                "the laps left out are not predicted better with it".into()
            };
            let tr = RunTrial {
                effect: t.effect(),
                value: Some(value),
                ci95: Some(ci),
                delta_aicc: Some(test.delta_aicc),
                p_value: Some(test.p),
                p_threshold: thr,
                heldout_better: test.heldout_better,
                passed,
                note,
            };
            round.push((t, tr, test));
        }
        if first_round {
            trials.extend(round.iter().map(|r| r.1.clone()));
            first_round = false;
        }
        let Some(best) = round
            .iter()
            .filter(|r| r.1.passed)
            .min_by(|a, b| a.2.delta_aicc.total_cmp(&b.2.delta_aicc))
        else {
            break;
        };
        let (term, mut tr, test) = (best.0, best.1.clone(), &best.2);
        // Within the speed family: which other members cannot be ruled out?
        if in_speed_family(&term) && !st.terms.iter().any(in_speed_family) {
            let mut members = vec![term.effect()];
            let mut notes = Vec::new();
            for (alt, atr, _) in round
                .iter()
                .filter(|r| r.1.passed && in_speed_family(&r.0) && r.0 != term)
            {
                let with_alt = join(&cur, &lin.term_matrix(&[*alt], n_bins));
                if let Some(t2) = test_add(
                    &lin,
                    &with_alt,
                    &lin.term_matrix(&[term], n_bins),
                    laps,
                    floor,
                ) {
                    if t2.p >= F_TEST_ALPHA {
                        members.push(alt.effect());
                        notes.push(format!(
                            "{} alone explains the run nearly as well (ΔAICc {:+.1} against {:+.1}; adding {} to it: p = {:.1e})",
                            super::effect_name(alt.effect()),
                            atr.delta_aicc.unwrap_or(0.0),
                            test.delta_aicc,
                            super::effect_name(term.effect()),
                            t2.p
                        ));
                    }
                }
            }
            if members.len() > 1 {
                tr.note = "kept as the representative form of an undecidable group".into();
                groups.push(Group {
                    members,
                    representative: term,
                    why: notes.join("; "),
                });
            }
        }
        if tr.note == PASSES {
            tr.note = "kept".into();
        }
        chosen_trials.push(tr);
        let mut next = st.clone();
        next.terms.push(term);
        next.theta.extend(test.values.iter().copied());
        let (s2, l2) = prob.fit(next, MAX_ITER);
        st = s2;
        lin = l2;
        if st.terms.len() >= 6 {
            break;
        }
    }
    // Two or more forces of the speed family can mimic a third (speed-linear
    // plus a negative constant drag for a quadratic drag): if one member alone
    // explains the run with a lower AICc, it replaces them, and the members
    // it cannot rule out form its undecidable group.
    let fam: Vec<usize> = (0..st.terms.len())
        .filter(|&k| in_speed_family(&st.terms[k]))
        .collect();
    if fam.len() >= 2 {
        let offsets = term_offsets(&st.terms);
        let others: Vec<Term> = st
            .terms
            .iter()
            .copied()
            .filter(|t| !in_speed_family(t))
            .collect();
        let fam_terms: Vec<Term> = fam.iter().map(|&k| st.terms[k]).collect();
        let fam_theta =
            DVector::from_iterator(fam.len(), fam.iter().map(|&k| st.theta[offsets[k]]));
        // The residual without the family's forces, to first order.
        let r0 = &lin.rt + lin.term_matrix(&fam_terms, n_bins) * &fam_theta;
        let base = lin.model_matrix(&others, n_bins);
        let k_pair = lin.n_nuisance + base.ncols() + fam.len();
        let aicc_pair = aicc(lin.rt.norm_squared(), lin.rows(), k_pair);
        let singles: Vec<(Term, f64, f64)> = pool
            .iter()
            .copied()
            .filter(in_speed_family)
            .filter_map(|m| {
                let f = least_squares(&join(&base, &lin.term_matrix(&[m], n_bins)), &r0)?;
                Some((
                    m,
                    aicc(f.sse, lin.rows(), k_pair - fam.len() + 1),
                    f.beta[base.ncols()],
                ))
            })
            .collect();
        if let Some(&(m, a, beta)) = singles.iter().min_by(|x, y| x.1.total_cmp(&y.1)) {
            if a < aicc_pair {
                let mut members = vec![m.effect()];
                for alt in pool
                    .iter()
                    .copied()
                    .filter(|t| in_speed_family(t) && *t != m)
                {
                    let with_alt = join(&base, &lin.term_matrix(&[alt], n_bins));
                    if let Some(t2) = test_add_to(
                        &lin,
                        &r0,
                        &with_alt,
                        &lin.term_matrix(&[m], n_bins),
                        laps,
                        floor,
                    ) {
                        if t2.p >= F_TEST_ALPHA {
                            members.push(alt.effect());
                        }
                    }
                }
                let mut next = st.clone();
                next.terms = others.clone();
                next.theta = others
                    .iter()
                    .flat_map(|t| {
                        let k = st.terms.iter().position(|x| x == t).expect("kept term");
                        st.theta[offsets[k]..offsets[k] + t.n_params()].to_vec()
                    })
                    .collect();
                let kept: Vec<RunTrial> = st
                    .terms
                    .iter()
                    .zip(&chosen_trials)
                    .filter(|(t, _)| !in_speed_family(t))
                    .map(|(_, tr)| tr.clone())
                    .collect();
                let replaced: Vec<String> = fam_terms
                    .iter()
                    .map(|t| super::effect_name(t.effect()))
                    .collect();
                next.terms.push(m);
                next.theta.push(beta);
                chosen_trials = kept;
                chosen_trials.push(RunTrial {
                    effect: m.effect(),
                    value: Some(beta),
                    ci95: None,
                    delta_aicc: Some(a - aicc_pair),
                    p_value: None,
                    p_threshold: F_TEST_ALPHA,
                    heldout_better: None,
                    passed: true,
                    note: format!(
                        "replaces {} (AICc {:+.1})",
                        replaced.join(" + "),
                        a - aicc_pair
                    ),
                });
                groups.clear();
                if members.len() > 1 {
                    groups.push(Group {
                        members,
                        representative: m,
                        why: format!("one force of the family explains the run better than {} together, and the data cannot tell which", replaced.join(" + ")),
                    });
                }
                let (s2, l2) = prob.fit(next, MAX_ITER);
                st = s2;
                lin = l2;
            }
        }
    }

    // One backward check: a term that the others have made superfluous goes.
    // At the converged fit the residual is orthogonal to every column, so
    // leaving term k out raises the SSE by the Wald form θ_kᵀ C_kk⁻¹ θ_k
    // (C the unscaled covariance), tested by the same F-test.
    if st.terms.len() > 1 {
        let full = lin.model_matrix(&st.terms, n_bins);
        let p_all = full.ncols();
        let dof = lin.rows().saturating_sub(lin.n_nuisance + p_all).max(1);
        let sse = lin.rt.norm_squared().max(dof as f64 * floor * floor);
        let weakest = least_squares(&full, &lin.rt).and_then(|f| {
            let mut o = 0;
            let mut worst: Option<(usize, usize, f64)> = None;
            // Column 0 is the odometer scale, never dropped.
            for (k, t) in st.terms.iter().enumerate() {
                let q = t.n_params();
                let th = DVector::from_column_slice(&st.theta[o..o + q]);
                let c = f
                    .cov
                    .view((lin.odo_cols() + o, lin.odo_cols() + o), (q, q))
                    .clone_owned();
                if let Some(ci) = c.try_inverse() {
                    let rise = (th.transpose() * ci * &th)[(0, 0)];
                    let p = f_test_p(sse + rise, sse, q, dof);
                    if worst.is_none_or(|w| p > w.2) {
                        worst = Some((k, o, p));
                    }
                }
                o += q;
            }
            worst
        });
        if let Some((k, o, p)) = weakest {
            if p >= F_TEST_ALPHA {
                let mut next = st.clone();
                let np = next.terms[k].n_params();
                next.theta.drain(o..o + np);
                let gone = next.terms.remove(k);
                chosen_trials.remove(k);
                groups.retain(|g| g.representative != gone);
                let (s2, l2) = prob.fit(next, MAX_ITER);
                st = s2;
                lin = l2;
            }
        }
    }

    // With the effects in the model, what is left is noise: its correlation,
    // re-read from the extended fit, sets the final intervals (a missing hill
    // had passed, in part, for correlated noise). The selection stands.
    if !st.terms.is_empty() {
        let r_w = arc_lag1(&lin, &lin.rt);
        let next = if prob.rho > 0.0 {
            rho_from_whitened(prob.rho, r_w)
        } else {
            r_w.clamp(0.0, 0.95)
        };
        let next = if next <= RHO_MIN { 0.0 } else { next };
        if (next - prob.rho).abs() > 0.02 {
            prob.rho = next;
            let (s2, l2) = prob.fit(st.clone(), MAX_ITER);
            st = s2;
            lin = l2;
        }
    }

    // The extended fit's estimates and intervals.
    let xt = lin.model_matrix(&st.terms, n_bins);
    let np = xt.ncols();
    let dof = lin.rows().saturating_sub(lin.n_nuisance + np).max(1);
    let fin = least_squares(&xt, &lin.rt);
    let s2 = (lin.rt.norm_squared() / dof as f64).max(floor * floor);
    let tq = t_quantile(dof as f64, LEVEL);
    let mean_speed = {
        let (a, b) = (prob.arcs[0].first, prob.arcs[prob.arcs.len() - 1].end - 1);
        (al.x[b] - al.x[a]) / (log.t_s[b] - log.t_s[a])
    };
    let sheet_eta = car
        .vehicle
        .ext
        .drivetrain
        .unwrap_or(car.vehicle.transmission_efficiency);
    let mut effects = Vec::new();
    let mut extensions = Vec::new();
    let mut undecidable = Vec::new();
    let mut o = 0;
    for (k, t) in st.terms.iter().enumerate() {
        let p = &st.theta[o..o + t.n_params()];
        let cov = fin
            .as_ref()
            .map(|f| {
                let k = lin.odo_cols() + o;
                f.cov
                    .view((k, k), (t.n_params(), t.n_params()))
                    .clone_owned()
                    * s2
            })
            .unwrap_or_else(|| DMatrix::zeros(t.n_params(), t.n_params()));
        o += t.n_params();
        let tr = &chosen_trials[k];
        let (mut value, mut ci) = if *t == Term::Wind {
            let (w, ci) = wind_speed(p[0], p[1], &cov, dof);
            (w, ci)
        } else {
            let h = tq * cov[(0, 0)].max(0.0).sqrt();
            (p[0], [p[0] - h, p[0] + h])
        };
        let source = serde_json::json!({"kind": "fitted", "input": input, "method": "diagnose (multiple shooting over every logged sample)"});
        if let Term::Hill { .. } = *t {
            // A closed hill: its rise and its fall, each a grade on a stretch of the lap.
            for (a, b, w) in t.grade_pieces(n_bins, track.lap_m) {
                let (v, c) = (w * value, [w * ci[0], w * ci[1]]);
                let c = [c[0].min(c[1]), c[0].max(c[1])];
                effects.push(FoundEffect {
                    effect: Effect::Grade,
                    value: v,
                    unit: "1".into(),
                    ci95: Some(c),
                    delta_aicc: tr.delta_aicc.unwrap_or(0.0),
                    p_value: tr.p_value.unwrap_or(1.0),
                    from_deg: None,
                    from_m: Some(a),
                    to_m: Some(b),
                });
                extensions.push(serde_json::json!({
                    "effect": "grade", "value": v, "unit": "1", "ci95": c, "from_m": a, "to_m": b,
                    "source": source.clone()
                }));
            }
            continue;
        }
        let (mut from_deg, from_m, to_m) = (None, None, None);
        match *t {
            Term::Wind => from_deg = Some(direction_deg(p[0], p[1])),
            Term::Linear(Effect::Drivetrain, _) => {
                value += sheet_eta;
                ci = [ci[0] + sheet_eta, ci[1] + sheet_eta];
            }
            _ => {}
        }
        let e = t.effect();
        let group = groups.iter().find(|g| g.representative == *t);
        let mut x = serde_json::json!({
            "effect": super::effect_name(e), "value": value, "unit": unit_of(e), "ci95": ci,
            "source": source
        });
        if let Some(d) = from_deg {
            x["from_deg"] = serde_json::json!(d);
        }
        if let (Some(a), Some(b)) = (from_m, to_m) {
            x["from_m"] = serde_json::json!(a);
            x["to_m"] = serde_json::json!(b);
        }
        if let Some(g) = group {
            let names: Vec<String> = g.members.iter().map(|m| super::effect_name(*m)).collect();
            x["form_undecidable"] = serde_json::json!(names);
            let f = family_force(car, t, value, mean_speed);
            let fl = family_force(car, t, ci[0], mean_speed);
            let fh = family_force(car, t, ci[1], mean_speed);
            undecidable.push(Undecidable {
                effects: g.members.clone(),
                why: format!(
                    "over this run's speeds they look alike: {}. The extended model carries their combined force in the form of {}: {:.3} N [{:.3}, {:.3}] at the mean speed {:.1} km/h",
                    g.why,
                    super::effect_name(e),
                    f,
                    fl.min(fh),
                    fl.max(fh),
                    mean_speed * 3.6
                ),
            });
        } else {
            effects.push(FoundEffect {
                effect: e,
                value,
                unit: unit_of(e).into(),
                ci95: Some(ci),
                delta_aicc: tr.delta_aicc.unwrap_or(0.0),
                p_value: tr.p_value.unwrap_or(1.0),
                from_deg,
                from_m,
                to_m,
            });
        }
        extensions.push(x);
    }
    // The smallest effect each test not passed could have named (90 % power).
    let z90 = 1.2815515655446004;
    let mut detectable = Vec::new();
    let cur = lin.model_matrix(&st.terms, n_bins);
    let named: Vec<Effect> = st.terms.iter().map(|t| t.effect()).collect();
    let grouped: Vec<Effect> = groups.iter().flat_map(|g| g.members.clone()).collect();
    let min_of = |t: Term, thr: f64| -> Option<f64> {
        // (No held-out check: only the estimate's error is needed.)
        let test = test_add(&lin, &cur, &lin.term_matrix(&[t], n_bins), 0, floor)?;
        let var = if t == Term::Wind {
            0.5 * (test.cov[(0, 0)] + test.cov[(1, 1)])
        } else {
            test.cov[(0, 0)]
        };
        Some((t_quantile(test.dof as f64, 1.0 - thr) + z90) * var.max(0.0).sqrt())
    };
    for &t in &pool {
        if named.contains(&t.effect()) || grouped.contains(&t.effect()) {
            continue;
        }
        if let Some(m) = min_of(t, F_TEST_ALPHA) {
            detectable.push(Detectable {
                effect: t.effect(),
                min_value: m,
                unit: unit_of(t.effect()).into(),
            });
        }
    }
    if !named.contains(&Effect::Grade) {
        // A 150 m rise and 150 m fall, at every fourth bin: the median.
        let count = n_bins * (HILL_MAX_BINS - HILL_MIN_BINS + 1).pow(2);
        let mut m: Vec<f64> = (0..n_bins)
            .step_by(4)
            .filter_map(|from| {
                min_of(
                    Term::Hill {
                        from,
                        up: 6,
                        down: 6,
                    },
                    F_TEST_ALPHA / count as f64,
                )
            })
            .collect();
        m.sort_by(f64::total_cmp);
        if let Some(&med) = m.get(m.len() / 2) {
            detectable.push(Detectable {
                effect: Effect::Grade,
                min_value: med,
                unit: "1 (a 150 m rise and fall)".into(),
            });
        }
    }
    let n_rows = lin.rows() as f64;
    let kmh = |sse: f64| (sse / n_rows).sqrt() * 3.6;
    let base_sse = base_lin.rt.norm_squared();
    let ext_cv = if laps >= 2 {
        leave_one_lap_out(&xt, &lin.rt, &lin.lap).unwrap_or(f64::NAN)
    } else {
        f64::NAN
    };
    let names = |terms: &[Term]| -> Vec<String> {
        std::iter::once("sheet model".to_string())
            .chain(terms.iter().map(|t| super::effect_name(t.effect())))
            .collect()
    };
    let diagnosis = Diagnosis {
        baseline: FitSummary {
            terms: names(&[]),
            rmse: kmh(base_sse),
            aicc: aicc(base_sse, lin.rows(), base_lin.n_nuisance + base_lin.odo_cols()),
        },
        effects,
        undecidable,
        extended: FitSummary {
            terms: names(&st.terms),
            rmse: kmh(lin.rt.norm_squared()),
            aicc: aicc(lin.rt.norm_squared(), lin.rows(), lin.n_nuisance + np),
        },
        heldout: Heldout {
            baseline_rmse: kmh(base_sse),
            extended_rmse: if ext_cv.is_finite() { kmh(ext_cv) } else { f64::NAN },
            scheme: "leave one lap out; logged speed minus the model's after each arc's start speed and switch times are fitted, km/h".into(),
        },
        detectable,
        noise: Some(NoiseModel {
            model: if prob.rho > 0.0 { "ar1" } else { "white" }.into(),
            rho: prob.rho,
        }),
    };
    // Baseline residual by lap position (100 m bins), for plots.
    let mut by = vec![(0.0, 0.0); (track.lap_m / 100.0).ceil() as usize];
    let mut row = 0;
    for a in &prob.arcs {
        for i in a.first..a.end {
            let k = ((al.x[i].rem_euclid(track.lap_m) / 100.0) as usize).min(by.len() - 1);
            by[k].0 += base_lin.rt[row] * 3.6;
            by[k].1 += 1.0;
            row += 1;
        }
    }
    let residual_by_position = by
        .iter()
        .enumerate()
        .filter(|(_, b)| b.1 > 0.0)
        .map(|(k, b)| ((k as f64 + 0.5) * 100.0, b.0 / b.1))
        .collect();
    trials.extend(chosen_trials.iter().skip(1).cloned());
    let extended = extended_car(car, &st.terms, &st.theta, n_bins, track.lap_m);
    // Fuel as the fitted trajectories burn it: the arcs, and before the first
    // one the standing start from the first sample.
    let lead_in = |c: &Car, state: &State| {
        let first = prob.arcs[0].first;
        if first == 0 {
            return 0.0;
        }
        let since = if log.engine[0] { 0.0 } else { 1e3 };
        shooting::shoot(
            c,
            track,
            &prob.s,
            0,
            first,
            al.x[0] * (1.0 + state.odo),
            log.speed_mps[0],
            since,
            &state.tau,
            0,
        )
        .fuel_l
    };
    let fuel_fitted_l = [
        lead_in(car, &base_state) + base_lin.fuel_l,
        lead_in(&extended, &st) + lin.fuel_l,
    ];
    Ok(RunDiagnosis {
        alignment: {
            // The odometer scale as fitted.
            let mut a = al.clone();
            a.x.iter_mut().for_each(|x| *x *= 1.0 + st.odo);
            a.scale.iter_mut().for_each(|c| *c *= 1.0 + st.odo);
            a
        },
        arcs: prob.arcs.len(),
        samples: lin.rows(),
        trials,
        diagnosis,
        extensions,
        cannot_show,
        warnings,
        residual_by_position,
        mean_speed_mps: mean_speed,
        extended_car: extended,
        switch_times: st.tau.clone(),
        fuel_fitted_l,
        rho: prob.rho,
        residual_rmse_kmh: kmh(lin.rt.norm_squared()),
    })
}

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

mod align;
mod candidates;
mod logged_drive;
mod noise;
mod select;
mod track_error;
mod verdict;

pub(crate) use align::align;
pub use align::Alignment;
pub use logged_drive::{logged_drive, LoggedDrive};

use super::shooting::{
    self, extended_car, least_squares, Linear, Problem, Samples, State, Term, BIN_M, C_CONST,
    C_CORNER, C_DRIVE, C_QUAD, C_SPEED,
};
use crate::diagnose::{Diagnosis, Effect};
use crate::io::measurements::RunLog;
use crate::sim::race::Car;
use crate::sim::track::Track;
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
    /// An electric log's drive as the arcs were driven by it ([`logged_drive`]).
    pub logged_drive: Option<LoggedDrive>,
}

/// What every step of the selection works with.
struct Setup<'a> {
    prob: Problem<'a>,
    /// The candidates this track and log can show.
    pool: Vec<Term>,
    n_bins: usize,
    laps: usize,
    /// The least residual noise the tests assume, m/s per sample.
    floor: f64,
}

/// What the track or the log cannot show, and what the reader should know.
struct Limits {
    pool: Vec<Term>,
    cannot_show: Vec<CannotShow>,
    warnings: Vec<String>,
}

/// The first fitted sample (the standing start is left out) and the arcs,
/// or an error when too little of the log is fast enough.
fn arcs_of(s: &Samples, log: &RunLog) -> Result<Vec<shooting::Arc>, String> {
    let start = (0..log.t_s.len())
        .find(|&i| log.speed_mps[i] >= FIT_FROM_MPS)
        .ok_or_else(|| {
            format!(
                "the log is never faster than {:.0} km/h: nothing to fit",
                FIT_FROM_MPS * 3.6
            )
        })?;
    let arcs = shooting::arcs(s, &log.gaps, start);
    let rows: usize = arcs.iter().map(|a| a.end - a.first).sum();
    if arcs.len() < 3 || rows < 60 {
        return Err(format!(
            "only {} logged samples in {} arcs above {:.0} km/h; a run diagnosis needs at least 60 in 3",
            rows,
            arcs.len(),
            FIT_FROM_MPS * 3.6
        ));
    }
    Ok(arcs)
}

/// The noise floor per sample. It is per second of log: the model's
/// numerical error is correlated over about a second, so faster samples do
/// not average it out.
fn noise_floor(log: &RunLog) -> f64 {
    let mut dt: Vec<f64> = log.t_s.windows(2).map(|w| w[1] - w[0]).collect();
    dt.sort_by(f64::total_cmp);
    let rate_hz = 1.0 / dt[dt.len() / 2].max(1e-6);
    NOISE_FLOOR_MPS * rate_hz.max(1.0).sqrt()
}

/// The candidates the track and the log can show, and why the others not.
fn limits(track: &Track, log: &RunLog, al: &Alignment, arcs: &[shooting::Arc]) -> Limits {
    let n = log.t_s.len();
    let mut warnings = Vec::new();
    if al.lap_m_logged.is_empty() {
        warnings.push(format!(
            "partial: the log holds no complete lap of the track's {:.0} m; no lap can be left out, and grades are located on the part driven",
            track.lap_m
        ));
    } else if al.laps < 2 {
        warnings.push("partial: one lap only, so no lap can be left out".into());
    }
    let fitted_on = arcs.iter().any(|a| (a.first..a.end).any(|i| log.engine[i]));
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
    Limits {
        pool,
        cannot_show,
        warnings,
    }
}

/// The sheet's model fitted under its noise model: the AR(1) ρ and white
/// share of what every single-force candidate together leaves (so that a
/// missing force does not pass for correlated noise), read by
/// [`noise::noise_matching`] (the noise under which the fit's own design
/// reads the same lag-1 and lag-2, so the bias of what the arcs' start
/// speeds, switch times and the candidates remove is taken back). Then
/// refitted whitened with it and read again the same way (two rounds).
fn baseline_fit(setup: &mut Setup) -> (State, Linear) {
    let prob = &mut setup.prob;
    let (mut base_state, mut base_lin) = prob.fit(prob.initial_state(&[], &[]), MAX_ITER);
    let (pool, n_bins) = (&setup.pool, setup.n_bins);
    let noise_of = |lin: &Linear, noise0: (f64, f64)| {
        let full = lin.model_matrix(pool, n_bins);
        let e = match least_squares(&full, &lin.rt) {
            Some(f) => &lin.rt - &full * f.beta,
            None => lin.rt.clone(),
        };
        noise::noise_matching(lin, &full, &e, noise0)
    };
    let mut noise = noise::as_modelled(noise_of(&base_lin, (0.0, 0.0)));
    for _ in 0..2 {
        if noise.0 == 0.0 {
            break;
        }
        (prob.rho, prob.white) = noise;
        (base_state, base_lin) = prob.fit(base_state.clone(), MAX_ITER);
        let next = noise::as_modelled(noise_of(&base_lin, noise));
        if (next.0 - noise.0).abs() < 0.01 && (next.1 - noise.1).abs() < 0.01 {
            break;
        }
        noise = next;
    }
    if prob.rho > 0.0
        && ((noise.0 - prob.rho).abs() >= 0.01 || (noise.1 - prob.white).abs() >= 0.01)
    {
        (prob.rho, prob.white) = noise;
        (base_state, base_lin) = prob.fit(base_state.clone(), MAX_ITER);
    }
    (base_state, base_lin)
}

/// The shooting problem over the arcs, with the odometer's bounds from the
/// alignment, and what every step of the selection shares.
fn setup<'a>(
    car: &'a Car,
    track: &'a Track,
    log: &RunLog,
    al: &Alignment,
    s: Samples<'a>,
    arcs: Vec<shooting::Arc>,
    pool: Vec<Term>,
) -> Setup<'a> {
    let n_bins = (track.lap_m / BIN_M).ceil() as usize;
    let prob = Problem {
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
        white: 0.0,
    };
    Setup {
        prob,
        pool,
        n_bins,
        laps: al.laps,
        floor: noise_floor(log),
    }
}

/// Diagnose a race log against the sheet's car on `track` (`input` names the log in the extensions' provenance).
pub fn diagnose_run(
    car: &Car,
    track: &Track,
    log: &RunLog,
    input: &str,
) -> Result<RunDiagnosis, String> {
    let n = log.t_s.len();
    if n > MAX_RUN_SAMPLES {
        return Err(format!(
            "{n} samples; a run diagnosis takes at most {MAX_RUN_SAMPLES} (its cost grows with them: a 7-lap race logged at 10 Hz, 26,740 samples, takes 4.3 s and 220 MB here): cut the log to the race, or thin it"
        ));
    }
    let al = align(log, track)?;
    let drive = logged_drive(car, log);
    let s = Samples {
        t: &log.t_s,
        x: &al.x,
        v: &log.speed_mps,
        engine: drive.as_ref().map_or(&log.engine, |d| &d.on),
        lap: &al.lap_of,
        drive_a: drive.as_ref().map(|d| d.current_a.as_slice()),
    };
    let arcs = arcs_of(&s, log)?;
    let Limits {
        pool,
        mut cannot_show,
        warnings,
    } = limits(track, log, &al, &arcs);
    let mut setup = setup(car, track, log, &al, s, arcs, pool);
    let n_bins = setup.n_bins;
    let (base_state, base_lin) = baseline_fit(&mut setup);
    if !base_lin.rt.iter().all(|r| r.is_finite()) {
        return Err(format!(
            "on the track `{}`{}: the sheet's model cannot replay this log (its speed residuals are not finite: somewhere the model's car cannot move as the logged one did, e.g. up a grade it cannot climb); check the track's altitude and the sheet's drive and resistance keys",
            track.name,
            track.file.as_ref().map(|f| format!(" ({f})")).unwrap_or_default()
        ));
    }
    if let Some(why) = blown_up_sensitivity(&setup, &base_lin, &al, track) {
        return Err(why);
    }
    let mut sel = select::forward(&setup, base_state.clone(), base_lin.clone());
    select::collapse_speed_family(&setup, &mut sel);
    select::backward_check(&setup, &mut sel);
    select::reread_noise(&mut setup, &mut sel);
    // The selected model's linearisation too (a 7 m radius typed into a track
    // kept the baseline's sensitivities sane and gave the selected one 1e90).
    if let Some(why) = blown_up_sensitivity(&setup, &sel.lin, &al, track) {
        return Err(why);
    }
    let arcs = &setup.prob.arcs;
    let mean_speed = mean_speed_between_gaps(arcs, &al.x, &log.t_s);
    let mut named = verdict::named(&setup, &sel, input, mean_speed);
    cannot_show.append(&mut named.beyond);
    let detectable = verdict::detectable(&setup, &sel);
    let (mut diagnosis, mut extensions) =
        verdict::summary(&setup, &base_lin, &sel, named, detectable);
    let mut warnings = warnings;
    // A built track's radii carry their own error: in the cornering interval.
    if let Some(h) = track_error::cornering_k_rel_se(track, log, &al)
        .and_then(|se| track_error::widen_cornering(&mut diagnosis, &mut extensions, se))
    {
        warnings.push(format!(
            "cornering's interval includes the track's curvature error (±{:.1} % of k at 95 %, from the track file's curvature_se: the scatter of the laps it was built from)",
            h * 100.0
        ));
    }
    let residual_by_position = residual_by_position(&setup, &base_lin, &al);
    let extended = extended_car(car, &sel.st.terms, &sel.st.theta, n_bins, track.lap_m);
    let fuel_fitted_l = [
        lead_in_fuel(&setup, log, &al, car, &base_state) + base_lin.fuel_l,
        lead_in_fuel(&setup, log, &al, &extended, &sel.st) + sel.lin.fuel_l,
    ];
    let Selected {
        st,
        lin,
        mut trials,
        chosen,
        ..
    } = sel;
    trials.extend(chosen.iter().skip(1).cloned());
    Ok(RunDiagnosis {
        alignment: {
            // The odometer scale as fitted.
            let mut a = al.clone();
            a.x.iter_mut().for_each(|x| *x *= 1.0 + st.odo);
            a.scale.iter_mut().for_each(|c| *c *= 1.0 + st.odo);
            a
        },
        arcs: setup.prob.arcs.len(),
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
        rho: setup.prob.rho,
        residual_rmse_kmh: verdict::rmse_kmh(lin.rt.norm_squared(), lin.rows()),
        logged_drive: drive,
    })
}

use select::Selected;

/// The most samples a run diagnosis takes (issue 31 item 3: a 4 MiB GPS
/// export of about 100,000 fixes took 46 s and 875 MB, a 60 MiB one
/// aborted on a 1.5 GB allocation).
pub const MAX_RUN_SAMPLES: usize = 50_000;

/// The largest sensitivity of the logged speed to a candidate's parameter
/// that physics allows, per unit of the parameter in its own unit: a grade
/// of 1 changes the speed by g·T over an arc of T seconds (under 10⁴ m/s for
/// any arc of a race), a drag area of 1 m² or a force of 1 N by less. A
/// column past 10¹² is the linearisation blowing up (a fuzzed track's 1 m
/// pothole gave 10⁴⁹), and every interval from it would be meaningless.
const SENSITIVITY_MAX: f64 = 1e12;

/// Where the baseline's candidate columns exceed [`SENSITIVITY_MAX`] (or are
/// not finite): the arc and its lap position, as the refusal says them.
fn blown_up_sensitivity(
    setup: &Setup,
    lin: &Linear,
    al: &Alignment,
    track: &Track,
) -> Option<String> {
    let (mut worst, mut row) = (0.0f64, 0usize);
    for col in lin.x.column_iter() {
        for (i, &x) in col.iter().enumerate() {
            if !x.is_finite() || x.abs() > worst {
                worst = if x.is_finite() {
                    x.abs()
                } else {
                    f64::INFINITY
                };
                row = i;
            }
        }
    }
    if worst <= SENSITIVITY_MAX {
        return None;
    }
    let arc = lin
        .blocks
        .iter()
        .position(|b| row >= b.row && row < b.row + b.len)
        .unwrap_or(0);
    let a = setup.prob.arcs.get(arc)?;
    let x =
        al.x.get(a.first)
            .copied()
            .unwrap_or(0.0)
            .rem_euclid(track.lap_m);
    Some(format!(
        "the model's sensitivities to the candidate effects blow up ({worst:.1e} per unit) on the arc that starts {x:.0} m into lap {} of the track `{}`{}: the model cannot be linearised about this log there (a step in the track's altitude or radius the car meets at speed?); check the track near {x:.0} m",
        a.lap + 1,
        track.name,
        track.file.as_ref().map(|f| format!(" ({f})")).unwrap_or_default()
    ))
}

/// The baseline residual by lap position (100 m bins), km/h, for plots.
fn residual_by_position(setup: &Setup, base: &Linear, al: &Alignment) -> Vec<(f64, f64)> {
    let lap_m = setup.prob.track.lap_m;
    let mut by = vec![(0.0, 0.0); (lap_m / 100.0).ceil() as usize];
    let mut row = 0;
    for a in &setup.prob.arcs {
        for i in a.first..a.end {
            let k = ((al.x[i].rem_euclid(lap_m) / 100.0) as usize).min(by.len() - 1);
            by[k].0 += base.rt[row] * 3.6;
            by[k].1 += 1.0;
            row += 1;
        }
    }
    by.iter()
        .enumerate()
        .filter(|(_, b)| b.1 > 0.0)
        .map(|(k, b)| ((k as f64 + 0.5) * 100.0, b.0 / b.1))
        .collect()
}

/// Fuel before the first arc, as the fitted model burns it: the standing
/// start replayed from the first sample, L.
/// The mean speed over the arcs, m/s: from the first arc's first sample to
/// the last's last, less every gap in time between two arcs (a new session,
/// minutes long, is no part of the car's speed).
fn mean_speed_between_gaps(arcs: &[shooting::Arc], x: &[f64], t: &[f64]) -> f64 {
    let (a, b) = (arcs[0].first, arcs[arcs.len() - 1].end - 1);
    let (mut dx, mut dt) = (x[b] - x[a], t[b] - t[a]);
    for w in arcs.windows(2).filter(|w| w[0].before_gap) {
        let (i, j) = (w[0].end - 1, w[1].first);
        dx -= x[j] - x[i];
        dt -= t[j] - t[i];
    }
    dx / dt
}

fn lead_in_fuel(setup: &Setup, log: &RunLog, al: &Alignment, c: &Car, state: &State) -> f64 {
    let first = setup.prob.arcs[0].first;
    if first == 0 {
        return 0.0;
    }
    let since = if log.engine[0] { 0.0 } else { 1e3 };
    let x0 = al.x[0] * (1.0 + state.odo);
    let track = setup.prob.track;
    shooting::shoot(
        c,
        track,
        &setup.prob.s,
        0,
        first,
        x0,
        log.speed_mps[0],
        since,
        &state.tau,
        0,
    )
    .fuel_l
}

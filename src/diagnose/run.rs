//! Diagnosis of a measured run (a race log) against the simulator.
//!
//! 1. **Align**: each lap's logged distance is scaled to the track's lap
//!    length (a wheel circumference 1 % off drifts the odometer); a complete
//!    lap more than 2 % off means the wrong track and is an error.
//! 2. **Residual work, without differentiating speed**: the log is cut into
//!    segments of up to 8 s with one engine state (the first 2 s after a start,
//!    while the clutch takes up, are left out, and one sample is skipped
//!    between segments so that their noise is independent). Over a segment the
//!    simulator's net force, at the measured speed and position, does the work
//!    ∫M_eff·a_model ds while the measured kinetic energy changes by
//!    ½M_eff(v_end² − v_start²); the difference y = ∫F_extra ds is the work of
//!    whatever the model lacks (positive = extra resistance).
//! 3. **Candidates**, the contract's vocabulary, each a force whose integral
//!    over each segment is regressed on y: `speed-linear` f1·m·g·v,
//!    `constant-drag` F, `quadratic-drag` ½ρ·ΔCdA·v², `wind` (a wind w from φ
//!    on the shell, through the heading integrated from the track's
//!    curvature), `grade` (m·g·s on a lap stretch, located by scanning 25 m
//!    bins over stretches of 50–400 m), `cornering` k·m·a_y²/g and
//!    `drivetrain` (engine-on segments: the drive force scales with the
//!    efficiency).
//! 4. **Selection** as in the trace engine: AICc falls, nested F-test
//!    p < 0.001 (divided by the number of stretches scanned, for `grade`), the
//!    sign — for `wind` the direction within 45° — survives leaving any lap
//!    out; forward selection; pairs that each pass alone but of which neither
//!    keeps an interval excluding zero when fitted together are `undecidable`,
//!    reported with their combined extra force at the run's mean speed.
//! 5. **Gain**: leave one lap out, fit the rest, predict its residual force;
//!    and replay every lap freely from its logged start speed with the
//!    logged engine schedule, with and without the found effects.

use crate::diagnosis::{Diagnosis, Effect, FitSummary, FoundEffect, Heldout, Undecidable};
use crate::fit::{aicc, nonlinear_least_squares_scaled, t_quantile, LEVEL};
use crate::io::measurements::RunLog;
use crate::sim::engine::drive;
use crate::sim::race::Car;
use crate::sim::track::Track;
use crate::sim::vehicle::Extensions;
use nalgebra::DVector;
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

const SEG_INTERVALS: usize = 8;
const CLUTCH_SKIP_S: f64 = 2.0;
const BIN_M: f64 = 25.0;
const GRADE_MIN_BINS: usize = 2;
const GRADE_MAX_BINS: usize = 16;
const F_ALPHA: f64 = 0.001;

/// The lap alignment.
#[derive(Debug, Clone, Serialize)]
pub struct Alignment {
    pub laps: usize,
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
    let mean_scale = if complete.is_empty() {
        1.0
    } else {
        track.lap_m * complete.len() as f64 / complete.iter().sum::<f64>()
    };
    let scale: Vec<f64> = (0..starts.len())
        .map(|k| {
            complete
                .get(k)
                .map(|l| track.lap_m / l)
                .unwrap_or(mean_scale)
        })
        .collect();
    let mut x = vec![0.0; n];
    let mut lap_of = vec![0; n];
    let mut k = 0;
    for i in 0..n {
        while k + 1 < starts.len() && i >= starts[k + 1] {
            k += 1;
        }
        x[i] = k as f64 * track.lap_m + (d[i] - d[starts[k]]) * scale[k];
        lap_of[i] = k;
    }
    Ok(Alignment {
        laps: starts.len(),
        lap_m_logged: complete,
        scale,
        x,
        lap_of,
        starts,
    })
}

/// One energy-balance segment.
#[derive(Debug, Clone)]
pub struct Segment {
    pub lap: usize,
    pub engine: bool,
    pub length_m: f64,
    pub duration_s: f64,
    /// Work the model lacks, J (positive = extra resistance).
    pub y: f64,
    /// ∫ of the linear candidates' forces per unit coefficient, J.
    pub basis: [f64; 5],
    /// Distance covered in each 25 m bin of the lap.
    pub bins: Vec<f64>,
    /// (v, heading, Δs) at the trapezoid nodes, for the wind term.
    pub wind_nodes: Vec<(f64, f64, f64)>,
}

const B_SPEED: usize = 0;
const B_CONST: usize = 1;
const B_QUAD: usize = 2;
const B_CORNER: usize = 3;
const B_DRIVE: usize = 4;

/// Seconds since the engine last started, per row (∞ while off).
fn since_start(log: &RunLog) -> Vec<f64> {
    let mut since = vec![f64::INFINITY; log.t_s.len()];
    // A log that starts with the engine on has been running: treat it as engaged.
    let mut start = log.t_s[0] - 10.0;
    for (i, slot) in since.iter_mut().enumerate() {
        if log.engine[i] {
            if i > 0 && !log.engine[i - 1] {
                start = log.t_s[i];
            }
            *slot = log.t_s[i] - start;
        }
    }
    since
}

/// Cut the log into energy-balance segments.
pub fn segments(car: &Car, track: &Track, log: &RunLog, al: &Alignment) -> Vec<Segment> {
    let veh = &car.vehicle;
    let n = log.t_s.len();
    let n_bins = (track.lap_m / BIN_M).ceil() as usize;
    let since = since_start(log);
    let (m, g, rho) = (veh.mass_kg, veh.g_mps2, veh.air_density);
    // Per row: a_model, heading, a_y, drive force per unit efficiency, lap position.
    let rows: Vec<(f64, f64, f64, f64, f64)> = (0..n)
        .map(|i| {
            let (v, on) = (log.speed_mps[i], log.engine[i]);
            let p = track.at(al.x[i], 0);
            let lap_x = al.x[i].rem_euclid(track.lap_m);
            let (torque, per_eta) = if on {
                let omega = v / (veh.wheel_radius_m * (1.0 - veh.slip_rear));
                let d = drive(&car.engine, omega * veh.gear_ratio, since[i]);
                let eta = veh.ext.drivetrain.unwrap_or(veh.transmission_efficiency);
                (
                    d.engine_torque_nm * veh.gear_ratio * eta,
                    d.engine_torque_nm * veh.gear_ratio / veh.wheel_radius_m,
                )
            } else {
                (0.0, 0.0)
            };
            let first = veh.forces(v, &p, lap_x, torque, on, 0.0);
            let f = veh.forces(v, &p, lap_x, torque, on, first.accel_mps2);
            let ay = if p.radius_m != 0.0 {
                v * v / p.radius_m
            } else {
                0.0
            };
            (f.accel_mps2, p.heading_rad, ay, per_eta, lap_x)
        })
        .collect();
    let gaps: std::collections::HashSet<usize> = log.gaps.iter().copied().collect();
    let usable = |k: usize, on: bool| log.engine[k] == on && !(on && since[k] < CLUTCH_SKIP_S);
    let mut out = Vec::new();
    let mut i = 0;
    while i + 1 < n {
        let on = log.engine[i];
        if !usable(i, on) {
            i += 1;
            continue;
        }
        let mut j = i;
        while j + 1 < n
            && j - i < SEG_INTERVALS
            && usable(j + 1, on)
            && !gaps.contains(&(j + 1))
            && al.lap_of[j + 1] == al.lap_of[i]
        {
            j += 1;
        }
        if j - i >= 3 {
            let m_eff = veh.effective_mass(on);
            let mut seg = Segment {
                lap: al.lap_of[i],
                engine: on,
                length_m: al.x[j] - al.x[i],
                duration_s: log.t_s[j] - log.t_s[i],
                y: 0.0,
                basis: [0.0; 5],
                bins: vec![0.0; n_bins],
                wind_nodes: Vec::with_capacity(2 * (j - i)),
            };
            let mut model_work = 0.0;
            for k in i..j {
                let ds = al.x[k + 1] - al.x[k];
                let (a, b) = (rows[k], rows[k + 1]);
                let (va, vb) = (log.speed_mps[k], log.speed_mps[k + 1]);
                let avg = |fa: f64, fb: f64| 0.5 * (fa + fb) * ds;
                model_work += m_eff * avg(a.0, b.0);
                seg.basis[B_SPEED] += avg(m * g * va, m * g * vb);
                seg.basis[B_CONST] += ds;
                seg.basis[B_QUAD] += avg(0.5 * rho * va * va, 0.5 * rho * vb * vb);
                seg.basis[B_CORNER] += avg(m * a.2 * a.2 / g, m * b.2 * b.2 / g);
                seg.basis[B_DRIVE] += avg(a.3, b.3);
                seg.wind_nodes.push((va, a.1, 0.5 * ds));
                seg.wind_nodes.push((vb, b.1, 0.5 * ds));
                // Bin coverage of [lap_x, lap_x + ds), wrapping at the line.
                let (mut xa, xb) = (a.4, a.4 + ds);
                while xa < xb - 1e-9 {
                    let edge = ((xa / BIN_M).floor() + 1.0) * BIN_M;
                    let step = edge.min(xb) - xa;
                    let bin = (xa.rem_euclid(track.lap_m) / BIN_M).floor() as usize % n_bins;
                    seg.bins[bin] += step;
                    xa += step.max(1e-9);
                }
            }
            let ke = 0.5 * m_eff * (log.speed_mps[j].powi(2) - log.speed_mps[i].powi(2));
            seg.y = model_work - ke;
            out.push(seg);
        }
        i = j + 2;
    }
    out
}

/// A candidate as the fit sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Term {
    Linear(Effect, usize),
    Wind,
    /// A grade on lap bins [from, to) (to may exceed the bin count: it wraps).
    Grade(usize, usize),
}

impl Term {
    fn n_params(&self) -> usize {
        if *self == Term::Wind {
            2
        } else {
            1
        }
    }
    fn effect(&self) -> Effect {
        match self {
            Term::Linear(e, _) => *e,
            Term::Wind => Effect::Wind,
            Term::Grade(..) => Effect::Grade,
        }
    }
    fn scale(&self) -> Vec<f64> {
        match self {
            Term::Linear(Effect::SpeedLinear, _) => vec![1e-4],
            Term::Linear(Effect::ConstantDrag, _) => vec![0.1],
            Term::Linear(Effect::QuadraticDrag, _) => vec![1e-3],
            Term::Linear(Effect::Cornering, _) => vec![0.1],
            Term::Linear(_, _) => vec![0.01],
            Term::Wind => vec![0.5, 0.5],
            Term::Grade(..) => vec![1e-3],
        }
    }
}

fn grade_cover(seg: &Segment, from: usize, to: usize) -> f64 {
    let n = seg.bins.len();
    (from..to).map(|b| seg.bins[b % n]).sum()
}

/// Contribution of `term` with parameters `p` to segment `seg`'s y.
fn contribution(term: &Term, p: &[f64], seg: &Segment, car: &Car) -> f64 {
    let veh = &car.vehicle;
    match *term {
        Term::Linear(_, b) => p[0] * seg.basis[b],
        Term::Grade(a, b) => p[0] * veh.mass_kg * veh.g_mps2 * grade_cover(seg, a, b),
        Term::Wind => {
            let q = 0.5 * veh.air_density * veh.drag_area_m2;
            seg.wind_nodes
                .iter()
                .map(|&(v, psi, ds)| {
                    let air = v + p[0] * psi.cos() + p[1] * psi.sin();
                    q * (air * air.abs() - v * v) * ds
                })
                .sum()
        }
    }
}

/// A fit of some terms to some segments.
#[derive(Debug, Clone)]
pub struct RunFit {
    pub terms: Vec<Term>,
    pub params: Vec<f64>,
    pub covariance: nalgebra::DMatrix<f64>,
    pub sse: f64,
    pub n: usize,
}

impl RunFit {
    fn dof(&self) -> usize {
        self.n.saturating_sub(self.params.len()).max(1)
    }
    pub fn aicc(&self) -> f64 {
        aicc(self.sse, self.n, self.params.len())
    }
    fn offset(&self, k: usize) -> usize {
        self.terms[..k].iter().map(|t| t.n_params()).sum()
    }
    fn ci(&self, i: usize) -> [f64; 2] {
        let h = t_quantile(self.dof() as f64, LEVEL) * self.covariance[(i, i)].max(0.0).sqrt();
        [self.params[i] - h, self.params[i] + h]
    }
    fn predict(&self, seg: &Segment, car: &Car) -> f64 {
        self.terms
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let o = self.offset(k);
                contribution(t, &self.params[o..o + t.n_params()], seg, car)
            })
            .sum()
    }
}

/// Least squares of y on the terms over `segs` (weights: per metre, so long
/// and short segments count alike in force terms).
pub fn fit_terms(terms: &[Term], segs: &[&Segment], car: &Car) -> Option<RunFit> {
    let np: usize = terms.iter().map(|t| t.n_params()).sum();
    if np == 0 {
        let sse = segs.iter().map(|s| (s.y / s.length_m).powi(2)).sum();
        return Some(RunFit {
            terms: vec![],
            params: vec![],
            covariance: nalgebra::DMatrix::zeros(0, 0),
            sse,
            n: segs.len(),
        });
    }
    let scales: Vec<f64> = terms.iter().flat_map(|t| t.scale()).collect();
    let start = vec![0.0; np];
    let f = nonlinear_least_squares_scaled("run diagnosis", &start, &scales, segs.len(), |p| {
        DVector::from_iterator(
            segs.len(),
            segs.iter().map(|s| {
                let mut o = 0;
                let mut pred = 0.0;
                for t in terms {
                    pred += contribution(t, &p[o..o + t.n_params()], s, car);
                    o += t.n_params();
                }
                (s.y - pred) / s.length_m
            }),
        )
    })
    .ok()?;
    Some(RunFit {
        terms: terms.to_vec(),
        params: f.params.iter().copied().collect(),
        covariance: f.covariance.clone(),
        sse: f.sse(),
        n: segs.len(),
    })
}

fn f_p(small: &RunFit, big: &RunFit) -> f64 {
    let q = (big.params.len() - small.params.len()).max(1) as f64;
    let d2 = big.dof() as f64;
    if big.sse <= 0.0 {
        return 0.0;
    }
    let f = ((small.sse - big.sse).max(0.0) / q) / (big.sse / d2);
    1.0 - FisherSnedecor::new(q, d2).expect("F").cdf(f)
}

/// The best grade stretch given the current fit: the scan's SSE reduction of a
/// one-column regression on the current residuals.
fn scan_grade(
    current: &RunFit,
    segs: &[&Segment],
    car: &Car,
    taken: &[Term],
) -> Option<(Term, usize)> {
    let n_bins = segs.first()?.bins.len();
    let resid: Vec<f64> = segs
        .iter()
        .map(|s| (s.y - current.predict(s, car)) / s.length_m)
        .collect();
    let mg = car.vehicle.mass_kg * car.vehicle.g_mps2;
    let mut best: Option<(f64, Term)> = None;
    let mut count = 0;
    for from in 0..n_bins {
        for len in GRADE_MIN_BINS..=GRADE_MAX_BINS {
            let term = Term::Grade(from, from + len);
            count += 1;
            if taken
                .iter()
                .any(|t| matches!(t, Term::Grade(a, b) if from < *b && *a < from + len))
            {
                continue;
            }
            let (mut sxx, mut sxy) = (0.0, 0.0);
            for (s, r) in segs.iter().zip(&resid) {
                let x = mg * grade_cover(s, from, from + len) / s.length_m;
                sxx += x * x;
                sxy += x * r;
            }
            if sxx > 0.0 {
                let gain = sxy * sxy / sxx;
                if best.as_ref().is_none_or(|(g, _)| gain > *g) {
                    best = Some((gain, term));
                }
            }
        }
    }
    best.map(|(_, t)| (t, count))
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
    pub stable: Option<bool>,
    pub passed: bool,
    pub note: String,
}

fn direction_deg(wx: f64, wy: f64) -> f64 {
    wy.atan2(wx).to_degrees().rem_euclid(360.0)
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// Try adding `term` to `current`.
fn trial(
    term: Term,
    current: &RunFit,
    segs: &[&Segment],
    car: &Car,
    laps: usize,
    threshold: f64,
) -> (RunTrial, Option<RunFit>) {
    let mut terms = current.terms.clone();
    terms.push(term);
    let fail = |note: &str| RunTrial {
        effect: term.effect(),
        value: None,
        ci95: None,
        delta_aicc: None,
        p_value: None,
        p_threshold: threshold,
        stable: None,
        passed: false,
        note: note.into(),
    };
    let Some(big) = fit_terms(&terms, segs, car) else {
        return (fail("cannot be identified from this run"), None);
    };
    let o = big.offset(terms.len() - 1);
    let (value, ci) = if term == Term::Wind {
        let (wx, wy) = (big.params[o], big.params[o + 1]);
        let w = wx.hypot(wy);
        // Interval of the speed by propagating the 2×2 covariance onto |w|.
        let (c00, c01, c11) = (
            big.covariance[(o, o)],
            big.covariance[(o, o + 1)],
            big.covariance[(o + 1, o + 1)],
        );
        let var = if w > 0.0 {
            (wx * wx * c00 + 2.0 * wx * wy * c01 + wy * wy * c11) / (w * w)
        } else {
            c00
        };
        let h = t_quantile(big.dof() as f64, LEVEL) * var.max(0.0).sqrt();
        (w, [w - h, w + h])
    } else {
        (big.params[o], big.ci(o))
    };
    let delta = big.aicc() - current.aicc();
    let p = f_p(current, &big);
    let stable = if laps >= 3 {
        let full_dir = if term == Term::Wind {
            direction_deg(big.params[o], big.params[o + 1])
        } else {
            0.0
        };
        Some((0..laps).all(|left| {
            let rest: Vec<&Segment> = segs.iter().copied().filter(|s| s.lap != left).collect();
            match fit_terms(&terms, &rest, car) {
                Some(f) if term == Term::Wind => {
                    angle_diff_deg(direction_deg(f.params[o], f.params[o + 1]), full_dir) <= 45.0
                }
                Some(f) => f.params[o].signum() == big.params[o].signum(),
                None => false,
            }
        }))
    } else {
        None
    };
    let excludes_zero = ci[0] > 0.0 || ci[1] < 0.0;
    let passed = delta < 0.0 && p < threshold && stable != Some(false) && excludes_zero;
    let note = if passed {
        "kept".to_string()
    } else if delta >= 0.0 {
        "AICc does not fall".into()
    } else if p >= threshold {
        format!("F-test p = {p:.1e} ≥ {threshold:.1e}")
    } else if stable == Some(false) {
        "not stable when a lap is left out".into()
    } else {
        "its interval includes zero".into()
    };
    (
        RunTrial {
            effect: term.effect(),
            value: Some(value),
            ci95: Some(ci),
            delta_aicc: Some(delta),
            p_value: Some(p),
            p_threshold: threshold,
            stable,
            passed,
            note,
        },
        Some(big),
    )
}

/// The whole run diagnosis.
#[derive(Debug, Clone)]
pub struct RunDiagnosis {
    pub alignment: Alignment,
    pub segments: usize,
    pub baseline: RunFit,
    pub extended: RunFit,
    pub trials: Vec<RunTrial>,
    pub diagnosis: Diagnosis,
    /// The found effects as sheet extensions.
    pub extensions: Vec<serde_json::Value>,
    /// Mean residual force per lap bin of 100 m, N (baseline), for plots.
    pub residual_by_position: Vec<(f64, f64)>,
    pub mean_speed_mps: f64,
}

fn linear_terms() -> Vec<Term> {
    vec![
        Term::Linear(Effect::SpeedLinear, B_SPEED),
        Term::Linear(Effect::ConstantDrag, B_CONST),
        Term::Linear(Effect::QuadraticDrag, B_QUAD),
        Term::Linear(Effect::Cornering, B_CORNER),
        Term::Linear(Effect::Drivetrain, B_DRIVE),
    ]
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

pub fn diagnose_run(
    car: &Car,
    track: &Track,
    log: &RunLog,
    input: &str,
) -> Result<RunDiagnosis, String> {
    let al = align(log, track)?;
    let all = segments(car, track, log, &al);
    if all.len() < 20 {
        return Err(format!(
            "only {} usable segments; a run diagnosis needs at least 20",
            all.len()
        ));
    }
    let segs: Vec<&Segment> = all.iter().collect();
    let laps = al.laps;
    let baseline = fit_terms(&[], &segs, car).expect("the baseline has no parameters");
    let has_engine = segs.iter().any(|s| s.engine);
    let has_corners = segs.iter().any(|s| s.basis[B_CORNER] > 0.0);
    let mut pool: Vec<Term> = linear_terms()
        .into_iter()
        .filter(|t| match t {
            Term::Linear(Effect::Drivetrain, _) => has_engine,
            Term::Linear(Effect::Cornering, _) => has_corners,
            _ => true,
        })
        .collect();
    pool.push(Term::Wind);

    // Alone against the baseline.
    let mut trials = Vec::new();
    let mut passing = Vec::new();
    for &t in &pool {
        let (tr, _) = trial(t, &baseline, &segs, car, laps, F_ALPHA);
        if tr.passed {
            passing.push(t);
        }
        trials.push(tr);
    }
    if let Some((g, count)) = scan_grade(&baseline, &segs, car, &[]) {
        let (tr, _) = trial(g, &baseline, &segs, car, laps, F_ALPHA / count as f64);
        if tr.passed {
            passing.push(g);
        }
        trials.push(tr);
    }

    // Undecidable pairs among the single-parameter candidates.
    let mut undecidable = Vec::new();
    let mut blocked: Vec<Term> = Vec::new();
    let mean_speed = segs.iter().map(|s| s.length_m).sum::<f64>()
        / segs.iter().map(|s| s.duration_s).sum::<f64>();
    for (i, &a) in passing.iter().enumerate() {
        for &b in &passing[i + 1..] {
            if a.n_params() != 1
                || b.n_params() != 1
                || matches!(a, Term::Grade(..))
                || matches!(b, Term::Grade(..))
            {
                continue;
            }
            let joint = fit_terms(&[a, b], &segs, car);
            let why = match &joint {
                None => Some("fitted together they cannot be separated (singular)".to_string()),
                Some(j) => {
                    let (ca, cb) = (j.ci(0), j.ci(1));
                    let ex = |c: [f64; 2]| c[0] > 0.0 || c[1] < 0.0;
                    (!ex(ca) && !ex(cb)).then(|| {
                        // Their combined extra force at the run's mean speed, with its interval.
                        let per_m = |t: Term| match t {
                            Term::Linear(_, b) => segs.iter().map(|s| s.basis[b]).sum::<f64>() / segs.iter().map(|s| s.length_m).sum::<f64>(),
                            _ => 0.0,
                        };
                        let g = [per_m(a), per_m(b)];
                        let f = j.params[0] * g[0] + j.params[1] * g[1];
                        let var = g[0] * g[0] * j.covariance[(0, 0)] + 2.0 * g[0] * g[1] * j.covariance[(0, 1)] + g[1] * g[1] * j.covariance[(1, 1)];
                        let h = t_quantile(j.dof() as f64, LEVEL) * var.max(0.0).sqrt();
                        format!(
                            "each explains the run alone, but fitted together neither interval excludes zero; together they add {f:.3} N [{:.3}, {:.3}] at the mean speed {:.1} km/h",
                            f - h,
                            f + h,
                            mean_speed * 3.6
                        )
                    })
                }
            };
            if let Some(why) = why {
                undecidable.push(Undecidable {
                    effects: vec![a.effect(), b.effect()],
                    why,
                });
                blocked.extend([a, b]);
            }
        }
    }

    // Forward selection; grade may be added twice (a missing hill is a rise and a fall).
    let mut current = baseline.clone();
    let mut found: Vec<RunTrial> = Vec::new();
    // Every candidate not blocked is re-tested given the ones already chosen:
    // a large effect can mask a smaller one in the tests against the baseline.
    let mut remaining: Vec<Term> = pool
        .iter()
        .copied()
        .filter(|t| !blocked.contains(t))
        .collect();
    let grade_allowed = true;
    let mut grades = 0;
    loop {
        let mut best: Option<(RunTrial, RunFit, Term)> = None;
        let consider = |t: Term, thr: f64, best: &mut Option<(RunTrial, RunFit, Term)>| {
            let (tr, f) = trial(t, &current, &segs, car, laps, thr);
            if let (true, Some(f)) = (tr.passed, f) {
                if best.as_ref().is_none_or(|(_, bf, _)| f.aicc() < bf.aicc()) {
                    *best = Some((tr, f, t));
                }
            }
        };
        for &t in &remaining {
            consider(t, F_ALPHA, &mut best);
        }
        if grade_allowed && grades < 2 {
            if let Some((g, count)) = scan_grade(&current, &segs, car, &current.terms) {
                consider(g, F_ALPHA / count as f64, &mut best);
            }
        }
        match best {
            Some((tr, f, t)) => {
                if matches!(t, Term::Grade(..)) {
                    grades += 1;
                } else {
                    remaining.retain(|r| *r != t);
                }
                found.push(tr);
                current = f;
            }
            None => break,
        }
    }
    // A selected force of the speed family that another passing one could
    // replace (AICc within 2, Burnham & Anderson's "substantial support") is
    // not identified either: it joins the undecidable groups and is dropped.
    let family = |t: &Term| {
        matches!(
            t,
            Term::Linear(
                Effect::SpeedLinear | Effect::ConstantDrag | Effect::QuadraticDrag,
                _
            )
        )
    };
    let mut dropped = false;
    for t in current.terms.clone() {
        if !family(&t) {
            continue;
        }
        for &alt in passing.iter().filter(|a| family(a) && **a != t) {
            let swapped: Vec<Term> = current
                .terms
                .iter()
                .map(|x| if *x == t { alt } else { *x })
                .collect();
            if let Some(f) = fit_terms(&swapped, &segs, car) {
                if f.aicc() <= current.aicc() + 2.0 {
                    undecidable.push(Undecidable {
                        effects: vec![t.effect(), alt.effect()],
                        why: format!(
                            "{} was selected, but {} explains the run as well (AICc {:+.1}); over this speed band they look alike",
                            crate::diagnose::effect_name(t.effect()),
                            crate::diagnose::effect_name(alt.effect()),
                            f.aicc() - current.aicc()
                        ),
                    });
                    let idx = current.terms.iter().position(|x| *x == t).unwrap();
                    found.remove(idx);
                    let kept: Vec<Term> =
                        current.terms.iter().copied().filter(|x| *x != t).collect();
                    current = fit_terms(&kept, &segs, car).unwrap_or_else(|| baseline.clone());
                    dropped = true;
                    break;
                }
            }
        }
        if dropped {
            break;
        }
    }
    let extended = current;

    // Effects in the contract's units, and as sheet extensions.
    let n_bins = segs[0].bins.len();
    let sheet_eta = car.vehicle.transmission_efficiency;
    let mut effects = Vec::new();
    let mut extensions = Vec::new();
    for (k, t) in extended.terms.iter().enumerate() {
        let o = extended.offset(k);
        let tr = &found[k];
        let (mut value, mut ci) = (tr.value.unwrap_or(0.0), tr.ci95);
        let (mut from_deg, mut from_m, mut to_m) = (None, None, None);
        match *t {
            Term::Wind => {
                from_deg = Some(direction_deg(extended.params[o], extended.params[o + 1]))
            }
            Term::Grade(a, b) => {
                from_m = Some((a % n_bins) as f64 * BIN_M);
                to_m = Some(((b - 1) % n_bins + 1) as f64 * BIN_M);
            }
            Term::Linear(Effect::Drivetrain, _) => {
                // The fitted parameter is the efficiency shortfall.
                value = sheet_eta - value;
                ci = ci.map(|[lo, hi]| [sheet_eta - hi, sheet_eta - lo]);
            }
            _ => {}
        }
        let e = t.effect();
        effects.push(FoundEffect {
            effect: e,
            value,
            unit: unit_of(e).into(),
            ci95: ci,
            delta_aicc: tr.delta_aicc.unwrap_or(0.0),
            p_value: tr.p_value.unwrap_or(1.0),
            from_deg,
            from_m,
            to_m,
        });
        let mut x = serde_json::json!({
            "effect": crate::diagnose::effect_name(e), "value": value, "unit": unit_of(e), "ci95": ci,
            "source": {"kind": "fitted", "input": input, "method": "diagnose"}
        });
        if let Some(d) = from_deg {
            x["from_deg"] = serde_json::json!(d);
        }
        if let (Some(a), Some(b)) = (from_m, to_m) {
            x["from_m"] = serde_json::json!(a);
            x["to_m"] = serde_json::json!(b);
        }
        extensions.push(x);
    }

    // Held out: leave one lap out.
    let heldout = |terms: &[Term]| -> Option<f64> {
        if laps < 2 {
            return None;
        }
        let (mut sse, mut n) = (0.0, 0usize);
        for left in 0..laps {
            let train: Vec<&Segment> = segs.iter().copied().filter(|s| s.lap != left).collect();
            let test: Vec<&Segment> = segs.iter().copied().filter(|s| s.lap == left).collect();
            let f = fit_terms(terms, &train, car)?;
            for s in test {
                sse += ((s.y - f.predict(s, car)) / s.length_m).powi(2);
                n += 1;
            }
        }
        Some((sse / n.max(1) as f64).sqrt())
    };
    let hb = heldout(&[]);
    let he = if extended.terms.is_empty() {
        hb
    } else {
        heldout(&extended.terms)
    };
    let rmse = |f: &RunFit| (f.sse / f.n as f64).sqrt();
    let names = |f: &RunFit| -> Vec<String> {
        std::iter::once("sheet model".to_string())
            .chain(
                f.terms
                    .iter()
                    .map(|t| crate::diagnose::effect_name(t.effect())),
            )
            .collect()
    };
    let diagnosis = Diagnosis {
        baseline: FitSummary {
            terms: names(&baseline),
            rmse: rmse(&baseline),
            aicc: baseline.aicc(),
        },
        effects,
        undecidable,
        extended: FitSummary {
            terms: names(&extended),
            rmse: rmse(&extended),
            aicc: extended.aicc(),
        },
        heldout: Heldout {
            baseline_rmse: hb.unwrap_or(f64::NAN),
            extended_rmse: he.unwrap_or(f64::NAN),
            scheme: "leave one lap out; residual force per segment, N".into(),
        },
    };
    // Residual force of the baseline by lap position (100 m bins), for plots.
    let mut by = vec![(0.0, 0.0); (track.lap_m / 100.0).ceil() as usize];
    for s in &segs {
        let centre = s
            .bins
            .iter()
            .enumerate()
            .map(|(b, d)| (b as f64 + 0.5) * BIN_M * d)
            .sum::<f64>()
            / s.length_m;
        let k = ((centre / 100.0) as usize).min(by.len() - 1);
        by[k].0 += s.y / s.length_m;
        by[k].1 += 1.0;
    }
    let residual_by_position = by
        .iter()
        .enumerate()
        .filter(|(_, b)| b.1 > 0.0)
        .map(|(k, b)| ((k as f64 + 0.5) * 100.0, b.0 / b.1))
        .collect();
    let mut trials_all = trials;
    trials_all.extend(found.iter().skip(1).cloned());
    Ok(RunDiagnosis {
        alignment: al,
        segments: segs.len(),
        baseline,
        extended,
        trials: trials_all,
        diagnosis,
        extensions,
        residual_by_position,
        mean_speed_mps: mean_speed,
    })
}

/// A fit's terms as model extensions (for the replay).
pub fn extensions_of(fit: &RunFit, car: &Car, n_bins: usize) -> Extensions {
    let mut ext = car.vehicle.ext.clone();
    for (k, t) in fit.terms.iter().enumerate() {
        let o = fit.offset(k);
        let p = fit.params[o];
        match *t {
            Term::Linear(Effect::SpeedLinear, _) => ext.speed_linear += p,
            Term::Linear(Effect::ConstantDrag, _) => ext.constant_drag += p,
            Term::Linear(Effect::QuadraticDrag, _) => ext.quadratic_cda += p,
            Term::Linear(Effect::Cornering, _) => ext.cornering += p,
            Term::Linear(Effect::Drivetrain, _) => {
                ext.drivetrain = Some(
                    ext.drivetrain
                        .unwrap_or(car.vehicle.transmission_efficiency)
                        - p,
                )
            }
            Term::Linear(..) => {}
            Term::Wind => {
                let (wx, wy) = (fit.params[o], fit.params[o + 1]);
                ext.wind = Some((wx.hypot(wy), wy.atan2(wx)));
            }
            Term::Grade(a, b) => {
                let (from, to) = (
                    (a % n_bins) as f64 * BIN_M,
                    ((b - 1) % n_bins + 1) as f64 * BIN_M,
                );
                if to > from {
                    ext.grade.push((from, to, p));
                } else {
                    // A stretch across the line: two pieces.
                    ext.grade.push((from, n_bins as f64 * BIN_M, p));
                    ext.grade.push((0.0, to, p));
                }
            }
        }
    }
    ext
}

/// Refit the extended model without lap `left` (the held-out replay's model).
pub fn fit_without_lap(
    d: &RunDiagnosis,
    segs: &[Segment],
    car: &Car,
    left: usize,
) -> Option<RunFit> {
    let train: Vec<&Segment> = segs.iter().filter(|s| s.lap != left).collect();
    fit_terms(&d.extended.terms, &train, car)
}

/// Free replay of every lap from its logged start: speed RMSE (km/h) and km/L.
#[derive(Debug, Clone, Serialize)]
pub struct Replay {
    pub speed_rmse_kmh: f64,
    pub per_lap_rmse_kmh: Vec<f64>,
    pub fuel_l: f64,
    pub km_per_l: f64,
    #[serde(skip)]
    pub speed_kmh: Vec<f64>,
}

pub fn replay(car: &Car, track: &Track, log: &RunLog, al: &Alignment) -> Replay {
    let n = log.t_s.len();
    let since = since_start(log);
    let mut sim = vec![0.0; n];
    let (mut fuel, mut per_lap) = (0.0, Vec::new());
    for k in 0..al.starts.len() {
        let a = al.starts[k];
        let b = if k + 1 < al.starts.len() {
            al.starts[k + 1]
        } else {
            n - 1
        };
        if b <= a {
            continue;
        }
        let (v, f) = car.replay(
            track,
            al.x[a],
            log.speed_mps[a],
            &log.t_s[a..=b],
            &log.engine[a..=b],
            since[a].min(1e6),
        );
        fuel += f;
        let mut se = 0.0;
        for (i, vs) in (a..=b).zip(&v) {
            sim[i] = vs * 3.6;
            se += (vs * 3.6 - log.speed_mps[i] * 3.6).powi(2);
        }
        per_lap.push((se / (b - a + 1) as f64).sqrt());
    }
    let se: f64 = (0..n)
        .map(|i| (sim[i] - log.speed_mps[i] * 3.6).powi(2))
        .sum();
    let dist_km = (al.x[n - 1] - al.x[0]) / 1000.0;
    Replay {
        speed_rmse_kmh: (se / n as f64).sqrt(),
        per_lap_rmse_kmh: per_lap,
        fuel_l: fuel,
        km_per_l: if fuel > 0.0 { dist_km / fuel } else { 0.0 },
        speed_kmh: sim,
    }
}

//! Multiple shooting: the race diagnosis's output-error fit over every logged
//! sample.
//!
//! The log is cut into arcs of about [`ARC_S`] seconds. Each arc is
//! integrated by the simulator's own RK4 step ([`Car::advance`]: vehicle,
//! engine, clutch take-up, the candidate extensions) from its own start speed
//! v₀ (a nuisance parameter), and every logged speed inside it is a residual
//! r_i = v_log,i − v_model(t_i). Each engine start or stop is a nuisance
//! time τ inside the logged second in which the logged state changed
//! (t_{k−1} < τ ≤ t_k).
//!
//! Sensitivities (the Gauss–Newton Jacobian) come from the variational
//! equation along the arc, δv̇ = λ(t)·δv + u_c(t), with λ = ∂a/∂v (a central
//! difference of the model's acceleration) and u_c the acceleration of one
//! unit of candidate c (Bock's multiple shooting, "Recent advances in
//! parameter identification techniques for ODE", 1983). Over one step h the
//! exact solution for frozen λ and u is δv ← e^{λh}·δv + u·(e^{λh} − 1)/λ.
//! The switch times' columns are forward differences of whole arcs.
//!
//! Nuisances are local to an arc, so the global problem is solved with them
//! projected out arc by arc (Frisch–Waugh–Lovell: r̃ = (I − QQᵀ)r,
//! X̃ = (I − QQᵀ)X with QR = N_a the arc's nuisance columns); the
//! nuisance step follows from δn = R⁻¹Qᵀ(r − Xδθ).

use super::whiten_in_place;
use crate::diagnose::Effect;
use crate::sim::race::Car;
use crate::sim::track::Track;
use nalgebra::{DMatrix, DVector};

/// Longest RK4 step inside an arc, s (the study `arc_step_converges` shows
/// the speeds within 1e-4 km/h of a 0.05 s reference).
pub const ARC_STEP_S: f64 = 0.25;
/// Target arc length, s: long enough that each arc's start speed is well
/// determined, short enough that a model error cannot drift far.
pub const ARC_S: f64 = 20.0;
/// Samples on either side of an arc boundary that must hold one engine
/// state, so that every switch has data on both sides inside its arc.
const CLEAR: usize = 2;
/// Forward-difference step of a switch time, s.
const TAU_EPS: f64 = 0.01;
/// Length of a grade bin on the lap, m.
pub const BIN_M: f64 = 25.0;

/// Column indices of the candidate forces' sensitivities.
pub const C_SPEED: usize = 0;
pub const C_CONST: usize = 1;
pub const C_QUAD: usize = 2;
pub const C_CORNER: usize = 3;
pub const C_DRIVE: usize = 4;
pub const C_WX: usize = 5;
pub const C_WY: usize = 6;
/// The odometer scale: ∂v/∂(relative change of every arc's start position).
pub const C_ODO: usize = 7;
/// First grade bin's column.
pub const C_BIN0: usize = 8;

/// The log as the fit sees it (aligned race position).
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    pub t: &'a [f64],
    pub x: &'a [f64],
    pub v: &'a [f64],
    pub engine: &'a [bool],
    pub lap: &'a [usize],
}

/// One shooting arc: data samples `first..end`.
#[derive(Debug, Clone)]
pub struct Arc {
    pub lap: usize,
    pub first: usize,
    pub end: usize,
    /// Sample indices k (first < k < end) where the logged engine state differs from k − 1.
    pub switches: Vec<usize>,
}

/// Cut the log into arcs: from sample `start`, about [`ARC_S`] seconds each,
/// cut where the engine state holds for [`CLEAR`] samples on either side, at
/// a lap start where possible, and always at a gap in time.
pub fn arcs(s: &Samples, gaps: &[usize], start: usize) -> Vec<Arc> {
    let n = s.t.len();
    let clear = |c: usize| {
        let a = c.saturating_sub(CLEAR);
        let b = (c + CLEAR).min(n - 1);
        (a..=b).all(|k| s.engine[k] == s.engine[c])
    };
    let mut out = Vec::new();
    let mut i = start;
    while i + 3 < n {
        let mut c = i + 1;
        let mut cut = n;
        while c < n {
            if gaps.contains(&c) {
                cut = c;
                break;
            }
            let lap_start = s.lap[c] != s.lap[c - 1];
            let long = s.t[c] - s.t[i] >= ARC_S;
            let too_long = s.t[c] - s.t[i] >= 2.5 * ARC_S;
            if c >= i + 4 && ((lap_start || long) && clear(c) || too_long) {
                cut = c;
                break;
            }
            c += 1;
        }
        if cut - i >= 4 {
            out.push(Arc {
                lap: s.lap[i],
                first: i,
                end: cut,
                switches: (i + 1..cut)
                    .filter(|&k| s.engine[k] != s.engine[k - 1])
                    .collect(),
            });
        }
        i = cut;
    }
    out
}

/// One integrated arc.
#[derive(Debug, Clone)]
pub struct Shot {
    /// Model speed at each sample first..=last, m/s.
    pub v: Vec<f64>,
    pub fuel_l: f64,
    /// Sensitivity of each sample's speed to v₀ and to the start position x₀
    /// (per m), then to each candidate column.
    pub d_v0: Vec<f64>,
    pub d_x0: Vec<f64>,
    pub cols: Vec<Vec<f64>>,
}

/// The candidate accelerations per unit coefficient at one instant.
fn forcing(
    car: &Car,
    inst: &crate::sim::race::Instant,
    v: f64,
    on: bool,
    lap_x: f64,
    u: &mut [f64],
) {
    let veh = &car.vehicle;
    let (m, g, me) = (veh.mass_kg, veh.g_mps2, inst.mass_eff_kg);
    let p = &inst.point;
    u[C_SPEED] = -v * m * g * p.cos_grade / me;
    u[C_CONST] = -1.0 / me;
    u[C_QUAD] = -0.5 * veh.air_density * v * v / me;
    let ay = if p.radius_m != 0.0 {
        v * v / p.radius_m - g * p.bank_rad.sin()
    } else {
        0.0
    };
    u[C_CORNER] = -m * ay * ay / g / me;
    u[C_DRIVE] = if on { inst.drive_per_eta_n / me } else { 0.0 };
    let air = match veh.ext.wind {
        Some((w, from)) => v + w * (p.heading_rad - from).cos(),
        None => v,
    };
    let k = 2.0 * 0.5 * veh.air_density * veh.drag_area_m2 * air.abs() / me;
    u[C_WX] = -k * p.heading_rad.cos();
    u[C_WY] = -k * p.heading_rad.sin();
    u[C_ODO] = 0.0;
    for x in u[C_BIN0..].iter_mut() {
        *x = 0.0;
    }
    let n_bins = u.len() - C_BIN0;
    if n_bins > 0 {
        let b = ((lap_x / BIN_M).floor() as usize).min(n_bins - 1);
        u[C_BIN0 + b] = -m * g / me;
    }
}

/// Integrate from sample `first` (position `x0`, speed `v0`, engine as logged there,
/// `since_on0` s after the last start) to sample `last`, switching at the
/// times `taus[k]` (t_{k−1} < τ ≤ t_k for a change at sample k); with `n_cols` > 0 also the sensitivities.
#[allow(clippy::too_many_arguments)]
pub fn shoot(
    car: &Car,
    track: &Track,
    s: &Samples,
    first: usize,
    last: usize,
    x0: f64,
    v0: f64,
    since_on0: f64,
    taus: &[f64],
    n_cols: usize,
) -> Shot {
    let slip = car.engine.clutch_slip_time_s;
    let (mut x, mut v) = (x0, v0.max(0.0));
    let mut on = s.engine[first];
    let mut since_on = since_on0;
    let mut hint = 0usize;
    let mut a_prev = car
        .instant(track, &mut hint, x, v, on, since_on, 0.0)
        .accel_mps2;
    let mut fuel = 0.0;
    let mut shot = Shot {
        v: Vec::with_capacity(last - first + 1),
        fuel_l: 0.0,
        d_v0: Vec::with_capacity(if n_cols > 0 { last - first + 1 } else { 0 }),
        d_x0: Vec::with_capacity(if n_cols > 0 { last - first + 1 } else { 0 }),
        cols: vec![Vec::with_capacity(last - first + 1); n_cols],
    };
    // Variational state (δx, δv) of each column; then v₀'s and x₀'s.
    let mut dx = vec![0.0; n_cols + 2];
    let mut dv = vec![0.0; n_cols + 2];
    let (i_v0, i_x0) = (n_cols, n_cols + 1);
    dv[i_v0] = 1.0;
    dx[i_x0] = 1.0;
    let mut u = vec![0.0; n_cols + 2];
    let record = |shot: &mut Shot, v: f64, dv: &[f64]| {
        shot.v.push(v);
        if n_cols > 0 {
            shot.d_v0.push(dv[i_v0]);
            shot.d_x0.push(dv[i_x0]);
            for (c, x) in shot.cols.iter_mut().zip(dv) {
                c.push(*x);
            }
        }
    };
    record(&mut shot, v, &dv);
    for k in first..last {
        let (ta, tb) = (s.t[k], s.t[k + 1]);
        let pieces: [(f64, f64, bool); 2] = if s.engine[k + 1] != s.engine[k] {
            let tau = taus[k + 1].clamp(ta, tb);
            [(ta, tau, s.engine[k]), (tau, tb, s.engine[k + 1])]
        } else {
            [(ta, tb, s.engine[k]), (tb, tb, s.engine[k])]
        };
        for (a, b, state) in pieces {
            if state != on {
                on = state;
                if on {
                    since_on = 0.0;
                    fuel += car.engine.start_fuel_l;
                }
            }
            let mut rem = b - a;
            while rem > 1e-12 {
                let mut h = rem.min(ARC_STEP_S);
                if on && since_on < slip {
                    h = h.min(slip / 10.0).min(slip - since_on).max(1e-9);
                }
                if n_cols > 0 {
                    // δx' = δv, δv' = λ_x·δx + λ_v·δv + u_c, the Jacobian frozen
                    // over the step (central differences: ±1e-4 m/s, and over
                    // the step's own length in x so that a curve's start is seen), Heun's step.
                    let i1 = car.instant(track, &mut hint, x, v, on, since_on, a_prev);
                    let ev = 1e-4;
                    let a = |xx: f64, vv: f64, hint: &mut usize| {
                        car.instant(track, hint, xx, vv, on, since_on, a_prev)
                            .accel_mps2
                    };
                    let lv = (a(x, v + ev, &mut hint) - a(x, (v - ev).max(0.0), &mut hint))
                        / (v + ev - (v - ev).max(0.0));
                    let ex = (0.5 * h * v).max(0.5);
                    let lx = (a(x + ex, v, &mut hint) - a(x - ex, v, &mut hint)) / (2.0 * ex);
                    forcing(car, &i1, v, on, x.rem_euclid(track.lap_m), &mut u[..n_cols]);
                    for c in 0..n_cols + 2 {
                        let (x0, v0, uc) = (dx[c], dv[c], u[c]);
                        let (k1x, k1v) = (v0, lx * x0 + lv * v0 + uc);
                        let (x2, v2) = (x0 + h * k1x, v0 + h * k1v);
                        let (k2x, k2v) = (v2, lx * x2 + lv * v2 + uc);
                        dx[c] = x0 + 0.5 * h * (k1x + k2x);
                        dv[c] = v0 + 0.5 * h * (k1v + k2v);
                    }
                }
                let (x1, v1, f) = car.advance(track, &mut hint, x, v, on, since_on, a_prev, h);
                a_prev = (v1 - v) / h;
                x = x1;
                v = v1.max(0.0);
                fuel += f;
                if on {
                    since_on += h;
                }
                rem -= h;
            }
        }
        record(&mut shot, v, &dv);
    }
    shot.fuel_l = fuel;
    shot
}

/// A candidate as the fit sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Term {
    /// One sensitivity column (speed-linear, constant-drag, quadratic-drag, cornering, drivetrain).
    Linear(Effect, usize),
    /// (w_x, w_y): the wind's velocity components it blows from.
    Wind,
    /// A missing hill that closes on the lap: slope s over `up` bins from
    /// bin `from`, then −s·up/down over the next `down` bins (indices wrap).
    Hill { from: usize, up: usize, down: usize },
}

impl Term {
    pub fn n_params(&self) -> usize {
        if *self == Term::Wind {
            2
        } else {
            1
        }
    }
    pub fn effect(&self) -> Effect {
        match self {
            Term::Linear(e, _) => *e,
            Term::Wind => Effect::Wind,
            Term::Hill { .. } => Effect::Grade,
        }
    }
    /// The term's columns, as weighted sums of the candidate columns.
    pub fn columns(&self, n_bins: usize) -> Vec<Vec<(usize, f64)>> {
        match *self {
            Term::Linear(_, c) => vec![vec![(c, 1.0)]],
            Term::Wind => vec![vec![(C_WX, 1.0)], vec![(C_WY, 1.0)]],
            Term::Hill { from, up, down } => {
                let k = up as f64 / down as f64;
                vec![(from..from + up)
                    .map(|b| (C_BIN0 + b % n_bins, 1.0))
                    .chain((from + up..from + up + down).map(|b| (C_BIN0 + b % n_bins, -k)))
                    .collect()]
            }
        }
    }
    /// The lap bins a hill covers.
    pub fn bins(&self, n_bins: usize) -> Vec<usize> {
        match *self {
            Term::Hill { from, up, down } => (from..from + up + down).map(|b| b % n_bins).collect(),
            _ => vec![],
        }
    }
    /// A hill's rise and fall as (from_m, to_m, slope per unit s) pieces on
    /// the lap, split at the line.
    pub fn grade_pieces(&self, n_bins: usize, lap_m: f64) -> Vec<(f64, f64, f64)> {
        let Term::Hill { from, up, down } = *self else {
            return vec![];
        };
        let k = up as f64 / down as f64;
        let span = n_bins as f64 * BIN_M;
        let mut out = Vec::new();
        for (a, b, w) in [(from, from + up, 1.0), (from + up, from + up + down, -k)] {
            let (x0, x1) = (a as f64 * BIN_M, b as f64 * BIN_M);
            if x1 <= span {
                out.push((x0, x1.min(lap_m.max(span)), w));
            } else if x0 >= span {
                out.push((x0 - span, x1 - span, w));
            } else {
                out.push((x0, lap_m.max(span), w));
                out.push((0.0, x1 - span, w));
            }
        }
        out
    }
}

/// The car with `terms` at `theta` added to its own extensions.
pub fn extended_car(car: &Car, terms: &[Term], theta: &[f64], n_bins: usize, lap_m: f64) -> Car {
    let mut c = car.clone();
    let ext = &mut c.vehicle.ext;
    let mut o = 0;
    for t in terms {
        let p = &theta[o..o + t.n_params()];
        o += t.n_params();
        match *t {
            Term::Linear(Effect::SpeedLinear, _) => ext.speed_linear += p[0],
            Term::Linear(Effect::ConstantDrag, _) => ext.constant_drag += p[0],
            Term::Linear(Effect::QuadraticDrag, _) => ext.quadratic_cda += p[0],
            Term::Linear(Effect::Cornering, _) => ext.cornering += p[0],
            Term::Linear(Effect::Drivetrain, _) => {
                ext.drivetrain = Some(
                    ext.drivetrain
                        .unwrap_or(car.vehicle.transmission_efficiency)
                        + p[0],
                )
            }
            Term::Linear(..) => {}
            Term::Wind => {
                let (bx, by) = ext
                    .wind
                    .map(|(w, f)| (w * f.cos(), w * f.sin()))
                    .unwrap_or((0.0, 0.0));
                let (wx, wy) = (bx + p[0], by + p[1]);
                ext.wind = Some((wx.hypot(wy), wy.atan2(wx)));
            }
            Term::Hill { .. } => {
                for (a, b, w) in t.grade_pieces(n_bins, lap_m) {
                    ext.grade.push((a, b, w * p[0]));
                }
            }
        }
    }
    c
}

/// Seconds since the engine last started at sample `first` (0 while off):
/// the start at the fitted switch time `tau[k]` of the stretch's first
/// on-sample k, or `t_start` when the log begins with the engine on (1000 s
/// when that is unknown: long past the clutch take-up).
pub fn since_last_start(s: &Samples, first: usize, tau: &[f64], t_start: Option<f64>) -> f64 {
    if !s.engine[first] {
        return 0.0;
    }
    let mut k = first;
    while k > 0 && s.engine[k - 1] {
        k -= 1;
    }
    if k == 0 {
        t_start.map(|t0| s.t[first] - t0).unwrap_or(1e3)
    } else {
        s.t[first] - tau[k]
    }
}

/// Where each term's parameters start in a flattened θ.
pub fn term_offsets(terms: &[Term]) -> Vec<usize> {
    terms
        .iter()
        .scan(0, |o, t| {
            let at = *o;
            *o += t.n_params();
            Some(at)
        })
        .collect()
}

/// The fit's full state: terms and their parameters, every arc's start
/// speed, every switch time.
#[derive(Debug, Clone)]
pub struct State {
    pub terms: Vec<Term>,
    pub theta: Vec<f64>,
    pub v0: Vec<f64>,
    /// Relative correction of the odometer scale (every arc starts at x·(1 + odo)).
    pub odo: f64,
    /// τ for every sample index (meaningful where the logged state changes).
    pub tau: Vec<f64>,
}

/// The problem: the base car, the track, the samples and their arcs.
pub struct Problem<'a> {
    pub car: &'a Car,
    pub track: &'a Track,
    pub s: Samples<'a>,
    pub arcs: Vec<Arc>,
    pub n_bins: usize,
    /// Time the engine was last started before the log's first sample (it
    /// is on there and the race starts with it), s.
    pub t_start: Option<f64>,
    /// Bounds of the odometer correction (from the logged lap changes).
    pub odo_bounds: (f64, f64),
    /// Lag-1 correlation of the speed noise between consecutive samples
    /// (AR(1)); 0 for white noise. Every arc is whitened with it.
    pub rho: f64,
}

/// One arc's rows in the linear problem and its nuisance columns N = QR.
#[derive(Debug, Clone)]
pub struct Block {
    pub row: usize,
    pub len: usize,
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    /// Sample indices of its switch-time columns (after the v₀ column).
    pub switches: Vec<usize>,
}

/// The linear problem at a state, nuisances projected out.
#[derive(Debug, Clone)]
pub struct Linear {
    /// Residuals v_log − v_model, m/s, rows in arc order, whitened for the
    /// problem's AR(1) noise (as logged when ρ = 0).
    pub r: DVector<f64>,
    /// The same, not whitened.
    pub r_plain: DVector<f64>,
    /// Projected residuals.
    pub rt: DVector<f64>,
    /// Projected candidate columns (rows × (C_BIN0 + n_bins)).
    pub xt: DMatrix<f64>,
    /// Raw candidate columns.
    pub x: DMatrix<f64>,
    /// Lap of each row.
    pub lap: Vec<usize>,
    /// Per arc: its row range, the orthonormal nuisance basis, its R factor
    /// and the sample indices of its switch columns.
    pub blocks: Vec<Block>,
    /// Σ r² at the state, and the number of nuisance parameters.
    pub sse_raw: f64,
    pub n_nuisance: usize,
    /// Fuel over all arcs, L.
    pub fuel_l: f64,
    /// The odometer scale is inside its bounds, so a free parameter of the model.
    pub odo_free: bool,
}

impl Linear {
    pub fn rows(&self) -> usize {
        self.r.len()
    }
    /// Projected columns of a set of terms.
    pub fn term_matrix(&self, terms: &[Term], n_bins: usize) -> DMatrix<f64> {
        let cols: Vec<Vec<(usize, f64)>> = terms.iter().flat_map(|t| t.columns(n_bins)).collect();
        let mut m = DMatrix::zeros(self.rows(), cols.len());
        for (j, c) in cols.iter().enumerate() {
            for &(k, w) in c {
                let mut dst = m.column_mut(j);
                dst += self.xt.column(k) * w;
            }
        }
        m
    }
    /// Columns of the model before its terms: the odometer scale while it is free.
    pub fn odo_cols(&self) -> usize {
        self.odo_free as usize
    }
    /// Projected columns of the model: the odometer scale (while free), then `terms`.
    pub fn model_matrix(&self, terms: &[Term], n_bins: usize) -> DMatrix<f64> {
        let t = self.term_matrix(terms, n_bins);
        let k = self.odo_cols();
        let mut m = DMatrix::zeros(self.rows(), k + t.ncols());
        if k == 1 {
            m.column_mut(0).copy_from(&self.xt.column(C_ODO));
        }
        m.columns_mut(k, t.ncols()).copy_from(&t);
        m
    }
    /// Raw columns of the odometer scale (always) and `terms`, for the Gauss–Newton step.
    fn raw_model_matrix(&self, terms: &[Term], n_bins: usize) -> DMatrix<f64> {
        let t = self.raw_term_matrix(terms, n_bins);
        let mut m = DMatrix::zeros(self.rows(), 1 + t.ncols());
        m.column_mut(0).copy_from(&self.x.column(C_ODO));
        m.columns_mut(1, t.ncols()).copy_from(&t);
        m
    }
    fn projected_full(&self, terms: &[Term], n_bins: usize) -> DMatrix<f64> {
        let t = self.term_matrix(terms, n_bins);
        let mut m = DMatrix::zeros(self.rows(), 1 + t.ncols());
        m.column_mut(0).copy_from(&self.xt.column(C_ODO));
        m.columns_mut(1, t.ncols()).copy_from(&t);
        m
    }
    fn raw_term_matrix(&self, terms: &[Term], n_bins: usize) -> DMatrix<f64> {
        let cols: Vec<Vec<(usize, f64)>> = terms.iter().flat_map(|t| t.columns(n_bins)).collect();
        let mut m = DMatrix::zeros(self.rows(), cols.len());
        for (j, c) in cols.iter().enumerate() {
            for &(k, w) in c {
                let mut dst = m.column_mut(j);
                dst += self.x.column(k) * w;
            }
        }
        m
    }
}

impl<'a> Problem<'a> {
    pub fn n_cols(&self) -> usize {
        C_BIN0 + self.n_bins
    }

    /// Seconds since the last start at sample `first`, given the switch times.
    fn since_on_at(&self, first: usize, tau: &[f64]) -> f64 {
        since_last_start(&self.s, first, tau, self.t_start)
    }

    /// The initial state: start speeds as logged, switches at the middle of their second.
    pub fn initial_state(&self, terms: &[Term], theta: &[f64]) -> State {
        let s = &self.s;
        let tau: Vec<f64> = std::iter::once(s.t[0])
            .chain(s.t.windows(2).map(|w| 0.5 * (w[0] + w[1])))
            .collect();
        State {
            terms: terms.to_vec(),
            theta: theta.to_vec(),
            v0: self.arcs.iter().map(|a| s.v[a.first]).collect(),
            odo: 0.0,
            tau,
        }
    }

    /// Integrate every arc at `st` and linearise.
    pub fn linearise(&self, st: &State) -> Linear {
        let car = extended_car(
            self.car,
            &st.terms,
            &st.theta,
            self.n_bins,
            self.track.lap_m,
        );
        let nc = self.n_cols();
        let rows: usize = self.arcs.iter().map(|a| a.end - a.first).sum();
        let mut r = DVector::zeros(rows);
        let mut r_plain = DVector::zeros(rows);
        let mut x = DMatrix::zeros(rows, nc);
        let mut lap = Vec::with_capacity(rows);
        let mut blocks = Vec::with_capacity(self.arcs.len());
        let mut fuel = 0.0;
        let mut row = 0;
        let n = self.s.t.len();
        let mut n_nuis = 0;
        for (ai, a) in self.arcs.iter().enumerate() {
            let last = a.end.min(n - 1);
            let since = self.since_on_at(a.first, &st.tau);
            let x0 = self.s.x[a.first] * (1.0 + st.odo);
            let shot = shoot(
                &car, self.track, &self.s, a.first, last, x0, st.v0[ai], since, &st.tau, nc,
            );
            fuel += shot.fuel_l;
            let na = a.end - a.first;
            let k = 1 + a.switches.len();
            n_nuis += k;
            let mut nm = DMatrix::zeros(na, k);
            for i in 0..na {
                r[row + i] = self.s.v[a.first + i] - shot.v[i];
                nm[(i, 0)] = shot.d_v0[i];
                for c in 0..nc {
                    x[(row + i, c)] = shot.cols[c][i];
                }
                // The odometer column: the arc's start moved, times its distance from the log's start.
                x[(row + i, C_ODO)] = self.s.x[a.first] * shot.d_x0[i];
                lap.push(a.lap);
            }
            for (j, &sw) in a.switches.iter().enumerate() {
                let mut tau2 = st.tau.clone();
                let lo = self.s.t[sw - 1];
                let hi = self.s.t[sw];
                // Difference inward, so that τ stays inside its second.
                let step = if tau2[sw] + TAU_EPS <= hi {
                    TAU_EPS
                } else {
                    -TAU_EPS
                };
                tau2[sw] = (tau2[sw] + step).clamp(lo, hi);
                let since2 = self.since_on_at(a.first, &tau2);
                let s2 = shoot(
                    &car, self.track, &self.s, a.first, last, x0, st.v0[ai], since2, &tau2, 0,
                );
                for i in 0..na {
                    nm[(i, 1 + j)] = (s2.v[i] - shot.v[i]) / step;
                }
            }
            // AR(1) noise: whiten the arc's residuals, columns and nuisance columns.
            r_plain.rows_mut(row, na).copy_from(&r.rows(row, na));
            if self.rho > 0.0 {
                // Column-major storage: an arc's rows of a column are contiguous.
                whiten_in_place(&mut r.as_mut_slice()[row..row + na], self.rho);
                let nrows = x.nrows();
                let xs = x.as_mut_slice();
                for c in 0..nc {
                    whiten_in_place(&mut xs[c * nrows + row..c * nrows + row + na], self.rho);
                }
                let ns = nm.as_mut_slice();
                for j in 0..k {
                    whiten_in_place(&mut ns[j * na..(j + 1) * na], self.rho);
                }
            }
            let qr = nm.clone().qr();
            let (q, rr) = (qr.q(), qr.r());
            blocks.push(Block {
                row,
                len: na,
                q,
                r: rr,
                switches: a.switches.clone(),
            });
            row += na;
        }
        // Project.
        let mut rt = r.clone();
        let mut xt = x.clone();
        for Block {
            row: r0,
            len: na,
            q,
            ..
        } in &blocks
        {
            let mut rs = rt.rows_mut(*r0, *na);
            let c = q.transpose() * &rs;
            rs -= q * c;
            let mut xs = xt.rows_mut(*r0, *na);
            let cx = q.transpose() * &xs;
            xs -= q * cx;
        }
        Linear {
            sse_raw: r.norm_squared(),
            r_plain,
            r,
            rt,
            xt,
            x,
            lap,
            blocks,
            n_nuisance: n_nuis,
            fuel_l: fuel,
            odo_free: self.odo_bounds.0 < st.odo && st.odo < self.odo_bounds.1,
        }
    }

    /// Gauss–Newton on every parameter and nuisance of `st.terms`, from
    /// `st`, until the steps are below a thousandth of their standard errors
    /// (at most `max_iter`). Returns the converged state and its linearisation.
    pub fn fit(&self, mut st: State, max_iter: usize) -> (State, Linear) {
        let mut lin = self.linearise(&st);
        for _ in 0..max_iter {
            let xt = lin.projected_full(&st.terms, self.n_bins);
            let p = xt.ncols();
            let step = least_squares(&xt, &lin.rt);
            let dtheta = step
                .as_ref()
                .map(|f| f.beta.clone())
                .unwrap_or_else(|| DVector::zeros(p));
            let xraw = lin.raw_model_matrix(&st.terms, self.n_bins);
            let mut next = st.clone();
            next.odo = (next.odo + dtheta[0]).clamp(self.odo_bounds.0, self.odo_bounds.1);
            for (i, d) in dtheta.iter().skip(1).enumerate() {
                next.theta[i] += d;
            }
            let mut max_nuis: f64 = 0.0;
            for (ai, b) in lin.blocks.iter().enumerate() {
                let (r0, na, q, rr, sw) = (&b.row, &b.len, &b.q, &b.r, &b.switches);
                let mut resid = lin.r.rows(*r0, *na).clone_owned();
                if p > 0 {
                    resid -= xraw.rows(*r0, *na) * &dtheta;
                }
                let rhs = q.transpose() * resid;
                let Some(dn) = rr.clone().solve_upper_triangular(&rhs) else {
                    continue;
                };
                next.v0[ai] += dn[0];
                max_nuis = max_nuis.max(dn[0].abs());
                for (j, &k) in sw.iter().enumerate() {
                    let (lo, hi) = (self.s.t[k - 1], self.s.t[k]);
                    let old = next.tau[k];
                    next.tau[k] = (old + dn[1 + j]).clamp(lo + (1e-3f64).min(0.5 * (hi - lo)), hi);
                    max_nuis = max_nuis.max((next.tau[k] - old).abs() * 0.3);
                }
            }
            let lin2 = self.linearise(&next);
            // Converged when the parameter steps are small against their errors.
            let s2 = lin.rt.norm_squared() / (lin.rows() - lin.n_nuisance - p).max(1) as f64;
            let small = step.as_ref().is_none_or(|f| {
                (0..p).all(|i| dtheta[i].abs() <= 1e-3 * (s2 * f.cov[(i, i)]).sqrt().max(1e-300))
            });
            if std::env::var("VERA_DEBUG_FIT").is_ok() {
                eprintln!(
                    "fit {:?}: sse {:.6} -> {:.6}, theta {:?}, dtheta {:?}, max nuisance step {:.2e}",
                    st.terms.iter().map(|t| t.effect()).collect::<Vec<_>>(),
                    lin.sse_raw,
                    lin2.sse_raw,
                    next.theta,
                    dtheta.as_slice(),
                    max_nuis
                );
            }
            if lin2.sse_raw > lin.sse_raw * (1.0 + 1e-6) {
                // A step that makes things worse: keep the last state.
                break;
            }
            st = next;
            lin = lin2;
            if small && max_nuis < 1e-4 {
                break;
            }
        }
        (st, lin)
    }
}

/// Ordinary least squares with its unscaled covariance (XᵀX)⁻¹.
#[derive(Debug, Clone)]
pub struct LsFit {
    pub beta: DVector<f64>,
    pub cov: DMatrix<f64>,
    pub sse: f64,
}

/// Least squares of `y` on the columns of `x` (columns scaled to unit norm
/// for the solve); `None` when the columns are (nearly) dependent.
pub fn least_squares(x: &DMatrix<f64>, y: &DVector<f64>) -> Option<LsFit> {
    let p = x.ncols();
    if p == 0 {
        return Some(LsFit {
            beta: DVector::zeros(0),
            cov: DMatrix::zeros(0, 0),
            sse: y.norm_squared(),
        });
    }
    let norms: Vec<f64> = (0..p).map(|j| x.column(j).norm()).collect();
    if norms.iter().any(|n| *n <= 0.0 || !n.is_finite()) {
        return None;
    }
    let mut xs = x.clone();
    for (j, n) in norms.iter().enumerate() {
        let mut c = xs.column_mut(j);
        c /= *n;
    }
    let xtx = xs.transpose() * &xs;
    let eig = xtx.clone().symmetric_eigen();
    let (mn, mx) = eig
        .eigenvalues
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &e| (a.min(e), b.max(e)));
    if mn <= 1e-10 * mx {
        return None;
    }
    let inv = xtx.try_inverse()?;
    let bs = &inv * (xs.transpose() * y);
    let beta = DVector::from_iterator(p, (0..p).map(|j| bs[j] / norms[j]));
    let mut cov = inv;
    for i in 0..p {
        for j in 0..p {
            cov[(i, j)] /= norms[i] * norms[j];
        }
    }
    let sse = (y - x * &beta).norm_squared();
    Some(LsFit { beta, cov, sse })
}

/// Leave-one-lap-out prediction error of `y` on `x`: Σ over laps of the
/// squared error of the lap's rows predicted by the fit to the other laps.
pub fn leave_one_lap_out(x: &DMatrix<f64>, y: &DVector<f64>, lap: &[usize]) -> Option<f64> {
    let laps = lap.iter().copied().max().map(|m| m + 1).unwrap_or(0);
    if x.ncols() == 0 {
        return Some(y.norm_squared());
    }
    let mut total = 0.0;
    for l in 0..laps {
        let train: Vec<usize> = (0..lap.len()).filter(|&i| lap[i] != l).collect();
        let test: Vec<usize> = (0..lap.len()).filter(|&i| lap[i] == l).collect();
        if test.is_empty() {
            continue;
        }
        let xt = x.select_rows(&train);
        let yt = y.select_rows(&train);
        let f = least_squares(&xt, &yt)?;
        let xs = x.select_rows(&test);
        let ys = y.select_rows(&test);
        total += (ys - xs * f.beta).norm_squared();
    }
    Some(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn car() -> Car {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let sheet = crate::sheet::Sheet::read(&root.join("data/vera-data.json")).unwrap();
        crate::sim::car_from_sheet(&sheet, "sheet").unwrap()
    }

    fn lausitz() -> Track {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        crate::io::read_track(&root.join("data/tracks/lausitz.csv")).unwrap()
    }

    /// A 60 s coast then burn, sampled at 1 Hz.
    type Columns = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<bool>, Vec<usize>);

    fn samples() -> Columns {
        let t: Vec<f64> = (0..60).map(|i| i as f64).collect();
        let x: Vec<f64> = t.iter().map(|t| 500.0 + 8.0 * t).collect();
        let v = vec![8.0; 60];
        let e: Vec<bool> = (0..60).map(|i| i >= 30).collect();
        (t, x, v, e, vec![0; 60])
    }

    #[test]
    fn arc_step_converges() {
        // The arc integrator's step against a 0.05 s reference: the speeds of
        // a coast and a burn with its clutch take-up agree within 1e-4 km/h.
        let (car, track) = (car(), lausitz());
        let (t, x, v, e, l) = samples();
        let s = Samples {
            t: &t,
            x: &x,
            v: &v,
            engine: &e,
            lap: &l,
        };
        let mut tau = t.clone();
        tau[30] = 29.37;
        let a = shoot(&car, &track, &s, 0, 59, 500.0, 8.0, 0.0, &tau, 0);
        // Reference: the same with every sample interval cut in five.
        let tf: Vec<f64> = (0..296).map(|i| i as f64 * 0.2).collect();
        let xf: Vec<f64> = tf.iter().map(|t| 500.0 + 8.0 * t).collect();
        let vf = vec![8.0; tf.len()];
        let ef: Vec<bool> = tf.iter().map(|&t| t > 29.37).collect();
        let lf = vec![0; tf.len()];
        let sf = Samples {
            t: &tf,
            x: &xf,
            v: &vf,
            engine: &ef,
            lap: &lf,
        };
        let k = ef.iter().position(|&b| b).unwrap();
        let mut tauf = tf.clone();
        tauf[k] = 29.37;
        let b = shoot(&car, &track, &sf, 0, 295, 500.0, 8.0, 0.0, &tauf, 0);
        let worst = (0..60)
            .map(|i| (a.v[i] - b.v[5 * i]).abs() * 3.6)
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "worst {worst} km/h");
        assert!((a.fuel_l / b.fuel_l - 1.0).abs() < 1e-4);
    }

    #[test]
    fn sensitivities_match_finite_differences() {
        // The variational columns against re-integration with the extension
        // switched on by a small amount (central differences), within 3 %:
        // the Jacobian freezes the previous step's acceleration that sets the
        // axle loads, and the engine's torque curve is steep near its top.
        let (car, track) = (car(), lausitz());
        let (t, x, v, e, l) = samples();
        let s = Samples {
            t: &t,
            x: &x,
            v: &v,
            engine: &e,
            lap: &l,
        };
        let mut tau = t.clone();
        tau[30] = 29.5;
        let nb = (track.lap_m / BIN_M).ceil() as usize;
        let base = shoot(&car, &track, &s, 0, 59, 500.0, 8.0, 0.0, &tau, C_BIN0 + nb);
        for (term, col, h) in [
            (Term::Linear(Effect::ConstantDrag, C_CONST), C_CONST, 0.05),
            (Term::Linear(Effect::QuadraticDrag, C_QUAD), C_QUAD, 1e-3),
            (Term::Linear(Effect::Drivetrain, C_DRIVE), C_DRIVE, 0.01),
            (Term::Linear(Effect::SpeedLinear, C_SPEED), C_SPEED, 2e-5),
        ] {
            let up = extended_car(&car, &[term], &[h], nb, track.lap_m);
            let down = extended_car(&car, &[term], &[-h], nb, track.lap_m);
            let p = shoot(&up, &track, &s, 0, 59, 500.0, 8.0, 0.0, &tau, 0);
            let m = shoot(&down, &track, &s, 0, 59, 500.0, 8.0, 0.0, &tau, 0);
            let fd = (p.v[59] - m.v[59]) / (2.0 * h);
            let an = base.cols[col][59];
            assert!((fd / an - 1.0).abs() < 0.03, "{term:?}: fd {fd} vs {an}");
        }
        // v0: the homogeneous solution.
        let p = shoot(&car, &track, &s, 0, 59, 500.0, 8.01, 0.0, &tau, 0);
        let m = shoot(&car, &track, &s, 0, 59, 500.0, 7.99, 0.0, &tau, 0);
        // (Within 1 % of the unit start perturbation, at every sample.)
        for k in [10, 29, 45, 59] {
            let fd = (p.v[k] - m.v[k]) / 0.02;
            assert!(
                (fd - base.d_v0[k]).abs() < 0.01,
                "v0 at {k}: fd {fd} vs {}",
                base.d_v0[k]
            );
        }
        // x₀: the start moved by ±1 m.
        let p = shoot(&car, &track, &s, 0, 59, 501.0, 8.0, 0.0, &tau, 0);
        let m = shoot(&car, &track, &s, 0, 59, 499.0, 8.0, 0.0, &tau, 0);
        for k in [10, 29, 45, 59] {
            let fd = (p.v[k] - m.v[k]) / 2.0;
            assert!(
                (fd - base.d_x0[k]).abs() < 2e-4,
                "x0 at {k}: fd {fd} vs {}",
                base.d_x0[k]
            );
        }
    }

    #[test]
    fn least_squares_by_hand() {
        // y = 2 + 3x on x = 0, 1, 2: exact.
        let x = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0]);
        let y = DVector::from_vec(vec![2.0, 5.0, 8.0]);
        let f = least_squares(&x, &y).unwrap();
        assert!((f.beta[0] - 2.0).abs() < 1e-12 && (f.beta[1] - 3.0).abs() < 1e-12);
        // (XᵀX)⁻¹ of [[3, 3], [3, 5]] is [[5, −3], [−3, 3]]/6.
        assert!((f.cov[(0, 0)] - 5.0 / 6.0).abs() < 1e-12);
        assert!(least_squares(
            &DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]),
            &y.rows(0, 2).into()
        )
        .is_none());
    }
}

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

mod lsq;
mod problem;
mod shot;
mod terms;

pub use lsq::*;
pub use problem::*;
pub use shot::*;
pub use terms::*;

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
/// Column of the constant drag force.
pub const C_CONST: usize = 1;
/// Column of the extra drag area.
pub const C_QUAD: usize = 2;
/// Column of the cornering drag.
pub const C_CORNER: usize = 3;
/// Column of the drivetrain efficiency.
pub const C_DRIVE: usize = 4;
/// Column of the wind's x component.
pub const C_WX: usize = 5;
/// Column of the wind's y component.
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
    /// An electric log's motor current over each sample interval k → k+1,
    /// A: the drive in place of the throttle law where it is given
    /// (`run::logged_drive`).
    pub drive_a: Option<&'a [f64]>,
}

/// One shooting arc: data samples `first..end`.
#[derive(Debug, Clone)]
pub struct Arc {
    pub lap: usize,
    pub first: usize,
    pub end: usize,
    /// Sample indices k (first < k < end) where the logged engine state differs from k − 1.
    pub switches: Vec<usize>,
    /// Whether a gap in time follows the arc: its shot then stops at its own
    /// last sample, not at the next arc's first (what the car did, and drew,
    /// in the gap is not in the log).
    pub before_gap: bool,
}

impl Arc {
    /// The sample the arc's shot runs to: the next arc's first, or its own
    /// last before a gap (or at the log's end).
    pub fn shot_end(&self, n: usize) -> usize {
        if self.before_gap {
            self.end - 1
        } else {
            self.end.min(n - 1)
        }
    }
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
                before_gap: gaps.contains(&cut),
            });
        }
        i = cut;
    }
    out
}

/// Seconds since the engine last started at sample `first` (0 while off):
/// the start at the fitted switch time `tau[k]` of the stretch's first
/// on-sample k, or `t_start` when the log begins with the engine on (1000 s
/// when that is unknown: long past the clutch take-up).
pub(crate) fn since_last_start(
    s: &Samples,
    first: usize,
    tau: &[f64],
    t_start: Option<f64>,
) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::Effect;
    use crate::sim::race::Car;
    use crate::sim::track::Track;
    use nalgebra::{DMatrix, DVector};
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
    fn an_arc_before_a_gap_shoots_to_its_own_last_sample() {
        // 60 samples with a gap before sample 30: the arcs meet at the gap,
        // the first runs to sample 29 (not into the gap), the last to the end.
        let (t, x, v, e, l) = samples();
        let s = Samples {
            t: &t,
            x: &x,
            v: &v,
            engine: &e,
            lap: &l,
            drive_a: None,
        };
        let arcs = arcs(&s, &[30], 0);
        let before: Vec<&Arc> = arcs.iter().filter(|a| a.end == 30).collect();
        assert_eq!(before.len(), 1);
        assert!(before[0].before_gap);
        assert_eq!(before[0].shot_end(60), 29);
        let last = arcs.last().unwrap();
        assert!(!last.before_gap && last.shot_end(60) == 59);
        // An arc that the next one follows runs to that one's first sample.
        if let Some(mid) = arcs.iter().find(|a| !a.before_gap && a.end < 60) {
            assert_eq!(mid.shot_end(60), mid.end);
        }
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
            drive_a: None,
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
            drive_a: None,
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
            drive_a: None,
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

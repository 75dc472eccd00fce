//! The candidates as the fit sees them, and the car they extend.

use super::*;
use crate::diagnose::Effect;
use crate::sim::race::Car;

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
    /// Parameters of the term (the wind has two).
    pub fn n_params(&self) -> usize {
        if *self == Term::Wind {
            2
        } else {
            1
        }
    }
    /// The effect of the vocabulary the term stands for.
    pub fn effect(&self) -> Effect {
        match self {
            Term::Linear(e, _) => *e,
            Term::Wind => Effect::Wind,
            Term::Hill { .. } => Effect::Grade,
        }
    }
    /// The term's columns, as weighted sums of the candidate columns.
    pub(crate) fn columns(&self, n_bins: usize) -> Vec<Vec<(usize, f64)>> {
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
    pub(crate) fn grade_pieces(&self, n_bins: usize, lap_m: f64) -> Vec<(f64, f64, f64)> {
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

/// Where each term's parameters start in a flattened θ.
pub(crate) fn term_offsets(terms: &[Term]) -> Vec<usize> {
    terms
        .iter()
        .scan(0, |o, t| {
            let at = *o;
            *o += t.n_params();
            Some(at)
        })
        .collect()
}

//! One candidate's test against the model selected so far, the candidates'
//! units and forms, and the scan for a closed hill.

use super::{HILL_MAX_BINS, HILL_MIN_BINS};
use crate::diagnose::shooting::{least_squares, leave_one_lap_out, Linear, Term, C_BIN0};
use crate::diagnose::Effect;
use crate::fit::{aicc, f_test_p, t_quantile, LEVEL};
use crate::sim::race::Car;
use nalgebra::{DMatrix, DVector};

/// One candidate's test against the current model.
pub(super) struct Test {
    pub values: Vec<f64>,
    pub cov: DMatrix<f64>,
    pub p: f64,
    pub delta_aicc: f64,
    pub heldout_better: Option<bool>,
    pub dof: usize,
}

pub(super) fn join(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
    m.columns_mut(0, a.ncols()).copy_from(a);
    m.columns_mut(a.ncols(), b.ncols()).copy_from(b);
    m
}

/// Test adding the columns `cand` to the model whose projected columns are
/// `cur`, at the linearisation `lin` of that model's converged fit.
pub(super) fn test_add(
    lin: &Linear,
    cur: &DMatrix<f64>,
    cand: &DMatrix<f64>,
    laps: usize,
    floor: f64,
) -> Option<Test> {
    test_add_to(lin, &lin.rt, cur, cand, laps, floor)
}

/// As [`test_add`], for the residual `y` of another model at the same linearisation.
pub(super) fn test_add_to(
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

pub(super) fn direction_deg(wx: f64, wy: f64) -> f64 {
    wy.atan2(wx).to_degrees().rem_euclid(360.0)
}

/// |w| and its interval from (w_x, w_y) and their covariance (delta method).
pub(super) fn wind_speed(wx: f64, wy: f64, c: &DMatrix<f64>, dof: usize) -> (f64, [f64; 2]) {
    let w = wx.hypot(wy);
    let var = if w > 0.0 {
        (wx * wx * c[(0, 0)] + 2.0 * wx * wy * c[(0, 1)] + wy * wy * c[(1, 1)]) / (w * w)
    } else {
        c[(0, 0)]
    };
    let h = t_quantile(dof as f64, LEVEL) * var.max(0.0).sqrt();
    (w, [w - h, w + h])
}

pub(super) fn unit_of(e: Effect) -> &'static str {
    match e {
        Effect::SpeedLinear => "s/m",
        Effect::ConstantDrag => "N",
        Effect::QuadraticDrag => "m2",
        Effect::Wind => "m/s",
        Effect::Grade | Effect::Cornering | Effect::Drivetrain => "1",
    }
}

pub(super) fn in_speed_family(t: &Term) -> bool {
    matches!(
        t,
        Term::Linear(
            Effect::SpeedLinear | Effect::ConstantDrag | Effect::QuadraticDrag,
            _
        )
    )
}

/// The extra force of a speed-family term with coefficient `p` at speed v, N.
pub(super) fn family_force(car: &Car, t: &Term, p: f64, v: f64) -> f64 {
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
pub(super) fn scan_hill(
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
pub(super) struct Group {
    pub members: Vec<Effect>,
    pub representative: Term,
    pub why: String,
}

//! The shooting problem at a state: residuals, columns, nuisances
//! projected out arc by arc, and its Gauss–Newton fit.

use super::*;
use crate::sim::race::Car;
use crate::sim::track::Track;
use nalgebra::{DMatrix, DVector};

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
    /// The white share of the noise's variance beside the AR(1) (a
    /// display's rounding); 0: AR(1) alone.
    pub white: f64,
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
    /// Rows: the fitted samples of every arc.
    pub fn rows(&self) -> usize {
        self.r.len()
    }
    /// Projected columns of a set of terms.
    pub(crate) fn term_matrix(&self, terms: &[Term], n_bins: usize) -> DMatrix<f64> {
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
    pub(crate) fn odo_cols(&self) -> usize {
        self.odo_free as usize
    }
    /// Projected columns of the model: the odometer scale (while free), then `terms`.
    pub(crate) fn model_matrix(&self, terms: &[Term], n_bins: usize) -> DMatrix<f64> {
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
    /// Columns of the candidate forces (the grade bins included).
    pub(crate) fn n_cols(&self) -> usize {
        C_BIN0 + self.n_bins
    }

    /// Seconds since the last start at sample `first`, given the switch times.
    fn since_on_at(&self, first: usize, tau: &[f64]) -> f64 {
        since_last_start(&self.s, first, tau, self.t_start)
    }

    /// The initial state: start speeds as logged, switches at the middle of their second.
    pub(crate) fn initial_state(&self, terms: &[Term], theta: &[f64]) -> State {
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
    pub(crate) fn linearise(&self, st: &State) -> Linear {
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
            let last = a.shot_end(n);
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
            self.switch_columns(&car, st, ai, last, x0, &shot, &mut nm);
            // AR(1) noise: whiten the arc's residuals, columns and nuisance columns.
            r_plain.rows_mut(row, na).copy_from(&r.rows(row, na));
            if self.rho > 0.0 {
                whiten_arc((self.rho, self.white), &mut r, &mut x, &mut nm, row);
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
        let (rt, xt) = project(&r, &x, &blocks);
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

    /// The arc's switch-time nuisance columns: each fitted switch time moved
    /// by TAU_EPS (inward, so that τ stays inside its second), the arc shot again.
    #[allow(clippy::too_many_arguments)]
    fn switch_columns(
        &self,
        car: &Car,
        st: &State,
        ai: usize,
        last: usize,
        x0: f64,
        shot: &Shot,
        nm: &mut DMatrix<f64>,
    ) {
        let a = &self.arcs[ai];
        let na = a.end - a.first;
        for (j, &sw) in a.switches.iter().enumerate() {
            let mut tau2 = st.tau.clone();
            let lo = self.s.t[sw - 1];
            let hi = self.s.t[sw];
            let step = if tau2[sw] + TAU_EPS <= hi {
                TAU_EPS
            } else {
                -TAU_EPS
            };
            tau2[sw] = (tau2[sw] + step).clamp(lo, hi);
            let since2 = self.since_on_at(a.first, &tau2);
            let s2 = shoot(
                car, self.track, &self.s, a.first, last, x0, st.v0[ai], since2, &tau2, 0,
            );
            for i in 0..na {
                nm[(i, 1 + j)] = (s2.v[i] - shot.v[i]) / step;
            }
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

/// AR(1) noise (with a white share): whiten one arc's residuals, its rows
/// of the columns and its nuisance columns (`nm`, the arc's rows only) from
/// `row` on (`crate::diagnose::whiten::ArWhite`; Prais–Winsten without a
/// white share).
fn whiten_arc(
    (rho, white): (f64, f64),
    r: &mut DVector<f64>,
    x: &mut DMatrix<f64>,
    nm: &mut DMatrix<f64>,
    row: usize,
) {
    let (na, k) = (nm.nrows(), nm.ncols());
    let factor = crate::diagnose::whiten::ArWhite::new(na, rho, white);
    let whiten = |e: &mut [f64]| factor.apply(e);
    whiten(&mut r.as_mut_slice()[row..row + na]);
    // Column-major storage: an arc's rows of a column are contiguous.
    let (nrows, nc) = (x.nrows(), x.ncols());
    let xs = x.as_mut_slice();
    for c in 0..nc {
        whiten(&mut xs[c * nrows + row..c * nrows + row + na]);
    }
    let ns = nm.as_mut_slice();
    for j in 0..k {
        whiten(&mut ns[j * na..(j + 1) * na]);
    }
}

/// The residual and the columns with every arc's nuisance columns projected off.
fn project(r: &DVector<f64>, x: &DMatrix<f64>, blocks: &[Block]) -> (DVector<f64>, DMatrix<f64>) {
    let mut rt = r.clone();
    let mut xt = x.clone();
    for b in blocks {
        let mut rs = rt.rows_mut(b.row, b.len);
        let c = b.q.transpose() * &rs;
        rs -= &b.q * c;
        let mut xs = xt.rows_mut(b.row, b.len);
        let cx = b.q.transpose() * &xs;
        xs -= &b.q * cx;
    }
    (rt, xt)
}

//! Least squares on the projected columns, and the leave-one-lap-out check.

use nalgebra::{DMatrix, DVector};

/// Ordinary least squares with its unscaled covariance (XᵀX)⁻¹.
#[derive(Debug, Clone)]
pub struct LsFit {
    pub beta: DVector<f64>,
    pub cov: DMatrix<f64>,
    pub sse: f64,
}

/// Least squares of `y` on the columns of `x` (columns scaled to unit norm
/// for the solve); `None` when the columns are (nearly) dependent.
pub(crate) fn least_squares(x: &DMatrix<f64>, y: &DVector<f64>) -> Option<LsFit> {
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
pub(crate) fn leave_one_lap_out(x: &DMatrix<f64>, y: &DVector<f64>, lap: &[usize]) -> Option<f64> {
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

//! Nonlinear least squares by Levenberg–Marquardt, with a statistical stop.

use super::{covariance_inverse, Fit, FitError, FitOutcome};
use nalgebra::{DMatrix, DVector};

/// The Levenberg–Marquardt fit stops once a near-Gauss–Newton step lowers the
/// sum of squares by less than this many residual variances s²: the estimates
/// then move by under √1e-6 = 0.001 standard errors. Chosen by
/// `tests::statistical_stop_matches_a_converged_reference` (≤ 0.01 σ from a
/// fit run to machine precision).
pub const STOP_SSE_IN_S2: f64 = 1e-6;

/// Nonlinear least squares by Levenberg–Marquardt with a forward-difference
/// Jacobian. `residual(params)` returns data minus prediction.
pub(crate) fn nonlinear_least_squares<F>(
    what: &str,
    start: &[f64],
    n: usize,
    residual: F,
) -> Result<Fit, FitError>
where
    F: FnMut(&[f64]) -> DVector<f64>,
{
    let scales: Vec<f64> = start.iter().map(|b| b.abs().max(1e-8)).collect();
    nonlinear_least_squares_scaled(what, start, &scales, n, residual)
}

/// As [`nonlinear_least_squares`], with a typical magnitude per parameter
/// (`scales`) that sets the finite-difference step, for parameters that start at 0.
pub(crate) fn nonlinear_least_squares_scaled<F>(
    what: &str,
    start: &[f64],
    scales: &[f64],
    n: usize,
    residual: F,
) -> Result<Fit, FitError>
where
    F: FnMut(&[f64]) -> DVector<f64>,
{
    levenberg_marquardt(what, start, scales, n, residual, STOP_SSE_IN_S2)
}

/// The Jacobian of the model (−∂r/∂β) by forward differences of 1e-7
/// relative (at least 1e-7 of the parameter's scale), stepping back where the
/// forward step leaves the model's domain.
fn jacobian<F>(beta: &[f64], r0: &DVector<f64>, scales: &[f64], f: &mut F) -> DMatrix<f64>
where
    F: FnMut(&[f64]) -> DVector<f64>,
{
    let (n, p) = (r0.len(), beta.len());
    let mut j = DMatrix::zeros(n, p);
    // Last parameter first: callers that put per-run nuisances last can
    // reuse the other runs' centre residuals (see `diagnose::fit`).
    for k in (0..p).rev() {
        let h = 1e-7 * beta[k].abs().max(scales[k]);
        let mut b = beta.to_vec();
        b[k] += h;
        let mut rk = f(&b);
        let mut step = h;
        if rk.iter().any(|x| !x.is_finite()) {
            // Past the model's domain (a physical limit): step back instead.
            b[k] = beta[k] - h;
            rk = f(&b);
            step = -h;
        }
        // Residual = data − model, so ∂model/∂β = −∂r/∂β.
        j.set_column(k, &(-(rk - r0) / step));
    }
    j
}

/// Every component of the step below 1e-10 of its parameter (or scale).
fn negligible(step: &[f64], beta: &[f64], scales: &[f64]) -> bool {
    step.iter()
        .zip(beta.iter().zip(scales))
        .all(|(s, (b, sc))| s.abs() <= 1e-10 * b.abs().max(*sc))
}

/// The Levenberg–Marquardt iteration, stopping at `stop_sse_in_s2` (0: only at
/// machine precision, the converged reference of the stopping-rule study).
pub(super) fn levenberg_marquardt<F>(
    what: &str,
    start: &[f64],
    scales: &[f64],
    n: usize,
    mut residual: F,
    stop_sse_in_s2: f64,
) -> Result<Fit, FitError>
where
    F: FnMut(&[f64]) -> DVector<f64>,
{
    let p = start.len();
    if n < p + 1 {
        return Err(FitError::TooFew {
            what: what.into(),
            n,
            p,
            need: p + 1,
        });
    }
    let mut beta = start.to_vec();
    let mut r = residual(&beta);
    let mut sse = r.norm_squared();
    let mut lambda = 1e-3;
    let mut outcome = FitOutcome::MaxIterations;
    for _ in 0..200 {
        let j = jacobian(&beta, &r, scales, &mut residual);
        let jtj = j.transpose() * &j;
        let jtr = j.transpose() * &r;
        let mut improved = false;
        for _ in 0..30 {
            let mut a = jtj.clone();
            for k in 0..p {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-30);
            }
            let Some(step) = a.lu().solve(&jtr) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = beta.iter().zip(step.iter()).map(|(b, s)| b + s).collect();
            let rt = residual(&trial);
            let sse_t = rt.norm_squared();
            if sse_t.is_finite() && sse_t <= sse {
                let rel = (sse - sse_t) / sse.max(f64::MIN_POSITIVE);
                // A near-Gauss–Newton step that lowers the sum of squares by
                // less than ε·s² leaves the estimates within about √ε standard
                // errors of the optimum: statistically converged.
                let s2 = sse_t / (n - p) as f64;
                let settled = lambda <= 1e-3 && sse - sse_t <= stop_sse_in_s2 * s2;
                let small_step = negligible(step.as_slice(), &trial, scales);
                beta = trial;
                r = rt;
                sse = sse_t;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                if rel < 1e-14 || small_step || settled {
                    outcome = FitOutcome::Converged;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            // No step reduces the sum of squares: we are at the minimum to working precision.
            outcome = FitOutcome::Converged;
        }
        if outcome == FitOutcome::Converged {
            break;
        }
    }
    let j = jacobian(&beta, &r, scales, &mut residual);
    fit_at(what, &j, beta, r, sse, outcome)
}

/// The fit at its optimum: covariance (JᵀJ)⁻¹·s² with s² = SSE/(n − p).
fn fit_at(
    what: &str,
    j: &DMatrix<f64>,
    beta: Vec<f64>,
    r: DVector<f64>,
    sse: f64,
    outcome: FitOutcome,
) -> Result<Fit, FitError> {
    let inv = covariance_inverse(j).ok_or(FitError::Singular { what: what.into() })?;
    let dof = j.nrows() - j.ncols();
    let s2 = sse / dof as f64;
    Ok(Fit {
        params: DVector::from_vec(beta),
        covariance: inv * s2,
        residuals: r,
        jacobian: j.clone(),
        dof,
        outcome,
    })
}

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

/// Where the last step needed damping, the fit also stops once the
/// Gauss–Newton decrement is below this many s²: the linearised optimum then
/// lies within √1e-4 = 0.01 standard errors, the tolerance of
/// `tests::statistical_stop_matches_a_converged_reference`. Its study on an
/// objective with kinks is `rig::roadload::tests::the_fits_stops_hold_on_a_real_ride_whose_model_stalls`
/// (0.003 σ from the converged reference in 36 iterations instead of 49).
pub const STOP_DECREMENT_IN_S2: f64 = 1e-4;

/// A damping λ at most this makes a step near-Gauss–Newton: its decrease of
/// the sum of squares measures the distance to the optimum.
pub const NEAR_GAUSS_NEWTON_LAMBDA: f64 = 1e-3;

/// The iteration cap of [`levenberg_marquardt`] (its outcome says when it is reached).
pub const MAX_ITERATIONS: usize = 200;

/// A step accepted only at a damping λ of at least this (the Gauss–Newton
/// step failed) is followed by a [`pattern_move`].
pub const PATTERN_LAMBDA: f64 = 1.0;

/// The pattern move of Hooke & Jeeves (1961): from the point β reached, along
/// the last two accepted steps d = β − β₋₂, to β + d, β + 3d, β + 7d, … (the
/// move doubled) while the sum of squares keeps falling. Where the objective
/// is a narrow curved valley whose walls are not smooth (a road-load fit whose
/// model speed stalls on slow climbs, C_rr and CdA correlated −0.99), the
/// damped steps zig-zag across it and creep along it by ~1/1000 of the way per
/// step; the two-step direction points along it. Only a lower sum of squares
/// is taken, so the fit stays a descent method and its stopping rules hold.
fn pattern_move<F>(
    beta: &mut Vec<f64>,
    two_ago: &[f64],
    r: &mut DVector<f64>,
    sse: &mut f64,
    residual: &mut F,
) where
    F: FnMut(&[f64]) -> DVector<f64>,
{
    let d: Vec<f64> = beta.iter().zip(two_ago).map(|(b, o)| b - o).collect();
    let mut reach = 1.0;
    // 20 doublings: the move at most 2²⁰ times the two steps.
    for _ in 0..20 {
        let trial: Vec<f64> = beta.iter().zip(&d).map(|(b, x)| b + reach * x).collect();
        let rt = residual(&trial);
        let sse_t = rt.norm_squared();
        if !(sse_t.is_finite() && sse_t < *sse) {
            return;
        }
        *beta = trial;
        *r = rt;
        *sse = sse_t;
        reach *= 2.0;
    }
}

/// Every component of the step below 1e-10 of its parameter (or scale).
fn negligible(step: &[f64], beta: &[f64], scales: &[f64]) -> bool {
    step.iter()
        .zip(beta.iter().zip(scales))
        .all(|(s, (b, sc))| s.abs() <= 1e-10 * b.abs().max(*sc))
}

/// The Levenberg–Marquardt iteration, stopping at `stop_sse_in_s2` (0: only at
/// machine precision, the converged reference of the stopping-rule study).
pub(crate) fn levenberg_marquardt<F>(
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
    let mut lambda = NEAR_GAUSS_NEWTON_LAMBDA;
    let mut outcome = FitOutcome::MaxIterations;
    let mut two_ago: Option<Vec<f64>> = None;
    // Whether the last step was taken only with damping (the Gauss–Newton step failed).
    let mut last_damped = false;
    let mut iterations = 0;
    // The Jacobian at β when the damped stop ends the fit there (else computed after).
    let mut final_jacobian = None;
    for _ in 0..MAX_ITERATIONS {
        iterations += 1;
        let j = jacobian(&beta, &r, scales, &mut residual);
        let jtj = j.transpose() * &j;
        let jtr = j.transpose() * &r;
        if last_damped && stop_sse_in_s2 > 0.0 {
            // Where Gauss–Newton steps fail (an objective whose walls are not
            // smooth), the decrease of a damped step no longer measures the
            // distance to the optimum; the linear model's own prediction does:
            // the decrement rᵀJ(JᵀJ)⁻¹Jᵀr is the fall of the sum of squares
            // to the linearised optimum, and (in its standard errors)² the
            // squared distance to it. Below ε·s² the estimates are within √ε σ.
            let s2 = sse / (n - p) as f64;
            if let Some(dec) = jtj.clone().cholesky().map(|c| c.solve(&jtr).dot(&jtr)) {
                if dec <= STOP_DECREMENT_IN_S2 * s2 {
                    outcome = FitOutcome::Converged;
                    final_jacobian = Some(j);
                    break;
                }
            }
        }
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
                let settled =
                    lambda <= NEAR_GAUSS_NEWTON_LAMBDA && sse - sse_t <= stop_sse_in_s2 * s2;
                let small_step = negligible(step.as_slice(), &trial, scales);
                let damped = lambda >= PATTERN_LAMBDA;
                last_damped = lambda > NEAR_GAUSS_NEWTON_LAMBDA;
                let before = std::mem::replace(&mut beta, trial);
                r = rt;
                sse = sse_t;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                if damped {
                    if let Some(old) = &two_ago {
                        pattern_move(&mut beta, old, &mut r, &mut sse, &mut residual);
                    }
                }
                two_ago = Some(before);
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
    let j = final_jacobian.unwrap_or_else(|| jacobian(&beta, &r, scales, &mut residual));
    fit_at(what, &j, beta, r, sse, outcome, iterations)
}

/// The fit at its optimum: covariance (JᵀJ)⁻¹·s² with s² = SSE/(n − p).
fn fit_at(
    what: &str,
    j: &DMatrix<f64>,
    beta: Vec<f64>,
    r: DVector<f64>,
    sse: f64,
    outcome: FitOutcome,
    iterations: usize,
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
        iterations,
    })
}

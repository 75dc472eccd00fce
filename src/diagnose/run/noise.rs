//! The noise model of a run diagnosis: the lag-1 correlation of the speed
//! residuals within arcs, and the AR(1) coefficient that whitening leaves.

use crate::diagnose::shooting::Linear;

/// Lag-1 correlation of `e` within the arcs, with the small-sample bias of
/// the estimator (−(1 + 3ρ)/n per arc of n samples) added back. Only
/// positive correlation is modelled (a filtering sensor); callers clamp.
pub(crate) fn arc_lag1(lin: &Linear, e: &nalgebra::DVector<f64>) -> f64 {
    let groups: Vec<&[f64]> = lin
        .blocks
        .iter()
        .map(|b| &e.as_slice()[b.row..b.row + b.len])
        .collect();
    crate::diagnose::lag1_bias_corrected(&groups).unwrap_or(0.0)
}

/// The AR(1) coefficient ρ for which whitening with `rho0` leaves a lag-1
/// correlation `r_w`: u_i = e_i − ρ₀e_{i−1} has lag-1
/// (ρ − ρ₀)(1 − ρρ₀) / (1 + ρ₀² − 2ρρ₀); solved by bisection on [0, 0.95].
pub(crate) fn rho_from_whitened(rho0: f64, r_w: f64) -> f64 {
    let f = |rho: f64| (rho - rho0) * (1.0 - rho * rho0) / (1.0 + rho0 * rho0 - 2.0 * rho * rho0);
    let (mut lo, mut hi) = (0.0f64, 0.95f64);
    if f(lo) >= r_w {
        return lo;
    }
    if f(hi) <= r_w {
        return hi;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < r_w {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

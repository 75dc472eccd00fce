//! The noise model of a run diagnosis: the lag-1 correlation of the speed
//! residuals within arcs, and the AR(1) coefficient that whitening leaves.

use crate::diagnose::shooting::Linear;

/// Simulated noise records per evaluation of [`rho_matching`]'s expectation.
const RHO_SIMULATIONS: usize = 16;

/// The AR(1) coefficient ρ under which the fit's own design reads, on
/// average, the lag-1 statistic `e` reads (issue 29 item 4): a parametric
/// bootstrap of the estimator's bias. `e` is what a fit left (its arcs'
/// nuisances projected off and the columns of `design` fitted, after
/// whitening with `rho0`); its pooled within-arc lag-1 r is biased low by
/// everything the fit removed, more than the mean-only −(1 + 3ρ)/n
/// correction used before (a 20-sample arc loses its start speed and switch times,
/// and the pool of candidates takes more). So: for a trial ρ, stationary
/// AR(1) noise is drawn per arc ([`RHO_SIMULATIONS`] records, fixed seed,
/// the same draws for every ρ), whitened with `rho0`, projected as the data
/// were (each arc's nuisance basis, then least squares on `design`), and
/// its lag-1 taken the same way; ρ is the root of E[r(ρ)] = r_obs, found by
/// bisection on [0, 0.95] (E[r] rises with ρ). Clamped at the ends.
pub(crate) fn rho_matching(
    lin: &Linear,
    design: &nalgebra::DMatrix<f64>,
    e: &nalgebra::DVector<f64>,
    rho0: f64,
) -> f64 {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let observed = match raw_lag1(lin, e) {
        Some(r) => r,
        None => return 0.0,
    };
    // The design's least-squares projector, X·(XᵀX)⁻¹·Xᵀ, as its fit gives it.
    let fit = crate::diagnose::shooting::least_squares(design, e);
    let n = e.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x0a_1217);
    let white: Vec<Vec<f64>> = (0..RHO_SIMULATIONS)
        .map(|_| (0..n).map(|_| StandardNormal.sample(&mut rng)).collect())
        .collect();
    let expected = |rho: f64| -> f64 {
        let mut sum = 0.0;
        for z in &white {
            let mut u = nalgebra::DVector::zeros(n);
            for b in &lin.blocks {
                let s = &mut u.as_mut_slice()[b.row..b.row + b.len];
                // Stationary AR(1) of unit innovation, then the fit's whitening.
                s[0] = z[b.row] / (1.0 - rho * rho).sqrt();
                for i in 1..b.len {
                    s[i] = rho * s[i - 1] + z[b.row + i];
                }
                if rho0 > 0.0 {
                    crate::diagnose::whiten::whiten_in_place(s, rho0);
                }
                let mut rows = u.rows_mut(b.row, b.len);
                let c = b.q.transpose() * &rows;
                rows -= &b.q * c;
            }
            if let Some(f) = &fit {
                let beta = &f.cov * (design.transpose() * &u);
                u -= design * beta;
            }
            sum += raw_lag1(lin, &u).unwrap_or(0.0);
        }
        sum / white.len() as f64
    };
    let (mut lo, mut hi) = (0.0f64, 0.95f64);
    if expected(lo) >= observed {
        return lo;
    }
    if expected(hi) <= observed {
        return hi;
    }
    for _ in 0..14 {
        let mid = 0.5 * (lo + hi);
        if expected(mid) < observed {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The pooled lag-1 correlation of `e` within the arcs, as it is (no bias term).
fn raw_lag1(lin: &Linear, e: &nalgebra::DVector<f64>) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for b in &lin.blocks {
        let g = &e.as_slice()[b.row..b.row + b.len];
        den += g.iter().map(|x| x * x).sum::<f64>();
        num += g.windows(2).map(|w| w[0] * w[1]).sum::<f64>();
    }
    (den > 0.0).then(|| num / den)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::shooting::Block;
    use nalgebra::{DMatrix, DVector};
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// 120 arcs of 20 samples, each with a start-speed column that decays
    /// (as a shot's ∂v/∂v₀ does) projected off, and a global column fitted.
    fn problem(rho: f64, seed: u64) -> (Linear, DMatrix<f64>, DVector<f64>) {
        let (arcs, len) = (120, 20);
        let n = arcs * len;
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut u = DVector::zeros(n);
        let mut prev: f64 = StandardNormal.sample(&mut rng);
        prev /= (1.0 - rho * rho).sqrt();
        for i in 0..n {
            let z: f64 = StandardNormal.sample(&mut rng);
            prev = rho * prev + z;
            u[i] = prev;
        }
        let design = DMatrix::from_fn(n, 1, |i, _| ((i % len) as f64 / len as f64).powi(2));
        let mut blocks = vec![];
        let mut xt = design.clone();
        let mut rt = u.clone();
        for a in 0..arcs {
            let nm = DMatrix::from_fn(len, 1, |i, _| (-0.05 * i as f64).exp());
            let qr = nm.qr();
            let (q, r) = (qr.q(), qr.r());
            let row = a * len;
            let mut rows = rt.rows_mut(row, len);
            let c = q.transpose() * &rows;
            rows -= &q * c;
            let mut xs = xt.rows_mut(row, len);
            let cx = q.transpose() * &xs;
            xs -= &q * cx;
            blocks.push(Block { row, len, q, r, switches: vec![] });
        }
        let fit = crate::diagnose::shooting::least_squares(&xt, &rt).unwrap();
        let e = &rt - &xt * fit.beta;
        let lin = Linear {
            r: u.clone(),
            r_plain: u.clone(),
            rt,
            xt: xt.clone(),
            x: design,
            lap: vec![0; n],
            blocks,
            sse_raw: 0.0,
            n_nuisance: arcs,
            fuel_l: 0.0,
            odo_free: false,
        };
        (lin, xt, e)
    }

    #[test]
    fn rho_matching_reads_the_true_rho_through_the_fits_projection() {
        // Over 20 records each of ρ = 0.8 and 0.5: the mean reading within
        // 0.02 of the truth, where the raw lag-1 of the same residuals is
        // biased low by more than 0.05 (what the arcs' start speeds remove).
        for rho in [0.8, 0.5] {
            let (mut read, mut raw) = (0.0, 0.0);
            for seed in 0..20 {
                let (lin, design, e) = problem(rho, seed);
                read += rho_matching(&lin, &design, &e, 0.0) / 20.0;
                raw += raw_lag1(&lin, &e).unwrap() / 20.0;
            }
            assert!((read - rho).abs() < 0.02, "ρ {rho}: read {read}");
            assert!(raw < rho - 0.05, "ρ {rho}: raw {raw}");
        }
        // White noise reads 0 (clamped), not a negative ρ.
        let (lin, design, e) = problem(0.0, 3);
        assert!(rho_matching(&lin, &design, &e, 0.0) < 0.05);
    }
}

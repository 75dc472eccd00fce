//! The noise model of a run diagnosis: the lag-1 correlation of the speed
//! residuals within arcs, and the AR(1) coefficient that whitening leaves.

use crate::diagnose::shooting::Linear;

/// Simulated noise records per evaluation of [`noise_matching`]'s expectations.
const RHO_SIMULATIONS: usize = 8;

/// The noise whose records, under the fit's own design, read on average the
/// lag-1 and lag-2 statistics `e` reads (issue 29 item 4): AR(1) of
/// coefficient ρ with a white share w of the variance beside it (a sensor's
/// filtered noise read on a rounding display), by a parametric bootstrap
/// of the estimators' bias. `e` is what a fit left (its arcs' nuisances
/// projected off and the columns of `design` fitted, after whitening with
/// `noise0` = (ρ₀, w₀)); its pooled within-arc lags are biased low by
/// everything the fit removed, more than the mean-only −(1 + 3ρ)/n
/// correction used before (a 20-sample arc loses its start speed and switch
/// times, and the pool of candidates takes more). So: for a trial (ρ, w),
/// noise records are drawn per arc ([`RHO_SIMULATIONS`], fixed seed, the
/// same draws for every trial), whitened with `noise0`, projected as the
/// data were (each arc's nuisance basis, then least squares on `design`),
/// and their lags taken the same way. For each ρ the w that matches the
/// lag-1 is found by bisection (the lag-1 falls as w rises), and ρ is the
/// root of E[r₂] = r₂,obs along that curve (bisection on [0, 0.95]).
/// AR(1) alone (w = 0) where the lag-1 cannot be reached with any white
/// share; white noise (0, 0) where the lag-1 is no more than AR(1) at
/// [`super::RHO_MIN`] leaves.
pub(crate) fn noise_matching(
    lin: &Linear,
    design: &nalgebra::DMatrix<f64>,
    e: &nalgebra::DVector<f64>,
    noise0: (f64, f64),
) -> (f64, f64) {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let Some(observed) = lags(lin, e) else {
        return (0.0, 0.0);
    };
    // The design's least-squares projector, X·(XᵀX)⁻¹·Xᵀ, as its fit gives it.
    let fit = crate::diagnose::shooting::least_squares(design, e);
    let n = e.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x0a_1217);
    let records: Vec<(Vec<f64>, Vec<f64>)> = (0..RHO_SIMULATIONS)
        .map(|_| {
            let mut draw = || (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
            (draw(), draw())
        })
        .collect();
    // The fit's own whitening, one factor per arc length.
    let mut factors: std::collections::HashMap<usize, crate::diagnose::whiten::ArWhite> =
        Default::default();
    if noise0.0 > 0.0 && noise0.1 > 0.0 {
        for b in &lin.blocks {
            factors.entry(b.len).or_insert_with(|| {
                crate::diagnose::whiten::ArWhite::new(b.len, noise0.0, noise0.1)
            });
        }
    }
    let expected = |rho: f64, white: f64| -> [f64; 2] {
        let mut sum = [0.0; 2];
        let (a, c) = ((1.0 - white).sqrt(), white.sqrt());
        for (z, y) in &records {
            let mut u = nalgebra::DVector::zeros(n);
            for b in &lin.blocks {
                let s = &mut u.as_mut_slice()[b.row..b.row + b.len];
                // Stationary AR(1) of unit variance, plus the white share.
                let mut ar = z[b.row];
                for i in 0..b.len {
                    if i > 0 {
                        ar = rho * ar + (1.0 - rho * rho).sqrt() * z[b.row + i];
                    }
                    s[i] = a * ar + c * y[b.row + i];
                }
                if noise0.0 > 0.0 {
                    match factors.get(&b.len) {
                        Some(f) => f.apply(s),
                        None => crate::diagnose::whiten::whiten_in_place(s, noise0.0),
                    }
                }
                let mut rows = u.rows_mut(b.row, b.len);
                let q = b.q.transpose() * &rows;
                rows -= &b.q * q;
            }
            if let Some(f) = &fit {
                let beta = &f.cov * (design.transpose() * &u);
                u -= design * beta;
            }
            let l = lags(lin, &u).unwrap_or([0.0; 2]);
            sum[0] += l[0];
            sum[1] += l[1];
        }
        sum.map(|x| x / records.len() as f64)
    };
    let bisect = |f: &dyn Fn(f64) -> bool, mut lo: f64, mut hi: f64| {
        // f(x): the root lies above x.
        for _ in 0..10 {
            let mid = 0.5 * (lo + hi);
            if f(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    // For a ρ, the white share that matches the lag-1 (None: not reachable at w = 0).
    let white_for = |rho: f64| -> Option<f64> {
        if expected(rho, 0.0)[0] < observed[0] {
            return None;
        }
        if expected(rho, 0.99)[0] > observed[0] {
            return Some(0.99);
        }
        Some(bisect(&|w| expected(rho, w)[0] > observed[0], 0.0, 0.99))
    };
    // No more lag-1 than AR(1) noise at the modelling threshold would leave:
    // white as modelled ([`as_modelled`]), without the search.
    if expected(super::RHO_MIN, 0.0)[0] >= observed[0] {
        return (0.0, 0.0);
    }
    // Along the lag-1 curve, the lag-2 rises with ρ; below the curve's
    // reach (no white share fits) ρ is too small.
    let above = |rho: f64| match white_for(rho) {
        None => true,
        Some(w) => expected(rho, w)[1] < observed[1],
    };
    let rho = if above(0.95) {
        0.95
    } else {
        bisect(&above, 0.0, 0.95)
    };
    (rho, white_for(rho).unwrap_or(0.0))
}

/// The noise as the fit models it: white (0, 0) where the noise's own lag-1
/// correlation, (1 − w)·ρ, is at most [`super::RHO_MIN`]; else as read.
pub(crate) fn as_modelled((rho, white): (f64, f64)) -> (f64, f64) {
    if (1.0 - white) * rho <= super::RHO_MIN {
        (0.0, 0.0)
    } else {
        (rho, white)
    }
}

/// The pooled lag-1 and lag-2 correlations of `e` within the arcs, as they are.
fn lags(lin: &Linear, e: &nalgebra::DVector<f64>) -> Option<[f64; 2]> {
    let (mut l1, mut l2, mut den) = (0.0, 0.0, 0.0);
    for b in &lin.blocks {
        let g = &e.as_slice()[b.row..b.row + b.len];
        den += g.iter().map(|x| x * x).sum::<f64>();
        l1 += g.windows(2).map(|w| w[0] * w[1]).sum::<f64>();
        l2 += g.windows(3).map(|w| w[0] * w[2]).sum::<f64>();
    }
    (den > 0.0).then(|| [l1 / den, l2 / den])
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
    fn problem(rho: f64, white: f64, seed: u64) -> (Linear, DMatrix<f64>, DVector<f64>) {
        let (arcs, len) = (120, 20);
        let n = arcs * len;
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut u = DVector::zeros(n);
        let mut prev: f64 = StandardNormal.sample(&mut rng);
        prev /= (1.0 - rho * rho).sqrt();
        // Unit marginal variance, then a white share of it beside.
        let scale = (1.0 - rho * rho).sqrt();
        for i in 0..n {
            let (z, y): (f64, f64) = (
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            );
            prev = rho * prev + z;
            u[i] = (1.0 - white).sqrt() * prev * scale + white.sqrt() * y;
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
            blocks.push(Block {
                row,
                len,
                q,
                r,
                switches: vec![],
            });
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
    fn noise_matching_reads_the_true_rho_through_the_fits_projection() {
        // Over 20 records each of ρ = 0.8 and 0.5: the mean reading within
        // 0.02 of the truth, where the raw lag-1 of the same residuals is
        // biased low by more than 0.05 (what the arcs' start speeds remove).
        for rho in [0.8, 0.5] {
            let (mut read, mut raw) = (0.0, 0.0);
            for seed in 0..20 {
                let (lin, design, e) = problem(rho, 0.0, seed);
                read += noise_matching(&lin, &design, &e, (0.0, 0.0)).0 / 20.0;
                raw += lags(&lin, &e).unwrap()[0] / 20.0;
            }
            assert!((read - rho).abs() < 0.02, "ρ {rho}: read {read}");
            assert!(raw < rho - 0.05, "ρ {rho}: raw {raw}");
        }
        // White noise reads 0 (clamped), not a negative ρ.
        let (lin, design, e) = problem(0.0, 0.0, 3);
        assert!(noise_matching(&lin, &design, &e, (0.0, 0.0)).0 < 0.05);
    }

    #[test]
    fn noise_matching_reads_an_ar1_with_a_white_share_beside_it() {
        // ρ = 0.8 with 10 % of the variance white (a rounding display): the
        // mean of 20 records within 0.03 in ρ and 0.03 in the share.
        let (mut rho, mut white) = (0.0, 0.0);
        for seed in 0..20 {
            let (lin, design, e) = problem(0.8, 0.1, 100 + seed);
            let (r, w) = noise_matching(&lin, &design, &e, (0.0, 0.0));
            rho += r / 20.0;
            white += w / 20.0;
        }
        assert!((rho - 0.8).abs() < 0.03, "ρ {rho}");
        assert!((white - 0.1).abs() < 0.03, "w {white}");
    }
}

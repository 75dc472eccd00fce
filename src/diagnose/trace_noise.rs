//! The noise of a trace rig's residuals (spin-down, coast-down, pendulum,
//! road load), read through the fit's own projection (issue 29 item 4): AR(1)
//! of lag-1 correlation ρ with a white share w beside it (a filtering sensor
//! read on a rounding display), Σ = (1 − w)·S_ρ + w·I with S_ρ,ij = ρ^|i−j|
//! within a run (unit marginal variance).
//!
//! The residuals are e = M·ε with M = I − Q·Qᵀ, Q an orthonormal basis of
//! the fit's Jacobian (every parameter, each run's nuisance included): the
//! fit absorbs part of the noise, and most of it at long lags, so the
//! residuals' lag-k correlation r_k = Σ e_i·e_{i+k} / Σ e_i² (pooled over the
//! runs) reads lower than the noise's. Its expectation, to O(1/n), is the
//! ratio of the quadratic forms' expectations:
//!
//!   E[εᵀ·M·D_k·M·ε] / E[εᵀ·M·ε] = tr(M·D_k·M·Σ) / tr(M·Σ),
//!
//! D_k the symmetric lag-k matrix within runs (εᵀ·D_k·ε = Σ ε_i·ε_{i+k}), and
//! tr(M·A·M·Σ) = tr(A·Σ) − 2·tr(Qᵀ·A·Σ·Q) + tr(Qᵀ·A·Q · Qᵀ·Σ·Q) for
//! symmetric A and Σ. (ρ, w) solve r₁ and r₂ at once (the method of moments
//! through the design; cf. the projection-aware bias of Durbin–Watson-type
//! statistics, Durbin & Watson 1950). The lag-1 bias correction −(1 + 3ρ)/n
//! it replaces knew neither the projection nor the white share: with ρ = 0.8
//! on a 0.1 km/h display the spin-downs read 0.72.

use nalgebra::DMatrix;

/// The white share is sought below this (the rest of the noise AR(1)).
pub const WHITE_MAX: f64 = 0.8;
/// ρ is sought below this.
const RHO_MAX: f64 = 0.98;

/// What the design makes of AR(1) noise at one ρ: the traces of the
/// expectation's terms, for lags 1 and 2.
struct Traces {
    /// a_k: the lag-k numerator's AR part; c: the denominator's AR part.
    a: [f64; 2],
    c: f64,
}

/// The fit's design, as the expectations need it.
pub(crate) struct Design {
    lens: Vec<usize>,
    q: DMatrix<f64>,
    /// tr(Qᵀ·D_k·Q), k = 1, 2.
    g: [f64; 2],
    /// Qᵀ·D_k·Q, k = 1, 2.
    gm: [DMatrix<f64>; 2],
    /// D_k·q_c for every column c of Q, k = 1, 2.
    dq: [Vec<Vec<f64>>; 2],
    n: usize,
    p: usize,
}

/// x ← D_k·x within runs: ½(x_{i−k} + x_{i+k}).
fn lag_matrix_times(lens: &[usize], x: &[f64], k: usize) -> Vec<f64> {
    let mut out = vec![0.0; x.len()];
    let mut at = 0;
    for &n in lens {
        let r = &x[at..at + n];
        for i in 0..n {
            let mut s = 0.0;
            if i >= k {
                s += r[i - k];
            }
            if i + k < n {
                s += r[i + k];
            }
            out[at + i] = 0.5 * s;
        }
        at += n;
    }
    out
}

/// x ← S_ρ·x within runs (S_ij = ρ^|i−j|): forward and backward AR(1)
/// recursions, f + b − x.
fn ar_times(lens: &[usize], x: &[f64], rho: f64) -> Vec<f64> {
    let mut out = vec![0.0; x.len()];
    let mut at = 0;
    for &n in lens {
        let r = &x[at..at + n];
        let mut f = vec![0.0; n];
        let mut acc = 0.0;
        for i in 0..n {
            acc = r[i] + rho * acc;
            f[i] = acc;
        }
        acc = 0.0;
        for i in (0..n).rev() {
            acc = r[i] + rho * acc;
            out[at + i] = f[i] + acc - r[i];
        }
        at += n;
    }
    out
}

impl Design {
    /// The design of a fit with Jacobian `jacobian` (rows run after run, of
    /// lengths `lens`). None when it has no residual degrees of freedom.
    pub(crate) fn new(jacobian: &DMatrix<f64>, lens: &[usize]) -> Option<Design> {
        let (n, p) = jacobian.shape();
        if n <= p + 2 || lens.iter().sum::<usize>() != n {
            return None;
        }
        // Columns scaled to unit norm first: the Jacobian's scales differ by decades.
        let mut j = jacobian.clone();
        for mut c in j.column_iter_mut() {
            let norm = c.norm();
            if norm > 0.0 {
                c /= norm;
            }
        }
        let q = j.qr().q();
        let p = q.ncols();
        let dq: [Vec<Vec<f64>>; 2] = [1, 2].map(|lag| {
            (0..p)
                .map(|c| lag_matrix_times(lens, q.column(c).as_slice(), lag))
                .collect()
        });
        let mut gm = [DMatrix::zeros(p, p), DMatrix::zeros(p, p)];
        for (m, d) in gm.iter_mut().zip(&dq) {
            for a in 0..p {
                for b in 0..p {
                    m[(a, b)] = q.column(a).iter().zip(&d[b]).map(|(x, y)| x * y).sum();
                }
            }
        }
        Some(Design {
            lens: lens.to_vec(),
            g: [gm[0].trace(), gm[1].trace()],
            dq,
            gm,
            q,
            n,
            p,
        })
    }

    fn traces(&self, rho: f64) -> Traces {
        let p = self.p;
        let sq: Vec<Vec<f64>> = (0..p)
            .map(|c| ar_times(&self.lens, self.q.column(c).as_slice(), rho))
            .collect();
        // H = Qᵀ·S·Q.
        let mut h = DMatrix::zeros(p, p);
        for a in 0..p {
            for b in 0..p {
                h[(a, b)] = self
                    .q
                    .column(a)
                    .iter()
                    .zip(&sq[b])
                    .map(|(x, y)| x * y)
                    .sum();
            }
        }
        let mut a = [0.0; 2];
        for (k, ak) in a.iter_mut().enumerate() {
            let lag = k + 1;
            let pairs: usize = self.lens.iter().map(|&n| n.saturating_sub(lag)).sum();
            // tr(Qᵀ·D_k·S·Q) = Σ_c (D_k·q_c)·(S·q_c).
            let t: f64 = sq
                .iter()
                .zip(&self.dq[k])
                .map(|(s, d)| d.iter().zip(s).map(|(x, y)| x * y).sum::<f64>())
                .sum();
            *ak = pairs as f64 * rho.powi(lag as i32) - 2.0 * t + (&self.gm[k] * &h).trace();
        }
        Traces {
            a,
            c: self.n as f64 - h.trace(),
        }
    }

    /// The expected lag-k correlation of the residuals under (ρ, w).
    pub(crate) fn expected(&self, rho: f64, white: f64, lag: usize) -> f64 {
        self.expected_at(&self.traces(rho), white, lag)
    }

    fn expected_at(&self, t: &Traces, white: f64, lag: usize) -> f64 {
        let k = lag - 1;
        ((1.0 - white) * t.a[k] - white * self.g[k])
            / ((1.0 - white) * t.c + white * (self.n - self.p) as f64)
    }

    /// The white share at which the lag-1 expectation is `r1`, given the traces at ρ.
    fn white_for(&self, t: &Traces, r1: f64) -> f64 {
        let alpha = t.a[0] - r1 * t.c;
        let beta = self.g[0] + r1 * (self.n - self.p) as f64;
        if alpha + beta == 0.0 {
            return f64::NAN;
        }
        alpha / (alpha + beta)
    }

    /// (ρ, w) whose expected lag-1 and lag-2 correlations are the residuals'
    /// `r1` and `r2`; where no white share in [0, `WHITE_MAX`] matches both,
    /// pure AR(1) matching `r1` alone (w = 0). ρ = 0 where the residuals are
    /// no more correlated than white noise through this design.
    pub(crate) fn match_lags(&self, r1: f64, r2: f64) -> (f64, f64) {
        if r1 <= self.expected(0.0, 0.0, 1) {
            return (0.0, 0.0);
        }
        // The lag-2 mismatch along the curve of (ρ, w) that matches lag 1.
        let h = |rho: f64| {
            let t = self.traces(rho);
            let w = self.white_for(&t, r1);
            ((0.0..=WHITE_MAX).contains(&w)).then(|| (self.expected_at(&t, w, 2) - r2, w))
        };
        let grid: Vec<f64> = (1..=98).map(|i| i as f64 * 0.01).collect();
        let mut prev: Option<(f64, f64)> = None;
        for &rho in &grid {
            let Some((d, _)) = h(rho) else {
                prev = None;
                continue;
            };
            if let Some((r0, d0)) = prev {
                if d0.signum() != d.signum() {
                    let (mut lo, mut hi) = (r0, rho);
                    for _ in 0..40 {
                        let mid = 0.5 * (lo + hi);
                        match h(mid) {
                            Some((dm, _)) if dm.signum() == d0.signum() => lo = mid,
                            _ => hi = mid,
                        }
                    }
                    let rho = 0.5 * (lo + hi);
                    let w = h(rho).map_or(0.0, |x| x.1);
                    return (rho, w);
                }
            }
            prev = Some((rho, d));
        }
        // Pure AR(1): the lag-1 expectation rises with ρ.
        let (mut lo, mut hi) = (0.0, RHO_MAX);
        if self.expected(hi, 0.0, 1) < r1 {
            return (RHO_MAX, 0.0);
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if self.expected(mid, 0.0, 1) < r1 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (0.5 * (lo + hi), 0.0)
    }
}

/// The residuals' pooled lag-1 and lag-2 correlations (runs never joined).
pub(crate) fn lag_correlations(residuals: &[Vec<f64>]) -> Option<(f64, f64)> {
    let den: f64 = residuals.iter().flatten().map(|e| e * e).sum();
    if den <= 0.0 {
        return None;
    }
    let lag = |k: usize| -> f64 {
        residuals
            .iter()
            .map(|r| r.windows(k + 1).map(|w| w[0] * w[k]).sum::<f64>())
            .sum::<f64>()
            / den
    };
    Some((lag(1), lag(2)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn the_products_are_those_of_the_matrices_by_hand() {
        // One run of 4: S_0.5·[1, 0, 0, 0] = [1, 0.5, 0.25, 0.125];
        // D_1·[1, 2, 3, 4] = [1, 2, 3, 1.5]; D_2·[1, 2, 3, 4] = [1.5, 2, 0.5, 1].
        assert_eq!(
            ar_times(&[4], &[1.0, 0.0, 0.0, 0.0], 0.5),
            vec![1.0, 0.5, 0.25, 0.125]
        );
        assert_eq!(
            lag_matrix_times(&[4], &[1.0, 2.0, 3.0, 4.0], 1),
            vec![1.0, 2.0, 3.0, 1.5]
        );
        assert_eq!(
            lag_matrix_times(&[4], &[1.0, 2.0, 3.0, 4.0], 2),
            vec![1.5, 2.0, 0.5, 1.0]
        );
        // Two runs never mix.
        assert_eq!(
            lag_matrix_times(&[2, 2], &[1.0, 2.0, 3.0, 4.0], 1),
            vec![1.0, 0.5, 2.0, 1.5]
        );
        // Without a design (a constant's column only, n large), the expected
        // lag-1 of white noise is about −1/n and of AR(0.6) about 0.6.
        let n = 400;
        let d = Design::new(&DMatrix::from_element(n, 1, 1.0), &[n]).unwrap();
        assert!((d.expected(0.0, 0.0, 1) + 1.0 / n as f64).abs() < 1e-3);
        assert!((d.expected(0.6, 0.0, 1) - 0.6).abs() < 0.02);
        assert!((d.expected(0.6, 0.0, 2) - 0.36).abs() < 0.03);
    }

    #[test]
    fn the_lags_of_ar1_with_a_white_share_read_the_true_noise_through_a_fit() {
        // Four runs of 60 samples, each fitted with its own quadratic (a
        // decay's start, slope and curvature: most of the long-lag noise is
        // absorbed). Noise: AR(1) ρ = 0.8 with a white share of 10 %. Over 200
        // draws the mean estimate is within 0.03 of each truth, while the
        // raw lag-1 reads far below ρ·(1 − w) = 0.72.
        let (runs, m) = (4, 60);
        let n = runs * m;
        let mut jac = DMatrix::zeros(n, 3 * runs);
        for r in 0..runs {
            for i in 0..m {
                let t = i as f64 / m as f64;
                jac[(r * m + i, 3 * r)] = 1.0;
                jac[(r * m + i, 3 * r + 1)] = t;
                jac[(r * m + i, 3 * r + 2)] = t * t;
            }
        }
        let lens = vec![m; runs];
        let d = Design::new(&jac, &lens).unwrap();
        let q = jac.clone().qr().q();
        let mut rng = StdRng::seed_from_u64(3);
        let (rho, w) = (0.8f64, 0.1f64);
        let (mut sum_rho, mut sum_w, mut sum_raw) = (0.0, 0.0, 0.0);
        let draws = 200;
        for _ in 0..draws {
            let mut e = vec![0.0; n];
            for r in 0..runs {
                let mut x: f64 = StandardNormal.sample(&mut rng);
                for i in 0..m {
                    if i > 0 {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        x = rho * x + (1.0 - rho * rho).sqrt() * z;
                    }
                    let z: f64 = StandardNormal.sample(&mut rng);
                    e[r * m + i] = (1.0 - w).sqrt() * x + w.sqrt() * z;
                }
            }
            let ev = nalgebra::DVector::from_vec(e);
            let res = &ev - &q * (q.transpose() * &ev);
            let groups: Vec<Vec<f64>> = (0..runs)
                .map(|r| res.as_slice()[r * m..(r + 1) * m].to_vec())
                .collect();
            let (r1, r2) = lag_correlations(&groups).unwrap();
            let (a, b) = d.match_lags(r1, r2);
            sum_rho += a;
            sum_w += b;
            sum_raw += r1;
        }
        let k = draws as f64;
        let (mean_rho, mean_w, mean_raw) = (sum_rho / k, sum_w / k, sum_raw / k);
        assert!((mean_rho - rho).abs() < 0.03, "ρ {mean_rho}");
        assert!((mean_w - w).abs() < 0.03, "w {mean_w}");
        assert!(mean_raw < 0.6, "raw lag-1 {mean_raw}");
    }
}

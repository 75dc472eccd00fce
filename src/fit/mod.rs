//! Statistics shared by every reduction: sample moments, Student-t intervals,
//! linear least squares with its covariance, the Welch–Satterthwaite effective
//! degrees of freedom, and a small Gauss–Newton/Levenberg–Marquardt fit that
//! returns its covariance (JᵀJ)⁻¹·s² — the `levenberg-marquardt` crate gives none,
//! and for the two- and three-parameter fits of the rigs a dense solve is simpler.

mod nonlinear;

pub use nonlinear::*;

use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Confidence level used everywhere in vera-rig.
pub const LEVEL: f64 = 0.95;

/// Arithmetic mean. Panics on an empty slice: callers validate counts first.
pub fn mean(x: &[f64]) -> f64 {
    assert!(!x.is_empty(), "mean of no values");
    x.iter().sum::<f64>() / x.len() as f64
}

/// Median (the mean of the middle two for an even count), sorting `v` in
/// place; NaN for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Sample standard deviation (divisor n − 1); 0 for a single value.
pub fn std_dev(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// Two-sided Student-t quantile t_{(1+level)/2, dof}; the normal quantile for
/// infinite degrees of freedom.
/// NaN for degrees of freedom that are not positive (data that overflowed):
/// the caller's finiteness check then refuses the result instead of a panic.
pub(crate) fn t_quantile(dof: f64, level: f64) -> f64 {
    if dof.is_nan() || dof <= 0.0 || !(0.0..1.0).contains(&level) {
        return f64::NAN;
    }
    let p = 0.5 + level / 2.0;
    if !dof.is_finite() || dof > 1e7 {
        return statrs::distribution::Normal::standard().inverse_cdf(p);
    }
    StudentsT::new(0.0, 1.0, dof).map_or(f64::NAN, |t| t.inverse_cdf(p))
}

/// Two-sided p-value of a t statistic with `dof` degrees of freedom.
pub(crate) fn t_p_value(t: f64, dof: f64) -> f64 {
    StudentsT::new(0.0, 1.0, dof).map_or(f64::NAN, |d| 2.0 * (1.0 - d.cdf(t.abs())))
}

/// A value with its standard uncertainty and degrees of freedom, and the
/// 95 % interval that follows from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub value: f64,
    /// Standard uncertainty (one standard deviation of the estimate).
    pub std_err: f64,
    /// Degrees of freedom of `std_err` (∞ for a type-B-only uncertainty).
    pub dof: f64,
}

impl serde::Serialize for Estimate {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Estimate", 4)?;
        st.serialize_field("value", &self.value)?;
        // No uncertainty (a value taken as exact): no interval, not a zero-width one.
        st.serialize_field("ci95", &(self.std_err > 0.0).then(|| self.ci95()))?;
        st.serialize_field("std_err", &self.std_err)?;
        // JSON has no infinity: an unbounded dof (type-B only) is written as null.
        st.serialize_field("dof", &self.dof.is_finite().then_some(self.dof))?;
        st.end()
    }
}

impl Estimate {
    /// Half-width of the 95 % interval: t_{0.975,dof}·std_err.
    pub(crate) fn half_width(&self) -> f64 {
        if self.std_err == 0.0 {
            return 0.0;
        }
        t_quantile(self.dof, LEVEL) * self.std_err
    }

    /// The 95 % interval, value ± t·u.
    pub fn ci95(&self) -> [f64; 2] {
        let h = self.half_width();
        [self.value - h, self.value + h]
    }

    /// The estimate with a further relative type-B uncertainty `rel` (with
    /// `rel_dof` degrees of freedom) added in quadrature: u² = u₀² + (rel·|x|)²,
    /// dof by Welch–Satterthwaite (GUM 5.1.2, G.4.1).
    pub(crate) fn with_relative(self, rel: f64, rel_dof: f64) -> Estimate {
        let extra = self.value.abs() * rel;
        Estimate {
            value: self.value,
            std_err: self.std_err.hypot(extra),
            dof: welch_satterthwaite(&[(self.std_err, self.dof), (extra, rel_dof)]),
        }
    }

    /// The difference of two independent estimates, x − y: u² = u_x² + u_y²,
    /// dof by Welch–Satterthwaite.
    pub(crate) fn minus(self, other: &Estimate) -> Estimate {
        Estimate {
            value: self.value - other.value,
            std_err: self.std_err.hypot(other.std_err),
            dof: welch_satterthwaite(&[(self.std_err, self.dof), (other.std_err, other.dof)]),
        }
    }
}

/// Mean of a sample with its Student-t interval (dof n − 1).
pub(crate) fn mean_estimate(x: &[f64]) -> Estimate {
    let n = x.len() as f64;
    Estimate {
        value: mean(x),
        std_err: std_dev(x) / n.sqrt(),
        dof: n - 1.0,
    }
}

/// Welch–Satterthwaite effective degrees of freedom of Σ cᵢ·xᵢ, given each
/// term's contribution uᵢ = |cᵢ|·u(xᵢ) and its degrees of freedom νᵢ
/// (GUM, JCGM 100:2008, G.4.1).
pub(crate) fn welch_satterthwaite(contributions: &[(f64, f64)]) -> f64 {
    let total: f64 = contributions.iter().map(|(u, _)| u * u).sum();
    let denom: f64 = contributions
        .iter()
        .filter(|(u, nu)| *u > 0.0 && nu.is_finite())
        .map(|(u, nu)| u.powi(4) / nu)
        .sum();
    if denom == 0.0 {
        f64::INFINITY
    } else {
        total * total / denom
    }
}

/// Result of a least-squares fit.
#[derive(Debug, Clone)]
pub struct Fit {
    pub params: DVector<f64>,
    /// Covariance of the parameters, (JᵀJ)⁻¹·s².
    pub covariance: DMatrix<f64>,
    pub residuals: DVector<f64>,
    /// The model's derivatives at the estimate, n × p (a linear fit's design):
    /// its columns span what the fit can absorb of the noise.
    pub jacobian: DMatrix<f64>,
    /// Residual degrees of freedom n − p.
    pub dof: usize,
    /// Why the iteration stopped (linear fits: `Converged`).
    pub outcome: FitOutcome,
    /// Iterations taken (linear fits: 0).
    pub iterations: usize,
}

/// How an iterative fit ended: a typed outcome, never a bare bool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitOutcome {
    Converged,
    MaxIterations,
}

impl Fit {
    /// Parameter `i` as an estimate with the fit's dof.
    pub fn estimate(&self, i: usize) -> Estimate {
        Estimate {
            value: self.params[i],
            std_err: self.covariance[(i, i)].max(0.0).sqrt(),
            dof: self.dof as f64,
        }
    }

    /// Sum of squared residuals.
    pub(crate) fn sse(&self) -> f64 {
        self.residuals.norm_squared()
    }

    /// Root-mean-square residual.
    pub(crate) fn rmse(&self) -> f64 {
        (self.sse() / self.residuals.len() as f64).sqrt()
    }

    /// Small-sample Akaike criterion for Gaussian residuals:
    /// n·ln(SSE/n) + 2k + 2k(k+1)/(n−k−1), k = parameters + 1 (the variance).
    pub(crate) fn aicc(&self) -> f64 {
        aicc(self.sse(), self.residuals.len(), self.params.len())
    }
}

/// p-value of the nested F-test: F = ((SSE₀ − SSE₁)/q) / (SSE₁/ν₁), with q
/// extra parameters and ν₁ residual degrees of freedom of the bigger model.
/// The one test every diagnosis (trace rigs and race logs) selects with.
pub(crate) fn f_test_p(sse_small: f64, sse_big: f64, q: usize, dof_big: usize) -> f64 {
    if sse_big <= 0.0 {
        return 0.0;
    }
    let (q, d2) = (q.max(1) as f64, dof_big.max(1) as f64);
    let f = ((sse_small - sse_big).max(0.0) / q) / (sse_big / d2);
    1.0 - statrs::distribution::FisherSnedecor::new(q, d2)
        .map(|d| statrs::distribution::ContinuousCDF::cdf(&d, f))
        .unwrap_or(0.0)
}

/// AICc of a Gaussian least-squares fit with `p` fitted parameters.
pub(crate) fn aicc(sse: f64, n: usize, p: usize) -> f64 {
    let n_f = n as f64;
    let k = (p + 1) as f64;
    let corr = if n_f - k - 1.0 > 0.0 {
        2.0 * k * (k + 1.0) / (n_f - k - 1.0)
    } else {
        f64::INFINITY
    };
    n_f * (sse.max(f64::MIN_POSITIVE) / n_f).ln() + 2.0 * k + corr
}

/// Errors of a fit: too few points or a singular design.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FitError {
    #[error("{what}: {n} data points cannot determine {p} parameters with an interval (need at least {need})")]
    TooFew {
        what: String,
        n: usize,
        p: usize,
        need: usize,
    },
    #[error("{what}: the data cannot separate the parameters (singular normal equations)")]
    Singular { what: String },
    #[error("{what}: the data overflow the fit (a value that is not a finite number)")]
    NonFinite { what: String },
}

/// (JᵀJ)⁻¹, or `None` when the columns of J are (numerically) dependent:
/// the data cannot separate the parameters. Columns are scaled to unit norm
/// first, so the test is on the correlation structure, not on the units.
pub(crate) fn covariance_inverse(j: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let p = j.ncols();
    let norms: Vec<f64> = (0..p).map(|k| j.column(k).norm()).collect();
    if norms.iter().any(|n| *n == 0.0 || !n.is_finite()) {
        return None;
    }
    let js = DMatrix::from_fn(j.nrows(), p, |i, k| j[(i, k)] / norms[k]);
    let a = js.transpose() * &js;
    let svd = a.clone().svd(false, false);
    let (max, min) = svd
        .singular_values
        .iter()
        .fold((0f64, f64::INFINITY), |(mx, mn), s| {
            (mx.max(*s), mn.min(*s))
        });
    if min <= 1e-12 * max {
        return None;
    }
    let inv = a.try_inverse()?;
    Some(DMatrix::from_fn(p, p, |i, k| {
        inv[(i, k)] / (norms[i] * norms[k])
    }))
}

/// Ordinary least squares y ≈ X·β with covariance (XᵀX)⁻¹·s².
pub(crate) fn linear_least_squares(
    what: &str,
    x: &DMatrix<f64>,
    y: &DVector<f64>,
) -> Result<Fit, FitError> {
    let (n, p) = x.shape();
    if x.iter().chain(y.iter()).any(|v| !v.is_finite()) {
        return Err(FitError::NonFinite { what: what.into() });
    }
    if n < p + 1 {
        return Err(FitError::TooFew {
            what: what.into(),
            n,
            p,
            need: p + 1,
        });
    }
    let xtx = x.transpose() * x;
    let inv = xtx
        .clone()
        .try_inverse()
        .ok_or(FitError::Singular { what: what.into() })?;
    // Solve through the SVD for accuracy; use the inverse only for the covariance.
    let beta = x
        .clone()
        .svd(true, true)
        .solve(y, 1e-14)
        .map_err(|_| FitError::Singular { what: what.into() })?;
    let residuals = y - x * &beta;
    let dof = n - p;
    let s2 = residuals.norm_squared() / dof as f64;
    Ok(Fit {
        params: beta,
        covariance: inv * s2,
        residuals,
        jacobian: x.clone(),
        dof,
        outcome: FitOutcome::Converged,
        iterations: 0,
    })
}

/// Integrate the autonomous decay dy/dt = f(y) from (t[0], y0) to every time
/// of `t` by RK4 with `substeps` steps per interval; y stops at 0 (a wheel or
/// a car that has stopped stays stopped). Used by the spin-down and the
/// coast-down fits.
pub(crate) fn integrate_decay(
    t: &[f64],
    y0: f64,
    substeps: usize,
    f: impl Fn(f64) -> f64,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len());
    let mut y = y0;
    out.push(y);
    for k in 1..t.len() {
        let h = (t[k] - t[k - 1]) / substeps as f64;
        for _ in 0..substeps {
            if y <= 0.0 {
                y = 0.0;
                break;
            }
            let k1 = f(y);
            let k2 = f(y + 0.5 * h * k1);
            let k3 = f(y + 0.5 * h * k2);
            let k4 = f(y + h * k3);
            y += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        out.push(y.max(0.0));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_difference_adds_variances_and_pools_dof() {
        let a = Estimate {
            value: 5.0,
            std_err: 3.0,
            dof: 4.0,
        };
        let b = Estimate {
            value: 2.0,
            std_err: 4.0,
            dof: 8.0,
        };
        let d = a.minus(&b);
        // u = √(9 + 16) = 5; ν = 5⁴/(3⁴/4 + 4⁴/8) = 625/(20.25 + 32) = 11.96.
        assert_eq!(d.value, 3.0);
        assert!((d.std_err - 5.0).abs() < 1e-12);
        assert!((d.dof - 625.0 / 52.25).abs() < 1e-9);
    }

    #[test]
    fn a_relative_term_adds_in_quadrature() {
        let a = Estimate {
            value: -2.0,
            std_err: 0.3,
            dof: 10.0,
        };
        let r = a.with_relative(0.2, f64::INFINITY);
        // extra = 0.2·2 = 0.4; u = 0.5; ν = 0.5⁴/(0.3⁴/10) = 0.0625/0.00081 = 77.2.
        assert!((r.std_err - 0.5).abs() < 1e-12);
        assert!((r.dof - 0.0625 / 0.00081).abs() < 1e-6);
    }
    use approx::assert_relative_eq;

    #[test]
    fn t_quantiles_match_tables() {
        // Student-t tables: t_{0.975,11} = 2.201, t_{0.975,5} = 2.571, normal 1.960.
        assert_relative_eq!(t_quantile(11.0, 0.95), 2.200985, max_relative = 1e-5);
        assert_relative_eq!(t_quantile(5.0, 0.95), 2.570582, max_relative = 1e-5);
        assert_relative_eq!(
            t_quantile(f64::INFINITY, 0.95),
            1.959964,
            max_relative = 1e-5
        );
    }

    #[test]
    fn mean_and_sd_by_hand() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_relative_eq!(mean(&x), 2.5);
        // Σ(x−2.5)² = 5, /3 → sd = 1.29099
        assert_relative_eq!(std_dev(&x), (5.0f64 / 3.0).sqrt(), max_relative = 1e-12);
        let e = mean_estimate(&x);
        assert_relative_eq!(e.std_err, (5.0f64 / 3.0).sqrt() / 2.0, max_relative = 1e-12);
        assert_eq!(e.dof, 3.0);
    }

    #[test]
    fn welch_satterthwaite_two_equal_terms() {
        // Two equal contributions with 4 dof each → ν = (2u²)²/(2u⁴/4) = 8.
        assert_relative_eq!(welch_satterthwaite(&[(1.0, 4.0), (1.0, 4.0)]), 8.0);
        // A type-B term with infinite dof only raises ν.
        assert!(welch_satterthwaite(&[(1.0, 4.0), (1.0, f64::INFINITY)]) > 4.0);
    }

    #[test]
    fn straight_line_by_hand() {
        // Four points near y = 1 + 2x.
        let xs = [0.0, 1.0, 2.0, 3.0];
        let ys = [1.1, 2.9, 5.1, 6.9];
        let x = DMatrix::from_fn(4, 2, |i, j| if j == 0 { 1.0 } else { xs[i] });
        let y = DVector::from_row_slice(&ys);
        let fit = linear_least_squares("line", &x, &y).unwrap();
        // Hand: x̄ = 1.5, ȳ = 4, Sxy = 4.35 + 0.55 + 0.55 + 4.35 = 9.8, Sxx = 5
        // → slope 1.96, intercept 4 − 1.96·1.5 = 1.06.
        assert_relative_eq!(fit.params[1], 1.96, max_relative = 1e-12);
        assert_relative_eq!(fit.params[0], 1.06, max_relative = 1e-12);
        // Residuals 0.04, −0.12, 0.12, −0.04 → SSE 0.032, s² = 0.016, var(slope) = s²/Sxx.
        assert_relative_eq!(fit.covariance[(1, 1)], 0.016 / 5.0, max_relative = 1e-9);
    }

    #[test]
    fn nonlinear_recovers_exponential() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.25).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * (-0.7 * t).exp()).collect();
        let fit = nonlinear_least_squares("exp", &[1.0, 0.1], t.len(), |b| {
            DVector::from_iterator(
                t.len(),
                t.iter().zip(&y).map(|(t, y)| y - b[0] * (-b[1] * t).exp()),
            )
        })
        .unwrap();
        assert_eq!(fit.outcome, FitOutcome::Converged);
        assert_relative_eq!(fit.params[0], 3.0, max_relative = 1e-7);
        assert_relative_eq!(fit.params[1], 0.7, max_relative = 1e-7);
    }

    #[test]
    fn statistical_stop_matches_a_converged_reference() {
        // A coast-down-like decay v' = −(a + b·v²) + F(t) with 1 Hz samples
        // and 0.05 m/s noise, fitted with its start speed; 20 seeds. Each
        // stopping level is compared with the fit run to machine precision
        // (stop 0): the largest difference of any estimate, in its standard
        // errors. First a plain coast (F = 0). Then a driven ride,
        // F = 0.05 + 0.5·sin(2πt/12) m/s², whose speed dips to 7.6–8 m/s
        // every 12 s, the model's speed held at a floor of 7.7 m/s (a stall,
        // as the road-load model's kinetic energy is held at 0): the sum of
        // squares has a kink wherever a dip reaches the floor. These kinks
        // are mild (the Gauss–Newton steps still succeed); the damped stop
        // (`STOP_DECREMENT_IN_S2`) is studied on a real ride whose are not,
        // `rig::roadload::tests::the_fits_stops_hold_on_a_real_ride_whose_model_stalls`.
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let t: Vec<f64> = (0..150).map(|i| i as f64).collect();
        let ride = |v0: f64, a: f64, b: f64, drive: bool, floor: f64| -> Vec<f64> {
            let f = |v: f64, s: f64| {
                let push = if drive {
                    0.05 + 0.5 * (std::f64::consts::TAU * s / 12.0).sin()
                } else {
                    0.0
                };
                push - (a + b * v * v)
            };
            let mut v = v0.max(floor);
            let mut out = Vec::with_capacity(t.len());
            for &ti in &t {
                out.push(v);
                for q in 0..4 {
                    let (h, s) = (0.25, ti + q as f64 * 0.25);
                    let k1 = f(v, s);
                    let k2 = f(v + 0.5 * h * k1, s + 0.5 * h);
                    let k3 = f(v + 0.5 * h * k2, s + 0.5 * h);
                    let k4 = f(v + h * k3, s + h);
                    // The state held at the floor, as the road-load model's
                    // kinetic energy is held at zero: a stall moves the rest of the ride.
                    v = (v + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).max(floor);
                }
            }
            out
        };
        let worst = |stop: f64, drive: bool, floor: f64| {
            let (v0, truth) = if drive {
                (8.0, ride(8.0, 0.03, 4e-4, true, floor))
            } else {
                (13.0, ride(13.0, 0.03, 4e-4, false, 0.0))
            };
            let mut worst: f64 = 0.0;
            for seed in 0..20 {
                let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
                let noise = Normal::new(0.0, 0.05).unwrap();
                let y: Vec<f64> = truth.iter().map(|v| v + noise.sample(&mut rng)).collect();
                let run = |stop: f64| {
                    levenberg_marquardt(
                        "decay",
                        &[if drive { v0 + 0.5 } else { v0 - 1.0 }, 0.02, 1e-4],
                        &[10.0, 0.03, 4e-4],
                        t.len(),
                        |b| {
                            let m = ride(b[0], b[1], b[2], drive, floor);
                            DVector::from_iterator(t.len(), y.iter().zip(m).map(|(y, m)| y - m))
                        },
                        stop,
                    )
                    .unwrap()
                };
                let (reference, fit) = (run(0.0), run(stop));
                for k in 0..3 {
                    let se = reference.covariance[(k, k)].sqrt();
                    worst = worst.max((fit.params[k] - reference.params[k]).abs() / se);
                }
            }
            worst
        };
        for (drive, floor) in [(false, 0.0), (true, 7.7)] {
            for stop in [1e-2, 1e-4, STOP_SSE_IN_S2] {
                eprintln!(
                    "driven {drive}, floor {floor} m/s, stop at {stop:e} s²: worst {:.2e} σ from the reference",
                    worst(stop, drive, floor)
                );
            }
            assert!(worst(STOP_SSE_IN_S2, drive, floor) <= 0.01, "floor {floor}");
        }
    }

    #[test]
    fn too_few_points_is_an_error() {
        let x = DMatrix::from_element(2, 2, 1.0);
        let y = DVector::from_element(2, 1.0);
        assert!(matches!(
            linear_least_squares("x", &x, &y),
            Err(FitError::TooFew { .. })
        ));
    }
}

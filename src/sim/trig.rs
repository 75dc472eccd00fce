//! The force model's two elementary functions in a curve, cheaper than
//! libm at an error stated and tested here: `atan` for the ETH cornering
//! stiffness (report D.2 f) from a table, and `sin` of the steering angle
//! from its series.
//!
//! ## atan
//!
//! C = scale·atan(W/W₀) is taken three times per force evaluation in a
//! curve, and libm's `atan` was 9 % of a race's instructions (issue 28). On
//! [0, 1] the table holds the cubic Hermite interpolant of atan on `n`
//! equal intervals (values and slopes 1/(1 + x²) exact at the knots, so the
//! interpolant is C¹); above 1, atan x = π/2 − atan(1/x). Its error is at
//! most h⁴/384 · max|atan⁗| = h⁴/384 · 4.67 (h = 1/n; atan⁗ x =
//! 24x(1 − x²)/(1 + x²)⁴, at most 4.6686 on [0, 1], near x = 0.32): 7.3e-10
//! at n = 64. The interval count is chosen by the study in this module's
//! tests: the coarsest that keeps the relative error below
//! `REQUIRED_RELATIVE_ERROR` (a test constant).
//! Measured on [0, 20] (largest absolute / relative error against libm):
//! n = 8: 2.9e-6 / 1.7e-5; 16: 1.8e-7 / 1.1e-6; 32: 1.2e-8 / 6.6e-8;
//! 64: 7.2e-10 / 4.1e-9; 128: 4.5e-11 / 2.6e-10 (order 4.0 each doubling).

use std::f64::consts::FRAC_PI_2;
use std::sync::LazyLock;

/// Intervals on [0, 1] (65 cubics with the one beyond 1, 2 KiB); chosen by
/// the study below.
const INTERVALS: usize = 64;

/// The stiffness's relative error allowed: the lateral forces and the steer
/// drag move by at most as much, and so km/L by less (the steer drag is a
/// small share of the losses): ten thousand times below the convergence
/// study's p99 target for the step (0.01 %, 1e-4 relative).
#[cfg(test)]
const REQUIRED_RELATIVE_ERROR: f64 = 1e-8;

/// The Hermite cubics of atan on [0, 1], one `[c0, c1, c2, c3]` per
/// interval in the local variable s ∈ [0, 1]: atan ≈ c0 + s(c1 + s(c2 + s·c3)).
pub(crate) struct UnitAtan {
    n: f64,
    cubics: Vec<[f64; 4]>,
}

impl UnitAtan {
    /// The table on `n` intervals.
    pub(crate) fn new(n: usize) -> Self {
        let h = 1.0 / n as f64;
        // One interval beyond 1, so that x = 1 needs no clamp of the index.
        let cubics = (0..=n)
            .map(|i| {
                let (x0, x1) = (i as f64 * h, (i + 1) as f64 * h);
                let (f0, f1) = (x0.atan(), x1.atan());
                let (d0, d1) = (h / (1.0 + x0 * x0), h / (1.0 + x1 * x1));
                let rise = f1 - f0;
                [f0, d0, 3.0 * rise - 2.0 * d0 - d1, d0 + d1 - 2.0 * rise]
            })
            .collect();
        UnitAtan {
            n: n as f64,
            cubics,
        }
    }

    /// atan x for 0 ≤ x ≤ 1 (through i32: fewer instructions than a
    /// saturating conversion to usize).
    #[inline(always)]
    fn on_unit(&self, x: f64) -> f64 {
        let t = x * self.n;
        let i = t as i32;
        let s = t - f64::from(i);
        let c = &self.cubics[i as usize];
        c[0] + s * (c[1] + s * (c[2] + s * c[3]))
    }

    /// atan x: the table for x ≥ 0, libm for negative x and NaN.
    #[inline(always)]
    pub(crate) fn atan(&self, x: f64) -> f64 {
        if (0.0..=1.0).contains(&x) {
            self.on_unit(x)
        } else if x > 1.0 {
            FRAC_PI_2 - self.on_unit(1.0 / x)
        } else {
            x.atan()
        }
    }
}

/// sin δ of a small angle (|δ| ≤ [`SERIES_MAX_RAD`]) by its Taylor series
/// through δ⁹, libm beyond. The remainder is at most |δ|¹¹/11! = 6.0e-15
/// at 0.25 rad, 2.4e-14 of sin δ there; the steering angle of a car in a
/// curve is L/R plus the slip angles, 0.08 rad at R = 20 m for a 1.6 m
/// wheelbase, so the series is the rule and libm the exception.
#[inline(always)]
pub(crate) fn sin_small(delta: f64) -> f64 {
    if delta.abs() <= SERIES_MAX_RAD {
        let z = delta * delta;
        delta
            * (1.0
                + z * (-1.0 / 6.0
                    + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362_880.0)))))
    } else {
        delta.sin()
    }
}

/// The largest angle [`sin_small`] takes from the series, rad.
const SERIES_MAX_RAD: f64 = 0.25;

/// The table the force model uses, built on first use.
static TABLE: LazyLock<UnitAtan> = LazyLock::new(|| UnitAtan::new(INTERVALS));

/// The shared table (see the module's error bound). Taken once per race
/// by [`super::vehicle::Vehicle::lean`]: the lock's check stays out of the
/// force evaluation.
pub(crate) fn table() -> &'static UnitAtan {
    &TABLE
}

impl std::fmt::Debug for UnitAtan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "UnitAtan({} intervals)", self.n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest absolute and relative error against libm on a dense sample
    /// of [0, 20] (loads up to twenty times W₀) plus the knots' neighbours.
    fn errors(table: &UnitAtan) -> (f64, f64) {
        let mut worst = (0.0f64, 0.0f64);
        let samples = 200_000;
        for k in 1..=samples {
            let x = 20.0 * k as f64 / samples as f64;
            let (got, exact) = (table.atan(x), x.atan());
            worst.0 = worst.0.max((got - exact).abs());
            worst.1 = worst.1.max(((got - exact) / exact).abs());
        }
        worst
    }

    #[test]
    fn the_interval_count_is_the_coarsest_that_meets_the_requirement() {
        // The study: the error falls as h⁴ (a cubic Hermite interpolant),
        // stays under the bound h⁴/384 · 4.67, and the chosen count is the
        // first of the doublings whose relative error meets the requirement.
        let counts = [8, 16, 32, 64, 128];
        let measured: Vec<(f64, f64)> = counts.iter().map(|&n| errors(&UnitAtan::new(n))).collect();
        for (&n, &(abs, _)) in counts.iter().zip(&measured) {
            let h = 1.0 / n as f64;
            assert!(abs <= h.powi(4) / 384.0 * 4.67, "n = {n}: {abs:e}");
        }
        for pair in measured.windows(2) {
            let order = (pair[0].0 / pair[1].0).log2();
            assert!((3.7..=4.3).contains(&order), "order {order}");
        }
        let chosen = counts
            .iter()
            .zip(&measured)
            .find(|(_, &(_, rel))| rel <= REQUIRED_RELATIVE_ERROR)
            .map(|(&n, _)| n);
        assert_eq!(chosen, Some(INTERVALS));
    }

    #[test]
    fn the_small_angle_sine_is_libm_to_its_bound() {
        // The bound |δ|¹¹/11! plus a few ulps of rounding, relative to sin δ,
        // everywhere on the series' range; libm itself beyond it.
        for k in -2500..=2500 {
            let d = k as f64 * 1e-4;
            let (got, exact) = (sin_small(d), d.sin());
            let bound = d.abs().powi(11) / 39_916_800.0 + 4.0 * f64::EPSILON * exact.abs();
            assert!((got - exact).abs() <= bound, "δ = {d}: {got} vs {exact}");
        }
        for d in [0.2500001, -0.3, 1.0, 3.0] {
            assert_eq!(sin_small(d), d.sin());
        }
        assert_eq!(sin_small(0.0), 0.0);
    }

    #[test]
    fn exact_at_the_ends_and_continuous_across_one() {
        let atan = |x: f64| table().atan(x);
        assert_eq!(atan(0.0), 0.0);
        assert!((atan(1.0) - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
        assert!((atan(1.0 - 1e-12) - atan(1.0 + 1e-12)).abs() < 1e-11);
        assert!((atan(f64::INFINITY) - FRAC_PI_2).abs() < 1e-15);
        assert!(atan(f64::NAN).is_nan());
        assert_eq!(atan(-0.5), (-0.5f64).atan());
    }
}

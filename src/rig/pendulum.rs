//! Tyre rolling resistance by the rolling pendulum (report section C.3).
//!
//! Exact equation of motion (report Eq. 13), re-derived by Lagrange: the wheel
//! pair rolls without slip (x_O = r·θ), the CG hangs h below the axle, so
//! v_G² = (r² + h² − 2rh·cosθ)·θ̇² and
//!
//! [I + m(r² + h² − 2rh·cosθ)]·θ̈ + m·r·h·sinθ·θ̇² + m·g·h·sinθ = −f_r·W·r·sgn θ̇,
//!
//! with the normal load W = m(g + h·sinθ·θ̈ + h·cosθ·θ̇²). Moving the θ̈ part of
//! W to the left gives exactly the report's Eq. 13 (we checked it term by term).
//!
//! Linearised (Eq. 14): [I + m(r − h)²]·θ̈ + m·g·h·θ = −f_r·m·g·r·sgn θ̇, a
//! Coulomb-damped oscillator whose amplitude falls by 2f_r·r/h per half period,
//! so by K·f_r per full period with **K = 4r/h** in degrees (Eq. 15–16; 443.34
//! for r = 236 mm, h = 122 mm). Per test **f_r = (A_start − A_end)/(K·n)**;
//! the mean of the tests with a Student-t interval (ν = n − 1).
//!
//! Check of the linearisation: from the measured period T = time/periods the
//! linear model gives I = m·g·h·(T/2π)² − m(r − h)²; we refine I and f_r
//! together so that integrating Eq. 13 (RK4, half-swing by half-swing, each
//! turning point located by Hermite interpolation) reproduces both the observed
//! count (the amplitude is A_end after n periods) and the observed time.
//! For tests counted "until it stopped" (A_end = 0) the pendulum stops at a
//! turning point where m·g·h·|sinθ| ≤ f_r·m·g·r, so the target amplitude is
//! the edge of that dead band, asin(f_r·r/h).

use crate::fit::{mean_estimate, Estimate};
use crate::io::measurements::PendulumCount;
use crate::io::rigfile::PendulumRig;
use serde::Serialize;
use std::f64::consts::PI;

/// Degrees of amplitude lost per full period per unit f_r: K = 4r/h in degrees.
pub(crate) fn attenuation_factor_deg(wheel_radius_m: f64, cg_below_axle_m: f64) -> f64 {
    (4.0 * wheel_radius_m / cg_below_axle_m).to_degrees()
}

/// Linearised rolling resistance of one test.
pub fn linear_rolling_resistance(start_deg: f64, end_deg: f64, periods: f64, k_deg: f64) -> f64 {
    (start_deg - end_deg) / (k_deg * periods)
}

/// Physical constants of the pendulum for the exact model.
#[derive(Debug, Clone, Copy)]
pub struct PendulumModel {
    pub mass_kg: f64,
    pub radius_m: f64,
    pub cg_below_axle_m: f64,
    pub inertia_cg_kgm2: f64,
    pub g_mps2: f64,
}

/// Amplitudes and times at each turning point of a simulated decay.
#[derive(Debug, Clone)]
pub struct Decay {
    /// |θ| at turning points, rad; index 0 is the release.
    pub amplitudes_rad: Vec<f64>,
    /// Time of each turning point, s.
    pub times_s: Vec<f64>,
    /// Half-swing index at which it stopped, if it did.
    pub stopped_at: Option<usize>,
}

impl PendulumModel {
    /// Linear-model inertia about the CG from a measured period.
    pub(crate) fn inertia_from_period(rig: &PendulumRig, period_s: f64) -> f64 {
        let (m, r, h, g) = (
            rig.mass_kg,
            rig.wheel_radius_m,
            rig.cg_below_axle_m,
            rig.g_mps2,
        );
        m * g * h * (period_s / (2.0 * PI)).powi(2) - m * (r - h).powi(2)
    }

    /// Linear-model period 2π·√((I + m(r−h)²)/(m·g·h)).
    pub(crate) fn linear_period_s(&self) -> f64 {
        let (m, r, h) = (self.mass_kg, self.radius_m, self.cg_below_axle_m);
        2.0 * PI * ((self.inertia_cg_kgm2 + m * (r - h).powi(2)) / (m * self.g_mps2 * h)).sqrt()
    }

    /// θ̈ of Eq. 13 with the direction of motion `s` (±1) held fixed.
    pub fn accel(&self, theta: f64, omega: f64, s: f64, f_r: f64) -> f64 {
        let (m, r, h, g, i) = (
            self.mass_kg,
            self.radius_m,
            self.cg_below_axle_m,
            self.g_mps2,
            self.inertia_cg_kgm2,
        );
        let (sn, cs) = theta.sin_cos();
        let w2 = omega * omega;
        let num = -m * h * r * sn * w2
            - m * g * h * sn
            - f_r * m * h * r * cs * w2 * s
            - f_r * m * g * r * s;
        let den = i + m * (r * r + h * h) - 2.0 * m * h * r * cs + f_r * m * h * r * sn * s;
        num / den
    }

    /// Integrate Eq. 13 from rest at `theta0_rad` for `half_swings` half periods.
    pub(crate) fn decay(&self, theta0_rad: f64, f_r: f64, half_swings: usize) -> Decay {
        let dt = self.linear_period_s() / 600.0;
        let mut amplitudes = vec![theta0_rad.abs()];
        let mut times = vec![0.0];
        let mut theta = theta0_rad;
        let mut t = 0.0;
        let mut stopped_at = None;
        for k in 0..half_swings {
            // At rest: does gravity beat the rolling moment the ground can hold?
            if theta.sin().abs() <= f_r * self.radius_m / self.cg_below_axle_m {
                stopped_at = Some(k);
                break;
            }
            let s = -theta.signum();
            let mut omega = 0.0;
            loop {
                let (th1, w1) = rk4_step(theta, omega, dt, |th, w| self.accel(th, w, s, f_r));
                if s * w1 <= 0.0 && s * omega > 0.0 {
                    // Turning point inside this step: ω is near-linear there.
                    let tau = omega / (omega - w1);
                    // Cubic Hermite for θ on [0, 1] with slopes ω·dt.
                    let (h00, h10, h01, h11) = hermite(tau);
                    theta = h00 * theta + h10 * omega * dt + h01 * th1 + h11 * w1 * dt;
                    t += tau * dt;
                    break;
                }
                theta = th1;
                omega = w1;
                t += dt;
            }
            amplitudes.push(theta.abs());
            times.push(t);
        }
        Decay {
            amplitudes_rad: amplitudes,
            times_s: times,
            stopped_at,
        }
    }
}

/// One RK4 step of (θ, θ̇) under the angular acceleration `accel(θ, θ̇)`.
pub(crate) fn rk4_step(
    theta: f64,
    omega: f64,
    h: f64,
    accel: impl Fn(f64, f64) -> f64,
) -> (f64, f64) {
    let (k1t, k1w) = (omega, accel(theta, omega));
    let (k2t, k2w) = (
        omega + 0.5 * h * k1w,
        accel(theta + 0.5 * h * k1t, omega + 0.5 * h * k1w),
    );
    let (k3t, k3w) = (
        omega + 0.5 * h * k2w,
        accel(theta + 0.5 * h * k2t, omega + 0.5 * h * k2w),
    );
    let (k4t, k4w) = (omega + h * k3w, accel(theta + h * k3t, omega + h * k3w));
    (
        theta + h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t),
        omega + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w),
    )
}

fn hermite(x: f64) -> (f64, f64, f64, f64) {
    let x2 = x * x;
    let x3 = x2 * x;
    (
        2.0 * x3 - 3.0 * x2 + 1.0,
        x3 - 2.0 * x2 + x,
        -2.0 * x3 + 3.0 * x2,
        x3 - x2,
    )
}

/// Value of a per-turning-point series at a fractional half-swing index;
/// after a stop the series holds its last value.
fn at_index(series: &[f64], idx: f64) -> f64 {
    let last = series.len() - 1;
    if idx >= last as f64 {
        return series[last];
    }
    let i = idx.floor() as usize;
    let frac = idx - i as f64;
    series[i] * (1.0 - frac) + series[i + 1] * frac
}

/// Root of a function decreasing through zero in [lo, hi], by the Illinois
/// variant of regula falsi (bracketing like bisection, superlinear like the
/// secant method): relative tolerance 1e-10 in the argument.
fn root_decreasing(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (mut f_lo, mut f_hi) = (f(lo), f(hi));
    if f_lo <= 0.0 {
        return lo;
    }
    if f_hi >= 0.0 {
        return hi;
    }
    let mut side = 0i8;
    for _ in 0..100 {
        let x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        let fx = f(x);
        if fx > 0.0 {
            lo = x;
            f_lo = fx;
            if side == 1 {
                f_hi /= 2.0;
            }
            side = 1;
        } else {
            hi = x;
            f_hi = fx;
            if side == -1 {
                f_lo /= 2.0;
            }
            side = -1;
        }
        if fx == 0.0 || (hi - lo) <= 1e-10 * hi.abs().max(1e-300) {
            return x;
        }
    }
    0.5 * (lo + hi)
}

/// The exact-model result of one test.
#[derive(Debug, Clone, Serialize)]
pub struct ExactTest {
    pub inertia_cg_kgm2: f64,
    pub rolling_resistance: f64,
    /// Amplitude the exact model reaches after the counted periods with that f_r, degrees.
    pub end_deg_check: f64,
}

/// The inertia about the CG for which the exact model takes the measured
/// time over the counted half-swings at f_r (bisection from 4× `guess`).
fn inertia_for_time(
    test: &PendulumCount,
    theta0: f64,
    f_r: f64,
    n_half: usize,
    guess: f64,
    model_with: &dyn Fn(f64) -> PendulumModel,
) -> Result<f64, String> {
    let half = 2.0 * test.periods;
    let time_short =
        |i: f64| test.time_s - at_index(&model_with(i).decay(theta0, f_r, n_half).times_s, half);
    let lo = 1e-9;
    let mut hi_i = 4.0 * guess;
    if time_short(lo) < 0.0 {
        return Err(
            "the measured time is shorter than the exact model allows for any inertia".into(),
        );
    }
    while time_short(hi_i) > 0.0 {
        hi_i *= 2.0;
    }
    Ok(root_decreasing(lo, hi_i, time_short))
}

/// Solve f_r (and I when `inertia` is None) so that Eq. 13 reproduces a test.
pub(crate) fn exact_test(
    test: &PendulumCount,
    rig: &PendulumRig,
    f_linear: f64,
) -> Result<ExactTest, String> {
    let half = 2.0 * test.periods;
    let n_half = half.ceil() as usize;
    let theta0 = test.start_deg.to_radians();
    let mut inertia = match rig.inertia_cg_kgm2 {
        Some(i) => i,
        None => PendulumModel::inertia_from_period(rig, test.time_s / test.periods),
    };
    if inertia <= 0.0 {
        return Err(format!(
            "the period {:.3} s is shorter than the rig geometry allows (inertia {:.4} kg m² ≤ 0); check the count or the rig file",
            test.time_s / test.periods,
            inertia
        ));
    }
    let model_with = |i: f64| PendulumModel {
        mass_kg: rig.mass_kg,
        radius_m: rig.wheel_radius_m,
        cg_below_axle_m: rig.cg_below_axle_m,
        inertia_cg_kgm2: i,
        g_mps2: rig.g_mps2,
    };
    let target = |f: f64| {
        if test.end_deg > 0.0 {
            test.end_deg.to_radians()
        } else {
            (f * rig.wheel_radius_m / rig.cg_below_axle_m)
                .min(1.0)
                .asin()
        }
    };
    let mut f_r = f_linear;
    for _ in 0..8 {
        let model = model_with(inertia);
        let excess =
            |f: f64| at_index(&model.decay(theta0, f, n_half).amplitudes_rad, half) - target(f);
        let mut hi = 3.0 * f_linear.max(1e-6);
        while excess(hi) > 0.0 {
            hi *= 2.0;
            if hi > 1.0 {
                return Err("no rolling resistance below 1 reproduces the count".into());
            }
        }
        f_r = root_decreasing(0.0, hi, excess);
        if rig.inertia_cg_kgm2.is_some() {
            break;
        }
        let previous = inertia;
        inertia = inertia_for_time(test, theta0, f_r, n_half, previous, &model_with)?;
        if (inertia - previous).abs() <= 1e-9 * previous {
            break;
        }
    }
    let check = at_index(
        &model_with(inertia)
            .decay(theta0, f_r, n_half)
            .amplitudes_rad,
        half,
    );
    Ok(ExactTest {
        inertia_cg_kgm2: inertia,
        rolling_resistance: f_r,
        end_deg_check: check.to_degrees(),
    })
}

/// One test's results.
#[derive(Debug, Clone, Serialize)]
pub struct TestResult {
    pub test: String,
    pub start_deg: f64,
    pub end_deg: f64,
    pub periods: f64,
    pub time_s: f64,
    pub period_s: f64,
    pub rolling_resistance_linear: f64,
    pub exact: Option<ExactTest>,
    pub exact_error: Option<String>,
}

/// Mean f_r of the tests sharing one (start, end) protocol.
#[derive(Debug, Clone, Serialize)]
pub struct ProtocolSummary {
    pub start_deg: f64,
    pub end_deg: f64,
    pub n: usize,
    pub rolling_resistance: f64,
}

#[derive(Debug, Clone, Serialize)]
/// The pendulum reduction.
pub struct PendulumReduction {
    pub attenuation_factor_deg: f64,
    pub tests: Vec<TestResult>,
    pub protocols: Vec<ProtocolSummary>,
    /// Mean of the linearised per-test values, Student-t interval.
    pub rolling_resistance: Estimate,
    /// Mean of the exact-model per-test values (tests where it could be solved).
    pub rolling_resistance_exact: Option<Estimate>,
    /// Inertia about the CG, given or inferred from the periods.
    pub inertia_cg_kgm2: Option<Estimate>,
    pub inertia_inferred: bool,
    /// Relative difference exact vs linear, (exact − linear)/linear.
    pub linearisation_bias: Option<f64>,
    /// Tests counted until the pendulum stopped: they include the very slow
    /// final swings that the report found give unrealistically low values.
    pub until_stop_tests: usize,
}

/// Reduce counted tests: the linearised coefficient per test and its mean, and the exact model per test.
pub fn reduce(tests: &[PendulumCount], rig: &PendulumRig) -> PendulumReduction {
    let k = attenuation_factor_deg(rig.wheel_radius_m, rig.cg_below_axle_m);
    // Each test's exact solve is independent (the wet file's eleven take 2 s
    // one after another): in parallel, in order, so the results are identical.
    use rayon::prelude::*;
    let results: Vec<TestResult> = tests
        .par_iter()
        .map(|t| {
            let f_lin = linear_rolling_resistance(t.start_deg, t.end_deg, t.periods, k);
            let exact = exact_test(t, rig, f_lin);
            TestResult {
                test: t.test.clone(),
                start_deg: t.start_deg,
                end_deg: t.end_deg,
                periods: t.periods,
                time_s: t.time_s,
                period_s: t.time_s / t.periods,
                rolling_resistance_linear: f_lin,
                exact_error: exact.as_ref().err().cloned(),
                exact: exact.ok(),
            }
        })
        .collect();
    let lin: Vec<f64> = results
        .iter()
        .map(|r| r.rolling_resistance_linear)
        .collect();
    let exact: Vec<f64> = results
        .iter()
        .filter_map(|r| r.exact.as_ref().map(|e| e.rolling_resistance))
        .collect();
    let inertias: Vec<f64> = results
        .iter()
        .filter_map(|r| r.exact.as_ref().map(|e| e.inertia_cg_kgm2))
        .collect();
    let rolling_resistance = mean_estimate(&lin);
    let rolling_resistance_exact = (exact.len() >= 2).then(|| mean_estimate(&exact));
    let inertia_inferred = rig.inertia_cg_kgm2.is_none();
    let inertia_cg_kgm2 = match rig.inertia_cg_kgm2 {
        Some(i) => Some(Estimate {
            value: i,
            std_err: 0.0,
            dof: f64::INFINITY,
        }),
        None => (inertias.len() >= 2).then(|| mean_estimate(&inertias)),
    };
    let mut protocols: Vec<ProtocolSummary> = Vec::new();
    for r in &results {
        match protocols
            .iter_mut()
            .find(|p| p.start_deg == r.start_deg && p.end_deg == r.end_deg)
        {
            Some(p) => {
                p.rolling_resistance += r.rolling_resistance_linear;
                p.n += 1;
            }
            None => protocols.push(ProtocolSummary {
                start_deg: r.start_deg,
                end_deg: r.end_deg,
                n: 1,
                rolling_resistance: r.rolling_resistance_linear,
            }),
        }
    }
    for p in &mut protocols {
        p.rolling_resistance /= p.n as f64;
    }
    PendulumReduction {
        attenuation_factor_deg: k,
        linearisation_bias: rolling_resistance_exact
            .map(|e| (e.value - rolling_resistance.value) / rolling_resistance.value),
        until_stop_tests: tests.iter().filter(|t| t.end_deg == 0.0).count(),
        tests: results,
        protocols,
        rolling_resistance,
        rolling_resistance_exact,
        inertia_cg_kgm2,
        inertia_inferred,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn inertia_from_period_by_hand() {
        // T² = 4π²·(I + m(r − h)²)/(m·g·h): with m = 10 kg, g = 10, h = 0.1 m,
        // r = 0.3 m and T = 2π s, I = 10·10·0.1·1 − 10·0.2² = 10 − 0.4 = 9.6 kg m².
        let r = PendulumRig {
            wheel_radius_m: 0.3,
            cg_below_axle_m: 0.1,
            mass_kg: 10.0,
            inertia_cg_kgm2: None,
            g_mps2: 10.0,
            note: None,
        };
        let i = PendulumModel::inertia_from_period(&r, 2.0 * std::f64::consts::PI);
        assert_relative_eq!(i, 9.6, max_relative = 1e-12);
        // And back: the linear period of that inertia is 2π s.
        let m = PendulumModel {
            mass_kg: 10.0,
            radius_m: 0.3,
            cg_below_axle_m: 0.1,
            inertia_cg_kgm2: i,
            g_mps2: 10.0,
        };
        assert_relative_eq!(
            m.linear_period_s(),
            2.0 * std::f64::consts::PI,
            max_relative = 1e-12
        );
    }

    fn rig() -> PendulumRig {
        PendulumRig {
            wheel_radius_m: 0.236,
            cg_below_axle_m: 0.122,
            mass_kg: 39.45,
            inertia_cg_kgm2: None,
            g_mps2: 9.81,
            note: None,
        }
    }

    #[test]
    fn attenuation_factor_is_the_reports_443_34() {
        // K = 4·236/122 rad = 7.7377 rad = 443.34°.
        assert_relative_eq!(
            attenuation_factor_deg(0.236, 0.122),
            443.34,
            max_relative = 2e-5
        );
    }

    #[test]
    fn report_worked_example() {
        // Report C.3: 20° → 10° in 12 periods gives f_r ≈ 0.0019 (0.00188).
        let f = linear_rolling_resistance(20.0, 10.0, 12.0, 443.34);
        assert_relative_eq!(f, 10.0 / (443.34 * 12.0), max_relative = 1e-12);
        assert!((f - 0.0019).abs() < 0.00005);
    }

    #[test]
    fn lagrangian_matches_eq13_numerically() {
        // Independent check of Eq. 13: energy E = ½M(θ)θ̇² − mgh·cosθ must lose
        // exactly the rolling-resistance work f_r·W·r·|dθ| along a half-swing.
        let model = PendulumModel {
            mass_kg: 39.45,
            radius_m: 0.236,
            cg_below_axle_m: 0.122,
            inertia_cg_kgm2: 0.3,
            g_mps2: 9.81,
        };
        let f_r = 0.01;
        let (m, r, h, g, i) = (39.45, 0.236, 0.122, 9.81, 0.3);
        let energy = |th: f64, w: f64| {
            0.5 * (i + m * (r * r + h * h - 2.0 * r * h * th.cos())) * w * w - m * g * h * th.cos()
        };
        // March one half-swing with small Euler-free RK4 steps, accumulating the work.
        let (mut th, mut w, s, dt) = (0.3f64, 0.0f64, -1.0, 1e-5);
        let e0 = energy(th, w);
        let mut work = 0.0;
        for _ in 0..20000 {
            let a = model.accel(th, w, s, f_r);
            let normal = m * (g + h * th.sin() * a + h * th.cos() * w * w);
            work += f_r * normal * r * (w * dt).abs();
            let (k1t, k1w) = (w, a);
            let (k2t, k2w) = (
                w + 0.5 * dt * k1w,
                model.accel(th + 0.5 * dt * k1t, w + 0.5 * dt * k1w, s, f_r),
            );
            let (k3t, k3w) = (
                w + 0.5 * dt * k2w,
                model.accel(th + 0.5 * dt * k2t, w + 0.5 * dt * k2w, s, f_r),
            );
            let (k4t, k4w) = (
                w + dt * k3w,
                model.accel(th + dt * k3t, w + dt * k3w, s, f_r),
            );
            th += dt / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
            w += dt / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
        }
        let lost = e0 - energy(th, w);
        assert_relative_eq!(lost, work, max_relative = 1e-3);
    }

    #[test]
    fn small_amplitude_exact_matches_linear() {
        // At 2° → 1° the exact model must agree with the linear one to well under 1 %.
        let r = rig();
        let k = attenuation_factor_deg(r.wheel_radius_m, r.cg_below_axle_m);
        let f_true = 0.002;
        let model = PendulumModel {
            mass_kg: r.mass_kg,
            radius_m: r.wheel_radius_m,
            cg_below_axle_m: r.cg_below_axle_m,
            inertia_cg_kgm2: 0.3,
            g_mps2: r.g_mps2,
        };
        let d = model.decay(2f64.to_radians(), f_true, 2);
        let per_period_deg = 2.0 - d.amplitudes_rad[2].to_degrees();
        assert_relative_eq!(per_period_deg, k * f_true, max_relative = 5e-3);
        // Its period approaches the linear one.
        assert_relative_eq!(d.times_s[2], model.linear_period_s(), max_relative = 2e-3);
    }

    #[test]
    fn exact_solve_reproduces_simulated_test() {
        // Simulate a test with known I and f_r by the exact model, then recover both.
        let r = rig();
        let model = PendulumModel {
            mass_kg: r.mass_kg,
            radius_m: r.wheel_radius_m,
            cg_below_axle_m: r.cg_below_axle_m,
            inertia_cg_kgm2: 0.35,
            g_mps2: r.g_mps2,
        };
        let d = model.decay(20f64.to_radians(), 0.0023, 18);
        let test = PendulumCount {
            test: "sim".into(),
            start_deg: 20.0,
            end_deg: d.amplitudes_rad[18].to_degrees(),
            periods: 9.0,
            time_s: d.times_s[18],
            line: 0,
        };
        let k = attenuation_factor_deg(r.wheel_radius_m, r.cg_below_axle_m);
        let f_lin = linear_rolling_resistance(test.start_deg, test.end_deg, 9.0, k);
        let e = exact_test(&test, &r, f_lin).unwrap();
        assert_relative_eq!(e.rolling_resistance, 0.0023, max_relative = 1e-4);
        assert_relative_eq!(e.inertia_cg_kgm2, 0.35, max_relative = 1e-4);
    }
}

//! SYNTHETIC rig data (not measured) from known parameters, for the
//! hidden-effect tests and the rig power study (`examples/rig_power.rs`).
//!
//! The generators share no code and no copied formula with the estimators:
//! each integrates its own equations of motion with its own integrator
//! (explicit midpoint for spin-downs and coast-downs, RK4 on a Newton–Euler
//! system for the pendulum, a solved 2 × 2 Newton system for the falling
//! mass), computes its own effective mass, and puts a wind on the shell only
//! where asked. A modelling error in an estimator (a wrong Eq. 13, a wrong
//! m_eff) therefore shows up as a failed recovery instead of cancelling.

pub use super::SpeedSensor;
use crate::io::measurements::{Drop, PendulumCount, TraceRun};
use crate::io::rigfile::PendulumRig;
use crate::rig::coastdown::{CoastData, CoastVehicle};
use crate::rig::pendulum_trace::{AngleRun, PendulumTraces};
use crate::rig::spindown::SpinData;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// A wheel spun up and left to run down: I·ω' = −(C₀ + b·ω + C₂·ω²).
#[derive(Debug, Clone, Copy)]
pub struct SpinTruth {
    pub inertia_kgm2: f64,
    pub radius_m: f64,
    /// Constant moment (bearings), N m.
    pub constant_nm: f64,
    /// Viscous moment coefficient b, N m s (the hidden `speed-linear`).
    pub viscous_nms: f64,
    /// Aerodynamic moment coefficient C₂, N m s².
    pub aero_nms2: f64,
}

impl SpinTruth {
    /// Vera's front wheel as the report measures it (App. 5): I 0.0404 kg m²,
    /// bearing moment 0.00053 N m, wheel aero 1.54e-5 N m s².
    pub const VERA: SpinTruth = SpinTruth {
        inertia_kgm2: 0.0404,
        radius_m: 0.236,
        constant_nm: 0.00053,
        viscous_nms: 0.0,
        aero_nms2: 1.54e-5,
    };
}

impl SpinTruth {
    /// Vera's wheel with a hidden viscous moment b·ω (N m s), the wheel aero
    /// lowered by b/35 so that the total moment at 35 rad/s is unchanged: a
    /// speed-linear term the run-down's end speeds alone cannot reveal.
    pub fn vera_with_viscous(b: f64) -> SpinTruth {
        SpinTruth {
            viscous_nms: b,
            aero_nms2: SpinTruth::VERA.aero_nms2 - b / 35.0,
            ..SpinTruth::VERA
        }
    }
}

/// `n_runs` spin-downs from about 45 km/h (each 0.3 km/h above the last) to
/// 12 km/h, sampled at 1 Hz by `sensor`; explicit midpoint at 1 ms.
pub fn spindown_runs(seed: u64, t: &SpinTruth, n_runs: usize, sensor: SpeedSensor) -> SpinData {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut runs = Vec::new();
    for k in 0..n_runs {
        let mut reader = sensor.start();
        let mut w = (45.0 + k as f64 * 0.3) / 3.6 / t.radius_m;
        let (mut time, h, mut next) = (0.0, 1e-3, 0.0);
        let (mut t_s, mut value) = (vec![], vec![]);
        let moment = |w: f64| t.constant_nm + t.viscous_nms * w + t.aero_nms2 * w * w;
        loop {
            if time >= next - 1e-9 {
                let shown = reader.read(w * t.radius_m * 3.6, &mut rng);
                if shown < 12.0 {
                    break;
                }
                t_s.push(next);
                value.push(shown / 3.6 / t.radius_m);
                next += 1.0;
            }
            let wm = w - 0.5 * h * moment(w) / t.inertia_kgm2;
            w -= h * moment(wm) / t.inertia_kgm2;
            time += h;
        }
        runs.push(TraceRun {
            run: (k + 1).to_string(),
            direction: None,
            t_s,
            value,
            lines: vec![],
        });
    }
    SpinData {
        runs,
        inertia_kgm2: t.inertia_kgm2,
    }
}

/// A car coasting on a straight: rolling, drag, a wind, a grade.
#[derive(Debug, Clone, Copy)]
pub struct CoastTruth {
    pub mass_kg: f64,
    pub wheels: usize,
    pub wheel_inertia_kgm2: f64,
    pub wheel_radius_m: f64,
    pub frontal_area_m2: f64,
    pub air_density: f64,
    pub f_r: f64,
    /// Speed-linear rolling: f_r + f1·v, s/m.
    pub f1: f64,
    /// The whole drag coefficient on the frontal area.
    pub cd: f64,
    /// The part of `cd` that meets the wind (the shell); the rest (the
    /// wheels' rotation drag) sees the road speed. Equal to `cd`: all of it.
    pub shell_cd: f64,
    /// Head wind met by `direction` +1 runs, m/s.
    pub wind_mps: f64,
    /// Rise per metre met by `direction` +1 runs.
    pub grade: f64,
}

impl CoastTruth {
    /// Vera in running order, nothing hidden: 80.6 kg, three wheels of
    /// 0.0404 kg m² and 0.236 m, A 0.32 m², f_r 0.0030, C_D 0.126.
    pub const CLEAN: CoastTruth = CoastTruth {
        mass_kg: 80.6,
        wheels: 3,
        wheel_inertia_kgm2: 0.0404,
        wheel_radius_m: 0.236,
        frontal_area_m2: 0.32,
        air_density: 1.2,
        f_r: 0.0030,
        f1: 0.0,
        cd: 0.126,
        shell_cd: 0.126,
        wind_mps: 0.0,
        grade: 0.0,
    };

    /// The vehicle as the coast-down reduction is told it (mass, wheels, area).
    pub fn vehicle(&self) -> CoastVehicle {
        CoastVehicle::new(
            self.mass_kg,
            self.wheel_inertia_kgm2,
            self.wheel_radius_m,
            self.wheels as f64,
            self.frontal_area_m2,
            self.air_density,
        )
    }
}

/// Coast-downs from about 48 km/h (each run 0.5 km/h above the last) to
/// 12 km/h, the span the report proposes (App. C.2), one per entry of
/// `directions` (+1 / −1 along the straight), sampled at 1 Hz by `sensor`.
/// The equation is written from the kinetic energy ½·m·v² + Σ ½·I·(v/r)²:
/// (m + n·I/r²)·v' = −F(v); explicit midpoint at 2 ms.
pub fn coastdown_runs(
    seed: u64,
    t: &CoastTruth,
    directions: &[f64],
    sensor: SpeedSensor,
) -> CoastData {
    const G: f64 = 9.81;
    let kinetic_mass =
        t.mass_kg + t.wheels as f64 * t.wheel_inertia_kgm2 / t.wheel_radius_m.powi(2);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut runs = Vec::new();
    for (k, &d) in directions.iter().enumerate() {
        let mut reader = sensor.start();
        let force = |v: f64| {
            let air = v + t.wind_mps * d;
            let drag_area = 0.5 * t.air_density * t.frontal_area_m2;
            (t.f_r + t.f1 * v) * t.mass_kg * G
                + drag_area * (t.shell_cd * air * air.abs() + (t.cd - t.shell_cd) * v * v)
                + t.mass_kg * G * t.grade * d
        };
        let mut v = (48.0 + 0.5 * k as f64) / 3.6;
        let (mut time, h, mut next) = (0.0, 2e-3, 0.0);
        let (mut t_s, mut value) = (vec![], vec![]);
        loop {
            if time >= next - 1e-9 {
                let shown = reader.read(v * 3.6, &mut rng);
                if shown < 12.0 {
                    break;
                }
                t_s.push(next);
                value.push(shown / 3.6);
                next += 1.0;
            }
            let vm = v - 0.5 * h * force(v) / kinetic_mass;
            v -= h * force(vm) / kinetic_mass;
            time += h;
        }
        runs.push(TraceRun {
            run: (k + 1).to_string(),
            direction: Some(d),
            t_s,
            value,
            lines: vec![],
        });
    }
    CoastData {
        runs,
        vehicle: t.vehicle(),
    }
}

/// The wheel-pendulum: a wheel with a mass below its axle rocking on the
/// floor, rolling resistance f0 + f1·|r·θ̇|.
#[derive(Debug, Clone, Copy)]
pub struct PendulumTruth {
    pub mass_kg: f64,
    pub radius_m: f64,
    pub cg_below_axle_m: f64,
    pub inertia_cg_kgm2: f64,
    pub g_mps2: f64,
    pub f0: f64,
    pub f1: f64,
}

impl PendulumTruth {
    /// The report's rig (App. 2): 39.45 kg, r 0.236 m, CG 0.122 m below the
    /// axle, I_cg 0.32 kg m² (assumed), f0 0.0024.
    pub const VERA: PendulumTruth = PendulumTruth {
        mass_kg: 39.45,
        radius_m: 0.236,
        cg_below_axle_m: 0.122,
        inertia_cg_kgm2: 0.32,
        g_mps2: 9.81,
        f0: 0.0024,
        f1: 0.0,
    };

    /// The rig file the reduction is given (no inertia: it is inferred).
    pub fn rig(&self) -> PendulumRig {
        PendulumRig {
            wheel_radius_m: self.radius_m,
            cg_below_axle_m: self.cg_below_axle_m,
            mass_kg: self.mass_kg,
            inertia_cg_kgm2: None,
            g_mps2: self.g_mps2,
            note: None,
        }
    }

    /// θ̈ by Newton–Euler, solved numerically: with the contact C at (r·θ, 0)
    /// and the CG G at (r·θ − h·sin θ, r − h·cos θ), a_G = A·θ̈ + B. Moments
    /// about C (counter-clockwise positive, the wheel turning clockwise for
    /// θ̇ > 0): −m·g·d_x + f·r·s·N = −I·θ̈ + m·(d × a_G), with d = G − C,
    /// s = sign θ̇ and the normal force N = m·(g + a_Gy). Two equations in
    /// (θ̈, N), solved by Cramer's rule at every evaluation.
    fn accel(&self, th: f64, w: f64, s: f64) -> f64 {
        let (m, r, h, g, i) = (
            self.mass_kg,
            self.radius_m,
            self.cg_below_axle_m,
            self.g_mps2,
            self.inertia_cg_kgm2,
        );
        let f = self.f0 + self.f1 * (r * w).abs();
        let (sn, cs) = th.sin_cos();
        let d = (-h * sn, r - h * cs);
        let a = (r - h * cs, h * sn);
        let b = (h * sn * w * w, h * cs * w * w);
        let cross = |u: (f64, f64), v: (f64, f64)| u.0 * v.1 - u.1 * v.0;
        // (I − m·d×A)·θ̈ + f·r·s·N = m·g·d_x + m·d×B;  −m·A_y·θ̈ + N = m·g + m·B_y
        let (a11, a12, r1) = (
            i - m * cross(d, a),
            f * r * s,
            m * g * d.0 + m * cross(d, b),
        );
        let (a21, a22, r2) = (-m * a.1, 1.0, m * g + m * b.1);
        (r1 * a22 - a12 * r2) / (a11 * a22 - a12 * a21)
    }

    /// Does the floor hold the wheel at rest at θ? The gravity moment about
    /// the contact m·g·h·|sin θ| against the most rolling moment f0·r·m·g.
    fn holds_at_rest(&self, th: f64) -> bool {
        self.mass_kg * self.g_mps2 * self.cg_below_axle_m * th.sin().abs()
            <= self.f0 * self.radius_m * self.mass_kg * self.g_mps2
    }

    /// One RK4 step of (θ, θ̇) with the friction sign `s` held for the step.
    fn step(&self, th: f64, w: f64, s: f64, dt: f64) -> (f64, f64) {
        let a1 = self.accel(th, w, s);
        let (th2, w2) = (th + 0.5 * dt * w, w + 0.5 * dt * a1);
        let a2 = self.accel(th2, w2, s);
        let (th3, w3) = (th + 0.5 * dt * w2, w + 0.5 * dt * a2);
        let a3 = self.accel(th3, w3, s);
        let (th4, w4) = (th + dt * w3, w + dt * a3);
        let a4 = self.accel(th4, w4, s);
        (
            th + dt / 6.0 * (w + 2.0 * w2 + 2.0 * w3 + w4),
            w + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        )
    }

    /// Turning points from rest at `start_rad`: (time, |θ|) of each, the
    /// start first, until `stop(amplitude)`, `max` of them, or the wheel
    /// stays at rest.
    /// RK4 at 0.1 ms; a turning point inside a step is placed where θ̇,
    /// linear across the step, crosses zero.
    fn turning_points(
        &self,
        start_rad: f64,
        max: usize,
        stop: impl Fn(f64) -> bool,
    ) -> Vec<(f64, f64)> {
        let dt = 1e-4;
        let (mut th, mut t) = (start_rad, 0.0);
        let mut points = vec![(0.0, start_rad.abs())];
        while points.len() < max && !stop(th.abs()) && !self.holds_at_rest(th) {
            let s = -th.signum();
            let mut w = 0.0;
            loop {
                let (th1, w1) = self.step(th, w, s, dt);
                if s * w1 <= 0.0 && s * w > 0.0 {
                    let tau = w / (w - w1);
                    th += 0.5 * w * tau * dt;
                    t += tau * dt;
                    break;
                }
                th = th1;
                w = w1;
                t += dt;
            }
            points.push((t, th.abs()));
        }
        points
    }
}

/// Angle traces of releases at 20°, 17° and 14°, 12 s each, logged at 50 Hz
/// by an encoder with 0.05° white noise. RK4 at 0.1 ms with the friction
/// sign taken per step.
pub fn pendulum_traces(seed: u64, t: &PendulumTruth) -> PendulumTraces {
    pendulum_traces_ar1(seed, t, 0.0)
}

/// [`pendulum_traces`] read by an angle sensor whose 0.05° noise is AR(1) of
/// lag-1 correlation `rho` between the 50 Hz samples (a potentiometer behind
/// an RC filter; `rho` = 0: the encoder's white noise, the same draws).
pub fn pendulum_traces_ar1(seed: u64, t: &PendulumTruth, rho: f64) -> PendulumTraces {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.05f64.to_radians()).expect("σ > 0");
    let mut runs = Vec::new();
    for (k, start) in [20.0f64, 17.0, 14.0].iter().enumerate() {
        let (mut th, mut w, mut time, dt) = (start.to_radians(), 0.0f64, 0.0, 1e-4);
        let (mut t_s, mut theta_rad) = (vec![], vec![]);
        let mut next = 0.0;
        let mut e: Option<f64> = None;
        while time < 12.0 {
            if time >= next - 1e-9 {
                t_s.push(next);
                let z = noise.sample(&mut rng);
                let x = match e {
                    Some(prev) => rho * prev + (1.0 - rho * rho).sqrt() * z,
                    None => z,
                };
                e = Some(x);
                theta_rad.push(th + x);
                next += 0.02;
            }
            if w == 0.0 && t.holds_at_rest(th) {
                time += dt;
                continue;
            }
            let s = if w == 0.0 { -th.signum() } else { w.signum() };
            let (th1, w1) = t.step(th, w, s, dt);
            // Stop at a turning point instead of swinging back with the old sign.
            if w != 0.0 && w1 * w < 0.0 {
                th += 0.5 * w * (w / (w - w1)) * dt;
                w = 0.0;
            } else {
                th = th1;
                w = w1;
            }
            time += dt;
        }
        runs.push(AngleRun {
            test: (k + 1).to_string(),
            t_s,
            theta_rad,
        });
    }
    let rig = t.rig();
    let inertia_start =
        PendulumTraces::inertia_from_crossings(&runs, &rig).expect("the swings cross zero");
    PendulumTraces {
        runs,
        rig,
        inertia_start,
    }
}

/// One counted pendulum test as the report's protocol takes it: release at
/// `start_deg`, count half-swings until the amplitude falls to `end_deg`.
/// Returns (periods, time): the count is real-valued, interpolated between
/// the turning points on either side of `end_deg`.
pub(crate) fn pendulum_count(t: &PendulumTruth, start_deg: f64, end_deg: f64) -> (f64, f64) {
    let end = end_deg.to_radians();
    let pts = t.turning_points(start_deg.to_radians(), 10_000, |a| a <= end);
    let k = pts
        .iter()
        .position(|&(_, a)| a <= end)
        .expect("the swing decays to the end amplitude before the wheel stops");
    let ((t0, a0), (t1, a1)) = (pts[k - 1], pts[k]);
    let frac = (a0 - end) / (a0 - a1);
    ((k - 1) as f64 / 2.0 + frac / 2.0, t0 + frac * (t1 - t0))
}

/// Counted tests with a test-to-test scatter of f0 (σ `scatter`, relative).
pub fn pendulum_counts(
    seed: u64,
    t: &PendulumTruth,
    n: usize,
    start_deg: f64,
    end_deg: f64,
    scatter: f64,
) -> Vec<PendulumCount> {
    let mut rng = StdRng::seed_from_u64(seed);
    let spread = Normal::new(0.0, scatter * t.f0).expect("σ ≥ 0");
    (0..n)
        .map(|i| {
            let truth = PendulumTruth {
                f0: t.f0 + spread.sample(&mut rng),
                ..*t
            };
            let (periods, time_s) = pendulum_count(&truth, start_deg, end_deg);
            PendulumCount {
                test: (i + 1).to_string(),
                start_deg,
                end_deg,
                periods,
                time_s,
                line: 0,
            }
        })
        .collect()
}

/// The falling-mass rig: a mass on a string wound on radius r turns the wheel.
#[derive(Debug, Clone, Copy)]
pub struct DropTruth {
    pub inertia_kgm2: f64,
    pub radius_m: f64,
    /// A friction moment at the axle, N m (the hidden `constant-drag`).
    pub friction_nm: f64,
    pub g_mps2: f64,
}

/// The time to fall `drop_m` from rest: the mass m·a = m·g − T, the wheel
/// I·α = T·r − τ, the string a = α·r; the 2 × 2 system in (a, T) solved by
/// Cramer's rule, then s = ½·a·t². `None` when the friction holds the mass.
pub(crate) fn drop_time(t: &DropTruth, mass_kg: f64, drop_m: f64) -> Option<f64> {
    // [m, 1; I/r, −r]·[a, T] = [m·g, −τ]
    let (a11, a12, b1) = (mass_kg, 1.0, mass_kg * t.g_mps2);
    let (a21, a22, b2) = (t.inertia_kgm2 / t.radius_m, -t.radius_m, -t.friction_nm);
    let a = (b1 * a22 - a12 * b2) / (a11 * a22 - a12 * a21);
    (a > 0.0).then(|| (2.0 * drop_m / a).sqrt())
}

/// The report's protocol: 12 drops of each of 45, 75, 100 and 130 g (1.0 m
/// for the lightest, 1.1 m for the rest), timed with white noise σ `sigma_s`.
pub fn drops(seed: u64, t: &DropTruth, sigma_s: f64) -> Vec<Drop> {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma_s).expect("σ ≥ 0");
    let mut out = Vec::new();
    for (m, s) in [(0.045, 1.0), (0.075, 1.1), (0.100, 1.1), (0.130, 1.1)] {
        let time = drop_time(t, m, s).expect("the mass falls");
        for _ in 0..12 {
            out.push(Drop {
                mass_kg: m,
                drop_m: s,
                time_s: time + noise.sample(&mut rng),
                position_deg: None,
                line: 0,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn drop_time_by_hand() {
        // 0.1 kg, I 0.04, r 0.2, no friction: a = m·g/(m + I/r²) = 0.981/1.1
        // = 0.89182 m/s²; 1 m takes √(2/0.89182) = 1.49752 s.
        let t = DropTruth {
            inertia_kgm2: 0.04,
            radius_m: 0.2,
            friction_nm: 0.0,
            g_mps2: 9.81,
        };
        assert_relative_eq!(
            drop_time(&t, 0.1, 1.0).unwrap(),
            1.49752,
            max_relative = 1e-5
        );
        // A friction moment of 0.2 N m needs T = 1 N at the string: more than m·g.
        let held = DropTruth {
            friction_nm: 0.2,
            ..t
        };
        assert!(drop_time(&held, 0.1, 1.0).is_none());
    }

    #[test]
    fn pendulum_small_swing_period_by_hand() {
        // Without friction and for small angles the rocking wheel is a
        // pendulum of ω² = m·g·h / (I + m·(r − h)²): 39.45·9.81·0.122 /
        // (0.32 + 39.45·0.114²) = 47.214 / 0.83269 = 56.70, T = 0.8344 s.
        let t = PendulumTruth {
            f0: 0.0,
            ..PendulumTruth::VERA
        };
        let pts = t.turning_points(1f64.to_radians(), 5, |_| false);
        let half = (pts[4].0 - pts[0].0) / 4.0;
        assert_relative_eq!(2.0 * half, 0.8344, max_relative = 2e-3);
    }
}

//! The report's 2.5D Vera model (section D.2), derived again.
//!
//! Four bodies: front-left, front-right and rear wheel, and the chassis.
//! With F_T,i the contact (traction) force, F_H,i the hub force, s_i the
//! longitudinal slip (ω_i = v/(R(1 − s_i))), for each wheel
//!
//!   F_T,i − F_H,i − m_w·g·sinθ = m_w·a            (translation)
//!   T_i − M_res,i − F_T,i·R = J·a/(R(1 − s_i))      (rotation)
//!
//! and for the chassis ΣF_H,i − M_ch·g·sinθ − F_aero − F_steer − F_ext = M_ch·a.
//! That is 7 linear equations in (F_T,fl, F_T,fr, F_T,r, F_H,fl, F_H,fr, F_H,r, a);
//! the report's printed 7×7 matrix is garbled (its last column mixes m_w/J and
//! R(1 − s)/J, which have no consistent units). Eliminating the forces gives
//!
//!   a = [Σ(T_i − M_res,i)/R − M·g·sinθ − F_aero − F_steer − F_ext] / (M + Σ J/(R²(1 − s_i))),
//!
//! M = M_ch + 3m_w. [`accel_matrix`] solves the full system (nalgebra) and is
//! the test oracle of the closed form.
//!
//! Loads (static plus longitudinal transfer; the report's rear grade term
//! h/(2L) is wrong, it is h/L like the front's):
//!   W_f = M·g·(l_r/L)·cosθ − M·a·h/L − M·g·sinθ·h/L − F_aero·h_p/L
//!   W_r = M·g·(l_f/L)·cosθ + M·a·h/L + M·g·sinθ·h/L + F_aero·h_p/L
//! and the lateral transfer on the front axle, ΔW = M·(v²/R − g·sinφ)·(l_r/L)·(h/b)
//! (the report's front-left normal equation writes sinθ where cosθ belongs).
//!
//! Cornering: steady-state linear bicycle model. Axle lateral forces from the
//! force balance, F_yf = M·a_y·l_r/L, F_yr = M·a_y·l_f/L (a_y = v²/R − g·sinφ),
//! slip angles α = F_y/C_α with the ETH cornering stiffness on each wheel's
//! load and pressure, steering angle δ = L/R + α_f − α_r, steering resistance
//! F_steer = F_yf·sinδ. (The report's α_r = l_r/R assumes zero side-slip
//! velocity, which does not balance the forces.)
//!
//! Bearings: SKF M = 0.5·μ·P·d per wheel with the equivalent load
//! P = max(F_r, 0.56·F_r + 1.5·F_a) from the radial (hub) and axial (lateral)
//! loads; μ is scaled so that M equals the sheet's measured `bearing_moment`
//! at the spin-down's load (the wheel's own weight) — which gives μ ≈ 0.006,
//! near the report's 0.007 ("equal to SKF simulations").

use super::track::TrackPoint;
use nalgebra::{SMatrix, SVector};
use serde::Serialize;

/// Effects from the sheet's `extensions` (all zero: the report's model).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Extensions {
    /// f1 in s/m: f_r → f_r + f1·v.
    pub speed_linear: f64,
    /// Extra resisting force, N.
    pub constant_drag: f64,
    /// Extra drag area ΔCdA, m².
    pub quadratic_cda: f64,
    /// Wind speed (m/s) and the direction it blows from (rad, track frame).
    pub wind: Option<(f64, f64)>,
    /// (from_m, to_m, slope) on the lap.
    pub grade: Vec<(f64, f64, f64)>,
    /// k in k·m·a_y²/g.
    pub cornering: f64,
    /// Transmission efficiency while the engine drives, replacing the sheet's.
    pub drivetrain: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
/// The car's chassis, wheels and drivetrain, from the sheet.
pub struct Vehicle {
    pub mass_kg: f64,
    pub wheelbase_m: f64,
    pub track_width_m: f64,
    pub cg_lf_m: f64,
    pub cg_lr_m: f64,
    pub cg_height_m: f64,
    pub pressure_centre_height_m: f64,
    pub wheel_radius_m: f64,
    pub wheel_mass_kg: f64,
    pub wheel_inertia_kgm2: f64,
    pub rolling_resistance: f64,
    /// μ of the SKF model, scaled to the measured bearing moment.
    pub bearing_mu: f64,
    pub bearing_bore_m: f64,
    pub wheel_aero_coefficient: f64,
    pub owc_moment_nm: f64,
    pub drag_area_m2: f64,
    pub air_density: f64,
    pub gear_ratio: f64,
    pub transmission_efficiency: f64,
    pub slip_rear: f64,
    pub slip_front: f64,
    pub tyre_pressure_bar: f64,
    pub g_mps2: f64,
    pub ext: Extensions,
}

/// Cornering stiffness of one tyre (ETH formula quoted in report D.2 f), N/deg,
/// from its load in N and pressure in bar.
pub(crate) fn cornering_stiffness_n_per_deg(load_n: f64, pressure_bar: f64) -> f64 {
    (57.806 + 15.101 * pressure_bar)
        * 2.0
        * ((load_n.max(0.0) / 1000.0) / (-0.082 + 0.186 * pressure_bar)).atan()
}

/// Everything the chassis and wheels feel at one instant.
#[derive(Debug, Clone, Copy, Default)]
pub struct Forces {
    pub accel_mps2: f64,
    /// Wheel speeds fl, fr, r, rad/s.
    pub omega: [f64; 3],
    pub load_n: [f64; 3],
    pub roll_moment_nm: [f64; 3],
    pub bearing_moment_nm: [f64; 3],
    pub wheel_aero_moment_nm: [f64; 3],
    pub owc_moment_nm: f64,
    pub shell_aero_n: f64,
    pub steer_n: f64,
    pub steer_angle_rad: f64,
    /// Loss powers, W.
    pub p_shell_aero: f64,
    pub p_wheel_aero: f64,
    pub p_rolling: f64,
    pub p_bearing: f64,
    pub p_owc: f64,
    pub p_steering: f64,
    pub p_slip: f64,
    pub p_speed_linear: f64,
    pub p_constant_drag: f64,
    pub p_quadratic_drag: f64,
    pub p_wind: f64,
    pub p_grade_ext: f64,
    pub p_cornering: f64,
    /// M·g·sinθ·v, W (rate of potential energy).
    pub p_potential: f64,
    /// Rate of kinetic energy (chassis and wheels), W.
    pub p_kinetic: f64,
    /// Contact force at the rear wheel, N.
    pub traction_rear_n: f64,
    /// Resisting forces other than gravity and the wheels' moments, N (for the oracle).
    pub external_n: f64,
}

impl Vehicle {
    fn slips(&self, driving: bool) -> [f64; 3] {
        if driving {
            [self.slip_front, self.slip_front, self.slip_rear]
        } else {
            [0.0; 3]
        }
    }

    /// M + Σ J/(R²(1 − s_i)): the mass the net force accelerates.
    pub(crate) fn effective_mass(&self, driving: bool) -> f64 {
        let r = self.wheel_radius_m;
        self.mass_kg
            + self
                .slips(driving)
                .iter()
                .map(|s| self.wheel_inertia_kgm2 / (r * r * (1.0 - s)))
                .sum::<f64>()
    }

    /// Kinetic energy at speed v: ½Mv² + Σ½Jω².
    pub(crate) fn kinetic_energy(&self, v: f64, driving: bool) -> f64 {
        let r = self.wheel_radius_m;
        0.5 * self.mass_kg * v * v
            + self
                .slips(driving)
                .iter()
                .map(|s| 0.5 * self.wheel_inertia_kgm2 * (v / (r * (1.0 - s))).powi(2))
                .sum::<f64>()
    }

    /// The shell's drag at the air speed (the wind extension), the same in
    /// still air, and the extra drag area's at the road speed, N.
    fn aero_forces(&self, v: f64, p: &TrackPoint) -> (f64, f64, f64) {
        let air = match self.ext.wind {
            Some((w, from)) => v + w * (p.heading_rad - from).cos(),
            None => v,
        };
        let q = 0.5 * self.air_density;
        let shell = q * self.drag_area_m2 * air * air.abs();
        let shell_still = q * self.drag_area_m2 * v * v;
        let quad = q * self.ext.quadratic_cda * v * v;
        (shell, shell_still, quad)
    }

    /// Axle loads (front pair, rear), N: weight on the grade, the load
    /// transfer of the previous step's acceleration and of the grade, and the
    /// aerodynamic pitch moment about the contact points.
    fn axle_loads(&self, p: &TrackPoint, a_prev: f64, aero: f64) -> (f64, f64) {
        let (m, g) = (self.mass_kg, self.g_mps2);
        let (l, lf, lr, h) = (
            self.wheelbase_m,
            self.cg_lf_m,
            self.cg_lr_m,
            self.cg_height_m,
        );
        let (sin_t, cos_t) = (p.sin_grade, p.cos_grade);
        let wf = m * g * (lr / l) * cos_t
            - m * a_prev * h / l
            - m * g * sin_t * h / l
            - aero * self.pressure_centre_height_m / l;
        let wr = m * g * (lf / l) * cos_t
            + m * a_prev * h / l
            + m * g * sin_t * h / l
            + aero * self.pressure_centre_height_m / l;
        (wf, wr)
    }

    /// Wheel loads, lateral tyre forces and steering in a curve of radius
    /// `p.radius_m` (straight: the axle loads halved at the front).
    fn lateral(&self, v: f64, p: &TrackPoint, wf: f64, wr: f64) -> Lateral {
        let mut out = Lateral {
            load: [0.5 * wf, 0.5 * wf, wr],
            lat: [0.0; 3],
            steer: 0.0,
            delta: 0.0,
            ay: 0.0,
        };
        if p.radius_m == 0.0 {
            return out;
        }
        let (m, g) = (self.mass_kg, self.g_mps2);
        let (l, lf, lr, h) = (
            self.wheelbase_m,
            self.cg_lf_m,
            self.cg_lr_m,
            self.cg_height_m,
        );
        let ay = v * v / p.radius_m - g * p.bank_rad.sin();
        let dw = m * ay * (lr / l) * (h / self.track_width_m);
        // Left turn (R > 0): the inner wheel is the left one and is unloaded.
        let mut load = [0.5 * wf - dw, 0.5 * wf + dw, wr];
        for w in &mut load {
            *w = w.max(0.0);
        }
        let c: Vec<f64> = load
            .iter()
            .map(|w| {
                cornering_stiffness_n_per_deg(*w, self.tyre_pressure_bar) * 180.0
                    / std::f64::consts::PI
            })
            .collect();
        let fyf = m * ay * lr / l;
        let fyr = m * ay * lf / l;
        let cf = c[0] + c[1];
        let delta = l / p.radius_m + fyf / cf - fyr / c[2].max(1e-9);
        out.load = load;
        out.lat = [fyf * c[0] / cf, fyf * c[1] / cf, fyr];
        out.delta = delta;
        out.steer = fyf * delta.sin();
        out.ay = ay;
        out
    }

    /// Each wheel's bearing moment by SKF's 0.5·μ·P·d, P the equivalent load
    /// of the radial hub force (the contact force of the rolling moment and
    /// the wheel's own inertia, approximately) and the axial (lateral) one.
    fn bearing_moments(
        &self,
        sides: &Lateral,
        roll: &[f64; 3],
        wheel_torque_nm: f64,
        a_prev: f64,
        slips: &[f64; 3],
        p: &TrackPoint,
    ) -> [f64; 3] {
        let (g, r, j) = (self.g_mps2, self.wheel_radius_m, self.wheel_inertia_kgm2);
        let mut bear = [0.0; 3];
        for i in 0..3 {
            let ft = if i == 2 {
                (wheel_torque_nm - roll[i] - j * a_prev / (r * (1.0 - slips[i]))) / r
            } else {
                -(roll[i] + j * a_prev / (r * (1.0 - slips[i]))) / r
            };
            let fh = ft - self.wheel_mass_kg * (g * p.sin_grade + a_prev);
            let nh = sides.load[i] - self.wheel_mass_kg * g * p.cos_grade;
            let radial = nh.hypot(fh);
            let axial = sides.lat[i].abs();
            let p_eq = radial.max(0.56 * radial + 1.5 * axial);
            bear[i] = 0.5 * self.bearing_mu * p_eq * self.bearing_bore_m;
        }
        bear
    }

    /// Forces and powers at speed `v` (m/s) on the track point `p`, lap position
    /// `lap_x` (m), with rear-wheel drive torque `wheel_torque_nm` (engine on ⇔
    /// `driving`) and the previous step's acceleration `a_prev` for the loads.
    pub fn forces(
        &self,
        v: f64,
        p: &TrackPoint,
        lap_x: f64,
        wheel_torque_nm: f64,
        driving: bool,
        a_prev: f64,
    ) -> Forces {
        let (m, g, r) = (self.mass_kg, self.g_mps2, self.wheel_radius_m);
        let sin_t = p.sin_grade;
        let slips = self.slips(driving);
        let omega = [
            v / (r * (1.0 - slips[0])),
            v / (r * (1.0 - slips[1])),
            v / (r * (1.0 - slips[2])),
        ];
        let (shell, shell_still, quad) = self.aero_forces(v, p);
        let aero = shell + quad;
        let (wf, wr) = self.axle_loads(p, a_prev, aero);
        let sides = self.lateral(v, p, wf, wr);
        let (load, steer, ay) = (sides.load, sides.steer, sides.ay);
        // Resisting moments per wheel.
        let f_speed = self.ext.speed_linear * v;
        let mut roll = [0.0; 3];
        let mut roll_ext = [0.0; 3];
        let mut waero = [0.0; 3];
        for i in 0..3 {
            roll[i] = self.rolling_resistance * load[i] * r;
            roll_ext[i] = f_speed * load[i] * r;
            waero[i] = self.wheel_aero_coefficient * omega[i] * omega[i];
        }
        let bear = self.bearing_moments(&sides, &roll, wheel_torque_nm, a_prev, &slips, p);
        let owc = if driving { 0.0 } else { self.owc_moment_nm };
        let res = [
            roll[0] + roll_ext[0] + bear[0] + waero[0],
            roll[1] + roll_ext[1] + bear[1] + waero[1],
            roll[2] + roll_ext[2] + bear[2] + waero[2] + owc,
        ];
        let grade_ext: f64 = self
            .ext
            .grade
            .iter()
            .filter(|(a, b, _)| lap_x >= *a && lap_x < *b)
            .map(|(_, _, s)| m * g * s)
            .sum();
        let corner_ext = self.ext.cornering * m * ay * ay / g;
        let external = aero + steer + self.ext.constant_drag + grade_ext + corner_ext;
        let torques = [0.0, 0.0, wheel_torque_nm];
        let drive_sum: f64 = (0..3).map(|i| (torques[i] - res[i]) / r).sum();
        let m_eff = self.effective_mass(driving);
        let a = (drive_sum - m * g * sin_t - external) / m_eff;
        let j = self.wheel_inertia_kgm2;
        let traction_rear = (wheel_torque_nm - res[2] - j * a / (r * (1.0 - slips[2]))) / r;
        let mut f = Forces {
            accel_mps2: a,
            omega,
            load_n: load,
            roll_moment_nm: roll,
            bearing_moment_nm: bear,
            wheel_aero_moment_nm: waero,
            owc_moment_nm: owc,
            shell_aero_n: shell,
            steer_n: steer,
            steer_angle_rad: sides.delta,
            traction_rear_n: traction_rear,
            external_n: external,
            ..Default::default()
        };
        let parts = Unbooked {
            shell_still,
            quad,
            roll_ext,
            grade_ext,
            corner_ext,
            m_eff,
        };
        self.book_powers(&mut f, v, sin_t, &parts);
        f
    }

    /// Every loss power, W: each resisting moment times its wheel speed, each
    /// force times the car's speed; the slip's, the potential and the kinetic rates.
    fn book_powers(&self, f: &mut Forces, v: f64, sin_t: f64, x: &Unbooked) {
        let (m, g, r) = (self.mass_kg, self.g_mps2, self.wheel_radius_m);
        let (omega, waero, roll, bear) = (
            f.omega,
            f.wheel_aero_moment_nm,
            f.roll_moment_nm,
            f.bearing_moment_nm,
        );
        let (shell, owc, steer, a) = (f.shell_aero_n, f.owc_moment_nm, f.steer_n, f.accel_mps2);
        f.p_shell_aero = x.shell_still * v;
        f.p_wind = (shell - x.shell_still) * v;
        f.p_quadratic_drag = x.quad * v;
        f.p_wheel_aero = (0..3).map(|i| waero[i] * omega[i]).sum();
        f.p_rolling = (0..3).map(|i| roll[i] * omega[i]).sum();
        f.p_speed_linear = (0..3).map(|i| x.roll_ext[i] * omega[i]).sum();
        f.p_bearing = (0..3).map(|i| bear[i] * omega[i]).sum();
        f.p_owc = owc * omega[2];
        f.p_steering = steer * v;
        f.p_constant_drag = self.ext.constant_drag * v;
        f.p_grade_ext = x.grade_ext * v;
        f.p_cornering = x.corner_ext * v;
        f.p_slip = f.traction_rear_n * (omega[2] * r - v);
        f.p_potential = m * g * sin_t * v;
        f.p_kinetic = x.m_eff * a * v;
    }
}

/// What [`Vehicle::forces`] computes but [`Forces`] does not keep, for the powers.
struct Unbooked {
    shell_still: f64,
    quad: f64,
    roll_ext: [f64; 3],
    grade_ext: f64,
    corner_ext: f64,
    m_eff: f64,
}

/// The lateral side of a curve (all zero on a straight but the loads).
struct Lateral {
    /// Wheel loads fl, fr, r after the lateral load transfer, N.
    load: [f64; 3],
    /// Lateral tyre forces, N.
    lat: [f64; 3],
    /// Steering drag, N, and angle, rad.
    steer: f64,
    delta: f64,
    /// Lateral acceleration less the bank's share, m/s².
    ay: f64,
}

/// Solve the 7×7 system of the module doc for
/// (F_T,fl, F_T,fr, F_T,r, F_H,fl, F_H,fr, F_H,r, a), given the resisting moments,
/// the drive torque, the grade and the external forces on the chassis.
pub fn accel_matrix(
    veh: &Vehicle,
    res: [f64; 3],
    wheel_torque_nm: f64,
    grade_rad: f64,
    external_n: f64,
    driving: bool,
) -> SVector<f64, 7> {
    let (r, j, mw) = (
        veh.wheel_radius_m,
        veh.wheel_inertia_kgm2,
        veh.wheel_mass_kg,
    );
    let m_ch = veh.mass_kg - 3.0 * mw;
    let slips = if driving {
        [veh.slip_front, veh.slip_front, veh.slip_rear]
    } else {
        [0.0; 3]
    };
    let g_sin = veh.g_mps2 * grade_rad.sin();
    let mut a = SMatrix::<f64, 7, 7>::zeros();
    let mut b = SVector::<f64, 7>::zeros();
    let torques = [0.0, 0.0, wheel_torque_nm];
    for i in 0..3 {
        // Translation: F_T,i − F_H,i − m_w·a = m_w·g·sinθ.
        a[(2 * i, i)] = 1.0;
        a[(2 * i, 3 + i)] = -1.0;
        a[(2 * i, 6)] = -mw;
        b[2 * i] = mw * g_sin;
        // Rotation: R·F_T,i + J/(R(1 − s_i))·a = T_i − M_res,i.
        a[(2 * i + 1, i)] = r;
        a[(2 * i + 1, 6)] = j / (r * (1.0 - slips[i]));
        b[2 * i + 1] = torques[i] - res[i];
    }
    // Chassis: ΣF_H − M_ch·a = M_ch·g·sinθ + F_ext.
    a[(6, 3)] = 1.0;
    a[(6, 4)] = 1.0;
    a[(6, 5)] = 1.0;
    a[(6, 6)] = -m_ch;
    b[6] = m_ch * g_sin + external_n;
    a.lu().solve(&b).expect("the Vera system is never singular")
}

#[cfg(test)]
mod hand_computed {
    //! The load, cornering, steering and bearing formulas of the module doc,
    //! each against numbers worked out by hand for a round-number car:
    //! m = 100 kg, g = 10, L = 1 m (l_f 0.4, l_r 0.6), h = 0.3 m, h_p = 0.2 m,
    //! track 0.5 m, r = 0.25 m, m_w = 1 kg, f_r = 0.002, μ = 0.001, bore 10 mm,
    //! C_dA = 0.05 m², ρ = 1.2, 5 bar, no slip.
    use super::*;
    use approx::assert_relative_eq;

    fn car() -> Vehicle {
        Vehicle {
            mass_kg: 100.0,
            wheelbase_m: 1.0,
            track_width_m: 0.5,
            cg_lf_m: 0.4,
            cg_lr_m: 0.6,
            cg_height_m: 0.3,
            pressure_centre_height_m: 0.2,
            wheel_radius_m: 0.25,
            wheel_mass_kg: 1.0,
            wheel_inertia_kgm2: 0.04,
            rolling_resistance: 0.002,
            bearing_mu: 0.001,
            bearing_bore_m: 0.01,
            wheel_aero_coefficient: 0.0,
            owc_moment_nm: 0.0,
            drag_area_m2: 0.05,
            air_density: 1.2,
            gear_ratio: 10.0,
            transmission_efficiency: 0.8,
            slip_rear: 0.0,
            slip_front: 0.0,
            tyre_pressure_bar: 5.0,
            g_mps2: 10.0,
            ext: Extensions::default(),
        }
    }

    fn point(radius_m: f64, grade: f64) -> TrackPoint {
        let inv = 1.0 / (1.0 + grade * grade).sqrt();
        TrackPoint {
            altitude_m: 0.0,
            lap_x: 0.0,
            sin_grade: grade * inv,
            cos_grade: inv,
            radius_m,
            bank_rad: 0.0,
            heading_rad: 0.0,
            segment: 0,
        }
    }

    #[test]
    fn longitudinal_load_transfer() {
        // v = 10 m/s: aero = ½·1.2·0.05·100 = 3 N. With a = 0.5 m/s²:
        // W_f = 1000·0.6 − 100·0.5·0.3 − 3·0.2 = 584.4 N, W_r = 400 + 15 + 0.6 = 415.6 N.
        let f = car().forces(10.0, &point(0.0, 0.0), 0.0, 0.0, false, 0.5);
        assert_relative_eq!(f.load_n[0], 292.2, max_relative = 1e-12);
        assert_relative_eq!(f.load_n[1], 292.2, max_relative = 1e-12);
        assert_relative_eq!(f.load_n[2], 415.6, max_relative = 1e-12);
    }

    #[test]
    fn the_grade_moves_load_by_h_over_l_on_both_axles() {
        // At rest on a 5 % grade the axle loads must add to M·g·cosθ: the
        // grade's moment M·g·sinθ·h is taken off the front and put on the rear
        // with the same h/L. The report's rear term h/(2L) would lose
        // M·g·sinθ·h/(2L) = 1000·0.04994·0.15 = 7.49 N.
        let f = car().forces(0.0, &point(0.0, 0.05), 0.0, 0.0, false, 0.0);
        let cos = 1.0 / (1.0f64 + 0.0025).sqrt();
        assert_relative_eq!(
            f.load_n.iter().sum::<f64>(),
            1000.0 * cos,
            max_relative = 1e-12
        );
        let sin = 0.05 * cos;
        assert_relative_eq!(
            f.load_n[2],
            1000.0 * (0.4 * cos + sin * 0.3),
            max_relative = 1e-12
        );
    }

    #[test]
    fn lateral_transfer_cornering_stiffness_and_steering() {
        // R = 50 m left at 10 m/s: a_y = 2 m/s²; ΔW = 100·2·0.6·(0.3/0.5) = 72 N
        // off the inner (left) front wheel: W_f/2 = (600 − 0.6)/2 = 299.7 → 227.7 and 371.7 N.
        let f = car().forces(10.0, &point(50.0, 0.0), 0.0, 0.0, false, 0.0);
        assert_relative_eq!(f.load_n[0], 227.7, max_relative = 1e-12);
        assert_relative_eq!(f.load_n[1], 371.7, max_relative = 1e-12);
        assert_relative_eq!(f.load_n[2], 400.6, max_relative = 1e-12);
        // ETH stiffness at 300 N and 5 bar: (57.806 + 15.101·5)·2·atan(0.3/(−0.082 + 0.93))
        // = 133.311·2·atan(0.353774) = 90.660 N/deg.
        assert_relative_eq!(
            cornering_stiffness_n_per_deg(300.0, 5.0),
            90.66018,
            max_relative = 1e-6
        );
        // F_yf = 100·2·0.6 = 120 N, F_yr = 80 N; C (N/rad) of the wheels at 227.7,
        // 371.7, 400.6 N: 4007.38, 6310.69, 6741.89; δ = 1/50 + 120/10318.07 − 80/6741.89
        // = 0.0197640 rad; F_steer = 120·sin δ = 2.37152 N.
        assert_relative_eq!(f.steer_angle_rad, 0.019763965, max_relative = 1e-6);
        assert_relative_eq!(f.steer_n, 2.3715214, max_relative = 1e-6);
    }

    #[test]
    fn skf_equivalent_load_radial_and_axial() {
        // Straight, 10 m/s, no acceleration: front wheel load 299.7 N, hub
        // radial load hypot(299.7 − 10, −0.002·299.7) = 289.7006 N (the rolling
        // moment's contact force); P = F_r; M = ½·0.001·289.7006·0.01.
        let f = car().forces(10.0, &point(0.0, 0.0), 0.0, 0.0, false, 0.0);
        assert_relative_eq!(
            f.bearing_moment_nm[0],
            0.5 * 0.001 * 289.7006200897 * 0.01,
            max_relative = 1e-9
        );
        // R = 20 m: a_y = 5; the inner front wheel carries 119.7 N with a lateral
        // force 300·2142.19/(2142.19 + 7864.32) = 64.224 N, so
        // P = 0.56·109.7003 + 1.5·64.224 = 157.768 N > F_r: M = ½·0.001·157.768·0.01.
        let f = car().forces(10.0, &point(20.0, 0.0), 0.0, 0.0, false, 0.0);
        assert_relative_eq!(
            f.bearing_moment_nm[0],
            0.5 * 0.001 * 157.7678137 * 0.01,
            max_relative = 1e-6
        );
        assert_relative_eq!(
            f.bearing_moment_nm[2],
            0.5 * 0.001 * 518.7364602 * 0.01,
            max_relative = 1e-6
        );
    }
}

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
use super::trig::{self, UnitAtan};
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

impl Extensions {
    /// The lap position of the first end of a grade stretch after `lap_x` (by
    /// more than `tol`, m) on a lap of `lap_m`, the next lap's (+ `lap_m`)
    /// past the last: where the grade extension's force jumps. The lap line
    /// counts as an end (a stretch may hold on one side of it only); an end
    /// off the lap never comes. None without a grade stretch.
    pub fn next_grade_end(&self, lap_x: f64, lap_m: f64, tol: f64) -> Option<f64> {
        if self.grade.is_empty() {
            return None;
        }
        let ends = self.grade.iter().flat_map(|&(a, b, _)| [a, b]);
        let on_lap = ends.filter(|&e| e > 0.0 && e < lap_m).chain([0.0]);
        on_lap
            .map(|e| if e > lap_x + tol { e } else { e + lap_m })
            .reduce(f64::min)
    }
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
/// from its load in N and pressure in bar: the formula as printed, which
/// [`Vehicle::lean`] folds into two per-car constants (the test oracle).
#[cfg(test)]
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

/// `[f(0), f(1), f(2)]`: one value per wheel (fl, fr, r), unrolled and
/// inlined (an array `map` over indices is neither in the race loop).
#[inline(always)]
fn each(f: impl Fn(usize) -> f64) -> [f64; 3] {
    [f(0), f(1), f(2)]
}

/// The force model's per-car constants: the ratios and reciprocals of sheet
/// values that every evaluation of [`Vehicle::forces`] would otherwise divide
/// out again. Built once per race by [`Vehicle::lean`] (a few dozen
/// operations), so a car changed between races is never stale.
#[derive(Debug, Clone, Copy)]
pub struct Lean {
    /// M·g, N.
    mg: f64,
    /// l_r/L and l_f/L: the static axle shares.
    lr_l: f64,
    lf_l: f64,
    /// h/L and h_p/L: the longitudinal load transfer's and the aero pitch's lever ratios.
    h_l: f64,
    hp_l: f64,
    /// ΔW per unit a_y: M·(l_r/L)·(h/b), kg.
    transfer_per_ay: f64,
    /// Axle lateral forces per unit a_y: M·l_r/L and M·l_f/L, kg.
    front_lateral_per_ay: f64,
    rear_lateral_per_ay: f64,
    /// ETH stiffness C = scale·atan(load·per_load), N/rad (report D.2 f);
    /// atan from [`trig`] (relative error below 1e-8).
    stiffness_scale: f64,
    stiffness_per_load: f64,
    atan: &'static UnitAtan,
    /// ½ρ·C_dA and ½ρ·ΔC_dA (the quadratic-drag extension), kg/m.
    half_rho_cda: f64,
    half_rho_dcda: f64,
    /// 1/R, 1/m.
    inv_r: f64,
    /// m_w·g, N.
    wheel_weight: f64,
    /// ½·μ·d of the SKF moment, m.
    bearing_per_load: f64,
    /// k·M/g of the cornering extension, kg·s²/m.
    cornering_per_ay2: f64,
    /// Per drive state (0 coasting, 1 driving): 1/(R(1 − s_i)) per wheel,
    /// J/(R(1 − s_i)), and the reciprocal of the effective mass.
    omega_per_v: [[f64; 3]; 2],
    inertia_per_a: [[f64; 3]; 2],
    inv_mass_eff: [f64; 2],
    mass_eff: [f64; 2],
}

impl Lean {
    /// One tyre's ETH cornering stiffness C = scale·atan(W·per_load), N/rad,
    /// at load W, N (report D.2 f; atan from the table).
    #[inline(always)]
    fn cornering_stiffness(&self, load_n: f64) -> f64 {
        self.stiffness_scale * self.atan.atan(load_n * self.stiffness_per_load)
    }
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

    /// The per-car constants of the force model.
    pub fn lean(&self) -> Lean {
        let (m, g, l, r) = (
            self.mass_kg,
            self.g_mps2,
            self.wheelbase_m,
            self.wheel_radius_m,
        );
        let (lr_l, lf_l) = (self.cg_lr_m / l, self.cg_lf_m / l);
        let pressure = self.tyre_pressure_bar;
        let per_state = |driving: bool| {
            let s = self.slips(driving);
            let per_v = [0, 1, 2].map(|i| 1.0 / (r * (1.0 - s[i])));
            (per_v, per_v.map(|w| self.wheel_inertia_kgm2 * w))
        };
        let (coast, drive) = (per_state(false), per_state(true));
        let mass_eff = [self.effective_mass(false), self.effective_mass(true)];
        Lean {
            mg: m * g,
            lr_l,
            lf_l,
            h_l: self.cg_height_m / l,
            hp_l: self.pressure_centre_height_m / l,
            transfer_per_ay: m * lr_l * (self.cg_height_m / self.track_width_m),
            front_lateral_per_ay: m * lr_l,
            rear_lateral_per_ay: m * lf_l,
            stiffness_scale: (57.806 + 15.101 * pressure) * 2.0 * 180.0 / std::f64::consts::PI,
            stiffness_per_load: 1.0 / (1000.0 * (-0.082 + 0.186 * pressure)),
            atan: trig::table(),
            half_rho_cda: 0.5 * self.air_density * self.drag_area_m2,
            half_rho_dcda: 0.5 * self.air_density * self.ext.quadratic_cda,
            inv_r: 1.0 / r,
            wheel_weight: self.wheel_mass_kg * g,
            bearing_per_load: 0.5 * self.bearing_mu * self.bearing_bore_m,
            cornering_per_ay2: self.ext.cornering * m / g,
            omega_per_v: [coast.0, drive.0],
            inertia_per_a: [coast.1, drive.1],
            inv_mass_eff: mass_eff.map(|x| 1.0 / x),
            mass_eff,
        }
    }

    /// The shell's drag at the air speed (the wind extension), the same in
    /// still air, and the extra drag area's at the road speed, N.
    #[inline(always)]
    fn aero_forces(&self, k: &Lean, v: f64, p: &TrackPoint) -> (f64, f64, f64) {
        let air = match self.ext.wind {
            Some((w, from)) => v + w * (p.heading_rad - from).cos(),
            None => v,
        };
        let shell = k.half_rho_cda * air * air.abs();
        let shell_still = k.half_rho_cda * v * v;
        let quad = k.half_rho_dcda * v * v;
        (shell, shell_still, quad)
    }

    /// Axle loads (front pair, rear), N: weight on the grade, the load
    /// transfer of the previous step's acceleration and of the grade, and the
    /// aerodynamic pitch moment about the contact points.
    #[inline(always)]
    fn axle_loads(&self, k: &Lean, p: &TrackPoint, a_prev: f64, aero: f64) -> (f64, f64) {
        let (sin_t, cos_t) = (p.sin_grade, p.cos_grade);
        let pitch = (self.mass_kg * a_prev + k.mg * sin_t) * k.h_l + aero * k.hp_l;
        let wf = k.mg * k.lr_l * cos_t - pitch;
        let wr = k.mg * k.lf_l * cos_t + pitch;
        (wf, wr)
    }

    /// Wheel loads, lateral tyre forces and steering in a curve of curvature
    /// `p.curvature` (straight: the axle loads halved at the front).
    #[inline(always)]
    fn lateral(&self, k: &Lean, v: f64, p: &TrackPoint, wf: f64, wr: f64) -> Lateral {
        let mut out = Lateral {
            load: [0.5 * wf, 0.5 * wf, wr],
            lat: [0.0; 3],
            steer: 0.0,
            delta: 0.0,
            ay: 0.0,
        };
        if p.curvature == 0.0 {
            return out;
        }
        let ay = v * v * p.curvature - self.g_mps2 * p.sin_bank;
        let dw = k.transfer_per_ay * ay;
        // Left turn (R > 0): the inner wheel is the left one and is unloaded.
        let load = [
            (0.5 * wf - dw).max(0.0),
            (0.5 * wf + dw).max(0.0),
            wr.max(0.0),
        ];
        let c = [
            k.cornering_stiffness(load[0]),
            k.cornering_stiffness(load[1]),
            k.cornering_stiffness(load[2]),
        ];
        let fyf = k.front_lateral_per_ay * ay;
        let fyr = k.rear_lateral_per_ay * ay;
        let inv_cf = 1.0 / (c[0] + c[1]);
        let delta = self.wheelbase_m * p.curvature + fyf * inv_cf - fyr / c[2].max(1e-9);
        out.load = load;
        out.lat = [fyf * c[0] * inv_cf, fyf * c[1] * inv_cf, fyr];
        out.delta = delta;
        out.steer = fyf * trig::sin_small(delta);
        out.ay = ay;
        out
    }

    /// Each wheel's bearing moment by SKF's 0.5·μ·P·d, P the equivalent load
    /// of the radial hub force (the contact force of the rolling moment and
    /// the wheel's own inertia, approximately) and the axial (lateral) one.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn bearing_moments(
        &self,
        k: &Lean,
        sides: &Lateral,
        roll: &[f64; 3],
        wheel_torque_nm: f64,
        a_prev: f64,
        state: usize,
        p: &TrackPoint,
    ) -> [f64; 3] {
        let along = self.wheel_mass_kg * (self.g_mps2 * p.sin_grade + a_prev);
        let weight = k.wheel_weight * p.cos_grade;
        let torques = [0.0, 0.0, wheel_torque_nm];
        each(|i| {
            let ft = (torques[i] - roll[i] - k.inertia_per_a[state][i] * a_prev) * k.inv_r;
            let fh = ft - along;
            let nh = sides.load[i] - weight;
            let radial = (nh * nh + fh * fh).sqrt();
            let axial = sides.lat[i].abs();
            let p_eq = radial.max(0.56 * radial + 1.5 * axial);
            k.bearing_per_load * p_eq
        })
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
        self.forces_with(&self.lean(), v, p, lap_x, wheel_torque_nm, driving, a_prev)
    }

    /// [`Vehicle::forces`] with the per-car constants already at hand (the
    /// race loop's form: inlined, so what a caller does not read is never computed).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn forces_with(
        &self,
        k: &Lean,
        v: f64,
        p: &TrackPoint,
        lap_x: f64,
        wheel_torque_nm: f64,
        driving: bool,
        a_prev: f64,
    ) -> Forces {
        let state = driving as usize;
        let sin_t = p.sin_grade;
        let omega = each(|i| v * k.omega_per_v[state][i]);
        let (shell, shell_still, quad) = self.aero_forces(k, v, p);
        let aero = shell + quad;
        let (wf, wr) = self.axle_loads(k, p, a_prev, aero);
        let sides = self.lateral(k, v, p, wf, wr);
        let (load, steer, ay) = (sides.load, sides.steer, sides.ay);
        // Resisting moments per wheel.
        let r = self.wheel_radius_m;
        let f_speed = self.ext.speed_linear * v;
        let roll = each(|i| self.rolling_resistance * load[i] * r);
        let roll_ext = each(|i| f_speed * load[i] * r);
        let waero = each(|i| self.wheel_aero_coefficient * omega[i] * omega[i]);
        let bear = self.bearing_moments(k, &sides, &roll, wheel_torque_nm, a_prev, state, p);
        let owc = if driving { 0.0 } else { self.owc_moment_nm };
        let res = each(|i| roll[i] + roll_ext[i] + bear[i] + waero[i]);
        let res = [res[0], res[1], res[2] + owc];
        let grade_ext: f64 = self
            .ext
            .grade
            .iter()
            .filter(|(a, b, _)| lap_x >= *a && lap_x < *b)
            .map(|(_, _, s)| k.mg * s)
            .sum();
        let corner_ext = k.cornering_per_ay2 * ay * ay;
        let external = aero + steer + self.ext.constant_drag + grade_ext + corner_ext;
        let drive_sum = (wheel_torque_nm - res[0] - res[1] - res[2]) * k.inv_r;
        let a = (drive_sum - k.mg * sin_t - external) * k.inv_mass_eff[state];
        let traction_rear = (wheel_torque_nm - res[2] - k.inertia_per_a[state][2] * a) * k.inv_r;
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
            m_eff: k.mass_eff[state],
        };
        self.book_powers(&mut f, k, v, sin_t, &parts);
        f
    }

    /// Every loss power, W: each resisting moment times its wheel speed, each
    /// force times the car's speed; the slip's, the potential and the kinetic rates.
    #[inline(always)]
    fn book_powers(&self, f: &mut Forces, k: &Lean, v: f64, sin_t: f64, x: &Unbooked) {
        let (omega, waero, roll, bear) = (
            f.omega,
            f.wheel_aero_moment_nm,
            f.roll_moment_nm,
            f.bearing_moment_nm,
        );
        let dot = |m: [f64; 3]| m[0] * omega[0] + m[1] * omega[1] + m[2] * omega[2];
        let (shell, owc, steer, a) = (f.shell_aero_n, f.owc_moment_nm, f.steer_n, f.accel_mps2);
        f.p_shell_aero = x.shell_still * v;
        f.p_wind = (shell - x.shell_still) * v;
        f.p_quadratic_drag = x.quad * v;
        f.p_wheel_aero = dot(waero);
        f.p_rolling = dot(roll);
        f.p_speed_linear = dot(x.roll_ext);
        f.p_bearing = dot(bear);
        f.p_owc = owc * omega[2];
        f.p_steering = steer * v;
        f.p_constant_drag = self.ext.constant_drag * v;
        f.p_grade_ext = x.grade_ext * v;
        f.p_cornering = x.corner_ext * v;
        f.p_slip = f.traction_rear_n * (omega[2] * self.wheel_radius_m - v);
        f.p_potential = k.mg * sin_t * v;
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

    /// The grade stretches' ends by hand on a 1000 m lap: stretches
    /// [100, 200) and [900, 1100) (the latter past the lap line), and the lap
    /// line itself.
    #[test]
    fn the_next_grade_end_by_hand() {
        let ext = Extensions {
            grade: vec![(100.0, 200.0, 0.01), (900.0, 1100.0, 0.02)],
            ..Extensions::default()
        };
        let next = |x: f64| ext.next_grade_end(x, 1000.0, 1e-6).unwrap();
        assert_eq!(next(0.0), 100.0);
        assert_eq!(
            next(100.0 - 1e-7),
            200.0,
            "an end within the tolerance is passed"
        );
        assert_eq!(next(150.0), 200.0);
        assert_eq!(next(200.0), 900.0);
        // 1100 is off the lap; the lap line is the next end, on the next lap.
        assert_eq!(next(950.0), 1000.0);
        assert_eq!(
            Extensions::default().next_grade_end(5.0, 1000.0, 1e-6),
            None
        );
    }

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
            curvature: if radius_m != 0.0 { 1.0 / radius_m } else { 0.0 },
            bank_rad: 0.0,
            sin_bank: 0.0,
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
    fn the_lean_constants_are_the_formulas() {
        // The per-car stiffness constants give the ETH formula at any load.
        let k = car().lean();
        for load in [0.0, 120.0, 300.0, 640.0] {
            let lean = k.stiffness_scale * (load * k.stiffness_per_load).atan();
            let direct = cornering_stiffness_n_per_deg(load, 5.0) * 180.0 / std::f64::consts::PI;
            assert_relative_eq!(lean, direct, max_relative = 1e-14);
        }
        // M + Σ J/R² = 100 + 3·0.04/0.0625 = 101.92 kg.
        assert_relative_eq!(k.mass_eff[0], 101.92, max_relative = 1e-14);
        assert_relative_eq!(k.inv_mass_eff[0] * 101.92, 1.0, max_relative = 1e-14);
        // ½·μ·d = 0.5·0.001·0.01.
        assert_relative_eq!(k.bearing_per_load, 5e-6, max_relative = 1e-14);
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

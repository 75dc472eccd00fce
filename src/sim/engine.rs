//! Engine, centrifugal clutch, transmission and fuel: an assumed model, since
//! the report keeps its engine model without describing it (section D).
//!
//! - Full-load torque T(n) = T_peak·(1 − ((n − n_peak)/(n_peak − n_idle_ref))²),
//!   a parabola through the peak, zero at `engine_rpm_max` and beyond; the
//!   engine always runs at full load when on (the "burn" of a burn-and-coast
//!   strategy), part load only while the clutch takes up.
//! - Brake efficiency η(n, load) = η_peak·(1 − k_n·(n/n_opt − 1)²)·(1 − k_l·(1 − load)²),
//!   fuel mass rate = P/(η·LHV). η_peak is the one calibrated constant.
//! - Centrifugal clutch: engages at `clutch_engage_rpm`; its torque ramps from 0
//!   to the engine's over `clutch_slip_time`; while the wheel side turns slower
//!   than the engagement speed the clutch slips and the difference is a loss.
//! - km/L basis: litres of petrol of density `fuel_density` (745 kg/m³ at 15 °C, EN 228).

use serde::Serialize;

#[derive(Debug, Clone, Copy, Serialize)]
/// The engine model (assumed; the report does not describe its engine model).
pub struct Engine {
    pub torque_peak_nm: f64,
    pub torque_peak_rpm: f64,
    pub rpm_max: f64,
    pub efficiency_peak: f64,
    pub efficiency_rpm: f64,
    pub efficiency_rpm_curvature: f64,
    pub efficiency_load_curvature: f64,
    pub fuel_density: f64,
    pub fuel_heating_value: f64,
    pub clutch_engage_rpm: f64,
    pub clutch_slip_time_s: f64,
    pub start_fuel_l: f64,
}

/// rpm to rad/s.
pub(crate) fn rpm_to_radps(rpm: f64) -> f64 {
    rpm * std::f64::consts::PI / 30.0
}

/// rad/s to rpm.
pub(crate) fn radps_to_rpm(w: f64) -> f64 {
    w * 30.0 / std::f64::consts::PI
}

impl Engine {
    /// Full-load torque at `rpm`, N m (0 above `rpm_max`).
    pub(crate) fn full_load_torque(&self, rpm: f64) -> f64 {
        if rpm >= self.rpm_max || rpm <= 0.0 {
            return 0.0;
        }
        let half_width = self.rpm_max - self.torque_peak_rpm;
        let x = (rpm - self.torque_peak_rpm) / half_width;
        (self.torque_peak_nm * (1.0 - x * x)).max(0.0)
    }

    /// Brake efficiency at `rpm` and load fraction.
    pub fn efficiency(&self, rpm: f64, load: f64) -> f64 {
        let dn = rpm / self.efficiency_rpm - 1.0;
        let dl = 1.0 - load.clamp(0.0, 1.0);
        (self.efficiency_peak
            * (1.0 - self.efficiency_rpm_curvature * dn * dn)
            * (1.0 - self.efficiency_load_curvature * dl * dl))
            .max(0.02)
    }

    /// Fuel volume rate, L/s, for brake power `p_w` at `rpm` and load.
    pub(crate) fn fuel_rate_l_per_s(&self, p_w: f64, rpm: f64, load: f64) -> f64 {
        if p_w <= 0.0 {
            return 0.0;
        }
        p_w / (self.efficiency(rpm, load) * self.fuel_heating_value) / self.fuel_density * 1000.0
    }
}

/// The engine and clutch state at one instant while the engine is on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveState {
    /// Engine speed, rad/s.
    pub engine_radps: f64,
    /// Engine (= clutch) torque, N m.
    pub engine_torque_nm: f64,
    /// Load fraction (clutch take-up ramp).
    pub load: f64,
    /// Brake power, W.
    pub engine_power_w: f64,
    /// Power lost in the slipping clutch, W.
    pub clutch_loss_w: f64,
    /// Power at the clutch output (gearbox input), W.
    pub clutch_out_w: f64,
}

/// Engine and clutch with the wheel-side shaft at `shaft_radps` (rear wheel ω × gear),
/// `since_on_s` after the start.
pub(crate) fn drive(e: &Engine, shaft_radps: f64, since_on_s: f64) -> DriveState {
    let engage = rpm_to_radps(e.clutch_engage_rpm);
    let engine_radps = shaft_radps.max(engage);
    let load = if e.clutch_slip_time_s > 0.0 {
        (since_on_s / e.clutch_slip_time_s).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let torque = load * e.full_load_torque(radps_to_rpm(engine_radps));
    DriveState {
        engine_radps,
        engine_torque_nm: torque,
        load,
        engine_power_w: torque * engine_radps,
        clutch_loss_w: torque * (engine_radps - shaft_radps.max(0.0)),
        clutch_out_w: torque * shaft_radps.max(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn engine() -> Engine {
        Engine {
            torque_peak_nm: 1.2,
            torque_peak_rpm: 5000.0,
            rpm_max: 9000.0,
            efficiency_peak: 0.2,
            efficiency_rpm: 4500.0,
            efficiency_rpm_curvature: 0.3,
            efficiency_load_curvature: 0.6,
            fuel_density: 745.0,
            fuel_heating_value: 43.0e6,
            clutch_engage_rpm: 1700.0,
            clutch_slip_time_s: 0.3,
            start_fuel_l: 2.6e-6,
        }
    }

    #[test]
    fn torque_curve_by_hand() {
        let e = engine();
        assert_relative_eq!(e.full_load_torque(5000.0), 1.2);
        // 1 − ((3000 − 5000)/4000)² = 0.75.
        assert_relative_eq!(e.full_load_torque(3000.0), 0.9, max_relative = 1e-12);
        assert_eq!(e.full_load_torque(9500.0), 0.0);
    }

    #[test]
    fn fuel_rate_by_hand() {
        // 1 kW at peak efficiency 0.2: 1000/(0.2·43e6) = 1.16279e-4 kg/s → /745·1000 = 1.560794e-4 L/s.
        let e = engine();
        assert_relative_eq!(
            e.fuel_rate_l_per_s(1000.0, 4500.0, 1.0),
            1.560794e-4,
            max_relative = 1e-6
        );
    }

    #[test]
    fn clutch_slips_below_engagement_and_ramps() {
        let e = engine();
        let d = drive(&e, 0.0, 0.15);
        assert_relative_eq!(d.load, 0.5);
        assert_relative_eq!(d.engine_radps, rpm_to_radps(1700.0), max_relative = 1e-12);
        // Standing still, all the engine's power is lost in the clutch.
        assert_relative_eq!(d.clutch_loss_w, d.engine_power_w, max_relative = 1e-12);
        let locked = drive(&e, 500.0, 1.0);
        assert_eq!(locked.clutch_loss_w, 0.0);
        assert_relative_eq!(
            locked.clutch_out_w,
            locked.engine_power_w,
            max_relative = 1e-12
        );
    }
}

//! The battery-electric drive: a pack, a controller and a brushed-equivalent
//! (BLDC) motor, an assumed model in textbook form (the Vera report has no
//! electric car; equations as in Hughes & Drury, *Electric Motors and
//! Drives*, 4th ed., ch. 3 "the d.c. motor", and any battery text for the
//! Thevenin cell):
//!
//! - Motor: torque T = k·I, back-EMF E = k·ω_m (the same constant in SI
//!   units), winding voltage V_m = E + I·R_m, copper loss I²·R_m. Friction and
//!   iron loss are a constant torque T_f at the shaft while the motor drives.
//! - Controller: the current limit is u·I_max for throttle u ∈ [0, 1] (the
//!   contract's law). At full duty the battery, the switch and the winding are
//!   in series, so the current can never exceed (V₀ − E)/(R_b + R_m): back-EMF
//!   limits the speed. Its loss is a constant fraction of its output:
//!   P_in = V_m·I/η_c.
//! - Battery: open-circuit voltage V₀ behind R_b. It delivers the controller's
//!   input and the idle draw, P_t = V₀·I_b − R_b·I_b², so
//!   I_b = 2·P_t/(V₀ + √(V₀² − 4·R_b·P_t)); the chemical power drawn is V₀·I_b,
//!   of which R_b·I_b² is lost in the pack.
//! - Idle: `idle_power` is drawn from the pack at all times (electronics,
//!   logger, radio), driving or not.
//! - With the throttle at 0 the motor free-wheels (a freewheel in the hub or a
//!   controller that does not brake): no current, no friction, no drag. The
//!   same when the back-EMF exceeds what the pack can push: the freewheel
//!   lets the car run faster than the motor's no-load speed.
//! - Not modelled: the controller's current ramp after a throttle release (a
//!   real log decays to idle over about 2 s); regeneration; the pack's state
//!   of charge (V₀ is held for a race of a few Wh).

use serde::Serialize;

/// The electric drive's constants (sheet keys in brackets).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Electric {
    /// V₀ (`battery_voltage`), V.
    pub battery_voltage_v: f64,
    /// R_b (`battery_resistance`), Ω.
    pub battery_resistance_ohm: f64,
    /// k (`motor_torque_constant`), N m/A = V s/rad.
    pub torque_constant: f64,
    /// R_m (`motor_resistance`), Ω.
    pub motor_resistance_ohm: f64,
    /// T_f (`motor_friction_torque`), N m.
    pub friction_torque_nm: f64,
    /// I_max (`motor_current_max`), A.
    pub current_max_a: f64,
    /// η_c (`controller_efficiency`).
    pub controller_efficiency: f64,
    /// P_idle (`idle_power`), W.
    pub idle_power_w: f64,
    /// The driver's throttle while the drive is on, 0–1 (the band's `--throttle`).
    pub throttle: f64,
    /// A motor current given from outside in place of the throttle law, A
    /// (the current a logged battery power implies, [`Electric::current_for_power`]):
    /// the diagnosis drives its arcs with what the motor really delivered.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_command_a: Option<f64>,
}

/// The electric drive at one instant; every power in W.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ElectricState {
    /// Motor current, A.
    pub current_a: f64,
    /// Battery current, A.
    pub battery_current_a: f64,
    /// Torque at the motor shaft after friction, N m.
    pub shaft_torque_nm: f64,
    /// Mechanical power at the shaft, T·ω_m.
    pub shaft_w: f64,
    /// Chemical power drawn from the pack, V₀·I_b.
    pub battery_w: f64,
    /// R_b·I_b².
    pub battery_loss_w: f64,
    /// V_m·I·(1/η_c − 1).
    pub controller_loss_w: f64,
    /// I²·R_m.
    pub copper_w: f64,
    /// The friction torque's power at the shaft.
    pub friction_w: f64,
    /// The idle draw.
    pub idle_w: f64,
}

impl Electric {
    /// The speed at the motor shaft above which the pack can push no current:
    /// ω₀ = V₀/k, rad/s.
    pub fn no_load_radps(&self) -> f64 {
        self.battery_voltage_v / self.torque_constant
    }

    /// The motor current at shaft speed `shaft_radps` with the drive on:
    /// I = min(u·I_max, (V₀ − k·ω)/(R_b + R_m)), not below 0; then held to the
    /// pack's largest power, V₀²/(4·R_b), where a high R_b would exceed it.
    pub fn current(&self, shaft_radps: f64) -> f64 {
        if let Some(i) = self.current_command_a {
            return i.max(0.0);
        }
        let w = shaft_radps.max(0.0);
        let e = self.torque_constant * w;
        let series = self.battery_resistance_ohm + self.motor_resistance_ohm;
        let voltage_limit = if series > 0.0 {
            (self.battery_voltage_v - e) / series
        } else if e < self.battery_voltage_v {
            f64::INFINITY
        } else {
            0.0
        };
        let i = (self.throttle.clamp(0.0, 1.0) * self.current_max_a)
            .min(voltage_limit)
            .max(0.0);
        let r_b = self.battery_resistance_ohm;
        if r_b <= 0.0 || i == 0.0 {
            return i;
        }
        // The pack's terminal power is at most V₀²/(4·R_b): solve
        // R_m·I² + E·I = η_c·(P_max − P_idle) for I where the current would pass it.
        let p_max = self.battery_voltage_v.powi(2) / (4.0 * r_b) * (1.0 - 1e-9);
        let p_out = self.controller_efficiency * (p_max - self.idle_power_w).max(0.0);
        if i * (e + i * self.motor_resistance_ohm) <= p_out {
            return i;
        }
        let r_m = self.motor_resistance_ohm;
        if r_m > 0.0 {
            (-e + (e * e + 4.0 * r_m * p_out).sqrt()) / (2.0 * r_m)
        } else {
            p_out / e
        }
    }

    /// The motor current that draws the chemical power `power_w` = V₀·I_b
    /// (what a logger's current × nominal voltage reads) at shaft speed
    /// `shaft_radps`: the inverse of [`Electric::state`]. The pack's terminals
    /// give P_t = V₀·I_b − R_b·I_b² with I_b = P/V₀; the winding receives
    /// η_c·(P_t − P_idle) = R_m·I² + k·ω·I, so
    /// I = (−k·ω + √((k·ω)² + 4·R_m·η_c·(P_t − P_idle)))/(2·R_m); 0 where the
    /// power does not exceed the idle draw.
    pub fn current_for_power(&self, power_w: f64, shaft_radps: f64) -> f64 {
        let v0 = self.battery_voltage_v;
        let ib = power_w / v0;
        let terminal_w = power_w - self.battery_resistance_ohm * ib * ib;
        let winding_w = self.controller_efficiency * (terminal_w - self.idle_power_w);
        if winding_w.is_nan() || winding_w <= 0.0 {
            return 0.0;
        }
        let e = self.torque_constant * shaft_radps.max(0.0);
        let r_m = self.motor_resistance_ohm;
        if r_m > 0.0 {
            // The root in the cancellation-free form 2c/(b + √(b² + 4ac)).
            2.0 * winding_w / (e + (e * e + 4.0 * r_m * winding_w).sqrt())
        } else if e > 0.0 {
            winding_w / e
        } else {
            0.0
        }
    }

    /// The drive at shaft speed `shaft_radps`: driving (the throttle applied)
    /// or free-wheeling (only the idle draw).
    pub fn state(&self, shaft_radps: f64, driving: bool) -> ElectricState {
        let w = shaft_radps.max(0.0);
        let i = if driving { self.current(w) } else { 0.0 };
        let k = self.torque_constant;
        // The freewheel lets go where the friction would turn the motor into a brake.
        let friction_nm = self.friction_torque_nm.min(k * i);
        let shaft_torque_nm = k * i - friction_nm;
        let copper_w = i * i * self.motor_resistance_ohm;
        let winding_w = copper_w + k * i * w;
        let controller_in_w = winding_w / self.controller_efficiency;
        let terminal_w = controller_in_w + self.idle_power_w;
        let (v0, r_b) = (self.battery_voltage_v, self.battery_resistance_ohm);
        let root = (v0 * v0 - 4.0 * r_b * terminal_w).max(0.0).sqrt();
        let battery_current_a = 2.0 * terminal_w / (v0 + root);
        ElectricState {
            current_a: i,
            battery_current_a,
            shaft_torque_nm,
            shaft_w: shaft_torque_nm * w,
            battery_w: v0 * battery_current_a,
            battery_loss_w: r_b * battery_current_a * battery_current_a,
            controller_loss_w: controller_in_w - winding_w,
            copper_w,
            friction_w: friction_nm * w,
            idle_w: self.idle_power_w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    pub(crate) fn drive() -> Electric {
        Electric {
            battery_voltage_v: 48.0,
            battery_resistance_ohm: 0.1,
            torque_constant: 0.06,
            motor_resistance_ohm: 0.2,
            friction_torque_nm: 0.02,
            current_max_a: 20.0,
            controller_efficiency: 0.95,
            idle_power_w: 8.0,
            throttle: 1.0,
            current_command_a: None,
        }
    }

    #[test]
    fn the_current_for_a_logged_power_inverts_the_drive_by_hand() {
        let e = drive();
        // The worked case above: 400 rad/s, 20 A draws V₀·I_b = 48·12.7881 = 613.83 W.
        let s = e.state(400.0, true);
        assert_relative_eq!(
            e.current_for_power(s.battery_w, 400.0),
            20.0,
            max_relative = 1e-9
        );
        // By hand from 613.83 W: I_b = 12.7881 A, P_t = 613.83 − 0.1·163.54 = 597.47 W,
        // winding 0.95·589.47 = 560.0 W = 0.2·I² + 24·I → I = 20 A.
        assert_relative_eq!(
            e.current_for_power(613.829, 400.0),
            20.0,
            max_relative = 1e-4
        );
        // At the idle draw or below it, no current.
        assert_eq!(e.current_for_power(8.0, 400.0), 0.0);
        assert_eq!(e.current_for_power(0.0, 0.0), 0.0);
        // At a standstill the whole winding power is copper: 0.2·I² = 0.95·(P_t − 8).
        let st = e.state(0.0, true);
        assert_relative_eq!(
            e.current_for_power(st.battery_w, 0.0),
            20.0,
            max_relative = 1e-9
        );
        // Given as a command, the current replaces the throttle law, limits and all.
        let cmd = Electric {
            current_command_a: Some(25.0),
            ..drive()
        };
        assert_eq!(cmd.current(750.0), 25.0);
    }

    #[test]
    fn current_limit_and_back_emf_by_hand() {
        let e = drive();
        // Standing still: the controller's limit, 20 A.
        assert_eq!(e.current(0.0), 20.0);
        // At 700 rad/s: E = 42 V, (48 − 42)/0.3 = 20 A: the two limits meet.
        assert_relative_eq!(e.current(700.0), 20.0, max_relative = 1e-12);
        // At 750 rad/s: E = 45 V, 3/0.3 = 10 A.
        assert_relative_eq!(e.current(750.0), 10.0, max_relative = 1e-12);
        // At and above ω₀ = 48/0.06 = 800 rad/s: no current.
        assert_eq!(e.current(800.0), 0.0);
        assert_eq!(e.current(900.0), 0.0);
        // Half throttle: half the limit.
        let half = Electric {
            throttle: 0.5,
            ..drive()
        };
        assert_eq!(half.current(100.0), 10.0);
    }

    #[test]
    fn powers_by_hand_and_they_close() {
        let e = drive();
        // 400 rad/s, 20 A: E = 24 V; copper 400·0.2 = 80 W; winding 80 + 0.06·20·400 = 560 W;
        // controller in 560/0.95 = 589.4737 W, loss 29.4737 W; terminal 597.4737 W;
        // I_b = 2·597.4737/(48 + √(2304 − 0.4·597.4737)) = 1194.947/93.4424 = 12.7881 A.
        let s = e.state(400.0, true);
        assert_relative_eq!(s.copper_w, 80.0, max_relative = 1e-12);
        assert_relative_eq!(
            s.controller_loss_w,
            560.0 / 0.95 - 560.0,
            max_relative = 1e-12
        );
        assert_relative_eq!(s.friction_w, 0.02 * 400.0, max_relative = 1e-12);
        assert_relative_eq!(s.shaft_w, (1.2 - 0.02) * 400.0, max_relative = 1e-12);
        let terminal = 560.0 / 0.95 + 8.0;
        let ib = 2.0 * terminal / (48.0 + (48.0f64 * 48.0 - 0.4 * terminal).sqrt());
        assert_relative_eq!(s.battery_current_a, ib, max_relative = 1e-12);
        assert_relative_eq!(ib, 12.7881, max_relative = 1e-5);
        // The terminal equation V₀·I_b − R_b·I_b² = P_t holds.
        assert_relative_eq!(48.0 * ib - 0.1 * ib * ib, terminal, max_relative = 1e-12);
        let losses = s.battery_loss_w + s.controller_loss_w + s.copper_w + s.friction_w + s.idle_w;
        assert_relative_eq!(s.battery_w, losses + s.shaft_w, max_relative = 1e-12);
    }

    #[test]
    fn free_wheeling_draws_only_the_idle_power() {
        let e = drive();
        let s = e.state(500.0, false);
        assert_eq!((s.current_a, s.shaft_w, s.friction_w), (0.0, 0.0, 0.0));
        assert_relative_eq!(s.battery_w, 8.0 + s.battery_loss_w, max_relative = 1e-12);
        // Above the no-load speed with the throttle open: the same (the freewheel).
        let fast = e.state(850.0, true);
        assert_eq!((fast.current_a, fast.shaft_torque_nm), (0.0, 0.0));
        // A current too small to overcome the friction turns nothing and brakes nothing.
        let weak = Electric {
            throttle: 0.01,
            ..drive()
        };
        let w = weak.state(300.0, true);
        // 0.2 A · 0.06 = 0.012 N m < 0.02 N m friction.
        assert_eq!(w.shaft_torque_nm, 0.0);
        assert_relative_eq!(w.friction_w, 0.012 * 300.0, max_relative = 1e-12);
    }

    #[test]
    fn a_weak_pack_holds_the_current_to_its_largest_power() {
        // R_b = 2 Ω: V₀²/(4 R_b) = 288 W at most, far below 20 A's demand.
        let e = Electric {
            battery_resistance_ohm: 2.0,
            ..drive()
        };
        // At 400 rad/s the voltage limit is (48 − 24)/2.2 = 10.91 A, whose winding
        // power 10.91·(24 + 10.91·0.2) = 285.6 W needs 308.6 W at the terminals.
        let s = e.state(400.0, true);
        let terminal = s.battery_w - s.battery_loss_w;
        assert!(terminal <= 288.0 && terminal > 287.999, "{s:?}");
        assert!(s.current_a < 10.9 && s.current_a > 10.0, "{s:?}");
    }
}

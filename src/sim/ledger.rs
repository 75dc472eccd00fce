//! The energy ledger: every power of the model integrated beside the motion,
//! one named field per channel (J; the fuel in L).
//!
//! The race's energy balance (report D.2): engine work (or, for an electric
//! car, the energy drawn from the battery) = Σ losses + kinetic energy at the
//! finish + potential energy gained. [`Ledger`] holds the
//! running integrals; [`Ledger::rk4`] advances them with the same weights as
//! the motion, so the balance closes to the integrator's round-off.

use serde::Serialize;

/// When a loss channel is listed in `energy.losses`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Listed {
    /// Always.
    Always,
    /// For an engine car (the clutch).
    Engine,
    /// For an electric car (the pack, the controller, the motor, the idle draw).
    Electric,
    /// When it acted (an extension's).
    Acted,
}

/// Declares the ledger once: its fields, each loss channel's name in the
/// contract's `energy.losses` (in that order), and when it is listed.
macro_rules! ledger {
    ($( $field:ident => $name:literal, $listed:ident; )*) => {
        /// Energies (J) and fuel (L) integrated over a race, or their rates (W, L/s).
        #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
        pub struct Ledger {
            /// Engine work, J.
            pub engine: f64,
            /// Energy drawn from an electric car's battery (V₀·I_b), J.
            pub battery: f64,
            $(
                #[doc = concat!("The `", $name, "` loss, J.")]
                pub $field: f64,
            )*
            /// Potential energy gained, J (M·g·sinθ·v integrated).
            pub potential: f64,
            /// Fuel burnt, L.
            pub fuel: f64,
        }

        impl Ledger {
            /// What was spent: fuel, L, or an electric car's battery energy, kWh.
            pub(crate) fn spent(&self) -> f64 {
                self.fuel + self.battery / crate::units::J_PER_KWH
            }

            /// The loss channels in the contract's order: (name, value, when listed).
            pub fn losses(&self) -> [(&'static str, f64, Listed); LOSS_CHANNELS] {
                [$( ($name, self.$field, Listed::$listed), )*]
            }

            /// One RK4 update: `self + h/6·(k1 + 2k2 + 2k3 + k4)`, channel by channel.
            #[inline(always)]
            pub(crate) fn rk4(&self, h: f64, k: [&Ledger; 4]) -> Ledger {
                let w = |a: f64, k1: f64, k2: f64, k3: f64, k4: f64| {
                    a + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                };
                Ledger {
                    engine: w(self.engine, k[0].engine, k[1].engine, k[2].engine, k[3].engine),
                    battery: w(self.battery, k[0].battery, k[1].battery, k[2].battery, k[3].battery),
                    $( $field: w(self.$field, k[0].$field, k[1].$field, k[2].$field, k[3].$field), )*
                    potential: w(
                        self.potential,
                        k[0].potential,
                        k[1].potential,
                        k[2].potential,
                        k[3].potential,
                    ),
                    fuel: w(self.fuel, k[0].fuel, k[1].fuel, k[2].fuel, k[3].fuel),
                }
            }
        }

        /// The loss channels' names in the contract's order (`energy.losses`).
        pub const LOSS_NAMES: [&str; LOSS_CHANNELS] = [$( $name, )*];
    };
}

/// How many loss channels the ledger has (the potential energy apart).
pub const LOSS_CHANNELS: usize = 21;

ledger! {
    shell_aero => "shell_aero", Always;
    wheel_aero => "wheel_aero", Always;
    rolling => "rolling", Always;
    bearing => "bearing", Always;
    owc => "owc", Always;
    steering => "steering", Always;
    transmission => "transmission", Always;
    slip => "slip", Always;
    clutch => "clutch", Engine;
    battery_loss => "battery", Electric;
    controller => "controller", Electric;
    motor_copper => "motor_copper", Electric;
    motor_friction => "motor_friction", Electric;
    idle => "idle", Electric;
    speed_linear => "speed-linear", Acted;
    constant_drag => "constant-drag", Acted;
    quadratic_drag => "quadratic-drag", Acted;
    wind => "wind", Acted;
    grade => "grade", Acted;
    cornering => "cornering", Acted;
    drivetrain => "drivetrain", Acted;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_weights_by_hand() {
        // h = 6: a + (k1 + 2k2 + 2k3 + k4) = 1 + (1 + 4 + 6 + 4) = 16.
        let start = Ledger {
            rolling: 1.0,
            ..Ledger::default()
        };
        let k = |x: f64| Ledger {
            rolling: x,
            fuel: x,
            ..Ledger::default()
        };
        let (k1, k2, k3, k4) = (k(1.0), k(2.0), k(3.0), k(4.0));
        let next = start.rk4(6.0, [&k1, &k2, &k3, &k4]);
        assert_eq!(next.rolling, 16.0);
        assert_eq!(next.fuel, 15.0);
        assert_eq!(next.engine, 0.0);
    }

    #[test]
    fn losses_in_the_contracts_order() {
        let l = Ledger {
            owc: 5.0,
            ..Ledger::default()
        };
        let losses = l.losses();
        assert_eq!(losses.len(), LOSS_NAMES.len());
        assert_eq!(losses[4], ("owc", 5.0, Listed::Always));
        assert_eq!(losses[20].0, "drivetrain");
        assert_eq!(
            losses[14].2,
            Listed::Acted,
            "speed-linear is an extension's channel"
        );
        assert_eq!(losses[9], ("battery", 0.0, Listed::Electric));
    }
}

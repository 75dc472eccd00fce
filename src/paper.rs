//! The Vera report's own values (appendices 7 and 8 and the text), kept as
//! a fixed reference so that every reduction and the sheet can print the
//! report's number beside ours, whatever the sheet holds now.

/// One value the report gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperValue {
    pub key: &'static str,
    pub value: f64,
    pub unit: &'static str,
    pub where_: &'static str,
}

macro_rules! rv {
    ($k:expr, $v:expr, $u:expr, $w:expr) => {
        PaperValue {
            key: $k,
            value: $v,
            unit: $u,
            where_: $w,
        }
    };
}

/// The report's values under the sheet's keys, SI units unless the key says otherwise.
pub const PAPER_VALUES: &[PaperValue] = &[
    rv!("mass_total", 80.6, "kg", "appendix 7 (total laden weight) and appendix 8 (total mass)"),
    rv!("mass_unladen", 30.6, "kg", "appendix 8 (unloaded mass)"),
    rv!("pilot_mass", 50.0, "kg", "appendix 8 (pilot mass)"),
    rv!("mass_without_shell", 74.5, "kg", "appendix 7 (laden weight w/o bodywork)"),
    rv!("shell_mass", 6.1, "kg", "appendix 7 (bodywork weight)"),
    rv!("shell_mass_front", 3.8, "kg", "appendix 7 (front bodywork weight)"),
    rv!("shell_mass_rear", 2.3, "kg", "appendix 7 (rear bodywork weight)"),
    rv!("axle_mass_front_left", 24.3, "kg", "appendix 7 (weight front left wheel, driver inside, no shell)"),
    rv!("axle_mass_front_right", 24.8, "kg", "appendix 7 (weight front right wheel, driver inside, no shell)"),
    rv!("axle_mass_rear", 25.4, "kg", "appendix 7 (weight rear wheel, driver inside, no shell)"),
    rv!("wheelbase", 1.41, "m", "appendix 7 and 8"),
    rv!("track_width", 0.51, "m", "appendix 7 and 8"),
    rv!("cg_lf", 0.481, "m", "appendix 7 and 8 (section C.1, without the shell)"),
    rv!("cg_lr", 0.929, "m", "appendix 7 and 8 (section C.1, without the shell)"),
    rv!("cg_height", 0.223, "m", "appendix 7 and 8 (section C.1)"),
    rv!("pressure_centre_height", 0.2, "m", "appendix 8 (pressure center height), section D.2 f"),
    rv!("wheel_radius", 0.236, "m", "appendix 7 (loaded wheel radius) and appendix 8"),
    rv!("wheel_radius_unloaded", 0.2375, "m", "appendix 7 (unloaded wheel radius)"),
    rv!("wheel_mass", 1.175, "kg", "appendix 7 and 8"),
    rv!("wheel_thickness", 0.040, "m", "appendix 7"),
    rv!("tyre_pressure_bar", 5.0, "bar", "appendix 7 and 8"),
    rv!("rolling_resistance", 0.0019, "1", "appendix 8 (the value the model used; appendix 7 gives 0.0024)"),
    rv!("rolling_resistance_light", 0.001608, "1", "appendix 3 (pendulum with the lower bar removed)"),
    rv!("rolling_resistance_wet", 0.0006, "1", "section C.3 d (wet tests until stop, \"about 0.0006\", discarded)"),
    rv!("wheel_inertia", 0.0404, "kg m2", "appendix 7 and 8 (section C.4: front wheel 0.04036)"),
    rv!("rear_wheel_inertia", 0.04039, "kg m2", "section C.4 c (front wheel plus 0.00003 of the one-way clutch part)"),
    rv!("bearing_moment", 0.000265, "N m", "section E.1 c (average bearing moment of the spin-down tests)"),
    rv!("bearing_friction_coefficient", 0.007, "1", "appendix 7 (coefficient wheel bearing; section C.5 gives 0.0015 for SKF)"),
    rv!("bearing_bore_diameter", 0.015, "m", "appendix 7 and 8"),
    rv!("wheel_aero_coefficient", 1.55e-5, "N m s2", "appendix 8 (wheel aerodynamic coefficient)"),
    rv!("owc_moment", 0.00361, "N m", "appendix 8 (one-way clutch resisting moment), section C.6 method 1"),
    rv!("drag_coefficient", 0.108, "1", "appendix 7 and 8 (shell, without wheels)"),
    rv!("frontal_area", 0.32, "m2", "appendix 7 and 8 (estimated)"),
    rv!("gear_ratio", 150.0 / 11.0, "1", "appendix 8 (150/11)"),
    rv!("transmission_efficiency", 0.8, "1", "appendix 7 (estimated from GPS data) and appendix 8 (chain efficiency 80 %)"),
    rv!("clutch_engage_rpm", 1700.0, "rpm", "appendix 7 and 8"),
    rv!("clutch_slip_time", 0.3, "s", "appendix 7 and 8"),
    rv!("engine_start_fuel_l", 2.6e-6, "L", "section D.3 (Vera.EngineStartFuelLoss in Load_Vera_parameters.m; appendix 8 prints 2.7e-6)"),
    rv!("slip_front", 0.0, "1", "appendix 8 (longitudinal front slip), section D.2 g"),
    rv!("slip_rear", 0.03, "1", "appendix 8 (longitudinal rear slip while driving), section D.2 g"),
    rv!("pendulum_mass", 39.45, "kg", "appendix 7 (total pendulum weight)"),
    rv!("pendulum_rod_mass", 15.9, "kg", "appendix 7 (main rods weight, each)"),
    rv!("pendulum_rod_length", 0.400, "m", "appendix 7"),
    rv!("pendulum_rod_diameter", 0.080, "m", "appendix 7"),
    rv!("pendulum_plate_mass", 2.65, "kg", "appendix 7 (each)"),
    rv!("pendulum_plate_thickness", 0.015, "m", "appendix 7"),
];

/// The report's value for a sheet key, if it gives one.
pub fn paper_value(key: &str) -> Option<&'static PaperValue> {
    PAPER_VALUES.iter().find(|r| r.key == key)
}

/// The report's own reductions of the bundled rig data, for side-by-side output.
pub mod results {
    /// Section C.3 / appendix 3: dry asphalt 20° → 10°.
    pub const PENDULUM_ASPHALT: f64 = 0.00242;
    /// Appendix 3: lower bar removed.
    pub const PENDULUM_ASPHALT_LIGHT: f64 = 0.001608;
    /// Section C.4: front wheel inertia (mean of the four per-mass means).
    pub const WHEEL_INERTIA_FRONT: f64 = 0.04036;
    /// Appendix 5: the 45 g "95 % confidence interval", 1.96·s/√n.
    pub const INERTIA_45G_HALF_WIDTH: f64 = 0.00271;
    /// Section C.5: the one-way clutch's moment by method 1 (energy) and 2 (Newton), N m.
    pub const OWC_METHOD1: f64 = 0.00361;
    /// Section C.5: the OWC moment by method 2 (Newton), N m.
    pub const OWC_METHOD2: f64 = 0.00335;
    /// Section C.1: CG height.
    pub const CG_HEIGHT: f64 = 0.223;
}

/// A design change of the report's section E, as the `report` command ranks them.
#[derive(Debug, Clone, Copy)]
pub struct DesignChange {
    pub label: &'static str,
    pub key: &'static str,
    /// The new value, or the factor on the sheet's value when `relative`.
    pub value: f64,
    pub relative: bool,
}

/// Section E's changes; two are ASSUMED sizes where the report gives no number.
pub const DESIGN_CHANGES: [DesignChange; 4] = [
    DesignChange {
        label: "paper-covered wheel spokes (E.1: wheel aero −61.47 %)",
        key: "wheel_aero_coefficient",
        value: 1.0 - 0.6147,
        relative: true,
    },
    DesignChange {
        label: "toothed belt instead of the chain (E.3: 98 %)",
        key: "transmission_efficiency",
        value: 0.98,
        relative: false,
    },
    DesignChange {
        label: "tubeless tyres (E.4; ASSUMED −20 % rolling resistance, the report gives no number)",
        key: "rolling_resistance",
        value: 0.8,
        relative: true,
    },
    DesignChange {
        label: "sealed wheel-house gaps (E.5; ASSUMED −5 % shell drag, the report gives no number)",
        key: "drag_coefficient",
        value: 0.95,
        relative: true,
    },
];

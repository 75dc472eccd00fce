//! Exact conversions and physical constants, written once.

/// km/h per m/s (exact).
pub const KMH_PER_MPS: f64 = 3.6;
/// J per Wh (exact).
pub const J_PER_WH: f64 = 3600.0;
/// J per kWh (exact).
pub const J_PER_KWH: f64 = 3.6e6;
/// Standard gravity used by the Vera report throughout, m/s².
pub const G_MPS2: f64 = 9.81;

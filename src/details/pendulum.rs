//! `pendulum`'s per-protocol counts (the types of its `--json` `details`, which the text prints too).

/// Per protocol: the mean count observed, the Coulomb-only fit's and the extended fit's.
pub struct ProtocolCounts {
    pub start_deg: f64,
    pub end_deg: f64,
    pub observed: f64,
    pub coulomb: f64,
    pub extended: f64,
}

//! Text renderers: each command's typed result as a person reads it.

mod diagnosis;
mod race;
mod rigs;
mod roadload;

pub use diagnosis::*;
pub use race::*;
pub use rigs::*;
pub use roadload::*;

use crate::fit::Estimate;
use crate::paper::paper_value;
use crate::render::{sig, with_interval};

/// An estimate as `value [low, high]`, or `value (no interval)` where it
/// carries no uncertainty (a value taken as exact: never a zero-width interval).
fn est(e: &Estimate, digits: usize) -> String {
    with_interval(e.value, (e.std_err > 0.0).then(|| e.ci95()), digits)
}

fn report_of(key: &str) -> String {
    paper_value(key)
        .map(|r| format!("{} ({})", sig(r.value, 4), r.where_))
        .unwrap_or_else(|| "—".into())
}

/// A key a reduction writes, as `value [low, high]` (empty when it writes none).
fn updated(up: &indexmap::IndexMap<String, crate::sheet::Parameter>, key: &str) -> String {
    up.get(key)
        .map(|p| with_interval(p.value, p.ci95, 3))
        .unwrap_or_default()
}

//! Text renderers: each command's typed result as a person reads it.

mod diagnosis;
mod race;
mod rigs;

pub use diagnosis::*;
pub use race::*;
pub use rigs::*;

use crate::fit::Estimate;
use crate::paper::paper_value;
use crate::render::{sig, with_interval};

fn est(e: &Estimate, digits: usize) -> String {
    with_interval(e.value, Some(e.ci95()), digits)
}

fn report_of(key: &str) -> String {
    paper_value(key)
        .map(|r| format!("{} ({})", sig(r.value, 4), r.where_))
        .unwrap_or_else(|| "—".into())
}

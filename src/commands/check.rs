//! `vera-rig check`: whether the sheet describes a car the simulator can
//! race (`sim::check`). Exit 0 when usable, warnings named; an error naming
//! the key at fault otherwise. Writes nothing.

use super::context::display;
use super::Output;
use crate::cli::Common;
use crate::sheet::Sheet;
use crate::sim::check::{check, Finding};
use anyhow::{bail, Result};
use serde::Serialize;

/// `check --json`.
#[derive(Debug, Serialize)]
pub struct CheckResult {
    pub command: &'static str,
    pub sheet: String,
    pub usable: bool,
    pub errors: Vec<Finding>,
    pub warnings: Vec<Finding>,
}

fn lines(findings: &[Finding]) -> String {
    findings
        .iter()
        .map(|f| format!("  {}: {}\n", f.key, f.message))
        .collect()
}

/// Check the sheet at `--data`.
pub fn run(common: &Common) -> Result<Output> {
    let sheet = Sheet::read(&common.data)?;
    let name = display(&common.data);
    let found = check(&sheet);
    if !found.errors.is_empty() {
        bail!(
            "{name}: the sheet cannot make a car:\n{}{}",
            lines(&found.errors),
            if found.warnings.is_empty() {
                String::new()
            } else {
                format!("and warnings:\n{}", lines(&found.warnings))
            }
        );
    }
    let text = if found.warnings.is_empty() {
        format!("{name}: usable; every key the simulator needs is present, in its unit and plausible.\n")
    } else {
        format!(
            "{name}: usable, with {} warning(s):\n{}",
            found.warnings.len(),
            lines(&found.warnings)
        )
    };
    let result = CheckResult {
        command: "check",
        sheet: name,
        usable: true,
        errors: found.errors,
        warnings: found.warnings,
    };
    Output::new(&result, text)
}

//! `vera-rig example DIR`: a rig's worth of SYNTHETIC files for a car that
//! has measured nothing yet (issue 30 item 6), made by
//! [`crate::synthetic::example`]: every rig's data and rig file, a logged run
//! and a GPS walk of a lap, and the truth they were generated from. An
//! existing file is never overwritten.

use super::context::display;
use super::Output;
use crate::synthetic::example::{example_files, ExampleCar};
use anyhow::{bail, Result};
use serde::Serialize;
use std::path::Path;

/// `example --json`.
#[derive(Debug, Serialize)]
pub struct ExampleResult {
    pub command: &'static str,
    pub dir: String,
    pub seed: u64,
    /// The files, each SYNTHETIC.
    pub files: Vec<String>,
}

/// The example files into `dir` (created), none of them over an existing file.
pub fn run(dir: &Path, seed: u64) -> Result<Output> {
    let files = example_files(&ExampleCar::WALKTHROUGH, seed)?;
    let there: Vec<String> = files
        .iter()
        .map(|(name, _)| dir.join(name))
        .filter(|p| p.exists() || p.is_symlink())
        .map(|p| display(&p))
        .collect();
    if !there.is_empty() {
        bail!(
            "{}: already there (refused, nothing written; example files never replace a file): {}",
            display(dir),
            there.join(", ")
        );
    }
    let names: Vec<String> = files.iter().map(|(n, _)| n.clone()).collect();
    let text = format!(
        "SYNTHETIC example data of a 95 kg three-wheeler (truth.json says what the rigs should find), seed {seed}:\n{}\n",
        names
            .iter()
            .map(|n| format!("  {}", display(&dir.join(n))))
            .collect::<Vec<_>>()
            .join("\n")
    );
    let result = ExampleResult {
        command: "example",
        dir: display(dir),
        seed,
        files: names,
    };
    let mut out = Output::new(&result, text)?;
    out.files = files
        .into_iter()
        .map(|(name, body)| (display(&dir.join(name)), body))
        .collect();
    Ok(out)
}

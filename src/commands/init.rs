//! `vera-rig init [--from vera]`: a new sheet with every key the simulator
//! needs. The template: each key `assumed`, with its plausible range and a
//! note saying what to measure (`sim::keys`). `--from vera`: the bundled
//! Vera sheet, each value's note saying it is Vera's. An existing sheet is
//! refused, never overwritten.

use super::context::display;
use super::Output;
use crate::cli::Common;
use crate::sheet::{Parameter, Sheet, Source};
use crate::sim::keys::SIMULATOR_KEYS;
use anyhow::{bail, Context, Result};
use serde::Serialize;
use serde_json::Value;

/// Vera's sheet as bundled (data/vera-data.json at build time).
const VERA_SHEET: &str = include_str!("../../data/vera-data.json");

/// `init --json`.
#[derive(Debug, Serialize)]
pub struct InitResult {
    pub command: &'static str,
    pub sheet: String,
    pub from: &'static str,
    /// Keys written, and how many of them are assumed (to be measured).
    pub keys: usize,
    pub assumed: usize,
}

/// The template sheet: every simulator key at its assumed template value.
pub fn template() -> Sheet {
    let parameters = SIMULATOR_KEYS
        .iter()
        .map(|k| {
            let mut extra = serde_json::Map::new();
            extra.insert("range".into(), Value::from(vec![k.lo, k.hi]));
            let note = format!(
                "template value (a generic prototype, not your car); plausible {}–{} {}; measure: {}",
                k.lo, k.hi, k.unit, k.measure
            );
            let p = Parameter {
                value: k.template,
                unit: k.unit.into(),
                ci95: None,
                source: Source::assumed(&note),
                extra,
            };
            (k.key.to_string(), p)
        })
        .collect();
    Sheet {
        schema: 1,
        parameters,
        extensions: vec![],
        extra: Default::default(),
    }
}

/// Vera's bundled sheet, each note saying whose values these are.
fn vera() -> Result<Sheet> {
    let mut sheet: Sheet =
        serde_json::from_str(VERA_SHEET).context("the bundled Vera sheet does not parse")?;
    for p in sheet.parameters.values_mut() {
        let note = p.source.note.take().unwrap_or_default();
        p.source.note = Some(format!(
            "Vera's value (init --from vera): replace it with your car's. {note}"
        ));
    }
    Ok(sheet)
}

/// A new sheet at `--data`: the template, or Vera's with `from = "vera"`.
pub fn run(common: &Common, from: Option<&str>) -> Result<Output> {
    if common.data.exists() {
        bail!(
            "{}: a sheet is already there (refused: nothing was overwritten; pass another --data PATH)",
            display(&common.data)
        );
    }
    let (sheet, from) = match from {
        None | Some("template") => (template(), "template"),
        Some("vera") => (vera()?, "vera"),
        Some(other) => bail!("--from {other}: expected `vera` or `template`"),
    };
    let assumed = sheet
        .parameters
        .values()
        .filter(|p| p.source.kind == crate::sheet::SourceKind::Assumed)
        .count();
    let result = InitResult {
        command: "init",
        sheet: display(&common.data),
        from,
        keys: sheet.parameters.len(),
        assumed,
    };
    let text = format!(
        "A new sheet at {} ({from}): {} keys, {assumed} of them assumed. Run the rigs to measure them \
         (each key's note says how), then `vera-rig check --data {}`.\n",
        result.sheet, result.keys, result.sheet
    );
    let mut out = Output::new(&result, text)?;
    out.new_sheet = Some(sheet);
    Ok(out)
}

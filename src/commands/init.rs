//! `vera-rig init [--from vera|template|electric]`: a new sheet with every key the simulator
//! needs. The template (`sim::keys::template_sheet`): each key `assumed`,
//! with its plausible range and a note saying what to measure. `--from vera`: the bundled
//! Vera sheet, each value's note saying it is Vera's. An existing sheet is
//! refused, never overwritten.

use super::context::display;
use super::Output;
use crate::cli::Common;
use crate::sheet::Sheet;
use crate::sim::PowertrainKind;
use anyhow::{bail, Context, Result};
use serde::Serialize;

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
    // Refused before any work, also under --dry-run (`sheet::create` refuses it again at the write).
    // What is there, named as what it is (issue 31 item 9).
    let path = &common.data;
    if let Ok(m) = std::fs::symlink_metadata(path) {
        let name = display(path);
        if m.file_type().is_symlink() && !path.exists() {
            let to = std::fs::read_link(path)
                .map(|t| display(&t))
                .unwrap_or_default();
            bail!("--data {name}: a symbolic link to `{to}`, which does not exist; init writes a new file, not through a dangling link: remove the link or give another path");
        }
        if path.is_dir() {
            bail!("--data {name}: a directory; expected the path of a new sheet file, e.g. {name}/our-car.json");
        }
        if !path.is_file() {
            bail!("--data {name}: not a regular file (a device or a FIFO); expected the path of a new sheet file");
        }
    }
    if common.data.exists() {
        return Err(crate::sheet::SheetError::Exists {
            file: display(&common.data),
        }
        .into());
    }
    let (sheet, from) = match from {
        None | Some("template") => (
            crate::sim::keys::template_sheet(PowertrainKind::Engine),
            "template",
        ),
        Some("electric") => (
            crate::sim::keys::template_sheet(PowertrainKind::Electric),
            "electric",
        ),
        Some("vera") => (vera()?, "vera"),
        Some(other) => bail!("--from {other}: expected `vera`, `template` or `electric`"),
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

//! What a command produced, and how it leaves the program: figures and text
//! files into the reports directory, the sheet last through its lock (never
//! with `--dry-run`), then the text or the JSON on stdout.

use super::context::display;
use crate::cli::Common;
use crate::render::plot::Figure;
use crate::sheet::{self, Parameter, Sheet};
use anyhow::{bail, Context, Result};
use indexmap::IndexMap;
use serde::Serialize;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// What a command produced, before anything is written.
pub struct Output {
    /// The command's typed result, serialised: `--json` prints it.
    pub json: Value,
    /// The same result rendered for a person.
    pub text: String,
    /// Keys to merge into the sheet.
    pub updates: IndexMap<String, Parameter>,
    /// Figures to draw into the reports directory: file name and figure.
    pub figures: Vec<(String, Figure)>,
    /// Text files: a bare name goes into the reports directory, a path where it says.
    pub files: Vec<(String, String)>,
    /// A race whose simulator figures go into the directory named.
    pub race_figures: Option<crate::render::plot::race::RaceFigures>,
    /// Extensions to put into the sheet (replacing those from the same input).
    pub extensions: Option<(String, Vec<Value>)>,
    /// A new sheet to create at `--data` (`init`; an existing one is refused).
    pub new_sheet: Option<Sheet>,
    /// The sheet's top-level switches to set with the updates (`sheet set`).
    pub switches: Vec<(String, String)>,
}

impl Output {
    /// The output of a typed result and its text; nothing else yet.
    pub fn new(result: &impl Serialize, text: String) -> Result<Output> {
        Ok(Output {
            json: serde_json::to_value(result).context("serialising the result")?,
            text,
            updates: IndexMap::new(),
            figures: vec![],
            files: vec![],
            new_sheet: None,
            switches: vec![],
            race_figures: None,
            extensions: None,
        })
    }

    /// The sheet keys this output merges.
    pub(crate) fn with_updates(mut self, updates: IndexMap<String, Parameter>) -> Output {
        self.updates = updates;
        self
    }

    /// The figures this output draws.
    pub(crate) fn with_figures(mut self, figures: Vec<(String, Figure)>) -> Output {
        self.figures = figures;
        self
    }

    /// The file names of the figures, for a README that shows them.
    pub fn figure_names(&self) -> impl Iterator<Item = &String> {
        self.figures.iter().map(|(n, _)| n)
    }
}

/// An output path that is the sheet (or its lock, or a link to either) is refused.
pub(crate) fn refuse_sheet_path(p: &Path, sheet_path: &Path, what: &str) -> Result<()> {
    if sheet::is_sheet_or_lock(p, sheet_path) {
        bail!(
            "{what} {}: that is the parameter sheet (or its lock); the sheet is written only by the rigs, through its lock (refused, nothing written)",
            display(p)
        );
    }
    Ok(())
}

/// Where a text file goes: a bare name into the reports directory.
fn file_path(common: &Common, name: &str) -> PathBuf {
    if Path::new(name).components().count() > 1 {
        PathBuf::from(name)
    } else {
        common.reports.join(name)
    }
}

/// Write everything the output holds, the sheet last; returns what was written.
pub fn write(common: &Common, out: &Output) -> Result<Vec<PathBuf>> {
    let changes_sheet =
        !out.updates.is_empty() || !out.switches.is_empty() || out.extensions.is_some();
    if changes_sheet {
        // Fail before plotting if the sheet cannot be read: then nothing is written.
        Sheet::read(&common.data)?;
    }
    for (name, _) in &out.figures {
        refuse_sheet_path(&common.reports.join(name), &common.data, "an output")?;
    }
    for (name, _) in &out.files {
        refuse_sheet_path(&file_path(common, name), &common.data, "an output")?;
    }
    if !out.figures.is_empty() || !out.files.is_empty() {
        std::fs::create_dir_all(&common.reports)
            .with_context(|| format!("creating {}", display(&common.reports)))?;
    }
    let mut written = Vec::new();
    if let Some(new) = &out.new_sheet {
        if let Some(dir) = common.data.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", display(dir)))?;
        }
        sheet::create(&common.data, new)?;
        written.push(common.data.clone());
    }
    for (name, figure) in &out.figures {
        let p = common.reports.join(name);
        crate::io::replace_via_temp(&p, anyhow::Error::from, |tmp| Ok(figure.draw(tmp)?))?;
        written.push(p);
    }
    for (name, body) in &out.files {
        let p = file_path(common, name);
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", display(dir)))?;
        }
        crate::io::replace_via_temp(&p, anyhow::Error::from, |tmp| {
            Ok(std::fs::write(tmp, body)?)
        })
        .with_context(|| format!("writing {}", display(&p)))?;
        written.push(p);
    }
    if let Some(f) = &out.race_figures {
        written.extend(crate::render::plot::race::figures(f)?);
    }
    if !out.updates.is_empty() || !out.switches.is_empty() {
        sheet::update_with_switches(&common.data, &out.updates, &out.switches)?;
        written.push(common.data.clone());
    }
    if let Some((input, ext)) = &out.extensions {
        sheet::update_extensions(&common.data, input, ext)?;
        written.push(common.data.clone());
    }
    Ok(written)
}

/// What goes to stdout: the JSON with `dry_run` and `written` added, or the
/// text with the files written (or the dry-run line).
pub fn printed(common: &Common, out: Output, written: &[PathBuf]) -> Result<String> {
    let mut text = String::new();
    if common.json {
        let mut j = out.json;
        if let Value::Object(m) = &mut j {
            m.insert("dry_run".into(), json!(common.dry_run));
            let names: Vec<String> = written.iter().map(|p| display(p)).collect();
            m.insert("written".into(), json!(names));
        }
        text.push_str(&serde_json::to_string_pretty(&j)?);
        text.push('\n');
    } else {
        text.push_str(&out.text);
        if common.dry_run {
            text.push_str("(dry run: nothing written)\n");
        } else {
            for p in written {
                text.push_str(&format!("wrote {}\n", display(p)));
            }
        }
    }
    Ok(text)
}

//! The parameter sheet `vera-data.json`: types, validation, and the locked,
//! atomic update that every reduction goes through.
//!
//! Guarantees (INTERFACE.md, "The parameter sheet"):
//! - a reduction replaces only its own keys; every other key, every extension
//!   and every unknown field of the file is kept as it was;
//! - a failed run writes nothing: the new sheet is written to a temporary file
//!   in the same directory, flushed to disk, and renamed over the old one, so a
//!   reader sees either the old or the new file, never half of one;
//! - concurrent runs do not clobber each other: the read–merge–write happens
//!   under an exclusive lock on `<sheet>.lock`, so the second run merges into
//!   the first run's result instead of overwriting it.

use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where a value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// A rig reduction.
    Measured,
    /// Taken from the Vera report (`where` says where).
    Report,
    /// Chosen without measurement (`note` says why).
    Assumed,
    /// Fitted by `diagnose`.
    Fitted,
}

/// Provenance of one value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Source {
    pub kind: SourceKind,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n: Option<usize>,
    #[serde(rename = "where", skip_serializing_if = "Option::is_none")]
    pub where_: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// What the input file declares itself: measured, reconstructed or
    /// synthetic (`# provenance:` in the file); absent when it declares nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<String>,
    /// Anything else a tool put there, kept untouched.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

impl Source {
    /// Provenance of a rig reduction; `provenance` is what the input file
    /// declares (`# provenance: …`), read from it.
    pub fn measured(rig: &str, input: &str, method: &str, n: usize) -> Source {
        Source {
            kind: SourceKind::Measured,
            rig: Some(rig.into()),
            input: Some(input.into()),
            method: Some(method.into()),
            n: Some(n),
            where_: None,
            note: None,
            provenance: crate::io::provenance_of(std::path::Path::new(input)),
            extra: Map::new(),
        }
    }

    /// Provenance of a value chosen without measurement; `note` says why and what to measure.
    pub fn assumed(note: &str) -> Source {
        Source {
            kind: SourceKind::Assumed,
            rig: None,
            input: None,
            method: None,
            n: None,
            where_: None,
            note: Some(note.into()),
            provenance: None,
            extra: Map::new(),
        }
    }

    /// True when the value rests on data that declares itself not measured.
    pub(crate) fn not_measured(&self) -> bool {
        self.provenance.as_deref().is_some_and(|p| p != "measured")
    }

    /// One line saying where the value comes from, for tables.
    pub(crate) fn describe(&self) -> String {
        let kind = match self.kind {
            SourceKind::Measured => "measured",
            SourceKind::Report => "report",
            SourceKind::Assumed => "assumed",
            SourceKind::Fitted => "fitted",
        };
        let mut parts = vec![kind.to_string()];
        if let Some(r) = &self.rig {
            parts.push(format!("rig {r}"));
        }
        if let Some(i) = &self.input {
            parts.push(i.clone());
        }
        if let Some(p) = self.provenance.as_ref().filter(|_| self.not_measured()) {
            parts.push(format!("{} data, not measured", p.to_uppercase()));
        }
        if let Some(m) = &self.method {
            parts.push(m.clone());
        }
        if let Some(n) = self.n {
            parts.push(format!("n = {n}"));
        }
        if let Some(w) = &self.where_ {
            parts.push(w.clone());
        }
        if let Some(n) = &self.note {
            parts.push(n.clone());
        }
        parts.join("; ")
    }
}

/// One parameter: value in SI (unless the key names another unit), unit,
/// 95 % interval (`null` where unknown) and provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    pub value: f64,
    pub unit: String,
    pub ci95: Option<[f64; 2]>,
    pub source: Source,
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

impl Parameter {
    /// Standard uncertainty: the stored `std_uncertainty`, else the interval's
    /// half-width over 1.96; `None` when neither is known.
    pub(crate) fn standard_uncertainty(&self) -> Option<f64> {
        self.extra
            .get("std_uncertainty")
            .and_then(Value::as_f64)
            .or_else(|| self.ci95.map(|[lo, hi]| (hi - lo) / (2.0 * 1.96)))
    }

    /// Degrees of freedom of that uncertainty (∞ when none is stored).
    pub fn dof(&self) -> f64 {
        self.extra
            .get("dof")
            .and_then(Value::as_f64)
            .unwrap_or(f64::INFINITY)
    }
}

/// The whole sheet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sheet {
    pub schema: u32,
    pub parameters: IndexMap<String, Parameter>,
    #[serde(default)]
    pub extensions: Vec<Value>,
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// What can go wrong with the sheet.
#[derive(Debug, thiserror::Error)]
pub enum SheetError {
    #[error("{file}: cannot read the parameter sheet (the bundled sheet is data/vera-data.json; pass another with --data)")]
    Unreadable {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}, line {line}, column {column}: not a valid parameter sheet: {msg}")]
    Invalid {
        file: String,
        line: usize,
        column: usize,
        msg: String,
    },
    #[error("{file}: {msg}")]
    Semantics { file: String, msg: String },
    #[error("{input}: the reduction gives `{key}` = {msg}; check this input (the sheet was left as it was)")]
    Result {
        input: String,
        key: String,
        msg: String,
    },
    #[error("{file}: `{key}` is in {old} in the sheet; this run would write it in {new} (refused: pick a key of this quantity)")]
    UnitChange {
        file: String,
        key: String,
        old: String,
        new: String,
    },
    #[error("{file}: a sheet is already there (refused: nothing was overwritten; pass another --data PATH, or remove it yourself)")]
    Exists { file: String },
    #[error("{file}: the parameter sheet is read-only; make it writable or pass --dry-run (nothing was written)")]
    ReadOnly { file: String },
    #[error("{file}: cannot write the parameter sheet ({what}); the sheet was left as it was")]
    Write {
        file: String,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
}

impl Sheet {
    /// Parse and validate sheet text.
    pub fn parse(file: &str, text: &str) -> Result<Sheet, SheetError> {
        let sheet: Sheet = serde_json::from_str(text).map_err(|e| SheetError::Invalid {
            file: file.into(),
            line: e.line(),
            column: e.column(),
            msg: e.to_string(),
        })?;
        sheet.validate(file)?;
        Ok(sheet)
    }

    /// Read and validate a sheet; errors name the file, line, column or key.
    pub fn read(path: &Path) -> Result<Sheet, SheetError> {
        let text = crate::io::read_text(path).map_err(|e| match e {
            crate::io::InputError::Unreadable { source, .. } => SheetError::Unreadable {
                file: path.display().to_string(),
                source,
            },
            other => SheetError::Semantics {
                file: path.display().to_string(),
                msg: other.to_string(),
            },
        })?;
        Sheet::parse(
            &path.display().to_string(),
            text.strip_prefix('\u{feff}').unwrap_or(&text),
        )
    }

    /// Schema 1; finite values; intervals ordered.
    pub fn validate(&self, file: &str) -> Result<(), SheetError> {
        let bad = |msg: String| SheetError::Semantics {
            file: file.into(),
            msg,
        };
        if self.schema != 1 {
            return Err(bad(format!(
                "schema {} is not supported; this vera-rig reads schema 1",
                self.schema
            )));
        }
        for (k, p) in &self.parameters {
            if !p.value.is_finite() {
                return Err(bad(format!("parameter `{k}` has a non-finite value")));
            }
            if let Some(r) = crate::ranges::outside_sheet_range(k, &p.unit, p.value) {
                return Err(bad(format!(
                    "parameter `{k}` = {} {}: expected {}",
                    p.value,
                    p.unit,
                    r.expected()
                )));
            }
            if let Some([lo, hi]) = p.ci95 {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(bad(format!(
                        "parameter `{k}` has ci95 [{lo}, {hi}]; expected finite [low, high] with low ≤ high"
                    )));
                }
            }
        }
        Ok(())
    }

    /// The parameter `key`, if the sheet has it.
    pub fn get(&self, key: &str) -> Option<&Parameter> {
        self.parameters.get(key)
    }

    /// Replace (or add) the given keys, in place; new keys go at the end.
    pub(crate) fn merge(&mut self, updates: &IndexMap<String, Parameter>) {
        for (k, p) in updates {
            self.parameters.insert(k.clone(), p.clone());
        }
    }

    /// The sheet as the JSON text it is written as.
    pub(crate) fn to_json_text(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a sheet always serialises");
        s.push('\n');
        s
    }
}

/// Is `p` the sheet at `sheet` or its lock (through links, or spelt another way)?
pub(crate) fn is_sheet_or_lock(p: &Path, sheet: &Path) -> bool {
    let (p, s) = (resolve(p), resolve(sheet));
    let lock = lock_path(&s);
    p == s || p == lock || same_file(&p, &s) || same_file(&p, &lock)
}

/// Whether two paths name one file: the same resolved path, or (both
/// existing) the same device and inode (a hard link has another name).
pub(crate) fn is_same_file(a: &Path, b: &Path) -> bool {
    let (a, b) = (resolve(a), resolve(b));
    a == b || same_file(&a, &b)
}

/// A path resolved as far as it exists: the file itself, else its directory.
fn resolve(x: &Path) -> PathBuf {
    std::fs::canonicalize(x).unwrap_or_else(|_| {
        let dir = x
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        match (std::fs::canonicalize(dir), x.file_name()) {
            (Ok(d), Some(n)) => d.join(n),
            _ => x.to_path_buf(),
        }
    })
}

/// Whether two existing paths are one file (a hard link to the sheet has
/// another name): the same device and inode. False where either is absent.
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    let _ = (a, b);
    false
}

fn lock_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".lock");
    path.with_file_name(name)
}

/// Merge `updates` into the sheet at `path`, under an exclusive lock, with an
/// atomic replace. On any error the file on disk is unchanged.
pub fn update(path: &Path, updates: &IndexMap<String, Parameter>) -> Result<Sheet, SheetError> {
    update_with_switches(path, updates, &[])
}

/// As [`update`], also setting the sheet's top-level switches
/// (`resistance_source`, `powertrain`) in the same locked, atomic write.
pub fn update_with_switches(
    path: &Path,
    updates: &IndexMap<String, Parameter>,
    switches: &[(String, String)],
) -> Result<Sheet, SheetError> {
    check_updates(updates)?;
    modify(path, |sheet| {
        sheet.merge(updates);
        for (key, value) in switches {
            sheet.extra.insert(key.clone(), Value::from(value.as_str()));
        }
    })
}

/// What [`update`] would refuse in `updates`, without writing: a result that
/// is not a number, or out of its range (`--dry-run` refuses the same).
pub fn check_updates(updates: &IndexMap<String, Parameter>) -> Result<(), SheetError> {
    // A result that is not a number, or out of its range, is the input's
    // fault, not the sheet's: blame the file (or rig) that produced it.
    for (k, p) in updates {
        let from = p
            .source
            .input
            .clone()
            .or_else(|| p.source.rig.clone())
            .unwrap_or_else(|| "this run".into());
        let blame = |msg: String| SheetError::Result {
            input: from.clone(),
            key: k.clone(),
            msg,
        };
        let finite = p.value.is_finite() && p.ci95.is_none_or(|c| c.iter().all(|x| x.is_finite()));
        if !finite {
            return Err(blame(format!(
                "{} {} with ci95 {:?}",
                p.value, p.unit, p.ci95
            )));
        }
        if let Some(r) = crate::ranges::outside_sheet_range(k, &p.unit, p.value) {
            let unit = if crate::ranges::dimensionless(&p.unit) {
                String::new()
            } else {
                format!(" {}", p.unit)
            };
            return Err(blame(format!(
                "{}{unit}; expected {}",
                p.value,
                r.expected()
            )));
        }
    }
    Ok(())
}

/// Replace the extensions that came from `input` (their `source.input`) by
/// `new`, keeping every other extension; locked and atomic like [`update`].
pub(crate) fn update_extensions(
    path: &Path,
    input: &str,
    new: &[Value],
) -> Result<Sheet, SheetError> {
    modify(path, |sheet| {
        sheet.extensions.retain(|e| {
            e.get("source")
                .and_then(|s| s.get("input"))
                .and_then(|i| i.as_str())
                != Some(input)
        });
        sheet.extensions.extend(new.iter().cloned());
    })
}

/// A key whose unit a write would change is refused: the value would be
/// read in the wrong unit by everything that reads the sheet.
fn refuse_unit_change(
    before: &IndexMap<String, Parameter>,
    sheet: &Sheet,
    file: &str,
) -> Result<(), SheetError> {
    for (k, p) in &sheet.parameters {
        if let Some(old) = before.get(k).filter(|o| o.unit != p.unit) {
            return Err(SheetError::UnitChange {
                file: file.into(),
                key: k.clone(),
                old: old.unit.clone(),
                new: p.unit.clone(),
            });
        }
    }
    Ok(())
}

/// Under the lock no other writer is between creating and renaming its
/// temporary file: any left (`.NAME.tmp.PID`) is a killed writer's, and is removed.
/// Write `sheet` as a new file at `path`, atomically, refusing an existing
/// one: the text goes to a temporary file beside it, which is then linked to
/// `path` (a link never replaces a file, so two runs cannot both create it).
pub fn create(path: &Path, sheet: &Sheet) -> Result<(), SheetError> {
    let file = path.display().to_string();
    sheet.validate(&file)?;
    let werr = write_error(&file);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("sheet");
    // A killed `init` leaves its temporary file: removed by the next one.
    crate::io::remove_dead_temporaries(dir, &format!(".{name}.new."));
    let tmp = dir.join(format!(".{name}.new.{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(werr("creating the temporary file"))?;
        f.write_all(sheet.to_json_text().as_bytes())
            .map_err(werr("writing the temporary file"))?;
        f.sync_all().map_err(werr("flushing the temporary file"))?;
        match std::fs::hard_link(&tmp, path) {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                Err(SheetError::Exists { file: file.clone() })
            }
            other => other.map_err(werr("creating the sheet")),
        }
    })();
    let _ = std::fs::remove_file(&tmp);
    result
}

/// The error of a failed write step `what` on the sheet `file`, from its I/O error.
fn write_error(
    file: &str,
) -> impl Fn(&'static str) -> Box<dyn FnOnce(std::io::Error) -> SheetError> + '_ {
    move |what| {
        let file = file.to_string();
        Box::new(move |source| SheetError::Write { file, what, source })
    }
}

fn remove_stale_temporaries(dir: &Path, stem: &str) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name().to_str().is_some_and(|n| n.starts_with(stem)) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

fn modify(path: &Path, change: impl FnOnce(&mut Sheet)) -> Result<Sheet, SheetError> {
    // Write through a link to its target (the link is kept) and lock the
    // target's name, so writers through the link and the real path queue.
    let resolved = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let path = resolved.as_path();
    let file = path.display().to_string();
    let perms = std::fs::metadata(path).ok().map(|m| m.permissions());
    if perms.as_ref().is_some_and(|p| p.readonly()) {
        return Err(SheetError::ReadOnly { file });
    }
    let werr = write_error(&file);
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(lock_path(path))
        .map_err(werr("opening the lock file"))?;
    lock.lock().map_err(werr("locking"))?;
    // Read under the lock: another run may have just replaced the file.
    let mut sheet = Sheet::read(path)?;
    let before = sheet.parameters.clone();
    change(&mut sheet);
    refuse_unit_change(&before, &sheet, &file)?;
    sheet.validate(&file)?;
    let text = sheet.to_json_text();
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = format!(
        ".{}.tmp.",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("sheet")
    );
    remove_stale_temporaries(dir, &stem);
    let tmp = dir.join(format!("{stem}{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(werr("creating the temporary file"))?;
        f.write_all(text.as_bytes())
            .map_err(werr("writing the temporary file"))?;
        if let Some(p) = &perms {
            // The rewritten sheet keeps the old one's permissions.
            std::fs::set_permissions(&tmp, p.clone()).map_err(werr("keeping the permissions"))?;
        }
        f.sync_all().map_err(werr("flushing the temporary file"))?;
        std::fs::rename(&tmp, path).map_err(werr("replacing the sheet"))?;
        // Make the rename itself durable (best effort: not every platform can open a directory).
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map(|_| sheet)
    // The lock is released when `lock` is dropped here.
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"{
  "schema": 1,
  "parameters": {
    "a": {"value": 1.0, "unit": "m", "ci95": null, "source": {"kind": "report", "where": "appendix 8"}},
    "b": {"value": 2.0, "unit": "kg", "ci95": [1.5, 2.5], "source": {"kind": "assumed", "note": "why"}, "keep": true}
  },
  "extensions": [{"effect": "wind", "value": 1.0}],
  "other_tool": {"x": 1}
}"#;

    fn param(v: f64) -> Parameter {
        Parameter {
            value: v,
            unit: "m".into(),
            ci95: Some([v - 1.0, v + 1.0]),
            source: Source::measured("cg", "data/cg.csv", "tilt", 3),
            extra: Map::new(),
        }
    }

    #[test]
    fn update_touches_only_its_keys() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vera-data.json");
        std::fs::write(&path, TEXT).unwrap();
        let mut up = IndexMap::new();
        up.insert("a".to_string(), param(5.0));
        update(&path, &up).unwrap();
        let after: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let before: Value = serde_json::from_str(TEXT).unwrap();
        assert_eq!(after["parameters"]["a"]["value"], 5.0);
        assert_eq!(after["parameters"]["b"], before["parameters"]["b"]);
        assert_eq!(after["extensions"], before["extensions"]);
        assert_eq!(after["other_tool"], before["other_tool"]);
    }

    #[test]
    fn invalid_sheet_is_not_touched() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vera-data.json");
        std::fs::write(&path, "{\"schema\": 1, \"parameters\": {").unwrap();
        let mut up = IndexMap::new();
        up.insert("a".to_string(), param(5.0));
        let e = update(&path, &up).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "{\"schema\": 1, \"parameters\": {"
        );
    }

    #[test]
    fn concurrent_updates_all_land() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vera-data.json");
        std::fs::write(&path, TEXT).unwrap();
        std::thread::scope(|s| {
            for i in 0..8 {
                let path = path.clone();
                s.spawn(move || {
                    let mut up = IndexMap::new();
                    up.insert(format!("k{i}"), param(i as f64));
                    update(&path, &up).unwrap();
                });
            }
        });
        let sheet = Sheet::read(&path).unwrap();
        for i in 0..8 {
            assert_eq!(sheet.get(&format!("k{i}")).unwrap().value, i as f64);
        }
        assert_eq!(sheet.get("b").unwrap().value, 2.0);
    }

    #[test]
    fn wrong_schema_rejected() {
        let e = Sheet::parse("s.json", r#"{"schema": 2, "parameters": {}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("schema 2"), "{e}");
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Writing and reading a sheet keeps every value, interval and unknown field.
        #[test]
        fn round_trip(values in proptest::collection::vec((-1e6f64..1e6, 0f64..10.0), 1..20), tag in "[a-z]{1,8}") {
            let mut parameters = IndexMap::new();
            for (i, (v, w)) in values.iter().enumerate() {
                let mut extra = Map::new();
                extra.insert("tool_field".into(), Value::String(tag.clone()));
                parameters.insert(format!("k{i}"), Parameter {
                    value: *v,
                    // A unit the range table does not know: any finite value.
                    unit: "furlong".into(),
                    ci95: if i % 2 == 0 { Some([v - w, v + w]) } else { None },
                    source: Source::measured("cg", "x.csv", "m", i),
                    extra,
                });
            }
            let mut extra = Map::new();
            extra.insert("other".into(), Value::String(tag.clone()));
            let sheet = Sheet { schema: 1, parameters, extensions: vec![Value::String(tag)], extra };
            let back = Sheet::parse("s.json", &sheet.to_json_text()).unwrap();
            prop_assert_eq!(back, sheet);
        }
    }
}

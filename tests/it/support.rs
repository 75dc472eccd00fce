//! Shared by the integration tests: a sandbox holding a copy of the bundled
//! sheet, and the bundled commands' `--json` on the bundled data. Each test
//! binary uses part of it.
#![allow(dead_code)]

use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A temporary directory with a copy of `data/vera-data.json`.
pub struct Sandbox {
    pub dir: tempfile::TempDir,
}

impl Sandbox {
    pub fn new() -> Sandbox {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(
            Path::new(ROOT).join("data/vera-data.json"),
            dir.path().join("vera-data.json"),
        )
        .unwrap();
        Sandbox { dir }
    }
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    pub fn sheet(&self) -> PathBuf {
        self.path("vera-data.json")
    }
    pub fn reports(&self) -> PathBuf {
        self.path("reports")
    }
    pub fn sheet_bytes(&self) -> Vec<u8> {
        std::fs::read(self.sheet()).unwrap()
    }
    pub fn sheet_json(&self) -> Value {
        serde_json::from_slice(&self.sheet_bytes()).unwrap()
    }
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        p
    }
    /// The JSON of a run that must succeed: `vera-rig ARGS --json` in the sandbox.
    pub fn json(&self, args: &[&str]) -> Value {
        let out = self
            .cmd(args)
            .arg("--json")
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        serde_json::from_slice(&out).expect("stdout is one JSON object")
    }
    /// The stderr of a run that must fail: `vera-rig ARGS` in the sandbox.
    pub fn fails(&self, args: &[&str]) -> String {
        let out = self
            .cmd(args)
            .assert()
            .failure()
            .get_output()
            .stderr
            .clone();
        String::from_utf8(out).expect("stderr is UTF-8")
    }
    /// `vera-rig ARGS --data <sandbox sheet> --reports <sandbox>/reports`, run from the project root.
    pub fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::cargo_bin("vera-rig").unwrap();
        c.current_dir(ROOT)
            .args(args)
            .arg("--data")
            .arg(self.sheet())
            .arg("--reports")
            .arg(self.reports());
        c
    }
}

/// `vera-rig ARGS --json --dry-run` on the bundled sheet (nothing written).
pub fn bundled_json(args: &[&str]) -> Value {
    dry_json_in(Path::new(ROOT), args)
}

/// `vera-rig ARGS --json --dry-run` run in `dir`: it must succeed.
pub fn dry_json_in(dir: &Path, args: &[&str]) -> Value {
    let out = Command::cargo_bin("vera-rig")
        .unwrap()
        .current_dir(dir)
        .args(args)
        .args(["--json", "--dry-run"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Issue 29 item 6: where a text or a JSON says NaN or inf, or gives a
/// zero-width interval in place of "unknown" (`[x, x]` in text, a `ci95` of
/// two equal numbers in JSON). The first such place, or None.
pub fn not_a_number(text: &str, json: Option<&Value>) -> Option<String> {
    if let Some(w) = text
        .split(|c: char| !c.is_alphanumeric())
        .find(|w| *w == "NaN" || *w == "inf" || *w == "nan")
    {
        return Some(format!("the text says `{w}`"));
    }
    for (i, _) in text.match_indices('[') {
        let Some(end) = text[i..].find(']') else {
            continue;
        };
        let inner = &text[i + 1..i + end];
        if let Some((a, b)) = inner.split_once(", ") {
            if a == b && a.trim().parse::<f64>().is_ok() {
                return Some(format!("the text gives a zero-width interval [{inner}]"));
            }
        }
    }
    fn walk(v: &Value, path: &str) -> Option<String> {
        match v {
            Value::Object(m) => m.iter().find_map(|(k, x)| {
                if k == "ci95" {
                    if let Some([a, b]) = x
                        .as_array()
                        .map(|a| a.as_slice())
                        .and_then(|a| <&[Value; 2]>::try_from(a).ok())
                    {
                        if a.as_f64().is_some() && a == b {
                            return Some(format!("{path}.ci95 is zero-width: {x}"));
                        }
                    }
                }
                walk(x, &format!("{path}.{k}"))
            }),
            Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, x)| walk(x, &format!("{path}[{i}]"))),
            _ => None,
        }
    }
    json.and_then(|j| walk(j, ""))
}

//! Strategy files: what `optimize` found, for the next command to race
//! (`--strategy-file`). `optimize` writes `<reports>/strategy.json`:
//!
//! ```json
//! {"schema": 1, "command": "optimize", "track": "…", "laps": 7, "use": "grid",
//!  "grid": {"kind": "band", "on_kmh": 26.0, "off_kmh": 36.0},
//!  "dp": {"kind": "schedule", "on_intervals": [[0.0, 140.0], …]}}
//! ```
//!
//! `use` says which of the two a race command follows (`dp` when the DP ran).
//! A file may also hold one plan alone: a rule (`{"kind": "band", …}`) or a
//! schedule (`{"kind": "schedule", "on_intervals": …}`).

use crate::sim::race::{Plan, Strategy};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `strategy.json` as `optimize` writes it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StrategyFile {
    pub schema: u32,
    pub command: String,
    pub track: String,
    pub laps: u32,
    /// `grid` or `dp`: the plan a race command follows.
    #[serde(rename = "use")]
    pub use_: String,
    pub grid: Option<Strategy>,
    /// The grid step `grid` was found at, km/h (absent in files before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid_step_kmh: Option<f64>,
    pub dp: Option<Plan>,
    /// An electric car's throttle the plan was found at, % (absent for an engine car).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throttle_pct: Option<f64>,
}

impl StrategyFile {
    /// The plan this file tells a race command to follow.
    fn plan(&self) -> Result<Plan, String> {
        match self.use_.as_str() {
            "grid" => self
                .grid
                .map(Plan::Rule)
                .ok_or_else(|| "`use` is `grid` but `grid` is null".to_string()),
            "dp" => self
                .dp
                .clone()
                .ok_or_else(|| "`use` is `dp` but `dp` is null".to_string()),
            other => Err(format!("`use` is `{other}`; expected `grid` or `dp`")),
        }
    }
}

/// The plan in the strategy file at `path`, validated; errors name the file
/// (and, for bad JSON, the line and column).
pub fn read(path: &Path) -> Result<Plan, String> {
    read_plan_file(path).map(|f| f.plan)
}

/// What a race command takes from a strategy file: the plan, and the race
/// `optimize` found it for (absent in a file holding one plan alone).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanFile {
    pub plan: Plan,
    /// An electric car's throttle the plan was found at, %.
    pub throttle_pct: Option<f64>,
    /// The track the plan was found on, as `optimize` was given it.
    pub track: Option<String>,
    pub laps: Option<u32>,
}

/// As [`read`], with the race the file records (throttle, track, laps).
pub fn read_plan_file(path: &Path) -> Result<PlanFile, String> {
    let name = path.display();
    let text = crate::io::read_text(path).map_err(|e| format!("{e}"))?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        format!(
            "{name}, line {}, column {}: not JSON: {e}",
            e.line(),
            e.column()
        )
    })?;
    let mut throttle = None;
    let mut race = (None, None);
    let plan = if value.get("schema").is_some() {
        // Each plan on its own first, so that a fault is named where it is
        // (serde's "did not match any variant of untagged enum Plan" names nothing).
        for key in ["grid", "dp"] {
            match value.get(key) {
                None | Some(serde_json::Value::Null) => {}
                Some(v) => {
                    plan_value(v).map_err(|e| format!("{name}: `{key}`: {e}"))?;
                }
            }
        }
        let file: StrategyFile = serde_json::from_value(value)
            .map_err(|e| format!("{name}: not a strategy file as `optimize` writes it: {e}"))?;
        if let Some(t) = file.throttle_pct {
            if !(t.is_finite() && t > 0.0 && t <= 100.0) {
                return Err(format!(
                    "{name}: `throttle_pct` {t}: expected a throttle above 0 and at most 100 %"
                ));
            }
            throttle = Some(t);
        }
        if !(1..=crate::ranges::caps::LAPS).contains(&file.laps) {
            return Err(format!(
                "{name}: `laps` {}: expected 1 to {}",
                file.laps,
                crate::ranges::caps::LAPS
            ));
        }
        if file.track.trim().is_empty() {
            return Err(format!(
                "{name}: `track` is empty: expected the track's file or name"
            ));
        }
        race = (Some(file.track.clone()), Some(file.laps));
        file.plan().map_err(|e| format!("{name}: {e}"))?
    } else {
        plan_value(&value).map_err(|e| {
            format!("{name}: {e}; expected a strategy file (`optimize` writes one), a rule {{\"kind\": \"band\"|\"finish\"|\"corner\", \"on_kmh\", \"off_kmh\"[, \"finish_m\"]}} or a schedule {{\"kind\": \"schedule\", \"on_intervals\": [[from_m, to_m], …]}}")
        })?
    };
    plan.validate().map_err(|e| format!("{name}: {e}"))?;
    Ok(PlanFile {
        plan,
        throttle_pct: throttle,
        track: race.0,
        laps: race.1,
    })
}

/// One plan from its JSON, by its `kind`: a rule or a schedule, each
/// fault said in the words of that kind (a missing or mistyped field).
fn plan_value(v: &serde_json::Value) -> Result<Plan, String> {
    match v.get("kind").and_then(|k| k.as_str()) {
        Some("schedule") => serde_json::from_value::<crate::sim::race::Schedule>(v.clone())
            .map(Plan::Schedule)
            .map_err(|e| format!("a schedule: {e}")),
        Some(k @ ("band" | "finish" | "corner")) => serde_json::from_value::<Strategy>(v.clone())
            .map(Plan::Rule)
            .map_err(|e| format!("a `{k}` rule: {e}")),
        Some(other) => Err(format!(
            "`kind` is `{other}`; expected band, finish, corner or schedule"
        )),
        None => Err(
            "no `kind` (a plan is {\"kind\": \"band\"|\"finish\"|\"corner\"|\"schedule\", …})"
                .into(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_text(text: &str) -> Result<Plan, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.json");
        std::fs::write(&p, text).unwrap();
        read(&p)
    }

    #[test]
    fn reads_what_optimize_writes_and_single_plans() {
        let file = r#"{"schema": 1, "command": "optimize", "track": "t", "laps": 7, "use": "dp",
            "grid": {"kind": "band", "on_kmh": 26.0, "off_kmh": 36.0},
            "dp": {"kind": "schedule", "on_intervals": [[0.0, 100.0], [300.0, 350.0]]}}"#;
        assert_eq!(
            read_text(file).unwrap(),
            Plan::schedule(vec![(0.0, 100.0), (300.0, 350.0)])
        );
        let rule = r#"{"kind": "finish", "on_kmh": 25, "off_kmh": 35, "finish_m": 300}"#;
        assert_eq!(
            read_text(rule).unwrap(),
            Plan::Rule(Strategy::Finish {
                on_kmh: 25.0,
                off_kmh: 35.0,
                finish_m: 300.0
            })
        );
        // Refused: bad JSON (line and column), a band upside down, overlapping burns.
        assert!(read_text("{\n  \"kind\": ").unwrap_err().contains("line 2"));
        let upside = r#"{"kind": "band", "on_kmh": 36, "off_kmh": 26}"#;
        assert!(read_text(upside).unwrap_err().contains("off speed"));
        let overlap = r#"{"kind": "schedule", "on_intervals": [[0, 100], [50, 150]]}"#;
        assert!(read_text(overlap).unwrap_err().contains("non-overlapping"));
        // An electric schedule's throttles: one per interval, each above 0 and at most 100.
        let two = r#"{"kind": "schedule", "on_intervals": [[0, 100], [200, 250]], "throttle_pct": [100, 50]}"#;
        assert!(read_text(two).is_ok());
        let short = r#"{"kind": "schedule", "on_intervals": [[0, 100], [200, 250]], "throttle_pct": [100]}"#;
        assert!(read_text(short).unwrap_err().contains("one per interval"));
        let over = r#"{"kind": "schedule", "on_intervals": [[0, 100]], "throttle_pct": [120]}"#;
        assert!(read_text(over).unwrap_err().contains("at most 100"));
        // A fault inside a plan is named where it is (issue 31 item 9: serde's
        // "untagged enum Plan" named nothing).
        let no_kind = r#"{"schema": 1, "command": "optimize", "track": "t", "laps": 2, "use": "dp",
            "grid": null, "dp": {"burns": [], "lambda_l_per_s": 0}}"#;
        let e = read_text(no_kind).unwrap_err();
        assert!(e.contains("`dp`: no `kind`"), "{e}");
        let no_field = r#"{"schema": 1, "command": "optimize", "track": "t", "laps": 2, "use": "grid",
            "grid": {"kind": "band", "on_kmh": 26}, "dp": null}"#;
        let e = read_text(no_field).unwrap_err();
        assert!(
            e.contains("`grid`: a `band` rule: missing field `off_kmh`"),
            "{e}"
        );
        let e = read_text(r#"{"kind": "schedule"}"#).unwrap_err();
        assert!(
            e.contains("a schedule: missing field `on_intervals`"),
            "{e}"
        );
    }
}

//! `vera-rig check`: whether the sheet describes a car the simulator can
//! race (`sim::check`). Exit 0 when usable, warnings named; an error naming
//! the key at fault otherwise. Writes nothing.

use super::context::display;
use super::Output;
use crate::cli::Common;
use crate::sheet::{Sheet, SourceKind};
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
    /// The keys still at `init`'s template values, each raced at the ends of
    /// its plausible range, ranked by how far that moves the economy.
    pub template_keys: Vec<TemplateKey>,
    /// The race those sweeps run: the bundled Lausitz, 7 laps, band 26–36 km/h.
    pub template_race: &'static str,
}

/// A key at its template value, and what its plausible range does to the race.
#[derive(Debug, Clone, Serialize)]
pub struct TemplateKey {
    pub key: String,
    pub unit: String,
    pub value: f64,
    /// The plausible range `init` wrote.
    pub range: [f64; 2],
    /// km/L (km/kWh for an electric car) at the range's low and high end, the
    /// other keys as the sheet has them; `null` where the car cannot race.
    pub economy: [Option<f64>; 2],
    /// Why the car cannot race at an end of the range (`[low, high]`).
    pub stalls: [Option<String>; 2],
}

/// The race the template sweep runs.
const TEMPLATE_RACE: &str = "the bundled Lausitz, 7 laps, band 26-36 km/h";

/// Every key still at `init`'s template value (its source `assumed`, its note
/// the template's), raced at the low and the high end of its plausible range
/// one at a time (issue 30 item 5), ranked: a range where the car cannot race
/// first, then by the economy's span. A one-at-a-time sweep: it says what
/// each guess can move, not how the guesses combine (`uncertainty` draws them together).
fn template_sweep(sheet: &Sheet, name: &str) -> Vec<TemplateKey> {
    use crate::sim::race::{RaceOptions, Strategy};
    let Ok(track) = crate::io::read_track(std::path::Path::new("lausitz")) else {
        return vec![];
    };
    let band = Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let opts = RaceOptions {
        laps: 7,
        ..Default::default()
    };
    let race_at = |key: &str, value: f64| -> Result<f64, String> {
        let mut s = sheet.clone();
        if let Some(p) = s.parameters.get_mut(key) {
            p.value = value;
        }
        let car = crate::sim::car_from_sheet(&s, name).map_err(|e| e.to_string())?;
        let r = car.race(&track, &band, &opts);
        match (&r.invalid, r.finished(&track, opts.laps)) {
            (Some(why), false) => Err(why.clone()),
            (None, false) => Err("did not finish".into()),
            _ if !r.economy().is_finite() => Err("no finite economy".into()),
            _ => Ok(r.economy()),
        }
    };
    let mut keys: Vec<TemplateKey> = sheet
        .parameters
        .iter()
        .filter(|(_, p)| {
            p.source.kind == SourceKind::Assumed
                && p.source
                    .note
                    .as_deref()
                    .is_some_and(|n| n.starts_with("template value"))
        })
        .filter_map(|(k, p)| {
            let spec = crate::sim::keys::spec(k)?;
            let range = [spec.lo, spec.hi];
            let ends = range.map(|x| race_at(k, x));
            Some(TemplateKey {
                key: k.clone(),
                unit: p.unit.clone(),
                value: p.value,
                range,
                economy: [ends[0].clone().ok(), ends[1].clone().ok()],
                stalls: [ends[0].clone().err(), ends[1].clone().err()],
            })
        })
        .collect();
    let span = |t: &TemplateKey| match t.economy {
        [Some(a), Some(b)] => (a - b).abs(),
        _ => f64::INFINITY,
    };
    keys.sort_by(|a, b| span(b).total_cmp(&span(a)));
    keys
}

/// The sweep as text: the keys ranked, and the ranges where the car cannot race.
fn template_text(keys: &[TemplateKey], n_keys: usize, unit: &str) -> String {
    if keys.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "{} of {n_keys} keys are still init's template values (a generic prototype, not your car); each raced at the ends of its plausible range, one at a time ({TEMPLATE_RACE}), largest effect first:\n",
        keys.len()
    );
    let show = |e: &Option<f64>| e.map_or("cannot race".to_string(), |x| format!("{x:.0}"));
    for t in keys {
        s.push_str(&format!(
            "  {:<28} {}–{} {}: {} … {} {unit}\n",
            t.key,
            t.range[0],
            t.range[1],
            t.unit,
            show(&t.economy[0]),
            show(&t.economy[1])
        ));
    }
    s
}

/// A warning for each end of a template key's plausible range where the car cannot race.
fn stall_warnings(keys: &[TemplateKey]) -> Vec<Finding> {
    let mut out = vec![];
    for t in keys {
        for (end, why) in t.range.iter().zip(&t.stalls) {
            if let Some(why) = why {
                out.push(Finding {
                    key: t.key.clone(),
                    message: format!(
                        "still the template's guess, and at {end} {} (inside its plausible range) the car cannot race: {why}; measure it before trusting a race",
                        t.unit
                    ),
                });
            }
        }
    }
    out
}

fn lines(findings: &[Finding]) -> String {
    crate::sim::check::Checked::lines(findings)
}

/// Check the sheet at `--data`.
pub fn run(common: &Common) -> Result<Output> {
    let sheet = Sheet::read(&common.data)?;
    let name = display(&common.data);
    let found = check(&sheet);
    if let Some(refusal) = found.refusal(&name) {
        bail!("{}", refusal.trim_end());
    }
    let template_keys = template_sweep(&sheet, &name);
    let mut found = found;
    found.warnings.extend(stall_warnings(&template_keys));
    let text = if found.warnings.is_empty() {
        format!("{name}: usable; every key the simulator needs is present, in its unit and plausible.\n")
    } else {
        format!(
            "{name}: usable, with {} warning(s):\n{}",
            found.warnings.len(),
            lines(&found.warnings)
        )
    };
    let unit = crate::sim::car_from_sheet(&sheet, &name)
        .map(|c| crate::sim::race::economy_unit(c.electric().is_some()))
        .unwrap_or("km/L");
    let text = text + &template_text(&template_keys, sheet.parameters.len(), unit);
    let result = CheckResult {
        command: "check",
        sheet: name,
        usable: true,
        errors: found.errors,
        warnings: found.warnings,
        template_keys,
        template_race: TEMPLATE_RACE,
    };
    Output::new(&result, text)
}

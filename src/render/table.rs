//! The parameter sheet as a table: every parameter with value, unit,
//! interval, source, the report's value beside it and the difference in %.

use super::sig;
use crate::paper::paper_value;
use crate::sheet::Sheet;

/// One row of the sheet table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SheetRow {
    pub key: String,
    pub value: f64,
    pub unit: String,
    pub ci95: Option<[f64; 2]>,
    pub source: String,
    pub report_value: Option<f64>,
    /// (value − report)/report in %, where the report gives a nonzero value.
    pub diff_percent: Option<f64>,
}

/// One row per sheet key, with the paper's value where it has one.
pub fn rows(sheet: &Sheet) -> Vec<SheetRow> {
    sheet
        .parameters
        .iter()
        .map(|(k, p)| {
            let rep = paper_value(k).map(|r| r.value);
            SheetRow {
                key: k.clone(),
                value: p.value,
                unit: p.unit.clone(),
                ci95: p.ci95,
                source: p.source.describe(),
                report_value: rep,
                diff_percent: rep.filter(|r| *r != 0.0).map(|r| (p.value - r) / r * 100.0),
            }
        })
        .collect()
}

/// `origin` is the first sentence: what generated the table from which sheet.
pub(crate) fn markdown(sheet: &Sheet, origin: &str) -> String {
    // The report's column only for a sheet that holds the report's values (Vera's).
    let paper = sheet
        .parameters
        .values()
        .any(|p| p.source.kind == crate::sheet::SourceKind::Report);
    let mut s = if paper {
        format!(
            "# Vera parameter sheet\n\n{origin} Values in SI unless the key names another unit; \
             intervals are 95 %; \"report\" is the Vera report's value for the same quantity, \"diff\" our value against it.\n\n\
             | key | value | unit | 95 % interval | source | report | diff % |\n|---|---|---|---|---|---|---|\n"
        )
    } else {
        format!(
            "# Parameter sheet\n\n{origin} Values in SI unless the key names another unit; intervals are 95 %.\n\n\
             | key | value | unit | 95 % interval | source |\n|---|---|---|---|---|\n"
        )
    };
    for r in rows(sheet) {
        let ci = r
            .ci95
            .map(|[lo, hi]| format!("[{}, {}]", sig(lo, 4), sig(hi, 4)))
            .unwrap_or_else(|| "—".into());
        let rep = r
            .report_value
            .map(|v| sig(v, 4))
            .unwrap_or_else(|| "—".into());
        let diff = r
            .diff_percent
            .map(|d| format!("{d:+.1}"))
            .unwrap_or_else(|| "—".into());
        let paper_cells = if paper {
            format!(" {rep} | {diff} |")
        } else {
            String::new()
        };
        s.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |{paper_cells}\n",
            r.key,
            sig(r.value, 4),
            r.unit,
            ci,
            r.source.replace('|', "/"),
        ));
    }
    if !sheet.extensions.is_empty() {
        s.push_str(&format!(
            "\n{} model extension(s) in the sheet's `extensions`.\n",
            sheet.extensions.len()
        ));
    }
    s
}

/// The sheet as CSV.
pub fn csv(sheet: &Sheet) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "key",
        "value",
        "unit",
        "ci95_low",
        "ci95_high",
        "source",
        "report_value",
        "diff_percent",
    ])
    .expect("in-memory CSV");
    let opt = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    for r in rows(sheet) {
        w.write_record([
            r.key.clone(),
            format!("{}", r.value),
            r.unit.clone(),
            opt(r.ci95.map(|c| c[0])),
            opt(r.ci95.map(|c| c[1])),
            r.source.clone(),
            opt(r.report_value),
            opt(r.diff_percent),
        ])
        .expect("in-memory CSV");
    }
    String::from_utf8(w.into_inner().expect("in-memory CSV")).expect("UTF-8")
}

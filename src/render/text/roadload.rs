//! `roadload` as text: what was read, the verdict on C_rr against CdA, the
//! values with their intervals and what they assume, configurations and
//! their differences, the trace diagnosis.

use super::{est, updated};
use crate::details::roadload::RoadloadDetails;
use crate::render::sig;
use crate::rig::roadload::reduce::Reduction;
use std::fmt::Write;

/// The road-load reduction for a person.
pub fn roadload(
    red: &Reduction,
    d: &RoadloadDetails,
    up: &indexmap::IndexMap<String, crate::sheet::Parameter>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Road load from measured drive power");
    for l in &d.logs {
        let _ = writeln!(s, "  read {}", l.summary.line(&l.input));
    }
    let v = &d.vehicle;
    let _ = writeln!(
        s,
        "  m = {} kg (+{} kg rotating), ρ = {} kg/m³, altitude {}",
        sig(v.mass_kg, 4),
        sig(v.rotating_kg, 3),
        sig(v.air_density, 4),
        d.altitude
    );
    for a in &d.assumptions {
        let _ = writeln!(s, "  assumed {} = {}: {}", a.key, sig(a.value, 4), a.source);
    }
    let sep = &red.separability;
    let _ = writeln!(
        s,
        "  C_rr and CdA {}: {}",
        if sep.separable {
            "separable"
        } else {
            "NOT separable"
        },
        sep.reason
    );
    let _ = writeln!(s, "  drive efficiency: {}", red.efficiency_reason);
    let _ = writeln!(
        s,
        "  intervals: {}",
        if red.robust_intervals {
            "cluster-robust, laps as clusters (wider than the AR(1) noise model's)"
        } else {
            "the AR(1) noise model's (the cluster-robust ones are not wider, or there are under 5 laps)"
        }
    );
    if up.is_empty() {
        let _ = writeln!(
            s,
            "  (with --by the sheet is not written: the comparison is the result)"
        );
    }
    for key in [
        "roadload_rolling_resistance",
        "roadload_drag_area",
        "roadload_drive_efficiency",
    ] {
        if up.contains_key(key) {
            let _ = writeln!(s, "  {key:<28} = {}", updated(up, key));
        }
    }
    if !sep.separable {
        let _ = writeln!(
            s,
            "  drag area at the held C_rr {}: a C_rr 0.001 higher lowers it by about m·g·0.001/(½ρ·v²) at the runs' speeds",
            sig(red.rolling.value, 3)
        );
    }
    if !d.configurations.is_empty() {
        let _ = writeln!(s, "  configurations (drag area, m², 95 %):");
        for (k, c) in d.configurations.iter().enumerate() {
            let _ = writeln!(
                s,
                "    {:<28} {} ({} arcs)",
                c.label,
                est(&red.drag_areas[k], 3),
                c.arcs
            );
        }
        let _ = writeln!(
            s,
            "  paired differences against {} (m², 95 %):",
            d.configurations[0].label
        );
        for (k, df) in d.differences.iter().enumerate() {
            let e = &red.differences[k];
            let [lo, hi] = e.ci95();
            let verdict = if lo > 0.0 || hi < 0.0 {
                "differs"
            } else {
                "cannot be told apart"
            };
            let _ = writeln!(s, "    {:<28} {} — {verdict}", df.a, est(e, 3));
        }
    }
    if !red.contributions.is_empty() {
        let _ = writeln!(s, "  what each assumed value adds (1σ, m²):");
        for c in &red.contributions {
            let diff = match (c.difference, c.cancels) {
                (Some(x), Some(true)) => format!("; to a difference {} (cancels)", sig(x, 2)),
                (Some(x), Some(false)) => {
                    format!("; to a difference {} (does not cancel)", sig(x, 2))
                }
                _ => String::new(),
            };
            let _ = writeln!(
                s,
                "    {:<24} to the drag area {}{diff}",
                c.key,
                sig(c.drag_area, 2)
            );
        }
    }
    let _ = writeln!(
        s,
        "  speed RMSE of the fit {} m/s over {} arcs",
        sig(d.rmse_mps, 3),
        red.model.arcs.len()
    );
    s.push_str(&super::diagnosis(&red.diagnosis, "m/s"));
    s
}

//! Races, the strategy search, the calibration and the uncertainty as text.

use std::fmt::Write;

/// A race: km/L, speeds, starts, and where the energy goes.
pub fn simulate(
    r: &crate::sim::race::RaceResult,
    track: &str,
    laps: u32,
    strategy: &crate::sim::race::Plan,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Race: {laps} laps of {track}, strategy {}, standing start",
        plan_label(strategy)
    );
    // What the race spent, and what the drive's switches are called.
    let (spent, starts, on) = match (r.km_per_kwh, r.energy_wh) {
        (Some(km_per_kwh), Some(wh)) => (
            format!("{km_per_kwh:.0} km/kWh ({wh:.2} Wh from the battery"),
            "pulses",
            "drive on",
        ),
        _ => (
            format!(
                "{:.0} km/L ({:.3} mL of fuel",
                r.km_per_l,
                r.fuel_l * 1000.0
            ),
            "engine starts",
            "engine on",
        ),
    };
    let _ = writeln!(
        s,
        "  {spent} for {:.0} m), mean speed {:.2} km/h, {:.0} s, {} {starts}, {on} {:.0} s, finish at {:.1} km/h",
        r.distance_m,
        r.mean_speed_kmh,
        r.time_s,
        r.engine_starts,
        r.engine_on_s,
        r.final_speed_kmh
    );
    let _ = writeln!(
        s,
        "  {}",
        if r.valid {
            format!("valid: mean speed at least {} km/h", r.min_mean_kmh)
        } else {
            format!("INVALID: {}", r.invalid.clone().unwrap_or_default())
        }
    );
    let e = &r.energy;
    let (input_name, input_j) = match e.battery_j {
        Some(b) => ("energy drawn from the battery", b),
        None => ("engine work", e.engine_j),
    };
    let _ = writeln!(s, "  energy: {input_name} {:.1} kJ", input_j / 1000.0);
    for (k, v) in &e.losses {
        // A race that spent nothing has no shares (not NaN %).
        let share = if input_j > 0.0 {
            format!("{:>5.1} %", v / input_j * 100.0)
        } else {
            "    — (nothing spent)".into()
        };
        let _ = writeln!(s, "    {:<16} {:>9.2} kJ  {share}", k, v / 1000.0);
    }
    let _ = writeln!(
        s,
        "    {:<16} {:>9.2} kJ",
        "kinetic (finish)",
        e.kinetic_final_j / 1000.0
    );
    let _ = writeln!(
        s,
        "    {:<16} {:>9.2} kJ",
        "potential",
        e.potential_j / 1000.0
    );
    let _ = writeln!(
        s,
        "  the balance closes to {:.1e} of the {input_name}",
        e.closure_error
    );
    s
}

/// The report's strategy-0 table beside the simulator's.
pub fn calibration_table(rows: &[crate::sim::calibrate::Row]) -> String {
    let mut s = String::from("  band     km/L  report    diff   mean km/h  report\n");
    for r in rows {
        let _ = writeln!(
            s,
            "  {:>2}–{:<2} {:>7.0} {:>7.0} {:+6.1} % {:>9.2} {:>7.2}",
            r.on_kmh,
            r.off_kmh,
            r.km_per_l,
            r.km_per_l_report,
            (r.km_per_l / r.km_per_l_report - 1.0) * 100.0,
            r.mean_speed_kmh,
            r.mean_speed_kmh_report
        );
    }
    s
}

/// The calibration of `engine_efficiency_peak` on the strategy-0 table.
pub(crate) fn calibration(c: &crate::sim::calibrate::Calibration, track: &str) -> String {
    let mut s = format!(
        "Calibration of engine_efficiency_peak on the report's strategy-0 table ({track}):\n"
    );
    let _ = writeln!(s, "  engine_efficiency_peak = {:.6}", c.efficiency_peak);
    s.push_str(&calibration_table(&c.rows));
    let _ = writeln!(
        s,
        "  worst: km/L {:.1} %, mean speed {:.2} km/h",
        c.worst_km_per_l * 100.0,
        c.worst_mean_speed_kmh
    );
    s
}

/// The grid's best strategies and the comparison with the report's.
pub fn optimize(
    r: &crate::optimize::GridResult,
    rows: &[(String, crate::optimize::Evaluated)],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Grid search: {} races{}; admissible = valid with mean speed ≥ {:.1} km/h",
        r.evaluated,
        took(r.seconds, Some(r.evaluated)),
        r.min_mean_kmh + r.margin_kmh
    );
    let unit = rows
        .first()
        .map(|r| r.1.unit())
        .or(r.best.as_ref().map(|b| b.unit()))
        .unwrap_or("km/L");
    let _ = writeln!(s, "  best admissible strategies:\n    strategy                             {unit:>6}   mean km/h");
    for e in r.ranking.iter().take(10) {
        let _ = writeln!(
            s,
            "    {:<36} {:>6.0} {:>10.2}",
            strategy_label(&e.strategy),
            e.economy,
            e.mean_speed_kmh
        );
    }
    let best = r.best.as_ref().map(|b| b.economy);
    let _ = writeln!(s, "  comparison on the same model:\n    strategy                             {unit:>6}   mean km/h  valid  grid best gains");
    for (l, e) in rows {
        let gain = best
            .map(|b| format!("{:+.1} %", (b / e.economy - 1.0) * 100.0))
            .unwrap_or_else(|| "—".into());
        let _ = writeln!(
            s,
            "    {:<36} {:>6.0} {:>10.2}  {:<5}  {gain}",
            l,
            e.economy,
            e.mean_speed_kmh,
            if e.valid { "yes" } else { "no" }
        );
    }
    s
}

/// A strategy in words: `band 26–36`, `finish 26–36, 500 m`, `corner 26–36` (km/h).
pub(crate) fn strategy_label(s: &crate::sim::race::Strategy) -> String {
    use crate::sim::race::Strategy;
    match *s {
        Strategy::Band { on_kmh, off_kmh } => format!("band {on_kmh}–{off_kmh}"),
        Strategy::Finish {
            on_kmh,
            off_kmh,
            finish_m,
        } => format!("finish {on_kmh}–{off_kmh}, {finish_m:.0} m"),
        Strategy::Corner { on_kmh, off_kmh } => format!("corner {on_kmh}–{off_kmh}"),
    }
}

/// " in 0.4 s (2424 races/s)": the wall-clock time of `count` races, or
/// nothing when it is not known (NaN: `report` leaves timings out).
fn took(seconds: f64, count: Option<usize>) -> String {
    match (seconds.is_finite(), count) {
        (false, _) => String::new(),
        (true, Some(n)) => format!(
            " in {seconds:.1} s ({:.0} races/s)",
            n as f64 / seconds.max(1e-9)
        ),
        (true, None) => format!(" in {seconds:.2} s"),
    }
}

/// What a driver is told for a rule, in the order it matters on the track.
/// `throttle`: an electric car's (0–1); `None` for an engine car.
pub fn driver_card(s: &crate::sim::race::Strategy, throttle: Option<f64>) -> String {
    use crate::sim::race::Strategy;
    let (on, off) = s.band();
    let rule = match throttle {
        Some(u) => format!(
            "throttle {:.0} % from {on} km/h to {off} km/h, then release it and glide",
            u * 100.0
        ),
        None => {
            format!("start the engine when the speed falls to {on} km/h, stop it at {off} km/h")
        }
    };
    let start = if throttle.is_some() { "pulse" } else { "start" };
    match *s {
        Strategy::Band { .. } => format!("  driver card: {rule}\n"),
        Strategy::Finish { finish_m, .. } => format!(
            "  driver card: {rule}; no new {start} in the last {finish_m:.0} m (from {finish_m:.0} m before the finish line of the last lap)\n"
        ),
        Strategy::Corner { .. } => {
            format!("  driver card: {rule}, but {start} only on a straight (wait for the corner's exit)\n")
        }
    }
}

/// A plan in words: its rule's label, or `burn map, N burns`.
pub(crate) fn plan_label(p: &crate::sim::race::Plan) -> String {
    match p {
        crate::sim::race::Plan::Rule(s) => strategy_label(s),
        crate::sim::race::Plan::Schedule(sch) => {
            format!("burn map, {} burns", sch.on_intervals.len())
        }
    }
}

/// Each strategy's nominal and worst-case km/L with a late driver, and the recommendation.
pub fn robustness(
    rows: &[crate::optimize::Robustness],
    rec: Option<&crate::optimize::Robustness>,
) -> String {
    let unit = crate::sim::race::economy_unit(rows.first().is_some_and(|r| r.km_per_kwh.is_some()));
    let mut s = format!(
        "  robustness: the driver 0.5 s late and reading the speed 1 km/h high or low (worst case):\n    strategy                             {unit:>6}  worst {unit:<6} loss   worst mean km/h  still valid\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "    {:<36} {:>6.0} {:>10.0} {:>8} {:>12.2}      {}",
            r.label,
            r.economy,
            r.worst_economy,
            r.loss.map_or("—".into(), |l| format!("{:.1} %", l * 100.0)),
            r.worst_mean_speed_kmh,
            if r.robust { "yes" } else { "no" }
        );
    }
    match rec {
        Some(r) => {
            let _ = writeln!(s, "  recommended (best worst case that stays valid): {} — {:.0} {unit}, {:.0} {unit} at worst", r.label, r.economy, r.worst_economy);
        }
        None => s.push_str(
            "  no strategy stays valid in the worst case: widen the margin (--margin-kmh)\n",
        ),
    }
    s
}

/// The DP's burn map, lap by lap, against the best grid strategy.
pub fn burn_map(
    d: &crate::optimize::dp::DpResult,
    burns: &[crate::optimize::dp::Burn],
    grid_best: Option<&crate::optimize::Evaluated>,
    lap_m: f64,
) -> String {
    let unit = d.full.unit();
    let mut s = format!(
        "  dynamic programming: {:.0} {unit} at {:.2} km/h in the full simulator ({} schedules simulated{}; the reduced model's own estimate {:.0})",
        d.full.economy,
        d.full.mean_speed_kmh,
        d.evaluated,
        took(d.seconds, None),
        d.reduced_km_per_kwh.unwrap_or(d.reduced_km_per_l)
    );
    if let Some(g) = grid_best {
        let _ = write!(
            s,
            "; {:+.2} % against the best grid strategy ({:.0} {unit})",
            (d.full.economy / g.economy - 1.0) * 100.0,
            g.economy
        );
    }
    if let Some(p) = &d.lap_pattern {
        let _ = write!(
            s,
            "\n  lap-invariant: the same burns on every lap after the first (of the {} distinct laps the DP's stationary policy drove, the best to repeat; {} laps of value iteration)",
            p.distinct_laps, p.value_iterations
        );
    }
    let (on_at, off_at) = if unit == "km/kWh" {
        ("throttle on at", "off at")
    } else {
        ("start the engine at", "stop at")
    };
    let _ = write!(s, "\n  driver card of the burn map, lap by lap in the order the driver meets them ({on_at} → {off_at}, lap position in m; the speeds the full simulation passes there; laps with the same burns are shown once):\n");
    // Consecutive laps whose burns start and stop at the same metre are one group.
    let mut laps: Vec<(u32, Vec<&crate::optimize::dp::Burn>)> = Vec::new();
    for b in burns {
        match laps.last_mut() {
            Some((lap, list)) if *lap == b.lap => list.push(b),
            _ => laps.push((b.lap, vec![b])),
        }
    }
    let positions = |list: &[&crate::optimize::dp::Burn]| -> Vec<(i64, i64)> {
        list.iter()
            .map(|b| (b.start_m.round() as i64, b.stop_m.round() as i64))
            .collect()
    };
    let mut k = 0;
    while k < laps.len() {
        let mut last = k;
        while last + 1 < laps.len()
            && laps[last + 1].0 == laps[last].0 + 1
            && positions(&laps[last + 1].1) == positions(&laps[k].1)
        {
            last += 1;
        }
        if last > k {
            let _ = write!(
                s,
                "    laps {}–{} (speeds of lap {}):",
                laps[k].0, laps[last].0, laps[k].0
            );
        } else {
            let _ = write!(s, "    lap {}:", laps[k].0);
        }
        for b in &laps[k].1 {
            // A burn across the line stops at a position of the next lap.
            let stop = if b.stop_m > lap_m {
                format!("{:.0} of the next lap", b.stop_m - lap_m)
            } else {
                format!("{:.0}", b.stop_m)
            };
            let _ = write!(
                s,
                " {:.0}→{stop} ({:.1}→{:.1} km/h{})",
                b.start_m,
                b.start_kmh,
                b.stop_kmh,
                b.throttle_pct
                    .map(|u| format!(", {u:.0} %"))
                    .unwrap_or_default()
            );
        }
        s.push('\n');
        k = last + 1;
    }
    s
}

/// km/L with its interval, the parameters' shares and the rigs worth improving.
pub fn uncertainty(
    r: &crate::uncertainty::UncertaintyResult,
    strategy: &crate::sim::race::Plan,
) -> String {
    let mut s = String::new();
    let unit = r.unit;
    if r.draws == 0 {
        let _ = writeln!(
            s,
            "Uncertainty ({}): {unit} {:.0} for the sheet's own car; no interval: none of the {} draws could race",
            plan_label(strategy),
            r.economy.value,
            r.draws_asked
        );
        if let Some(d) = r.dropped.sentence(r.draws_asked) {
            let _ = writeln!(s, "  {d}");
        }
        return s;
    }
    // A zero-width interval would say the value is exact: say why there is
    // none instead (issue 29 item 6), as the JSON's null ci95 does.
    let nothing_drawn = r.shares.is_empty();
    let interval = |lo: f64, hi: f64, digits: usize| match (lo == hi, nothing_drawn) {
        (true, true) => " (no interval: nothing is drawn)".to_string(),
        (true, false) => " (no interval: every draw raced the same)".to_string(),
        (false, _) => format!(" [{lo:.digits$}, {hi:.digits$}]"),
    };
    let _ = writeln!(
        s,
        "Uncertainty ({}, {} draws{}): {unit} {:.0}{}, mean speed {:.2}{} km/h; {:.0} % of the draws that raced valid",
        plan_label(strategy),
        r.draws,
        took(r.seconds, None),
        r.economy.value,
        interval(r.economy.ci95[0], r.economy.ci95[1], 0),
        r.mean_speed_kmh.value,
        interval(r.mean_speed_kmh.ci95[0], r.mean_speed_kmh.ci95[1], 2),
        r.valid_fraction * 100.0
    );
    if let Some(d) = r.dropped.sentence(r.draws_asked) {
        let _ = writeln!(s, "  {d}");
    }
    if r.shares.is_empty() {
        let _ = writeln!(
            s,
            "  no value of the sheet carries an interval (or an assumed range): nothing is drawn, so the interval is the point; measure the rigs (or `vera-rig report` merges the bundled ones) to get one"
        );
        return s;
    }
    let _ = writeln!(s, "  shares of the {unit} variance (first order: each the square of its slope over the draws, {unit} per σ, over the sum of squares; that sum is {:.2} × the Monte Carlo variance; 'at nominal' is the slope of ±1σ at the sheet's own car, which differs where {unit} is not linear over the draws):", r.linear_over_mc);
    for sh in r.shares.iter().filter(|x| x.share > 0.001) {
        let _ = writeln!(
            s,
            "    {:<32} {:>6.1} %   ({:+.1} {unit} per σ over the draws, {:+.1} at nominal; {})",
            sh.key,
            sh.share * 100.0,
            sh.sensitivity,
            sh.local_sensitivity,
            sh.origin
        );
    }
    let _ = writeln!(s, "  which measurement to improve (the {unit} interval narrows by, if that source's intervals were halved):");
    for i in r.improve.iter().filter(|x| x.interval_reduction > 0.0005) {
        let _ = writeln!(
            s,
            "    {:<20} {:>5.1} %",
            i.rig,
            i.interval_reduction * 100.0
        );
    }
    s
}

/// A design change's paired gain.
pub fn whatif(
    w: &crate::uncertainty::WhatIf,
    sets: &[String],
    exts: &[String],
    strategy: &crate::sim::race::Plan,
) -> String {
    let extensions = if exts.is_empty() {
        String::new()
    } else {
        format!(" + {}", exts.join(", "))
    };
    let interval = if w.draws == 0 {
        "no interval: no draw pair could race".to_string()
    } else if w.gain.ci95[0] == w.gain.ci95[1] {
        // A zero-width interval would say the gain is exact (the JSON's ci95 is null).
        format!(
            "(no interval: every one of the {} paired draws gives the same)",
            w.draws
        )
    } else {
        format!(
            "[{:+.2}, {:+.2}] % over {} paired draws",
            w.gain.ci95[0] * 100.0,
            w.gain.ci95[1] * 100.0,
            w.draws
        )
    };
    let mut s = format!(
        "What if {}{extensions}: {:.0} → {:.0} {}, gain {:+.2} % {interval} ({})\n",
        sets.join(", "),
        w.economy_base,
        w.economy,
        w.unit,
        w.gain.value * 100.0,
        plan_label(strategy)
    );
    if let Some(d) = w.dropped.sentence(w.draws_asked) {
        let _ = writeln!(s, "  {d}");
    }
    s
}

/// The design changes ranked by their km/L gain.
pub(crate) fn design_changes(ranked: &[(&str, crate::uncertainty::WhatIf)]) -> String {
    let mut t = String::from(
        "  design change                                                        km/L    gain [95 %]\n",
    );
    for (label, w) in ranked {
        let _ = writeln!(
            t,
            "  {:<68} {:>5.0}  {:+.1} % [{:+.1}, {:+.1}]",
            label,
            w.km_per_l,
            w.gain.value * 100.0,
            w.gain.ci95[0] * 100.0,
            w.gain.ci95[1] * 100.0
        );
    }
    t
}

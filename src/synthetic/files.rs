//! SYNTHETIC rig data as the files the rig commands read (INTERFACE.md's
//! formats), each headed `# SYNTHETIC …` and `# provenance: synthetic`, so
//! a generated car can go through the commands exactly as a measured one.

use crate::io::measurements::{Drop, PendulumCount, TraceRun};
use crate::rig::coastdown::CoastData;
use crate::rig::spindown::SpinData;
use std::fmt::Write;

/// The header: every line of `comment` as `# …`, then the provenance line.
fn header(comment: &str) -> String {
    let mut s = crate::io::comment_lines(comment);
    s.push_str("# provenance: synthetic\n");
    s
}

/// Counted pendulum tests: `test,start_deg,end_deg,periods,time_s`.
pub fn pendulum_counts_csv(tests: &[PendulumCount], comment: &str) -> String {
    let mut s = header(comment);
    s.push_str("test,start_deg,end_deg,periods,time_s\n");
    for t in tests {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.3}",
            t.test, t.start_deg, t.end_deg, t.periods, t.time_s
        );
    }
    s
}

/// Falling-mass drops: `mass_kg,drop_m,time_s` (and `position_deg` when every drop has one).
pub fn drops_csv(drops: &[Drop], comment: &str) -> String {
    let positions = drops.iter().all(|d| d.position_deg.is_some());
    let mut s = header(comment);
    s.push_str(if positions {
        "mass_kg,drop_m,time_s,position_deg\n"
    } else {
        "mass_kg,drop_m,time_s\n"
    });
    for d in drops {
        let _ = write!(s, "{},{},{:.3}", d.mass_kg, d.drop_m, d.time_s);
        match d.position_deg.filter(|_| positions) {
            Some(p) => {
                let _ = writeln!(s, ",{p}");
            }
            None => s.push('\n'),
        }
    }
    s
}

/// Spin-down traces: `run,t_s,speed_kmh`, the wheel's ω shown as road speed
/// on `radius_m` (what a bicycle computer on the wheel reads).
pub fn spindown_csv(data: &SpinData, radius_m: f64, comment: &str) -> String {
    let mut s = header(comment);
    s.push_str("run,t_s,speed_kmh\n");
    write_runs(&mut s, &data.runs, false, radius_m * 3.6);
    s
}

/// Coast-down traces: `run,direction,t_s,speed_kmh` (speeds in m/s in `data`).
pub fn coastdown_csv(data: &CoastData, comment: &str) -> String {
    let mut s = header(comment);
    s.push_str("run,direction,t_s,speed_kmh\n");
    write_runs(&mut s, &data.runs, true, 3.6);
    s
}

/// One row per sample, the value times `to_kmh`; the speeds keep four
/// decimals so a generator's display step (0.1 km/h) survives unchanged.
fn write_runs(s: &mut String, runs: &[TraceRun], direction: bool, to_kmh: f64) {
    for r in runs {
        for (t, v) in r.t_s.iter().zip(&r.value) {
            let _ = write!(s, "{},", r.run);
            if direction {
                let _ = write!(s, "{},", r.direction.unwrap_or(1.0));
            }
            let _ = writeln!(s, "{t},{:.4}", v * to_kmh);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::measurements::parse_pendulum_counts;
    use crate::io::Table;

    #[test]
    fn written_counts_read_back() {
        let count = |test: &str, time_s| PendulumCount {
            test: test.into(),
            start_deg: 20.0,
            end_deg: 10.0,
            periods: 9.5,
            time_s,
            line: 0,
        };
        let tests = vec![count("1", 8.0123), count("2", 7.9)];
        let text = pendulum_counts_csv(&tests, "SYNTHETIC test");
        assert!(text.starts_with("# SYNTHETIC test\n# provenance: synthetic\n"));
        let back = parse_pendulum_counts(&Table::parse("t.csv", &text, "counts").unwrap()).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!((back[0].periods, back[0].time_s), (9.5, 8.012));
        assert_eq!((back[1].test.as_str(), back[1].time_s), ("2", 7.9));
    }

    #[test]
    fn spin_speeds_are_road_speeds_on_the_radius() {
        let data = SpinData {
            runs: vec![TraceRun {
                run: "1".into(),
                direction: None,
                t_s: vec![0.0, 1.0],
                value: vec![40.0 / 3.6 / 0.25, 39.9 / 3.6 / 0.25],
                lines: vec![],
            }],
            inertia_kgm2: 0.05,
        };
        let text = spindown_csv(&data, 0.25, "SYNTHETIC");
        assert!(
            text.ends_with("run,t_s,speed_kmh\n1,0,40.0000\n1,1,39.9000\n"),
            "{text}"
        );
    }
}

//! An electric car's run log (INTERFACE.md, "Battery-electric cars"): the
//! odometer log's `t_s`, `distance_m`, `speed_kmh` (and optional `lap`) with
//! the drive as the logger records it, `throttle_pct` and the battery's
//! `power_w`, with the cumulative `energy_wh` where it is logged. `simulate
//! --log` of an electric car writes this format.

use super::super::{InputError, Table};
use crate::ranges::{range, Range, SPEED_KMH};

/// A throttle reading.
const THROTTLE_PCT: Range = range("a throttle", "%", 0.0, 100.0);
/// A battery power: this model has no regeneration, so not negative.
const POWER_W: Range = range(
    "a battery power of at least 0 (the model has no regeneration)",
    "W",
    0.0,
    1e5,
);
/// A cumulative energy reading.
const ENERGY_WH: Range = range("a cumulative energy", "Wh", 0.0, 1e6);

/// The columns an electric run log has; `lap` and `energy_wh` are optional.
pub const ELECTRIC_LOG_COLUMNS: &str = "t_s,distance_m,speed_kmh,throttle_pct,power_w";

/// An electric car's run log as read.
#[derive(Debug, Clone, PartialEq)]
pub struct ElectricLog {
    pub t_s: Vec<f64>,
    pub distance_m: Vec<f64>,
    pub speed_mps: Vec<f64>,
    /// 0–1.
    pub throttle: Vec<f64>,
    pub power_w: Vec<f64>,
    pub energy_wh: Option<Vec<f64>>,
    pub lap: Option<Vec<u32>>,
    /// The lap position of the first sample, m: 0 for this tidy log (it
    /// starts on the line); a logger export's first GPS fix, map-matched
    /// (`crate::powerlog::electric`).
    pub start_m: f64,
}

impl ElectricLog {
    /// Whether the drive is on at sample `k` (any throttle).
    pub fn driving(&self, k: usize) -> bool {
        self.throttle[k] > 0.0
    }

    /// The energy the log draws, Wh: `power_w` integrated by the trapezoid.
    pub fn energy_drawn_wh(&self) -> f64 {
        energy_drawn_wh(&self.t_s, &self.power_w)
    }

    /// The log as the diagnosis reads a run log: the drive on where the
    /// throttle is above 0 (GPS speed spikes left out, gaps recorded, as for
    /// any run log; no fuel), with the battery power (and the cumulative
    /// energy, where logged) of every sample kept.
    pub fn run_log(&self) -> super::RunLog {
        let mut log = super::RunLog::empty(self.lap.is_some(), false, self.start_m);
        let mut power = Vec::with_capacity(self.t_s.len());
        let mut energy = Vec::with_capacity(self.t_s.len());
        for k in 0..self.t_s.len() {
            let kept = log.push_sample(
                self.t_s[k],
                self.distance_m[k],
                self.speed_mps[k],
                self.driving(k),
                self.lap.as_ref().map(|l| l[k]),
                None,
            );
            if kept {
                power.push(self.power_w[k]);
                if let Some(e) = &self.energy_wh {
                    energy.push(e[k]);
                }
            }
        }
        log.power_w = Some(power);
        log.energy_wh = self.energy_wh.is_some().then_some(energy);
        log
    }
}

/// The energy logged powers `power_w` at times `t_s` draw, Wh (the trapezoid).
pub fn energy_drawn_wh(t_s: &[f64], power_w: &[f64]) -> f64 {
    (1..t_s.len().min(power_w.len()))
        .map(|k| 0.5 * (power_w[k - 1] + power_w[k]) * (t_s[k] - t_s[k - 1]))
        .sum::<f64>()
        / crate::units::J_PER_WH
}

/// Read an electric run log at `path`; without a header row its columns
/// are named by `columns`.
pub fn read_electric_log(
    path: &std::path::Path,
    columns: Option<&[String]>,
) -> Result<ElectricLog, InputError> {
    let text = crate::io::read_text(path)?;
    parse_electric_text(&path.display().to_string(), &text, columns)
}

/// [`read_electric_log`] of a file's text already read.
pub fn parse_electric_text(
    file: &str,
    text: &str,
    columns: Option<&[String]>,
) -> Result<ElectricLog, InputError> {
    let t = Table::parse_with_header(file, text, ELECTRIC_LOG_COLUMNS, columns)?;
    parse_electric_log(&t)
}

/// Whether a table is an electric run log (it has the battery's power).
pub fn is_electric_log(t: &Table) -> bool {
    t.optional_column("power_w").is_some()
}

/// Read an electric run log: times increasing, distance and energy never
/// decreasing, every value in its range (each error names the line).
pub fn parse_electric_log(t: &Table) -> Result<ElectricLog, InputError> {
    const COLS: &str = "t_s,distance_m,speed_kmh,throttle_pct,power_w (optional lap, energy_wh)";
    let c_t = t.column("t_s", COLS)?;
    let c_d = t.column("distance_m", COLS)?;
    let c_v = t.column("speed_kmh", COLS)?;
    let c_u = t.column("throttle_pct", COLS)?;
    let c_p = t.column("power_w", COLS)?;
    let (c_lap, c_e) = (t.optional_column("lap"), t.optional_column("energy_wh"));
    let mut log = ElectricLog {
        t_s: vec![],
        distance_m: vec![],
        speed_mps: vec![],
        throttle: vec![],
        power_w: vec![],
        energy_wh: c_e.map(|_| vec![]),
        lap: c_lap.map(|_| vec![]),
        start_m: 0.0,
    };
    for r in &t.rows {
        let (time, d) = super::runlog::time_and_distance(
            t,
            r,
            (c_t, c_d),
            (log.t_s.last().copied(), log.distance_m.last().copied()),
        )?;
        let v = t.within(r, c_v, &SPEED_KMH)? / 3.6;
        let u = t.within(r, c_u, &THROTTLE_PCT)? / 100.0;
        let p = t.within(r, c_p, &POWER_W)?;
        if let (Some(c), Some(e)) = (c_e, log.energy_wh.as_mut()) {
            let x = t.within(r, c, &ENERGY_WH)?;
            if let Some(&prev) = e.last() {
                if x < prev {
                    return Err(t.bad_value(
                        r,
                        c,
                        &format!("an energy of at least the previous row's ({prev} Wh): the energy drawn never decreases within a log (a new session is a new file)"),
                    ));
                }
            }
            e.push(x);
        }
        if let (Some(c), Some(l)) = (c_lap, log.lap.as_mut()) {
            l.push(t.number_where(r, c, "a lap number of at least 1", |v| {
                v >= 1.0 && v.fract() == 0.0
            })? as u32);
        }
        log.t_s.push(time);
        log.distance_m.push(d);
        log.speed_mps.push(v);
        log.throttle.push(u);
        log.power_w.push(p);
    }
    if log.t_s.len() < 60 {
        return Err(t.too_few(format!(
            "{} rows; a calibration needs at least 60 (a minute at 1 Hz)",
            log.t_s.len()
        )));
    }
    Ok(log)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(rows: &str) -> Table {
        let head = "t_s,distance_m,speed_kmh,throttle_pct,lap,power_w,energy_wh\n";
        Table::parse("e.csv", &format!("{head}{rows}"), ELECTRIC_LOG_COLUMNS).unwrap()
    }

    fn rows(n: usize, bad_at: usize, bad: &str) -> String {
        (0..n)
            .map(|k| {
                if k == bad_at {
                    format!("{bad}\n")
                } else {
                    format!("{k},{},20,0,1,8,{}\n", 5 * k, k as f64 * 0.01)
                }
            })
            .collect()
    }

    #[test]
    fn reads_a_log_and_names_the_line_of_each_fault() {
        let log = parse_electric_log(&table(&rows(70, 999, ""))).unwrap();
        assert_eq!(log.t_s.len(), 70);
        assert_eq!(log.energy_wh.as_ref().unwrap()[3], 0.03);
        assert!(!log.driving(0));
        // A negative power on the sixth data row (line 7): the model cannot regenerate.
        let e = parse_electric_log(&table(&rows(70, 5, "5,25,20,0,1,-3,0.05"))).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("line 7") && m.contains("regeneration"), "{m}");
        // The energy falling within the log.
        let e = parse_electric_log(&table(&rows(70, 5, "5,25,20,0,1,8,0.01"))).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("line 7") && m.contains("never decreases"), "{m}");
        // A throttle of 120 %.
        let e = parse_electric_log(&table(&rows(70, 5, "5,25,20,120,1,8,0.05"))).unwrap_err();
        assert!(e.to_string().contains("throttle"), "{e}");
    }
}

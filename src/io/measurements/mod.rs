//! Typed readers for the measurement files of the static rigs
//! (formats in `../shared/INTERFACE.md`, "Measurement files").

mod electric_log;
mod runlog;
mod trace;

pub use electric_log::*;
pub use runlog::*;
pub use trace::*;

use super::{InputError, Table};
use crate::ranges::*;
use std::path::Path;

/// Which way the car stood on the scales.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Condition {
    Flat,
    Raised,
}

/// One weighing of the CG rig: the three scale readings in kg.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CgTest {
    pub test: String,
    pub condition: Condition,
    pub front_left_kg: f64,
    pub front_right_kg: f64,
    pub rear_kg: f64,
    /// Line in the file, for messages.
    #[serde(skip)]
    pub line: u64,
}

const CG_COLUMNS: &str = "test,condition,front_left_kg,front_right_kg,rear_kg";

/// Read CG scale readings (INTERFACE.md).
pub fn read_cg(path: &Path) -> Result<Vec<CgTest>, InputError> {
    let t = Table::read(path, CG_COLUMNS)?;
    parse_cg(&t)
}

/// CG scale readings from a read table.
pub fn parse_cg(t: &Table) -> Result<Vec<CgTest>, InputError> {
    let c_test = t.column("test", CG_COLUMNS)?;
    let c_cond = t.column("condition", CG_COLUMNS)?;
    let c_fl = t.column("front_left_kg", CG_COLUMNS)?;
    let c_fr = t.column("front_right_kg", CG_COLUMNS)?;
    let c_r = t.column("rear_kg", CG_COLUMNS)?;
    let mut out = Vec::with_capacity(t.rows.len());
    for r in &t.rows {
        let condition = match r.cells[c_cond].to_ascii_lowercase().as_str() {
            "flat" => Condition::Flat,
            "raised" => Condition::Raised,
            _ => return Err(t.bad_value(r, c_cond, "`flat` or `raised`")),
        };
        out.push(CgTest {
            test: r.cells[c_test].clone(),
            condition,
            front_left_kg: t.within(r, c_fl, &AXLE_LOAD_KG)?,
            front_right_kg: t.within(r, c_fr, &AXLE_LOAD_KG)?,
            rear_kg: t.within(r, c_r, &AXLE_LOAD_KG)?,
            line: r.line,
        });
    }
    for cond in [Condition::Flat, Condition::Raised] {
        let n = out.iter().filter(|x| x.condition == cond).count();
        if n < 2 {
            return Err(t.too_few(format!(
                "{n} `{}` test(s); the CG reduction needs at least 2 flat and 2 raised tests to estimate the test-to-test scatter",
                match cond { Condition::Flat => "flat", Condition::Raised => "raised" }
            )));
        }
    }
    Ok(out)
}

/// One pendulum test counted by eye: amplitude from `start_deg` to `end_deg`
/// in `periods` full periods taking `time_s`. `end_deg` 0 = until it stopped.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PendulumCount {
    pub test: String,
    pub start_deg: f64,
    pub end_deg: f64,
    pub periods: f64,
    pub time_s: f64,
    #[serde(skip)]
    pub line: u64,
}

const PENDULUM_COLUMNS: &str = "test,start_deg,end_deg,periods,time_s";

/// Read counted pendulum tests.
pub fn read_pendulum_counts(path: &Path) -> Result<Vec<PendulumCount>, InputError> {
    let t = Table::read(path, PENDULUM_COLUMNS)?;
    parse_pendulum_counts(&t)
}

/// Counted pendulum tests from a read table.
pub fn parse_pendulum_counts(t: &Table) -> Result<Vec<PendulumCount>, InputError> {
    let c_test = t.optional_column("test");
    let c_start = t.column("start_deg", PENDULUM_COLUMNS)?;
    let c_end = t.column("end_deg", PENDULUM_COLUMNS)?;
    let c_n = t.column("periods", PENDULUM_COLUMNS)?;
    let c_t = t.column("time_s", PENDULUM_COLUMNS)?;
    let cap = crate::ranges::caps::PENDULUM_TESTS;
    if t.rows.len() > cap {
        return Err(t.too_few(format!(
            "{} tests; a pendulum table may hold at most {cap} (a session counts 5 to 20; each test costs about 20 ms to reduce)",
            t.rows.len()
        )));
    }
    let mut out = Vec::new();
    for (i, r) in t.rows.iter().enumerate() {
        let start_deg = t.number_where(
            r,
            c_start,
            "a start amplitude in degrees, above 0 and at most 90",
            |v| v > 0.0 && v <= 90.0,
        )?;
        let end_deg = t.number_where(
            r,
            c_end,
            "an end amplitude in degrees, at least 0 (0 = until it stopped) and below start_deg",
            |v| (0.0..start_deg).contains(&v),
        )?;
        out.push(PendulumCount {
            test: c_test
                .map(|c| r.cells[c].clone())
                .unwrap_or_else(|| (i + 1).to_string()),
            start_deg,
            end_deg,
            periods: t.within(r, c_n, &PERIODS)?,
            time_s: t.within(r, c_t, &RIG_TIME_S)?,
            line: r.line,
        });
    }
    if out.len() < 2 {
        return Err(t.too_few(format!(
            "{} test(s); the pendulum reduction needs at least 2 for a Student-t interval",
            out.len()
        )));
    }
    Ok(out)
}

/// One falling-mass drop of the inertia rig.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Drop {
    pub mass_kg: f64,
    pub drop_m: f64,
    pub time_s: f64,
    pub position_deg: Option<f64>,
    #[serde(skip)]
    pub line: u64,
}

const INERTIA_COLUMNS: &str = "mass_kg,drop_m,time_s (optional position_deg)";

/// Read the drops; `g_mps2` is needed to reject a drop faster than free fall.
pub fn read_inertia(path: &Path, g_mps2: f64) -> Result<Vec<Drop>, InputError> {
    let t = Table::read(path, INERTIA_COLUMNS)?;
    parse_inertia(&t, g_mps2)
}

/// Falling-mass drops from a read table (`g_mps2` to check that each mass falls slower than free fall).
pub fn parse_inertia(t: &Table, g_mps2: f64) -> Result<Vec<Drop>, InputError> {
    let c_m = t.column("mass_kg", INERTIA_COLUMNS)?;
    let c_s = t.column("drop_m", INERTIA_COLUMNS)?;
    let c_t = t.column("time_s", INERTIA_COLUMNS)?;
    let c_p = t.optional_column("position_deg");
    let mut out = Vec::new();
    for r in &t.rows {
        let mass_kg = t.within(r, c_m, &DROP_MASS_KG)?;
        let drop_m = t.within(r, c_s, &RIG_LENGTH_M)?;
        let free_fall_s = (2.0 * drop_m / g_mps2).sqrt();
        let time_s = t.number_where(
            r,
            c_t,
            &format!(
                "a drop time in seconds longer than free fall over {drop_m} m ({free_fall_s:.3} s)"
            ),
            |v| v > free_fall_s,
        )?;
        let position_deg = match c_p {
            Some(c) if !r.cells[c].is_empty() => Some(t.number(r, c, "an angle in degrees")?),
            _ => None,
        };
        out.push(Drop {
            mass_kg,
            drop_m,
            time_s,
            position_deg,
            line: r.line,
        });
    }
    if out.len() < 3 {
        return Err(t.too_few(format!(
            "{} drop(s); the inertia reduction needs at least 3 (two parameters and an interval)",
            out.len()
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        Table::parse("t.csv", text, "").unwrap()
    }

    #[test]
    fn cg_condition_must_be_flat_or_raised() {
        let t = table("test,condition,front_left_kg,front_right_kg,rear_kg\n1,tilted,24,24,25\n");
        let e = parse_cg(&t).unwrap_err().to_string();
        assert!(
            e.contains("line 2, column 2 (`condition`)") && e.contains("`flat` or `raised`"),
            "{e}"
        );
    }

    #[test]
    fn cg_negative_mass_rejected() {
        let t = table("test,condition,front_left_kg,front_right_kg,rear_kg\n1,flat,-24,24,25\n");
        let e = parse_cg(&t).unwrap_err().to_string();
        assert!(
            e.contains("column 3 (`front_left_kg`)") && e.contains("between 0.001 and 1000"),
            "{e}"
        );
    }

    #[test]
    fn cg_needs_two_of_each() {
        let t = table(
            "test,condition,front_left_kg,front_right_kg,rear_kg\n1,flat,24,24,25\n2,flat,24,24,25\n3,raised,24,24,25\n",
        );
        let e = parse_cg(&t).unwrap_err().to_string();
        assert!(e.contains("1 `raised`"), "{e}");
    }

    #[test]
    fn columns_in_any_order_extra_ignored() {
        let t = table("time_s,junk,periods,end_deg,start_deg\n8.4,x,9,10,20\n7.9,y,9,10,20\n");
        let p = parse_pendulum_counts(&t).unwrap();
        assert_eq!(p[0].periods, 9.0);
        assert_eq!(p[1].time_s, 7.9);
        assert_eq!(p[0].test, "1");
    }

    #[test]
    fn pendulum_end_above_start_rejected() {
        let t = table("start_deg,end_deg,periods,time_s\n10,20,9,8\n10,5,9,8\n");
        let e = parse_pendulum_counts(&t).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("end_deg"), "{e}");
    }

    #[test]
    fn inertia_faster_than_free_fall_rejected() {
        let t = table("mass_kg,drop_m,time_s\n0.045,1,0.3\n");
        let e = parse_inertia(&t, 9.81).unwrap_err().to_string();
        assert!(e.contains("free fall") && e.contains("column 3"), "{e}");
    }

    #[test]
    fn inertia_negative_time_rejected() {
        let t = table("mass_kg,drop_m,time_s\n0.045,1,-1.8\n");
        assert!(parse_inertia(&t, 9.81).is_err());
    }
}

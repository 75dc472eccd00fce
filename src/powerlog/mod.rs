//! Logs with measured drive power, as real loggers write them: a power
//! meter's ride (TCX, GoldenCheetah JSON, GPX with power) or an electric
//! car's export (a CSV, often without a header: `--columns`). [`read`] reads
//! the rows of each format; [`clean`] turns them into samples and arcs and
//! says what it did in a [`ReadSummary`], which every command that reads
//! such a log prints.

pub mod clean;
pub mod electric;
pub mod read;

use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// One sample: one GPS fix or one power reading, after repeated rows are collapsed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// The file line (or JSON sample number) of its first row.
    pub line: usize,
    pub t_s: f64,
    pub speed_mps: Option<f64>,
    /// Mean drive power over the rows collapsed into this sample, W.
    pub power_w: Option<f64>,
    pub altitude_m: Option<f64>,
    pub lat_deg: Option<f64>,
    pub lon_deg: Option<f64>,
    pub distance_m: Option<f64>,
    pub throttle_pct: Option<f64>,
    /// Lap-button segment or interval, from 1; 0 outside any.
    pub lap: usize,
    pub session: usize,
    /// A GPS fix repeated past the stall time: its speed is not current.
    pub stale: bool,
}

/// A stretch of samples `[start, end)` a fit may integrate over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Arc {
    pub start: usize,
    pub end: usize,
    pub lap: usize,
    pub session: usize,
}

/// What reading a log did, for the one summary line and `details.log`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReadSummary {
    pub format: &'static str,
    pub rows: usize,
    pub repeated_dropped: usize,
    pub samples: usize,
    pub sessions: usize,
    pub gaps: usize,
    pub gap_limit_s: f64,
    pub stops: usize,
    pub stalls: usize,
    pub laps: usize,
    pub clock: &'static str,
    pub receive_bursts: usize,
    pub arcs: usize,
    pub arc_seconds: f64,
    pub with_power: usize,
}

impl ReadSummary {
    /// The one line every command prints about a log it read.
    pub fn line(&self, input: &str) -> String {
        let bursts = if self.receive_bursts > 0 {
            format!(
                ", receive time in bursts ({} rows within 20 ms of the one before)",
                self.receive_bursts
            )
        } else {
            String::new()
        };
        format!(
            "{input}: {} {} rows → {} samples ({} repeated rows collapsed), {} session{}, {} gap{} over {:.1} s, {} stop{}, {} GPS stall{}, {} lap{}; time from {}{bursts}; {} arcs, {:.0} s fitted",
            self.format,
            self.rows,
            self.samples,
            self.repeated_dropped,
            self.sessions,
            plural(self.sessions),
            self.gaps,
            plural(self.gaps),
            self.gap_limit_s,
            self.stops,
            plural(self.stops),
            self.stalls,
            plural(self.stalls),
            self.laps,
            plural(self.laps),
            self.clock,
            self.arcs,
            self.arc_seconds
        )
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// A clean log: samples in file order and the arcs over them.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerLog {
    pub input: String,
    pub samples: Vec<Sample>,
    pub arcs: Vec<Arc>,
    pub summary: ReadSummary,
}

impl PowerLog {
    /// Read and clean one file; `columns` names a header-less CSV's columns,
    /// `arc_s` is the longest arc.
    pub fn read(path: &Path, columns: Option<&[String]>, arc_s: f64) -> Result<PowerLog> {
        let (format, rows) = read::read_rows(path, columns)?;
        clean::clean(&path.display().to_string(), format, rows, arc_s)
    }

    /// Whether any sample has a drive power.
    pub fn has_power(&self) -> bool {
        self.summary.with_power > 0
    }
}

/// What `roadload` needs of a log, for the message when it is missing.
pub const POWER_COLUMNS: &str = "a time (t_s, clock_ms or time_iso), a speed (speed_kmh or speed_mps; else distance_m/distance_km or lat_deg,lon_deg) and a drive power (power_w, or current_a/current_ma with voltage_v); TCX needs ns3:Watts, GoldenCheetah JSON WATTS";

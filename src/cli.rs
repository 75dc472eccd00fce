//! Command-line types (clap derive). The flags shared by every command are
//! global, so they may stand before or after the subcommand.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "vera-rig",
    version,
    about = "Reduce a Shell Eco-marathon car's lab rigs into one parameter sheet with 95 % intervals, race it, and find what the model gets wrong"
)]
/// The command line: the shared flags and one subcommand.
pub struct Cli {
    #[command(flatten)]
    pub common: Common,
    #[command(subcommand)]
    pub command: Command,
}

impl Cli {
    /// The command line of this process, with the paths it leaves to their
    /// defaults resolved (issue 30 items 2 and 4): a bundled sheet from any
    /// directory ([`crate::io::bundled_fallback`]), and the figures of a
    /// team's sheet kept out of the project's tracked `reports/`.
    pub fn parse_resolved() -> Cli {
        use clap::{CommandFactory, FromArgMatches};
        let matches = Cli::command().get_matches();
        let mut cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
        let reports_given =
            matches.value_source("reports") == Some(clap::parser::ValueSource::CommandLine);
        cli.common.data = crate::io::bundled_fallback(&cli.common.data);
        if !reports_given && !matches!(cli.command, Command::Report) {
            if let Some(own) = team_reports(&cli.common) {
                // Said where something may be written (a dry run writes nothing).
                if !cli.common.dry_run {
                    eprintln!(
                    "note: reports/ holds the project's tracked figures of Vera; the figures and files of {} go to {} (--reports DIR puts them elsewhere)",
                    cli.common.data.display(),
                    own.display()
                );
                }
                cli.common.reports = own;
            }
        }
        cli
    }
}

/// Where a team's sheet's figures go when `--reports` is left to its default
/// and that default is the project's tracked `reports/`: `reports/<sheet>/`
/// (git-ignored). `None` when the default is not the project's or the sheet
/// is the bundled one.
fn team_reports(common: &Common) -> Option<PathBuf> {
    use crate::sheet::is_same_file;
    let project = crate::io::project_dir();
    let tracked = is_same_file(&common.reports, &project.join("reports"));
    let bundled_sheet = is_same_file(&common.data, &project.join("data/vera-data.json"));
    if !tracked || bundled_sheet {
        return None;
    }
    let stem = common.data.file_stem()?.to_string_lossy().to_string();
    Some(common.reports.join(stem))
}

#[derive(Debug, Clone, Args)]
/// Flags every command takes (global: before or after the subcommand).
pub struct Common {
    /// The parameter sheet.
    #[arg(long, global = true, default_value = "data/vera-data.json")]
    pub data: PathBuf,
    /// Print one JSON object on stdout and nothing else.
    #[arg(long, global = true)]
    pub json: bool,
    /// Compute and print; write nothing (no sheet update, no plots).
    #[arg(long, global = true)]
    pub dry_run: bool,
    /// Where rigs write their plots and `sheet` its tables.
    #[arg(long, global = true, default_value = "reports")]
    pub reports: PathBuf,
    /// Leave wall-clock timings out of texts (`report`: the tracked reports
    /// stay unchanged when nothing else changed). Not a flag.
    #[arg(skip)]
    pub no_timings: bool,
}

/// The track a race runs on when neither `--track` nor a strategy file names one.
pub const DEFAULT_TRACK: &str = "data/tracks/lausitz.csv";
/// The laps of a race when neither `--laps` nor a strategy file says.
pub const DEFAULT_LAPS: u32 = 7;

/// Race settings shared by `simulate` and later commands.
#[derive(Debug, Clone, Args)]
pub struct RaceArgs {
    /// Track file, or a bundled track's name [default: the --strategy-file's track, else
    /// data/tracks/lausitz.csv].
    #[arg(long)]
    pub track: Option<PathBuf>,
    /// Laps from a standing start, 1 to 1000 [default: the --strategy-file's laps, else 7].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=LAPS_MAX))]
    pub laps: Option<u32>,
    /// band (engine on below --on-kmh, off above --off-kmh), finish (no start within
    /// --finish-m of the finish) or corner (start only on straights).
    #[arg(long, value_enum, default_value_t = StrategyKind::Band)]
    pub strategy: StrategyKind,
    #[arg(long, default_value_t = 26.0, value_parser = parse_band_kmh)]
    pub on_kmh: f64,
    #[arg(long, default_value_t = 36.0, value_parser = parse_band_kmh)]
    pub off_kmh: f64,
    #[arg(long, default_value_t = 500.0, value_parser = parse_finish_m)]
    pub finish_m: f64,
    /// Integration step with the drive on, s; coasting steps are up to six times it and an electric car's driving steps up to four times it, both shorter over hills (events are located exactly; at 0.5 s, coasting at up to 3 s, km/L is within 1e-5 of the converged value).
    #[arg(long, default_value_t = 0.5, value_parser = parse_dt)]
    pub dt: f64,
    /// Race the plan in this file (what `optimize` wrote to <reports>/strategy.json: the grid
    /// winner or the DP's burn map, or one rule or schedule) instead of the strategy flags.
    #[arg(long)]
    pub strategy_file: Option<PathBuf>,
    /// An electric car's throttle while the band drives, % (the current limit is this share
    /// of motor_current_max; default the --strategy-file's, else 100); an engine car runs at
    /// full load only (100).
    #[arg(long, value_parser = parse_throttle_pct)]
    pub throttle: Option<f64>,
}

/// A throttle in %: above 0 and at most 100.
fn parse_throttle_pct(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("`{s}`: expected a percentage, e.g. 60"))?;
    if v.is_finite() && v > 0.0 && v <= 100.0 {
        Ok(v)
    } else {
        Err(format!(
            "{v}: expected a throttle above 0 and at most 100 %"
        ))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
/// How `optimize` searches.
pub enum OptimizeMethod {
    Grid,
    Dp,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
/// The strategy families of the race flags.
pub enum StrategyKind {
    Band,
    Finish,
    Corner,
}

#[derive(Debug, Subcommand)]
/// The commands (INTERFACE.md, "Commands").
pub enum Command {
    /// Centre of gravity by axle tilt: mass_total, cg_lf, cg_lr, cg_height.
    Cg {
        /// Scale readings (test,condition,front_left_kg,front_right_kg,rear_kg).
        #[arg(default_value = "data/cg.csv")]
        file: PathBuf,
        /// Rig description.
        #[arg(long, default_value = "rigs/cg.json")]
        rig: PathBuf,
    },
    /// Tyre rolling resistance by the rolling pendulum, from counted periods.
    Pendulum {
        /// Counted tests (test,start_deg,end_deg,periods,time_s).
        #[arg(default_value = "data/asphalt.csv")]
        file: PathBuf,
        /// Rig description.
        #[arg(long, default_value = "rigs/pendulum.json")]
        rig: PathBuf,
        /// Sheet key to write the result under (the exact-model value goes to KEY_exact).
        #[arg(long, default_value = "rolling_resistance")]
        key: String,
    },
    /// Wheel inertia by the falling mass, with the rig's friction moment.
    Inertia {
        /// Drops (mass_kg,drop_m,time_s, optional position_deg).
        #[arg(default_value = "data/inertia.csv")]
        file: PathBuf,
        /// Rig description.
        #[arg(long, default_value = "rigs/inertia.json")]
        rig: PathBuf,
    },
    /// Wheel bearing, aero and one-way clutch moments by spin-down (both report methods).
    Spindown {
        /// Speed traces (run,t_s,speed_kmh or omega_radps); default data/spindown-free.csv,
        /// or data/spindown-owc.csv with --with-owc.
        file: Option<PathBuf>,
        /// Rig description.
        #[arg(long, default_value = "rigs/spindown.json")]
        rig: PathBuf,
        /// The runs have the one-way clutch engaged: reduce the OWC moment.
        #[arg(long)]
        with_owc: bool,
        /// Free-wheel runs to difference against (default: the free result in the sheet).
        #[arg(long, requires = "with_owc")]
        free: Option<PathBuf>,
    },
    /// Whole-car coast-down: two-speed summary (Bosch) or traces fitted in integrated form.
    Coastdown {
        /// Summary (v_start_kmh,v_stop_kmh,time_s) or trace (run,t_s,speed_kmh|speed_mps, optional direction).
        #[arg(default_value = "data/coastdown.csv")]
        file: PathBuf,
        /// Candidate effects to try, comma-separated (default: all that apply to the data).
        #[arg(long, value_delimiter = ',')]
        effects: Option<Vec<String>>,
    },
    /// Simulate a race with the sheet's car: km/L, mean speed and where the energy goes.
    Simulate {
        #[command(flatten)]
        race: RaceArgs,
        /// Write the run log (t_s,distance_m,speed_kmh,engine,lap,fuel_ml) here: a row every 0.5 s and at each engine switch, each integrated to its instant.
        #[arg(long)]
        log: Option<PathBuf>,
        /// Sample the run log at this rate instead (1 = a 1 Hz logger), Hz.
        #[arg(long)]
        log_hz: Option<f64>,
        /// Write the report's five figures into this directory.
        #[arg(long)]
        plots: Option<PathBuf>,
    },
    /// Search strategies: a parallel grid over on/off speeds and finish-line distances.
    Optimize {
        /// grid (a parallel sweep of band and finish strategies) or dp (optimal on/off control).
        #[arg(long, value_enum, default_value_t = OptimizeMethod::Grid)]
        method: OptimizeMethod,
        /// Track file.
        #[arg(long, default_value = "data/tracks/lausitz.csv")]
        track: PathBuf,
        /// Laps from a standing start (1 to 1000).
        #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..=LAPS_MAX))]
        laps: u32,
        /// Safety margin on the 30 km/h mean speed, km/h.
        #[arg(long, default_value_t = 0.3, value_parser = parse_margin_kmh)]
        margin_kmh: f64,
        /// Grid step, km/h (0.05 to 5).
        #[arg(long, default_value_t = 0.5, value_parser = parse_step_kmh)]
        step_kmh: f64,
        /// A plan to race beside what the search finds (compare and robustness), e.g. the
        /// strategy.json of an earlier run.
        #[arg(long)]
        strategy_file: Option<PathBuf>,
        /// With dp: every burn lasts at least this far, m (0: one 25 m station; a driver
        /// needs longer burns).
        #[arg(long, default_value_t = 0.0, value_parser = parse_min_burn_m)]
        min_burn_m: f64,
        /// With dp: the same burn positions on every lap after the first (a schedule a driver
        /// can learn); the first lap is the launch from rest.
        #[arg(long)]
        lap_invariant: bool,
        /// An electric car's throttle while it drives, % (pulse and glide at this throttle;
        /// an engine car runs at full load only).
        #[arg(long, default_value_t = 100.0, value_parser = parse_throttle_pct)]
        throttle: f64,
    },
    /// Propagate the sheet's intervals through the simulator (Monte Carlo): km/L with its interval.
    Uncertainty {
        #[command(flatten)]
        race: RaceArgs,
        /// Monte Carlo draws (1 to 100000).
        #[arg(long, default_value_t = 1000, value_parser = parse_draws)]
        draws: usize,
        /// Seed of the draws.
        #[arg(long, default_value_t = 2010)]
        seed: u64,
    },
    /// The km/L change of a design change against the current sheet, with its interval.
    Whatif {
        #[command(flatten)]
        race: RaceArgs,
        /// KEY=VALUE: a sheet value to change (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// An extension to add, as JSON (e.g. '{"effect": "constant-drag", "value": 0.5}').
        #[arg(long)]
        extension: Vec<String>,
        /// Paired Monte Carlo draws (1 to 100000).
        #[arg(long, default_value_t = 200, value_parser = parse_draws)]
        draws: usize,
        #[arg(long, default_value_t = 2010)]
        seed: u64,
    },
    /// Fit the engine's one calibrated constant to the report's strategy-0 table.
    Calibrate {
        /// Track (with --log, the one a GPS log is matched onto: built by `vera-rig track` from GPS).
        #[arg(long, default_value = "data/tracks/lausitz.csv")]
        track: PathBuf,
        /// Fit to this run log's own fuel (`fuel_ml`) instead of the report's strategy table;
        /// an odometer log or a GPS export (GPX, or CSV t_s,lat_deg,lon_deg,…).
        #[arg(long)]
        log: Option<PathBuf>,
        /// The run's weighed fuel in total, mL (instead of the log's `fuel_ml`).
        #[arg(long, requires = "log")]
        fuel_ml: Option<f64>,
        /// The columns of a log without a header, in order (`-` skips one), e.g.
        /// t_s,distance_m,speed_kmh,engine,-,fuel_ml
        #[arg(long, requires = "log")]
        columns: Option<String>,
    },
    /// Diagnose a measured run: where the simulation disagrees, the effect that explains it, the gain.
    Diagnose {
        /// Run log (t_s,distance_m,speed_kmh,engine, optional lap, fuel_ml), or a GPS export
        /// (GPX, or CSV t_s,lat_deg,lon_deg, optional speed_kmh, engine, fuel_ml).
        #[arg(default_value = "data/runs/lausitz-synthetic.csv")]
        file: PathBuf,
        /// The track the run was driven on (for a GPS export, one built from GPS by `vera-rig track`).
        #[arg(long, default_value = "data/tracks/lausitz.csv")]
        track: PathBuf,
        /// Write the named effects into the sheet's `extensions`.
        #[arg(long)]
        apply: bool,
        /// The columns of a log without a header, in order (`-` skips one), e.g.
        /// t_s,distance_m,speed_kmh,engine,-,fuel_ml
        #[arg(long)]
        columns: Option<String>,
    },
    /// Write the parameter sheet as reports/vera-data.md and reports/vera-data.csv.
    Sheet {
        #[command(subcommand)]
        action: Option<SheetAction>,
    },
    /// Write SYNTHETIC example files for a car that has measured nothing yet: every rig's
    /// data and rig file, a logged run, a GPS walk of a lap, and truth.json (what the rigs
    /// should find). Refuses to replace a file.
    Example {
        /// The directory to write them into (created).
        dir: PathBuf,
        /// Seed of the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Start a sheet for a new car at --data: every key the simulator needs, each assumed
    /// with a plausible range and a note saying what to measure (refuses an existing sheet).
    Init {
        /// `vera` (the bundled Vera sheet as a starting point), `template` (the default: an
        /// engine car) or `electric` (a battery-electric car's template).
        #[arg(long)]
        from: Option<String>,
    },
    /// A track file from a centre line (x_m,y_m[,altitude_m]) or a GPS lap (CSV lat_deg,lon_deg
    /// or GPX): the lap closed, resampled, smoothed, the signed curve radius from the heading.
    Track {
        /// The centre line or GPS trace.
        file: PathBuf,
        /// Where to write the track file [default: data/tracks/<FILE's name>.csv].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Smoothing length, m: a wave this long is halved (GPS noise needs 30–60 m).
        #[arg(long, default_value_t = 40.0)]
        smooth: f64,
        /// Row spacing of the track file, m.
        #[arg(long, default_value_t = 5.0)]
        step: f64,
        /// A radius above this is written as straight (0), m.
        #[arg(long, default_value_t = 1000.0)]
        straight_m: f64,
        /// A surveyed altitude profile (distance_m,altitude_m) to use instead of the trace's.
        #[arg(long)]
        altitude: Option<PathBuf>,
        /// A line for the file's header: where the trace came from, what it lacks.
        #[arg(long)]
        note: Option<String>,
        /// The columns of a CSV trace without a header, in order (`-` skips one), e.g. a
        /// logger's export: time_iso,lat_deg,lon_deg,speed_kmh,-,… (only lat_deg, lon_deg and
        /// altitude_m are read).
        #[arg(long)]
        columns: Option<String>,
    },
    /// The field road-load test on logs with measured drive power (a power meter's ride, an
    /// electric car's battery power): rolling resistance and drag area, the drive efficiency
    /// where the logs coast, configurations compared.
    Roadload(RoadloadArgs),
    /// Whether the sheet describes a car the simulator can race: every key in its unit and
    /// range, l_f + l_r = wheelbase, the engine's torque positive from the clutch up.
    Check,
    /// The main job: every bundled rig reduced, plots, the sheet with the results, in reports/.
    /// Leaves the sheet file itself unchanged.
    Report,
}

/// What `sheet` does besides writing its tables.
#[derive(Debug, Subcommand)]
pub enum SheetAction {
    /// Set values no rig measures (e.g. track_width, wheel_radius) by hand, through the
    /// sheet's lock: the key's unit and hard range checked, `measured` by hand with --note
    /// (or `assumed` with --assumed). `resistance_source=components|coastdown` and
    /// `powertrain=engine|electric|none` set the sheet's switches.
    Set(SheetSetArgs),
}

/// `sheet set`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct SheetSetArgs {
    /// KEY=VALUE, the value in the key's unit (several may be given).
    #[arg(required = true, value_name = "KEY=VALUE")]
    pub assignments: Vec<String>,
    /// The value's 95 % interval, LO,HI (one KEY=VALUE only).
    #[arg(long, value_name = "LO,HI", allow_hyphen_values = true)]
    pub ci95: Option<String>,
    /// The unit the value is in; it must be the key's (convert the value, do not relabel it).
    #[arg(long)]
    pub unit: Option<String>,
    /// How the value was measured (or, with --assumed, why it is assumed): kept in its source.
    #[arg(long)]
    pub note: Option<String>,
    /// The value is chosen, not measured: its source is `assumed`.
    #[arg(long)]
    pub assumed: bool,
}

/// `roadload`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct RoadloadArgs {
    /// Logs with measured drive power: CSV (a header of contract names, or --columns), Garmin
    /// TCX, GoldenCheetah JSON, GPX with a power extension.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// One drag area per file, per lap (lap-button segment, interval) or, as a placebo, the
    /// odd laps against the even ones; differences against the first.
    #[arg(long, value_enum)]
    pub by: Option<Grouping>,
    /// Names of the configurations, in order (with --by).
    #[arg(long, value_delimiter = ',', requires = "by")]
    pub labels: Option<Vec<String>>,
    /// The columns of a CSV without a header, in order (`-` skips one), e.g.
    /// time_iso,lat_deg,lon_deg,speed_kmh,-,throttle_pct,current_ma,voltage_v,power_w,energy_wh,distance_km,clock_ms
    #[arg(long)]
    pub columns: Option<String>,
    /// The vehicle's laden mass, kg (assumed ±2 %; default: the sheet's mass_total).
    #[arg(long, value_parser = parse_mass_kg)]
    pub mass_kg: Option<f64>,
    /// Rotating parts as mass (Σ J/r²), kg; default: the sheet's wheels, or 0 with --mass-kg.
    #[arg(long, value_parser = parse_rotating_kg)]
    pub rotating_kg: Option<f64>,
    /// Air density, kg/m³ (assumed ±2 %; default: the sheet's air_density).
    #[arg(long, value_parser = parse_air_density)]
    pub air_density: Option<f64>,
    /// Power-to-wheel efficiency when the logs cannot fit it (assumed ±2 %; default: the
    /// sheet's transmission_efficiency).
    #[arg(long, value_parser = parse_efficiency)]
    pub drive_efficiency: Option<f64>,
    /// Rolling resistance held when the runs cannot separate it from drag (assumed ±25 %;
    /// default: the sheet's rolling_resistance).
    #[arg(long, value_parser = parse_rolling)]
    pub rolling_resistance: Option<f64>,
    /// logged: the log's altitude enters the balance; flat: the road is level (a velodrome).
    #[arg(long, value_enum, default_value_t = AltitudeUse::Logged)]
    pub altitude: AltitudeUse,
    /// The longest arc integrated from one start speed, s.
    #[arg(long, default_value_t = 60.0, value_parser = parse_arc_s)]
    pub arc_s: f64,
}

/// How `roadload --by` groups the arcs into configurations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Grouping {
    File,
    Lap,
    Parity,
}

/// Whether a log's altitude enters the road-load balance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AltitudeUse {
    Logged,
    Flat,
}

fn parse_mass_kg(s: &str) -> Result<f64, String> {
    bounded(s, 1.0, 5000.0, "kg")
}

fn parse_rotating_kg(s: &str) -> Result<f64, String> {
    bounded(s, 0.0, 500.0, "kg")
}

fn parse_air_density(s: &str) -> Result<f64, String> {
    bounded(s, 0.5, 1.5, "kg/m³")
}

fn parse_efficiency(s: &str) -> Result<f64, String> {
    bounded(s, 0.3, 1.0, "an efficiency")
}

fn parse_rolling(s: &str) -> Result<f64, String> {
    bounded(s, 0.0, 0.05, "a rolling resistance coefficient")
}

fn parse_arc_s(s: &str) -> Result<f64, String> {
    bounded(s, 10.0, 3600.0, "s")
}

use crate::ranges::caps;

const LAPS_MAX: i64 = caps::LAPS as i64;

fn parse_min_burn_m(s: &str) -> Result<f64, String> {
    bounded(s, 0.0, 2000.0, "m: the shortest burn the DP may schedule")
}

/// A number inside [lo, hi], or a message that gives the range and why.
fn bounded(s: &str, lo: f64, hi: f64, why: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && lo <= v && v <= hi {
        Ok(v)
    } else {
        Err(format!("`{s}`: expected between {lo} and {hi} ({why})"))
    }
}

fn parse_dt(s: &str) -> Result<f64, String> {
    bounded(
        s,
        caps::DT_MIN_S,
        5.0,
        "s; below 1 ms a race takes hours, and 0.5 s is converged to 2e-6 in km/L",
    )
}

fn parse_step_kmh(s: &str) -> Result<f64, String> {
    bounded(
        s,
        caps::STEP_KMH_MIN,
        10.0,
        "km/h; a finer grid multiplies the races by the square and cannot be told from 0.05",
    )
}

fn parse_draws(s: &str) -> Result<usize, String> {
    let v = bounded(
        s,
        1.0,
        caps::DRAWS as f64,
        "draws; 100000 already take minutes",
    )?;
    if v.fract() != 0.0 {
        return Err(format!("`{s}`: expected a whole number of draws"));
    }
    Ok(v as usize)
}

fn parse_band_kmh(s: &str) -> Result<f64, String> {
    bounded(s, 0.0, crate::ranges::SPEED_KMH.hi, "km/h")
}

fn parse_finish_m(s: &str) -> Result<f64, String> {
    bounded(s, 0.0, caps::TRACK_LENGTH_M, "m, within a lap")
}

fn parse_margin_kmh(s: &str) -> Result<f64, String> {
    bounded(s, 0.0, 30.0, "km/h above the 30 km/h rule")
}

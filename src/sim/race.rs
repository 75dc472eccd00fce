//! The stepping loop: a race from a standing start over N laps under a
//! driving strategy, with an energy ledger beside every power.
//!
//! State: distance, speed and the running energies, advanced together by RK4
//! (fixed step, shorter while the clutch takes up); strategy events (engine on
//! at the on speed, off at the off speed, the finish line) are located inside
//! the step by Illinois regula falsi, the step redone up to the event, so
//! results converge with the step. The history is sampled at fixed instants
//! (each sample integrated to its instant), at every switch and at the finish. The engine work equals the sum of the
//! losses plus the final kinetic and the potential energy: the rear wheel's
//! 3 % slip makes its speed jump when the engine engages or lets go; that
//! jump of rotational energy is booked to `slip`.

use super::electric::{Electric, ElectricState};
use super::engine::{drive, Engine};
use super::ledger::Ledger;
pub use super::ledger::LOSS_NAMES;
use super::track::{Region, Track, TrackPoint};
use super::vehicle::{Forces, Lean, Vehicle};
use serde::Serialize;

/// A driving strategy (report D.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Strategy {
    /// Strategy 0: engine on below `on_kmh`, off above `off_kmh`.
    Band { on_kmh: f64, off_kmh: f64 },
    /// Strategy 1: as `band`, but no new start within `finish_m` of the finish.
    Finish {
        on_kmh: f64,
        off_kmh: f64,
        finish_m: f64,
    },
    /// Strategy 2: as `band`, but the engine starts only on a straight (after a corner).
    Corner { on_kmh: f64, off_kmh: f64 },
}

impl Strategy {
    /// The on and off speeds, km/h.
    pub fn band(&self) -> (f64, f64) {
        match *self {
            Strategy::Band { on_kmh, off_kmh } | Strategy::Corner { on_kmh, off_kmh } => {
                (on_kmh, off_kmh)
            }
            Strategy::Finish {
                on_kmh, off_kmh, ..
            } => (on_kmh, off_kmh),
        }
    }

    /// Both speeds positive with off above on, and the finish distance not negative.
    pub fn validate(&self) -> Result<(), String> {
        let (on, off) = self.band();
        if !(on.is_finite() && off.is_finite() && on > 0.0 && off > on) {
            return Err(format!(
                "the strategy's off speed ({off} km/h) must be above its on speed ({on} km/h), both positive"
            ));
        }
        if let Strategy::Finish { finish_m, .. } = self {
            if !(finish_m.is_finite() && *finish_m >= 0.0) {
                return Err(format!(
                    "--finish-m {finish_m}: expected a distance of at least 0 m"
                ));
            }
        }
        Ok(())
    }

    /// The same strategy with its on and off speeds moved by `d_on`, `d_off` km/h.
    pub fn with_band_shift(&self, d_on: f64, d_off: f64) -> Strategy {
        match *self {
            Strategy::Band { on_kmh, off_kmh } => Strategy::Band {
                on_kmh: on_kmh + d_on,
                off_kmh: off_kmh + d_off,
            },
            Strategy::Corner { on_kmh, off_kmh } => Strategy::Corner {
                on_kmh: on_kmh + d_on,
                off_kmh: off_kmh + d_off,
            },
            Strategy::Finish {
                on_kmh,
                off_kmh,
                finish_m,
            } => Strategy::Finish {
                on_kmh: on_kmh + d_on,
                off_kmh: off_kmh + d_off,
                finish_m,
            },
        }
    }

    pub(super) fn may_start(&self, remaining_m: f64, radius_m: f64) -> bool {
        match *self {
            Strategy::Band { .. } => true,
            Strategy::Finish { finish_m, .. } => remaining_m > finish_m,
            Strategy::Corner { .. } => radius_m == 0.0,
        }
    }
}

/// What the driver follows: a rule (band, finish, corner) or a burn map (the
/// engine on exactly over race-distance intervals [from, to), the DP's answer).
/// Serialised as the rule itself, or `{"kind": "schedule", "on_intervals": …}`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(untagged)]
pub enum Plan {
    Rule(Strategy),
    Schedule(Schedule),
}

/// A burn map: engine-on intervals of race distance, m.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Schedule {
    /// Always "schedule".
    pub kind: String,
    pub on_intervals: Vec<(f64, f64)>,
    /// An electric car's throttle over each interval, % (absent: the car's
    /// own throttle over all of them; an engine car has none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throttle_pct: Option<Vec<f64>>,
}

impl Plan {
    /// The burn map `on_intervals` as a plan.
    pub fn schedule(on_intervals: Vec<(f64, f64)>) -> Plan {
        Plan::Schedule(Schedule {
            kind: "schedule".into(),
            on_intervals,
            throttle_pct: None,
        })
    }

    /// A rule's speeds valid; a schedule's intervals finite, ordered and not overlapping.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            Plan::Rule(s) => s.validate(),
            Plan::Schedule(sch) => {
                if sch.kind != "schedule" {
                    return Err(format!("kind `{}`: expected `schedule`", sch.kind));
                }
                if let Some(u) = &sch.throttle_pct {
                    if u.len() != sch.on_intervals.len() {
                        return Err(format!(
                            "throttle_pct has {} values for {} on intervals: expected one per interval",
                            u.len(),
                            sch.on_intervals.len()
                        ));
                    }
                    if let Some(bad) = u
                        .iter()
                        .find(|x| !(x.is_finite() && **x > 0.0 && **x <= 100.0))
                    {
                        return Err(format!(
                            "throttle_pct {bad}: expected a throttle above 0 and at most 100 %"
                        ));
                    }
                }
                // The plan's fault, not the sheet's: a car at rest moves only in a burn.
                match sch.on_intervals.first() {
                    None => {
                        return Err(
                            "the schedule has no burns (on_intervals is empty): the car would never leave the start".into(),
                        )
                    }
                    Some(&(a, _)) if a.is_finite() && a > 0.0 => {
                        return Err(format!(
                            "the first burn starts at {a} m: the car stands at 0 m until a burn starts there (expected the first interval from 0)"
                        ))
                    }
                    _ => {}
                }
                let mut last = f64::NEG_INFINITY;
                for &(a, b) in &sch.on_intervals {
                    if !(a.is_finite() && b.is_finite() && a >= last && b > a) {
                        return Err(format!(
                            "on interval [{a}, {b}) m: expected increasing, non-overlapping intervals of race distance"
                        ));
                    }
                    last = b;
                }
                Ok(())
            }
        }
    }
}

impl Car {
    /// Race `plan`: its rule, or its burn map.
    pub fn race_plan(&self, track: &Track, plan: &Plan, opts: &RaceOptions) -> RaceResult {
        match plan {
            Plan::Rule(s) => self.race(track, s, opts),
            Plan::Schedule(sch) => match &sch.throttle_pct {
                Some(u) => {
                    let fractions: Vec<f64> = u.iter().map(|x| x / 100.0).collect();
                    self.race_schedule_at(track, &sch.on_intervals, &fractions, opts)
                }
                None => self.race_schedule(track, &sch.on_intervals, opts),
            },
        }
    }
}

#[derive(Debug, Clone, Copy)]
/// How a race is run.
pub struct RaceOptions {
    pub laps: u32,
    /// Nominal step with the drive on, s.
    pub dt_s: f64,
    /// The step with the drive off (the car coasting), as a multiple of
    /// `dt_s`, shorter over hills (`coast_grade_change`); a coasting step
    /// also ends on the next track row it would cross. Default 6 (3 s
    /// coasting at the 0.5 s step), chosen with `coast_grade_change` by the
    /// grid study on Lausitz and Nogaro (`examples/convergence.rs --grid
    /// [--track nogaro] --coast F --grade-change X`, held by
    /// `tests/it/convergence.rs`): every default-grid strategy within p99
    /// 0.0009 % (Lausitz) and 0.0053 % (Nogaro) of the converged km/L, max
    /// 0.0037 % and 0.0074 %, no knife edge, no flip. At 4 s Lausitz has 6
    /// knife edges (the rule allows 3). The ledger closes to round-off at any
    /// step (v² is integrated: [`StepFrame::squared`]). The car coasts 93 %
    /// of a race.
    pub coast_step_factor: f64,
    /// The most the grade (dz/ds) may change over a coasting step: on a
    /// track segment whose altitude cubic bends by |d²z/ds²| ≤ k the step is
    /// at most `coast_grade_change / (k·v)` (never under `dt_s`), so that it
    /// is long where the road is smooth and short over hills. Default 0.005,
    /// by the grid study at 3 s coasting on Nogaro (it never binds on
    /// Lausitz): p99 0.0031, 0.0028, 0.0034, 0.0053, 0.0077, 0.16 % at 0.001,
    /// 0.002, 0.003, 0.005, 0.008, 0.012 (0.31 % and 4 flips without it); the
    /// largest with a p99 not above that of a fixed 2 s step (0.0063 %).
    pub coast_grade_change: f64,
    /// The clutch's take-up (its slip time after a start, the torque
    /// ramping up) in this many equal steps, none longer than `dt_s`.
    /// Default 5, by the grid study (`examples/convergence.rs --grid --coast 4
    /// --take-up N`, both tracks): the p99 on Nogaro 0.0060, 0.0061, 0.0063,
    /// 0.0068, 0.0079, 0.0184, 0.1177 % at 10, 6, 5, 4, 3, 2, 1 steps, on
    /// Lausitz 0.0005, 0.0004, 0.0009, 0.0020, 0.0055, 0.0200, 0.1315 %. The
    /// take-up's fuel rate P/η(load) has a pole near the ramp's start (load
    /// −0.29), so its error, a bias per start, grows fast below 5; 3 would
    /// meet the p99 too, with ten times Lausitz's error, for 5 % of the time.
    pub take_up_steps: u32,
    /// An electric car's step with the drive on, as a multiple of `dt_s`,
    /// shortened over hills and cut at track rows as a coasting step is
    /// (its drive is smooth: no clutch to take up, the current limit
    /// applies at once); under 1 m/s (a standing start) `dt_s`. Default 4
    /// (2 s), by the grid study of the electric template on Lausitz and
    /// Nogaro at throttles 1, 0.6 and 0.35 (`examples/convergence.rs --grid
    /// --car electric --throttle U [--track nogaro] --coast 6 --drive F`,
    /// held by `tests/it/convergence.rs` at throttle 1): the worst p99 over
    /// the six 0.0049, 0.0048, 0.0050, 0.0083, 0.0172 % at 0.5, 1.5, 2, 3,
    /// 4 s, the worst max 0.011, 0.011, 0.012, 0.025, 0.81 % (4 s: one
    /// strategy over 0.1 %, one flip). Up to 2 s the step adds nothing to
    /// the coasting's error; 3 s also meets the targets, at half the
    /// margin, and is no faster (the bench race 4.40 M instructions against
    /// 2 s's 4.35 M; 0.5 s 5.76 M).
    pub electric_drive_step_factor: f64,
    /// Keep a history (plots, logs): a sample at every `sample_s` instant,
    /// at every engine switch and at the finish.
    pub history: bool,
    /// The history's fixed interval, s (its samples are read off the
    /// continuous extension of the step that holds each instant).
    pub sample_s: f64,
    /// The driver switches this long after the moment the strategy says, s.
    pub reaction_s: f64,
    /// The driver's speed reading is this much high, km/h (negative: low).
    pub speed_bias_kmh: f64,
    /// An electric car's throttle while driving, 0–1; `None`: the car's own
    /// (an engine car ignores it: the commands refuse any other than 1 for one).
    pub throttle: Option<f64>,
}

impl Default for RaceOptions {
    fn default() -> Self {
        RaceOptions {
            laps: 7,
            dt_s: 0.5,
            coast_step_factor: 6.0,
            coast_grade_change: 0.005,
            take_up_steps: 5,
            electric_drive_step_factor: 4.0,
            history: false,
            sample_s: 0.5,
            reaction_s: 0.0,
            speed_bias_kmh: 0.0,
            throttle: None,
        }
    }
}

/// The energy ledger of a race, J.
#[derive(Debug, Clone, Serialize)]
pub struct Energy {
    pub engine_j: f64,
    /// Drawn from an electric car's battery, J (absent for an engine car).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub battery_j: Option<f64>,
    pub losses: indexmap::IndexMap<String, f64>,
    pub kinetic_final_j: f64,
    pub potential_j: f64,
    /// (engine + battery) − Σ losses − kinetic − potential, relative to the input.
    pub closure_error: f64,
}

/// One sample of the history: at a fixed instant, at an engine switch
/// (`engine` the state after it) or at the finish.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    pub t_s: f64,
    pub distance_m: f64,
    pub speed_kmh: f64,
    pub engine: bool,
    pub lap: u32,
    pub fuel_ml: f64,
    pub fuel_rate_ml_s: f64,
    pub roll_moment_nm: [f64; 3],
    pub bearing_moment_nm: [f64; 3],
    pub owc_moment_nm: f64,
    pub wheel_aero_moment_nm: [f64; 3],
    pub shell_aero_n: f64,
    /// An electric car's throttle, % (0 while free-wheeling; 0 for an engine car).
    pub throttle_pct: f64,
    /// Power drawn from an electric car's battery, W.
    pub power_w: f64,
    /// Energy drawn from an electric car's battery so far, Wh.
    pub energy_wh: f64,
}

#[derive(Debug, Clone, Serialize)]
/// A race's result (INTERFACE.md, `simulate --json`).
pub struct RaceResult {
    /// km/L; NaN (null in JSON) for an electric car.
    pub km_per_l: f64,
    /// Fuel burnt, L; NaN (null in JSON) for an electric car.
    pub fuel_l: f64,
    /// An electric car's energy drawn from the battery, Wh (absent for an engine car).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_wh: Option<f64>,
    /// An electric car's km/kWh (absent for an engine car).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<f64>,
    /// km/L with the finish matched to the start: the fuel's worth of the
    /// kinetic energy carried over the line (at the race's mean fuel per
    /// joule at the wheels) taken off; null for an electric car.
    pub km_per_l_matched: f64,
    /// The same for an electric car's km/kWh.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh_matched: Option<f64>,
    pub mean_speed_kmh: f64,
    pub time_s: f64,
    pub distance_m: f64,
    pub engine_starts: u32,
    pub engine_on_s: f64,
    pub final_speed_kmh: f64,
    pub max_speed_kmh: f64,
    /// Mean speed at least `min_mean_kmh` and the race finished.
    pub valid: bool,
    /// Why not, when not.
    pub invalid: Option<String>,
    /// The rule the race was judged by: the least mean speed, km/h (the track's).
    pub min_mean_kmh: f64,
    pub energy: Energy,
    #[serde(skip)]
    pub history: Vec<Sample>,
}

impl RaceResult {
    /// Whether the race covered its `laps` laps of `track` (a stall or the
    /// time limit ends it short).
    pub fn finished(&self, track: &Track, laps: u32) -> bool {
        self.distance_m >= laps as f64 * track.lap_m - 1.0
    }

    /// An upper bound of how long `laps` laps of `track` can last, s: at the
    /// rules' least mean speed, at least 20 km/h (what the work and log caps count).
    pub fn time_bound_s(track: &Track, laps: u32) -> f64 {
        laps as f64 * track.lap_m / (track.min_mean_kmh.max(20.0) / crate::units::KMH_PER_MPS)
    }

    /// The economy the car is judged by: km/kWh for an electric car, km/L
    /// for an engine car.
    pub fn economy(&self) -> f64 {
        self.km_per_kwh.unwrap_or(self.km_per_l)
    }

    /// The economy with the finish matched to the start (`km_per_kwh_matched`
    /// or `km_per_l_matched`): what the race spent less the kinetic energy
    /// it carries over the line, so a race that ends mid-pulse does not jump.
    pub fn economy_matched(&self) -> f64 {
        self.km_per_kwh_matched.unwrap_or(self.km_per_l_matched)
    }

    /// The unit of [`RaceResult::economy`].
    pub fn economy_unit(&self) -> &'static str {
        economy_unit(self.km_per_kwh.is_some())
    }
}

/// "km/kWh" for an electric car, "km/L" for an engine car.
pub fn economy_unit(electric: bool) -> &'static str {
    if electric {
        "km/kWh"
    } else {
        "km/L"
    }
}

/// The car: vehicle and what drives it.
#[derive(Debug, Clone, Serialize)]
pub struct Car {
    pub vehicle: Vehicle,
    pub powertrain: Powertrain,
}

/// What drives the car (the sheet's `"powertrain"`).
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Powertrain {
    /// Vera's on/off engine, its centrifugal clutch and fuel.
    Engine(Engine),
    /// A battery, a controller and a motor ([`super::electric`]).
    Electric(Electric),
}

impl Car {
    /// The engine of an engine car.
    pub fn engine(&self) -> Option<&Engine> {
        match &self.powertrain {
            Powertrain::Engine(e) => Some(e),
            Powertrain::Electric(_) => None,
        }
    }

    /// The engine of an engine car, to change.
    pub fn engine_mut(&mut self) -> Option<&mut Engine> {
        match &mut self.powertrain {
            Powertrain::Engine(e) => Some(e),
            Powertrain::Electric(_) => None,
        }
    }

    /// The electric drive of an electric car.
    pub fn electric(&self) -> Option<&Electric> {
        match &self.powertrain {
            Powertrain::Electric(e) => Some(e),
            Powertrain::Engine(_) => None,
        }
    }

    /// The fuel of one engine start, L (0 for an electric car).
    pub fn start_fuel_l(&self) -> f64 {
        self.engine().map_or(0.0, |e| e.start_fuel_l)
    }

    /// How long the drive takes up after a start, s: the clutch's slip time
    /// (0 for an electric car, whose current limit applies at once).
    pub fn take_up_s(&self) -> f64 {
        self.engine().map_or(0.0, |e| e.clutch_slip_time_s)
    }

    /// An electric car at another throttle than its own, to race at `throttle`.
    pub(super) fn at_throttle(&self, throttle: Option<f64>) -> Option<Car> {
        let throttle = throttle?;
        match &self.powertrain {
            Powertrain::Electric(e) if e.throttle != throttle => {
                let mut c = self.clone();
                if let Powertrain::Electric(e) = &mut c.powertrain {
                    e.throttle = throttle;
                }
                Some(c)
            }
            _ => None,
        }
    }

    /// Drive an electric car's motor at `current_a` in place of its throttle
    /// law ([`Electric::current_command_a`]); nothing for an engine car.
    pub fn command_current(&mut self, current_a: f64) {
        if let Powertrain::Electric(e) = &mut self.powertrain {
            e.current_command_a = Some(current_a);
        }
    }

    /// The car with the electric drive's throttle at `throttle` (0–1); an
    /// engine car runs at full load only, so any other throttle is refused.
    pub fn with_throttle(mut self, throttle: f64) -> Result<Car, String> {
        if !(throttle.is_finite() && throttle > 0.0 && throttle <= 1.0) {
            return Err(format!(
                "--throttle {}: expected a percentage above 0 and at most 100",
                throttle * 100.0
            ));
        }
        match &mut self.powertrain {
            Powertrain::Electric(e) => e.throttle = throttle,
            Powertrain::Engine(_) if throttle != 1.0 => {
                return Err(format!(
                    "--throttle {}: the sheet's car has an on/off engine, which runs at full load; a throttle is for an electric car (`\"powertrain\": \"electric\"`)",
                    throttle * 100.0
                ))
            }
            Powertrain::Engine(_) => {}
        }
        Ok(self)
    }
}

/// The model's rates at one instant: dv/dt and every channel of the ledger.
pub(super) struct Deriv {
    pub dv: f64,
    pub rates: Ledger,
    /// The drive force per unit efficiency, N, and the track point the rates
    /// were taken at (the diagnosis's `instant` reads them; the race loop's
    /// inlined RK4 drops them). Not the whole [`Drive`]: a copy of it was a
    /// `memcpy` per evaluation (4 % of a race's instructions).
    pub drive_per_eta_n: f64,
    pub point: TrackPoint,
}

/// A coasting electric car's drive ([`Car::coasting_drive`]): what of
/// [`Drive`] is not zero at no current. Four numbers, not the whole drive,
/// so that a race step's stages build it in place (a copy of the whole
/// drive per stage was a `memcpy`).
#[derive(Debug, Clone, Copy)]
pub(super) struct IdleDraw {
    /// The efficiency the drive sees ([`Drive::eta`]).
    pub eta: f64,
    /// The pack's chemical power, its loss and the idle draw, W ([`ElectricState`]).
    pub battery_w: f64,
    pub battery_loss_w: f64,
    pub idle_w: f64,
}

impl IdleDraw {
    /// The drive it stands for: every other channel nil.
    #[inline(always)]
    fn drive(&self) -> Drive {
        Drive {
            eta: self.eta,
            electric: ElectricState {
                battery_w: self.battery_w,
                battery_loss_w: self.battery_loss_w,
                idle_w: self.idle_w,
                ..ElectricState::default()
            },
            ..Drive::default()
        }
    }
}

/// What the drive delivers at one instant (all zero with an engine off;
/// an electric car's idle draw at all times).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Drive {
    /// Torque at the rear wheel after the transmission, N m.
    pub wheel_torque_nm: f64,
    /// Fuel volume rate, L/s.
    pub fuel_rate_l_s: f64,
    /// The drive torque at the contact per unit transmission efficiency, N.
    pub drive_per_eta_n: f64,
    /// Brake power, the clutch's loss and the clutch's output, W.
    pub engine_w: f64,
    pub clutch_loss_w: f64,
    pub clutch_out_w: f64,
    /// The efficiency the drive sees (an extension's or the sheet's).
    pub eta: f64,
    /// An electric car's pack, controller and motor (zero for an engine car).
    pub electric: ElectricState,
}

impl Drive {
    /// What the drive spends per second: fuel, L/s, or an electric car's
    /// battery energy, kWh/s (the optimizer's and the diagnosis's "fuel").
    pub(crate) fn spend_rate(&self) -> f64 {
        self.fuel_rate_l_s + self.electric.battery_w / crate::units::J_PER_KWH
    }
}

impl Car {
    /// The drive's shaft speed at road speed `v` while driving, rad/s: the
    /// rear wheel's ω = v/(R·(1 − s_rear)) times the gear ratio.
    pub(crate) fn motor_radps(&self, v: f64) -> f64 {
        let veh = &self.vehicle;
        v / (veh.wheel_radius_m * (1.0 - veh.slip_rear)) * veh.gear_ratio
    }

    /// The engine, clutch and transmission at speed `v` (m/s), `since_on`
    /// seconds after the start: T_wheel = T_engine·i·η, fuel = P/(η_e·LHV·ρ).
    /// An electric car: T_wheel = T_shaft·i·η with the motor at the rear
    /// wheel's speed × gear ([`Electric::state`]).
    #[inline(always)]
    pub(crate) fn drive_at(&self, v: f64, on: bool, since_on: f64) -> Drive {
        // An engine car coasting: no drive, built in place (the race's
        // commonest case; the full drive is a call that returns a copy).
        if !on && matches!(self.powertrain, Powertrain::Engine(_)) {
            return Drive::default();
        }
        self.drive_when_driven(v, on, since_on)
    }

    /// The drive of a coasting electric car, the same at every speed: no
    /// current, so no torque, no friction (the freewheel lets go) and no
    /// shaft power, only the idle draw through the pack ([`Electric::state`]
    /// at i = 0). A race step takes it once for its four stages. None for
    /// an engine car (whose coasting drive is nothing) or a negative
    /// friction torque (then the friction would act at i = 0).
    pub(super) fn coasting_drive(&self) -> Option<IdleDraw> {
        match &self.powertrain {
            Powertrain::Electric(e) if e.friction_torque_nm >= 0.0 => {
                let d = self.drive_when_driven(0.0, false, 0.0);
                Some(IdleDraw {
                    eta: d.eta,
                    battery_w: d.electric.battery_w,
                    battery_loss_w: d.electric.battery_loss_w,
                    idle_w: d.electric.idle_w,
                })
            }
            _ => None,
        }
    }

    /// [`Car::drive_at`] but for a coasting engine car.
    fn drive_when_driven(&self, v: f64, on: bool, since_on: f64) -> Drive {
        let veh = &self.vehicle;
        let engine = match &self.powertrain {
            Powertrain::Engine(e) => e,
            Powertrain::Electric(e) => {
                let st = e.state(self.motor_radps(v), on);
                let eta = veh.ext.drivetrain.unwrap_or(veh.transmission_efficiency);
                return Drive {
                    wheel_torque_nm: st.shaft_torque_nm * veh.gear_ratio * eta,
                    drive_per_eta_n: st.shaft_torque_nm * veh.gear_ratio / veh.wheel_radius_m,
                    clutch_out_w: st.shaft_w,
                    eta,
                    electric: st,
                    ..Drive::default()
                };
            }
        };
        if !on {
            return Drive::default();
        }
        let d = drive(engine, self.motor_radps(v), since_on);
        let eta = veh.ext.drivetrain.unwrap_or(veh.transmission_efficiency);
        Drive {
            wheel_torque_nm: d.engine_torque_nm * veh.gear_ratio * eta,
            fuel_rate_l_s: engine.fuel_rate_l_per_s(
                d.engine_power_w,
                super::engine::radps_to_rpm(d.engine_radps),
                d.load,
            ),
            drive_per_eta_n: d.engine_torque_nm * veh.gear_ratio / veh.wheel_radius_m,
            engine_w: d.engine_power_w,
            clutch_loss_w: d.clutch_loss_w,
            clutch_out_w: d.clutch_out_w,
            eta,
            electric: ElectricState::default(),
        }
    }

    /// The rates at race position `s`, speed `v`: the forces of the track
    /// point there and the ledger's powers. `hint` carries the track segment.
    /// With a race step's `frame`, the point's radius, curvature and banking
    /// are its break region's and the grade stretches its start's
    /// ([`StepFrame`]).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn deriv(
        &self,
        k: &Lean,
        track: &Track,
        hint: &mut usize,
        s: f64,
        v: f64,
        on: bool,
        since_on: f64,
        a_prev: f64,
        frame: Option<&StepFrame>,
    ) -> Deriv {
        let mut p = track.at(s, *hint);
        *hint = p.segment;
        let mut lap_x = p.lap_x;
        if let Some(f) = frame {
            p = p.in_region(&f.lateral);
            lap_x = f.lap_x;
        }
        let veh = &self.vehicle;
        let v = v.max(0.0);
        let d = match frame.and_then(|f| f.coasting.as_ref()) {
            Some(coasting) if !on => coasting.drive(),
            _ => self.drive_at(v, on, since_on),
        };
        let f = veh.forces_with(k, v, &p, lap_x, d.wheel_torque_nm, on, a_prev);
        let eta_sheet = veh.transmission_efficiency;
        let rates = Ledger {
            engine: d.engine_w,
            shell_aero: f.p_shell_aero,
            wheel_aero: f.p_wheel_aero,
            rolling: f.p_rolling,
            bearing: f.p_bearing,
            owc: f.p_owc,
            steering: f.p_steering,
            transmission: (1.0 - eta_sheet) * d.clutch_out_w,
            slip: f.p_slip,
            clutch: d.clutch_loss_w,
            speed_linear: f.p_speed_linear,
            constant_drag: f.p_constant_drag,
            quadratic_drag: f.p_quadratic_drag,
            wind: f.p_wind,
            grade: f.p_grade_ext,
            cornering: f.p_cornering,
            drivetrain: (eta_sheet - d.eta) * d.clutch_out_w,
            battery: d.electric.battery_w,
            battery_loss: d.electric.battery_loss_w,
            controller: d.electric.controller_loss_w,
            motor_copper: d.electric.copper_w,
            motor_friction: d.electric.friction_w,
            idle: d.electric.idle_w,
            potential: f.p_potential,
            fuel: d.fuel_rate_l_s,
        };
        // At rest the resisting moments hold the car; they do not push it backwards.
        let dv = if v <= 0.0 {
            f.accel_mps2.max(0.0)
        } else {
            f.accel_mps2
        };
        Deriv {
            dv,
            rates,
            drive_per_eta_n: d.drive_per_eta_n,
            point: p,
        }
    }

    /// The full force breakdown at race position `s` (a history sample's).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn forces_at(
        &self,
        k: &Lean,
        track: &Track,
        s: f64,
        v: f64,
        on: bool,
        since_on: f64,
        a_prev: f64,
        hint: usize,
    ) -> (Forces, Drive) {
        let p = track.at(s, hint);
        let v = v.max(0.0);
        let d = self.drive_at(v, on, since_on);
        let f = self
            .vehicle
            .forces_with(k, v, &p, p.lap_x, d.wheel_torque_nm, on, a_prev);
        (f, d)
    }

    /// One RK4 step of length h from (s, v, ledger): the new position, speed and ledger.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn step(
        &self,
        k: &Lean,
        track: &Track,
        hint: &mut usize,
        s: f64,
        v: f64,
        ledger: &Ledger,
        on: bool,
        since_on: f64,
        a_prev: f64,
        h: f64,
    ) -> (f64, f64, Ledger) {
        let (s1, v1, out, _) =
            self.step_with_stages(k, track, hint, s, v, ledger, on, since_on, a_prev, h, None);
        (s1, v1, out)
    }

    /// [`Car::step`] and its stages, for the step's dense output ([`Stages::at`]).
    /// With a race step's `frame` ([`StepFrame`]), every stage takes the
    /// break region and the grade stretches of the step's start, and the
    /// speed may be integrated as v² (`frame.squared`). Without, each stage
    /// takes its own point's (a fixed-step caller whose steps may cross a
    /// break: the diagnosis's arcs, a replay), and RK4 runs on v.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn step_with_stages(
        &self,
        k: &Lean,
        track: &Track,
        hint: &mut usize,
        s: f64,
        v: f64,
        ledger: &Ledger,
        on: bool,
        since_on: f64,
        a_prev: f64,
        h: f64,
        frame: Option<&StepFrame>,
    ) -> (f64, f64, Ledger, Stages) {
        let squared = frame.is_some_and(|f| f.squared);
        // The load transfer's acceleration at a stage: a race step's own
        // stages' (stage 1 the previous step's end, 2 and 3 the stage
        // before, 4 the line through 1 and 3 at t + h); else the step's start.
        let tracked = |a: f64| if frame.is_some() { a } else { a_prev };
        // A stage's speed from the step's start by c·(the rate at speed vi):
        // on v, v + c·a; on v², √(v² + c·2a·vi).
        let ahead = |c: f64, a: f64, vi: f64| {
            if squared {
                (v * v + 2.0 * c * a * vi).max(0.0).sqrt()
            } else {
                v + c * a
            }
        };
        let d1 = self.deriv(k, track, hint, s, v, on, since_on, a_prev, frame);
        let v2 = ahead(0.5 * h, d1.dv, v);
        let d2 = self.deriv(
            k,
            track,
            hint,
            s + 0.5 * h * v,
            v2,
            on,
            since_on + 0.5 * h,
            tracked(d1.dv),
            frame,
        );
        let v3 = ahead(0.5 * h, d2.dv, v2);
        let d3 = self.deriv(
            k,
            track,
            hint,
            s + 0.5 * h * v2,
            v3,
            on,
            since_on + 0.5 * h,
            tracked(d2.dv),
            frame,
        );
        let v4 = ahead(h, d3.dv, v3);
        let d4 = self.deriv(
            k,
            track,
            hint,
            s + h * v3,
            v4,
            on,
            since_on + h,
            tracked(2.0 * d3.dv - d1.dv),
            frame,
        );
        let s1 = s + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
        // The speed's stage rates: dv/dt, or d(v²)/dt = 2·a·v.
        let rate = |d: &Deriv, vi: f64| if squared { 2.0 * d.dv * vi } else { d.dv };
        let k_speed = [rate(&d1, v), rate(&d2, v2), rate(&d3, v3), rate(&d4, v4)];
        let y1 = h / 6.0 * (k_speed[0] + 2.0 * k_speed[1] + 2.0 * k_speed[2] + k_speed[3]);
        let v1 = if squared {
            (v * v + y1).max(0.0).sqrt()
        } else {
            v + y1
        };
        let out = ledger.rk4(h, [&d1.rates, &d2.rates, &d3.rates, &d4.rates]);
        let stages = Stages {
            s0: s,
            v0: v,
            fuel0: ledger.fuel,
            battery0: ledger.battery,
            h,
            squared,
            a_end: d4.dv,
            k: [
                [v, k_speed[0], d1.rates.fuel, d1.rates.battery],
                [v2, k_speed[1], d2.rates.fuel, d2.rates.battery],
                [v3, k_speed[2], d3.rates.fuel, d3.rates.battery],
                [v4, k_speed[3], d4.rates.fuel, d4.rates.battery],
            ],
        };
        (s1, v1, out, stages)
    }
}

/// What every RK4 stage of a race step holds fixed ([`Car::step_with_stages`]).
/// A race step never crosses a break or a grade stretch's end (the race
/// locates each as an event), so its stages all take the step's start's:
/// also a last stage that lands a hair past a step that ends on one, which
/// would otherwise weigh the next region's lateral forces (or the next
/// stretch's grade) by h/6.
#[derive(Debug, Clone, Copy)]
pub(super) struct StepFrame {
    /// The break region's radius, curvature and banking ([`super::track::StepStart::lateral`]).
    pub lateral: Region,
    /// The lap position the grade stretches are read at, m: the step's start
    /// (a stretch end within [`super::track::BREAK_TOL_M`] ahead as passed).
    pub lap_x: f64,
    /// RK4 on v² in place of v: d(v²)/dt = 2·a·v. Then the kinetic energy
    /// ½·m·v² is advanced with the same weights as the ledger's powers, whose
    /// balance at each stage is m·a·v, so the ledger closes to round-off
    /// whatever the step. Not near rest, where √ is not smooth.
    pub squared: bool,
    /// A coasting electric car's drive, the same at every stage
    /// ([`Car::coasting_drive`]); None: each stage computes its own.
    pub coasting: Option<IdleDraw>,
}

/// An RK4 step's stages: its start, its length and, per stage, ds/dt, dv/dt
/// (or d(v²)/dt), the fuel rate and the battery power. What the history reads between the
/// step's ends.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Stages {
    s0: f64,
    v0: f64,
    fuel0: f64,
    battery0: f64,
    h: f64,
    /// The speed column is v², its rate d(v²)/dt ([`StepFrame::squared`]).
    squared: bool,
    /// dv/dt at the step's end (its last stage): the next step's load transfer.
    pub(super) a_end: f64,
    k: [[f64; 4]; 4],
}

impl Stages {
    /// Position, speed, fuel and battery energy at fraction θ of the step:
    /// the classic RK4's continuous extension of order 3 (Hairer, Nørsett &
    /// Wanner, *Solving ODE I*, II.6), y(θh) = y₀ + h·Σ b_i(θ)·k_i with
    /// b₁ = θ − 3θ²/2 + 2θ³/3, b₂ = b₃ = θ² − 2θ³/3, b₄ = −θ²/2 + 2θ³/3
    /// (at θ = 1 the step's own 1/6, 1/3, 1/3, 1/6).
    pub(super) fn at(&self, theta: f64) -> [f64; 4] {
        let (t2, t3) = (theta * theta, theta * theta * theta);
        let b = [
            theta - 1.5 * t2 + 2.0 / 3.0 * t3,
            t2 - 2.0 / 3.0 * t3,
            t2 - 2.0 / 3.0 * t3,
            -0.5 * t2 + 2.0 / 3.0 * t3,
        ];
        let speed0 = if self.squared {
            self.v0 * self.v0
        } else {
            self.v0
        };
        let y0 = [self.s0, speed0, self.fuel0, self.battery0];
        let mut out = [0.0; 4];
        for c in 0..4 {
            out[c] = y0[c] + self.h * (0..4).map(|i| b[i] * self.k[i][c]).sum::<f64>();
        }
        if self.squared {
            out[1] = out[1].max(0.0).sqrt();
        }
        out
    }

    /// Where inside the step column `col` of the continuous extension
    /// ([`Stages::at`]: 0 the position, 1 the speed) meets `target`, as the
    /// fraction θ of the step, when its ends lie on either side: regula falsi
    /// (Illinois) on the cubic from `guess`, to `tol`. No evaluation of the
    /// model; the race's event search starts from it.
    pub(super) fn crossing(&self, col: usize, target: f64, guess: f64, tol: f64) -> f64 {
        let g = |t: f64| self.at(t)[col] - target;
        let (g0, g1) = (g(0.0), g(1.0));
        if (g0 < 0.0) == (g1 < 0.0) {
            return guess;
        }
        let mut bracket = super::bracket::Illinois::new(0.0, g0, 1.0, g1);
        let mut t = guess.clamp(0.0, 1.0);
        for _ in 0..30 {
            let gt = g(t);
            if gt.abs() <= tol || !bracket.open() {
                break;
            }
            t = bracket.next(t, gt);
        }
        t
    }

    /// Where inside the step the speed turns (a least speed in a valley, a
    /// greatest over a crest), as the fraction θ of the step: the root in
    /// (0, 1) of the continuous extension's slope, the quadratic
    /// dy/dθ = h·[k₁ + θ·(2k₂ + 2k₃ − 3k₁ − k₄) + θ²·2(k₁ − k₂ − k₃ + k₄)]
    /// (k₁ at θ = 0, k₄ at θ = 1), solved in closed form. None unless the
    /// rate's sign at the start and at the end differ (then the root is one).
    pub(super) fn turn(&self) -> Option<f64> {
        let [k1, k2, k3, k4] = [self.k[0][1], self.k[1][1], self.k[2][1], self.k[3][1]];
        if (k1 < 0.0) == (k4 < 0.0) || k1 == 0.0 || k4 == 0.0 {
            return None;
        }
        // a·θ² + b·θ + c, with c = k₁ and a + b + c = k₄ of opposite signs.
        let (a, b, c) = (
            2.0 * (k1 - k2 - k3 + k4),
            2.0 * (k2 + k3) - 3.0 * k1 - k4,
            k1,
        );
        let inside = |t: f64| (0.0..=1.0).contains(&t);
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            // The roots without cancellation: q = −(b + sign(b)·√disc)/2,
            // θ = q/a and c/q (a linear slope where a = 0).
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            for t in [q / a, c / q] {
                if t.is_finite() && inside(t) {
                    return Some(t);
                }
            }
        }
        // Rounding put the root a hair outside: bisection.
        let slope = |t: f64| c + t * (b + t * a);
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if (slope(mid) < 0.0) == (k1 < 0.0) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    }
}

/// The model at one instant, as the diagnosis's shooting integrator needs it.
#[derive(Debug, Clone, Copy)]
pub struct Instant {
    /// dv/dt, m/s² (never negative at rest).
    pub accel_mps2: f64,
    /// The mass the net force accelerates, kg.
    pub mass_eff_kg: f64,
    /// Drive force at the contact per unit transmission efficiency, N (0 with the engine off).
    pub drive_per_eta_n: f64,
    /// Fuel volume rate, L/s.
    pub fuel_rate_l_s: f64,
    pub point: super::track::TrackPoint,
}

impl Car {
    /// The model's acceleration, effective mass, drive force per unit
    /// efficiency and fuel rate at race position `s`, speed `v`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn instant(
        &self,
        track: &Track,
        hint: &mut usize,
        s: f64,
        v: f64,
        on: bool,
        since_on: f64,
        a_prev: f64,
    ) -> Instant {
        let k = self.vehicle.lean();
        let d = self.deriv(&k, track, hint, s, v, on, since_on, a_prev, None);
        Instant {
            accel_mps2: d.dv,
            mass_eff_kg: self.vehicle.effective_mass(on),
            drive_per_eta_n: d.drive_per_eta_n,
            fuel_rate_l_s: d.rates.fuel,
            point: d.point,
        }
    }

    /// One RK4 step of length `h` (the race's own step): the new position,
    /// speed, and what the step spent: the fuel burnt, L, or an electric
    /// car's energy drawn from its battery, kWh (so that a diagnosis's
    /// "fuel" is the car's own measure of what it spends).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn advance(
        &self,
        track: &Track,
        hint: &mut usize,
        s: f64,
        v: f64,
        on: bool,
        since_on: f64,
        a_prev: f64,
        h: f64,
    ) -> (f64, f64, f64) {
        let k = self.vehicle.lean();
        let zero = Ledger::default();
        let (s1, v1, l1) = self.step(&k, track, hint, s, v, &zero, on, since_on, a_prev, h);
        (s1, v1, l1.spent())
    }
}

impl Car {
    /// Replay a stretch of a logged run: from race position `x0` and speed
    /// `v0` at `times[0]`, with the engine on or off as logged (`engine[k]` at
    /// `times[k]`; a change between two samples is put at their midpoint), and
    /// `since_on0` seconds since the engine last started. Returns the speed
    /// at every time and the fuel burnt, L. RK4 steps of at most 0.25 s.
    pub fn replay(
        &self,
        track: &Track,
        x0: f64,
        v0: f64,
        times: &[f64],
        engine: &[bool],
        since_on0: f64,
    ) -> (Vec<f64>, f64) {
        let mut out = Vec::with_capacity(times.len());
        let (mut s, mut v) = (x0, v0.max(0.0));
        let lean = self.vehicle.lean();
        let mut ledger = Ledger::default();
        let mut since_on = since_on0;
        let mut hint = 0usize;
        let mut a_prev = 0.0;
        let mut was_on = engine.first().copied().unwrap_or(false);
        out.push(v);
        for k in 1..times.len() {
            // A logged switch happened somewhere between two samples: at the midpoint, in expectation.
            let halves: &[(bool, f64)] = &if engine[k - 1] == engine[k] {
                vec![(engine[k], times[k] - times[k - 1])]
            } else {
                let half = 0.5 * (times[k] - times[k - 1]);
                vec![(engine[k - 1], half), (engine[k], half)]
            };
            for &(on, span) in halves {
                if on && !was_on {
                    since_on = 0.0;
                    ledger.fuel += self.start_fuel_l();
                }
                was_on = on;
                let n = (span / 0.25).ceil().max(1.0) as usize;
                let h = span / n as f64;
                for _ in 0..n {
                    let (s1, v1, l1) = self.step(
                        &lean, track, &mut hint, s, v, &ledger, on, since_on, a_prev, h,
                    );
                    a_prev = (v1 - v) / h;
                    s = s1;
                    v = v1.max(0.0);
                    ledger = l1;
                    if on {
                        since_on += h;
                    }
                }
            }
            out.push(v);
        }
        (out, ledger.fuel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step's stages from speed `v0` over `h` s with stage rates `k`, on v.
    fn stages_of(v0: f64, h: f64, k: [[f64; 4]; 4]) -> Stages {
        Stages {
            s0: 0.0,
            v0,
            fuel0: 0.0,
            battery0: 0.0,
            h,
            squared: false,
            a_end: 0.0,
            k,
        }
    }

    /// The turn by hand: stage rates k = (−1, −0.25, −0.25, 1) give the slope
    /// −1 + θ·(−1 + 3 − 1) + θ²·2(−1 + 0.5 + 1) = −1 + θ + θ², nil at
    /// θ = (√5 − 1)/2; rates of one sign have no turn.
    #[test]
    fn the_speed_turns_where_the_extensions_slope_is_nil() {
        let stages = |rates: [f64; 4]| {
            let mut k = [[0.0; 4]; 4];
            for i in 0..4 {
                k[i][1] = rates[i];
            }
            stages_of(10.0, 2.0, k)
        };
        let theta = stages([-1.0, -0.25, -0.25, 1.0]).turn().unwrap();
        assert!((theta - (5f64.sqrt() - 1.0) / 2.0).abs() < 1e-11, "{theta}");
        assert_eq!(stages([-1.0, -0.5, -0.2, -0.1]).turn(), None);
        assert_eq!(stages([0.3, 0.5, 0.2, 0.1]).turn(), None);
        // A crest: the same root, the signs reversed.
        let crest = stages([1.0, 0.25, 0.25, -1.0]).turn().unwrap();
        assert!((crest - theta).abs() < 1e-11);
    }

    /// The crossing by hand: a speed rising at 1 m/s² from 10 m/s over a 2 s
    /// step meets 11 m/s at θ = 1/2 and 11.5 m/s at 3/4, from any guess; a
    /// mark outside the step keeps the guess.
    #[test]
    fn an_event_on_the_extension_is_found_by_hand() {
        let k = [10.0, 11.0, 11.0, 12.0].map(|v| [v, 1.0, 0.0, 0.0]);
        let st = stages_of(10.0, 2.0, k);
        for guess in [0.1, 0.5, 0.9] {
            assert!((st.crossing(1, 11.0, guess, 1e-12) - 0.5).abs() < 1e-9);
            assert!((st.crossing(1, 11.5, guess, 1e-12) - 0.75).abs() < 1e-9);
        }
        // The position s = 10·t + t²/2 (t = 2θ) is 10.5 m at t = 1: θ = 1/2.
        assert!((st.crossing(0, 10.5, 0.2, 1e-12) - 0.5).abs() < 1e-9);
        assert_eq!(st.crossing(1, 13.0, 0.3, 1e-12), 0.3);
    }

    /// The continuous extension on y′ = cos t (y = sin t, the stages
    /// cos(c_i·h), c = 0, ½, ½, 1): at θ = 1 the step itself, and order 3
    /// inside it: halving the step divides the largest error inside by
    /// about 2⁴ = 16 (at least 10 asked here).
    #[test]
    fn the_steps_dense_output_is_third_order() {
        let worst = |h: f64| {
            let c = [0.0, 0.5, 0.5, 1.0];
            let mut k = [[0.0; 4]; 4];
            for i in 0..4 {
                k[i][0] = (c[i] * h).cos();
            }
            let st = stages_of(0.0, h, k);
            let rk4 = h / 6.0 * (k[0][0] + 2.0 * k[1][0] + 2.0 * k[2][0] + k[3][0]);
            assert!((st.at(1.0)[0] - rk4).abs() < 1e-15);
            assert_eq!(st.at(0.0)[0], 0.0);
            (1..10)
                .map(|j| {
                    let th = j as f64 / 10.0;
                    (st.at(th)[0] - (th * h).sin()).abs()
                })
                .fold(0.0, f64::max)
        };
        let (coarse, fine) = (worst(0.5), worst(0.25));
        assert!(coarse < 1e-3, "{coarse}");
        assert!(coarse / fine > 10.0, "order: {coarse:e} / {fine:e}");
    }
}

//! The race loop, step by step: the engine decision (strategy, burn map and
//! the driver's reaction), the step size (shorter while the clutch takes up),
//! one RK4 step, the first event inside it (finish, off or on speed, a burn
//! map boundary) with the step redone up to it, the bookkeeping, and the
//! energy ledger at the finish.

use super::ledger::{Ledger, Listed};
use super::race::{Car, Energy, RaceOptions, RaceResult, Sample, Stages, StepFrame, Strategy};
use super::track::{StepStart, Track, BREAK_TOL_M};
use super::vehicle::Lean;
use crate::units::KMH_PER_MPS;

/// How a race's `invalid` says the car stopped while the strategy kept the
/// drive off: the strategy's fault, not the sheet's (issue 31 item 9).
pub const COASTED_TO_A_STOP: &str = "with the drive off";
/// What ends a step early.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    None,
    Finish,
    Off,
    On,
    /// A burn-map boundary or a track break (the radius or banking changes)
    /// at this race distance, m.
    Boundary(f64),
}

/// Secant (Illinois) refinements of an event's location inside a step at most.
const EVENT_REFINEMENTS: usize = 12;
/// An event is located when the speed is this close to its threshold, m/s,
/// or the position to its mark, m.
const EVENT_TOL_MPS: f64 = 1e-7;
const EVENT_TOL_M: f64 = 1e-6;

/// A track row nearer than this share of a long step is crossed, not
/// landed on: the kink's error then is that of a step this much shorter,
/// and a step so short would cost a whole evaluation for nothing.
const ROW_NEARER_THAN: f64 = 0.05;

/// A race step from this speed up integrates v² in place of v
/// ([`StepFrame::squared`]), m/s: nearer rest √ is not smooth on a step's
/// scale, and from rest d(v²)/dt = 2·a·v is nil, so a standing start
/// would never move.
const SQUARED_FROM_MPS: f64 = 1.0;

/// The race in progress.
#[derive(Clone)]
struct Racing<'a> {
    car: &'a Car,
    /// The car's per-race force constants.
    lean: Lean,
    track: &'a Track,
    strategy: &'a Strategy,
    schedule: Option<&'a [(f64, f64)]>,
    opts: &'a RaceOptions,
    /// Race distance, m; the true speeds the driver acts at, m/s; the time limit, s.
    total: f64,
    v_on: f64,
    v_off: f64,
    max_time: f64,
    t: f64,
    s: f64,
    v: f64,
    ledger: Ledger,
    on: bool,
    since_on: f64,
    starts: u32,
    a_prev: f64,
    hint: usize,
    on_time: f64,
    v_max: f64,
    invalid: Option<String>,
    /// Time spent at rest, s.
    stuck: f64,
    /// The kinetic energy at the last switch-on, and the kinetic energy the
    /// burns have made so far (each burn's end less its start), J.
    ke_on: f64,
    burn_ke: f64,
    /// A switch the driver will make, and when.
    pending: Option<(bool, f64)>,
    history: Vec<Sample>,
    /// The index of the history's next fixed instant (at `k·sample_s`).
    next_sample: u64,
    /// A schedule's cars at its throttle levels and each interval's level:
    /// the car drives interval i as `levels.0[levels.1[i]]`.
    levels: Option<(&'a [Car], &'a [usize])>,
    /// The last step's stages (its dense output: a history's instants, a
    /// speed that turns inside it).
    stages: Stages,
    /// The track where the step in progress starts (one lookup for the step
    /// and every redo of it).
    start: StepStart,
    /// The car's drive while it coasts, where it is the same at every speed
    /// (an electric car's idle draw: [`Car::coasting_drive`]), once per race.
    coasting: Option<super::race::IdleDraw>,
}

/// Race `opts.laps` laps from a standing start under `strategy`, or with the
/// engine on exactly over the `schedule`'s race-distance intervals.
pub(super) fn race(
    car: &Car,
    track: &Track,
    strategy: &Strategy,
    schedule: Option<&[(f64, f64)]>,
    opts: &RaceOptions,
) -> RaceResult {
    if let Some(c) = car.at_throttle(opts.throttle) {
        return race(&c, track, strategy, schedule, opts);
    }
    let mut r = Racing::new(car, track, strategy, schedule, opts);
    while !r.step_once() {}
    r.result()
}

/// The band a schedule race carries: not used in schedule mode (the
/// schedule decides), any valid one will do.
pub(super) const SCHEDULE_BAND: Strategy = Strategy::Band {
    on_kmh: 1.0,
    off_kmh: 2.0,
};

/// A schedule raced with an electric car at `throttles[i]` over interval i:
/// one car per distinct throttle, the race switching between them at the
/// intervals' boundaries (located exactly, as every schedule boundary is).
pub(super) fn race_levels(
    car: &Car,
    track: &Track,
    schedule: &[(f64, f64)],
    throttles: &[f64],
    opts: &RaceOptions,
) -> RaceResult {
    let mut distinct: Vec<f64> = Vec::new();
    let level: Vec<usize> = throttles
        .iter()
        .map(|&u| match distinct.iter().position(|&d| d == u) {
            Some(k) => k,
            None => {
                distinct.push(u);
                distinct.len() - 1
            }
        })
        .collect();
    let cars: Vec<Car> = distinct
        .iter()
        .map(|&u| car.at_throttle(Some(u)).unwrap_or_else(|| car.clone()))
        .collect();
    let first = cars.first().unwrap_or(car);
    let mut r = Racing::new(first, track, &SCHEDULE_BAND, Some(schedule), opts);
    r.levels = Some((&cars, &level));
    while !r.step_once() {}
    r.result()
}

/// The band `on_kmh`–`off_kmh` raced once, and each finish distance of
/// `finish_m` (0: the plain band) resumed from the state where its rule can
/// first matter: the first step start within `finish_m` of the finish. Until
/// then a `finish` strategy decides as the band does, so every result is
/// bit-identical to racing the strategy alone; only the tails are raced again.
pub(super) fn race_finish_variants(
    car: &Car,
    track: &Track,
    (on_kmh, off_kmh): (f64, f64),
    finish_m: &[f64],
    opts: &RaceOptions,
) -> Vec<RaceResult> {
    if let Some(c) = car.at_throttle(opts.throttle) {
        return race_finish_variants(&c, track, (on_kmh, off_kmh), finish_m, opts);
    }
    let band = Strategy::Band { on_kmh, off_kmh };
    let variants: Vec<Strategy> = finish_m
        .iter()
        .map(|&finish_m| Strategy::Finish {
            on_kmh,
            off_kmh,
            finish_m,
        })
        .collect();
    // The variants still riding with the band, the longest finish distance first.
    let mut waiting: Vec<usize> = (0..finish_m.len()).filter(|&j| finish_m[j] > 0.0).collect();
    waiting.sort_by(|&a, &b| finish_m[b].total_cmp(&finish_m[a]));
    let mut results: Vec<Option<RaceResult>> = vec![None; finish_m.len()];
    let mut main = Racing::new(car, track, &band, None, opts);
    loop {
        while let Some(&j) = waiting.first() {
            if main.total - main.s > finish_m[j] {
                break;
            }
            let mut branch = main.clone();
            branch.strategy = &variants[j];
            while !branch.step_once() {}
            results[j] = Some(branch.result());
            waiting.remove(0);
        }
        if main.step_once() {
            break;
        }
    }
    let plain = main.result();
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| plain.clone()))
        .collect()
}

impl<'a> Racing<'a> {
    fn new(
        car: &'a Car,
        track: &'a Track,
        strategy: &'a Strategy,
        schedule: Option<&'a [(f64, f64)]>,
        opts: &'a RaceOptions,
    ) -> Racing<'a> {
        let total = opts.laps as f64 * track.lap_m;
        let (on_kmh, off_kmh) = strategy.band();
        Racing {
            car,
            lean: car.vehicle.lean(),
            track,
            strategy,
            schedule,
            opts,
            total,
            // A driver who reads the speed high acts at a true speed that much lower.
            v_on: (on_kmh - opts.speed_bias_kmh) / KMH_PER_MPS,
            v_off: (off_kmh - opts.speed_bias_kmh) / KMH_PER_MPS,
            max_time: 20.0 * total / (track.min_mean_kmh / KMH_PER_MPS) + 600.0,
            t: 0.0,
            s: 0.0,
            v: 0.0,
            ledger: Ledger::default(),
            on: false,
            since_on: 0.0,
            starts: 0,
            a_prev: 0.0,
            hint: 0,
            on_time: 0.0,
            v_max: 0.0,
            invalid: None,
            stuck: 0.0,
            ke_on: 0.0,
            burn_ke: 0.0,
            pending: None,
            history: Vec::new(),
            next_sample: 0,
            levels: None,
            stages: Stages::default(),
            start: track.step_start(0.0, 0),
            coasting: car.coasting_drive(),
        }
    }

    /// One step: the engine decision, the step (redone up to the first event
    /// inside it), the bookkeeping. True when the race ends here.
    fn step_once(&mut self) -> bool {
        if let (Some((cars, level)), Some(sch)) = (self.levels, self.schedule) {
            let s = self.s;
            if let Some(i) = sch.iter().position(|&(a, b)| s >= a - 1e-6 && s < b - 1e-6) {
                self.car = &cars[level[i]];
                self.coasting = self.car.coasting_drive();
            }
        }
        self.start = self.track.step_start(self.s, self.hint);
        let want = self.wanted_engine();
        if let Some(on) = self.driver_acts(want) {
            self.switch_engine(on);
            if self.opts.history {
                self.record_here();
            }
        }
        let mut h = self.step_size();
        let (mut s1, mut v1, mut l1) = self.step(h);
        let (mut event, frac) = self.first_event(s1, v1);
        if event != Event::None && frac < 1.0 {
            (h, s1, v1, l1) = self.locate(event, h, frac, (s1, v1));
        }
        if let Some((turned, located)) = self.turned_past(h, v1) {
            event = turned;
            (h, s1, v1, l1) = located;
        }
        if self.opts.history {
            // The stages of the step just taken (the located one, if any).
            let stages = self.stages;
            self.record_instants(h, &stages);
        }
        self.advance(s1, v1, l1, h);
        let stop = self.stops(event == Event::Finish, h);
        if stop && self.opts.history {
            self.record_here();
        }
        stop
    }

    /// The engine the strategy (or the burn map) wants at the step's start.
    fn wanted_engine(&self) -> bool {
        let s = self.s;
        let scheduled = self
            .schedule
            .map(|sch| sch.iter().any(|&(a, b)| s >= a - 1e-6 && s < b - 1e-6));
        match scheduled {
            Some(w) => w,
            None if self.on => self.v < self.v_off - 1e-6,
            None if self.v >= self.v_on + 1e-6 => false,
            None => {
                // Only the corner strategy looks at the track.
                let radius_m = match self.strategy {
                    Strategy::Corner { .. } => self.track.at(s, self.hint).radius_m,
                    _ => 0.0,
                };
                self.strategy.may_start(self.total - s, radius_m)
            }
        }
    }

    /// The switch the driver makes now: `reaction_s` after the strategy's moment.
    fn driver_acts(&mut self, want: bool) -> Option<bool> {
        if want == self.on {
            self.pending = None;
            return None;
        }
        if self.opts.reaction_s <= 0.0 {
            return Some(want);
        }
        match self.pending {
            Some((target, at)) if target == want && self.t >= at - 1e-9 => {
                self.pending = None;
                Some(want)
            }
            Some((target, _)) if target == want => None,
            _ => {
                self.pending = Some((want, self.t + self.opts.reaction_s));
                None
            }
        }
    }

    /// Start or stop the engine. Driving adds the rear wheel's slip speed:
    /// its rotational energy jumps, booked to `slip`.
    fn switch_engine(&mut self, on: bool) {
        let veh = &self.car.vehicle;
        let jump = veh.kinetic_energy(self.v, true) - veh.kinetic_energy(self.v, false);
        let ke = veh.kinetic_energy(self.v, false);
        if on {
            self.ke_on = ke;
        } else {
            self.burn_ke += ke - self.ke_on;
        }
        self.on = on;
        if on {
            self.since_on = 0.0;
            self.starts += 1;
            self.ledger.fuel += self.car.start_fuel_l();
            self.ledger.slip -= jump;
        } else {
            self.ledger.slip += jump;
        }
    }

    /// The nominal step, the clutch's take-up in `take_up_steps` while it slips, and
    /// never past the driver's pending switch or the end of the take-up.
    fn step_size(&self) -> f64 {
        let slip_s = self.car.take_up_s();
        let slipping = self.on && self.since_on < slip_s;
        let mut h = if slipping {
            (slip_s / self.opts.take_up_steps.max(1) as f64).min(self.opts.dt_s)
        } else if self.on && self.car.electric().is_some() && self.v >= SQUARED_FROM_MPS {
            // (Under 1 m/s, a standing start, the speed is on v and the
            // ledger closes only to the step's error: the nominal step.)
            self.long_step(self.opts.electric_drive_step_factor)
        } else if self.on {
            self.opts.dt_s
        } else {
            self.long_step(self.opts.coast_step_factor)
        };
        if let Some((_, at)) = self.pending {
            h = h.min((at - self.t).max(1e-6));
        }
        if slipping {
            h = h.min(slip_s - self.since_on).max(1e-6);
        }
        h
    }

    /// A long step, `dt_s · factor` (coasting: `coast_step_factor`; an
    /// electric car driving: `electric_drive_step_factor`), shorter over
    /// hills (`coast_grade_change`) and cut to end at the next track row
    /// where it would cross one (the grade's rate of change may jump there),
    /// by s + v·h + a·h²/2 with the last step's acceleration.
    fn long_step(&self, factor: f64) -> f64 {
        let mut h = self.opts.dt_s * factor;
        let (v, a) = (self.v, self.a_prev);
        // Over a hill the grade may change by `coast_grade_change` a step.
        let bend = self.start.grade_rate * v;
        if bend > 0.0 {
            h = h.min((self.opts.coast_grade_change / bend).max(self.opts.dt_s));
        }
        let ahead = self.start.next_row - self.s;
        if v <= 0.0 || v * h + 0.5 * a * h * h <= ahead {
            return h;
        }
        // The time to the row: the smaller root of a/2·τ² + v·τ − ahead = 0.
        let disc = v * v + 2.0 * a * ahead;
        let tau = if disc > 0.0 {
            2.0 * ahead / (v + disc.sqrt())
        } else {
            ahead / v
        };
        if tau < ROW_NEARER_THAN * h {
            h
        } else {
            tau.min(h)
        }
    }

    fn step(&mut self, h: f64) -> (f64, f64, Ledger) {
        let (s, v, on, since_on, a_prev) = (self.s, self.v, self.on, self.since_on, self.a_prev);
        let (car, track) = (self.car, self.track);
        // A race step never crosses a break or a grade stretch's end
        // (`first_event` locates each): its stages all take its start's.
        let frame = StepFrame {
            lateral: self.start.lateral,
            lap_x: self.start.lap_x,
            squared: v >= SQUARED_FROM_MPS,
            coasting: self.coasting,
        };
        let (s1, v1, l1, st) = car.step_with_stages(
            &self.lean,
            track,
            &mut self.hint,
            s,
            v,
            &self.ledger,
            on,
            since_on,
            a_prev,
            h,
            Some(&frame),
        );
        self.stages = st;
        (s1, v1, l1)
    }

    /// The earliest event inside the step to (s1, v1), as a fraction of the
    /// step by linear interpolation.
    fn first_event(&self, s1: f64, v1: f64) -> (Event, f64) {
        let (s, v) = (self.s, self.v);
        let mut event = Event::None;
        let mut frac = 1.0f64;
        if s1 >= self.total {
            frac = (self.total - s) / (s1 - s);
            event = Event::Finish;
        }
        let track = self.track;
        let lap_x = track.lap_position(s);
        let grade_end = (self.car.vehicle.ext)
            .next_grade_end(lap_x, track.lap_m, BREAK_TOL_M)
            .map(|e| s - lap_x + e);
        for x in [track.next_break(s), grade_end].into_iter().flatten() {
            if x <= s1 && x < self.total {
                let f = (x - s) / (s1 - s);
                if f < frac {
                    frac = f;
                    event = Event::Boundary(x);
                }
            }
        }
        if let Some(sch) = self.schedule {
            // The next interval boundary inside the step.
            for &x in sch.iter().flat_map(|(a, b)| [a, b]) {
                if x > s + 1e-6 && x <= s1 {
                    let f = (x - s) / (s1 - s);
                    if f < frac {
                        frac = f;
                        event = Event::Boundary(x);
                    }
                }
            }
            return (event, frac);
        }
        let (v_on, v_off) = (self.v_on, self.v_off);
        if self.on && v <= v_off && v1 > v_off {
            let f = (v_off - v) / (v1 - v);
            if f < frac {
                frac = f;
                event = Event::Off;
            }
        }
        if !self.on && v >= v_on && v1 < v_on {
            let f = (v - v_on) / (v - v1);
            if f < frac {
                frac = f;
                event = Event::On;
            }
        }
        (event, frac)
    }

    /// A speed threshold crossed and crossed back inside the step to speed
    /// `v1` of length `h`, which its ends do not show: coasting, a dip
    /// under the on speed in a valley; driving, a rise over the off speed
    /// on a crest. The speed turns where its continuous extension's slope
    /// is nil ([`Stages::turn`]); a step to there that is past the
    /// threshold brackets the crossing, which is then located as any. The
    /// event and the located step, or None (the step stands, its stages kept).
    #[allow(clippy::type_complexity)]
    fn turned_past(&mut self, h: f64, v1: f64) -> Option<(Event, (f64, f64, f64, Ledger))> {
        if self.schedule.is_some() {
            return None;
        }
        let (v, on) = (self.v, self.on);
        let (event, threshold) = if on {
            (Event::Off, self.v_off)
        } else {
            (Event::On, self.v_on)
        };
        // The ends on the same side, the start not past it already.
        let same_side = if on {
            v <= threshold && v1 <= threshold
        } else {
            v >= threshold && v1 >= threshold
        };
        if !same_side {
            return None;
        }
        let kept = self.stages;
        let theta = kept.turn()?;
        let v_turn = kept.at(theta)[1];
        let past = |x: f64| if on { x > threshold } else { x < threshold };
        if !past(v_turn) {
            return None;
        }
        let h_turn = theta * h;
        let (s_t, v_t, _) = self.step(h_turn);
        if !past(v_t) {
            // The extension dipped, the step to its turn does not: no crossing.
            self.stages = kept;
            return None;
        }
        let frac = (v - threshold) / (v - v_t);
        Some((event, self.locate(event, h_turn, frac, (s_t, v_t))))
    }

    /// The step that ends on the event: from where the full step `h` (which
    /// reached `full`; `frac` its linear guess) meets the mark on its
    /// continuous extension, regula falsi (Illinois, [`super::bracket`]) on
    /// the step length until the speed meets its threshold or the position
    /// its mark, so that an event costs no accuracy whatever the step.
    fn locate(
        &mut self,
        event: Event,
        h: f64,
        frac: f64,
        full: (f64, f64),
    ) -> (f64, f64, f64, Ledger) {
        let (speed, target, tol) = match event {
            Event::Off => (true, self.v_off, EVENT_TOL_MPS),
            Event::On => (true, self.v_on, EVENT_TOL_MPS),
            Event::Finish => (false, self.total, EVENT_TOL_M),
            Event::Boundary(x) => (false, x, EVENT_TOL_M),
            Event::None => unreachable!("no event to locate"),
        };
        let miss = |s: f64, v: f64| if speed { v - target } else { s - target };
        let mut bracket =
            super::bracket::Illinois::new(0.0, miss(self.s, self.v), h, miss(full.0, full.1));
        // The first try where the step's continuous extension meets the
        // mark (the linear guess `frac` only starts its search).
        let theta = self
            .stages
            .crossing(speed as usize, target, frac, 0.1 * tol);
        let mut hk = h * theta.max(1e-9);
        let mut last = None;
        for _ in 0..EVENT_REFINEMENTS {
            let (s1, v1, l1) = self.step(hk);
            let g = miss(s1, v1);
            last = Some((hk, s1, v1, l1));
            if g.abs() <= tol || !bracket.open() {
                break;
            }
            hk = bracket.next(hk, g);
            if !(hk > 0.0 && hk < h) {
                break;
            }
        }
        last.expect("at least one refinement")
    }

    /// The history's fixed instants inside the step [t, t + h): each one
    /// read off the step's continuous extension ([`Stages::at`], third
    /// order; on the bundled race the 5,421 logged rows agree with the
    /// instants integrated to by an RK4 step of their own to the printed
    /// digits but for 26 that differ by one in the last: < 1e-4 km/h,
    /// < 1e-6 mL), so a sample holds the model's state at that instant, not
    /// a step's, at a fifth of the cost.
    fn record_instants(&mut self, h: f64, stages: &Stages) {
        let every = self.opts.sample_s;
        loop {
            let at = self.next_sample as f64 * every;
            if at >= self.t + h {
                return;
            }
            self.next_sample += 1;
            let dt = at - self.t;
            if dt <= 0.0 {
                self.record_here();
                continue;
            }
            let [s, v, fuel, battery] = stages.at(dt / h);
            let mut ledger = self.ledger;
            ledger.fuel = fuel;
            ledger.battery = battery;
            let sample = self.sample(at, s, v, &ledger, self.since_on + dt);
            self.history.push(sample);
        }
    }

    /// A sample of the present state.
    fn record_here(&mut self) {
        let sample = self.sample(self.t, self.s, self.v, &self.ledger, self.since_on);
        self.history.push(sample);
    }

    /// The history sample at time `t`, position `s`, speed `v` (the engine as
    /// it is now): the full force breakdown is computed here, only for a history.
    fn sample(&self, t: f64, s: f64, v: f64, ledger: &Ledger, since_on: f64) -> Sample {
        let (f, d) = self.car.forces_at(
            &self.lean,
            self.track,
            s,
            v,
            self.on,
            since_on,
            self.a_prev,
            self.hint,
        );
        Sample {
            t_s: t,
            distance_m: s,
            speed_kmh: v * KMH_PER_MPS,
            engine: self.on,
            lap: (s / self.track.lap_m).floor() as u32 + 1,
            fuel_ml: ledger.fuel * 1000.0,
            fuel_rate_ml_s: d.fuel_rate_l_s * 1000.0,
            roll_moment_nm: f.roll_moment_nm,
            bearing_moment_nm: f.bearing_moment_nm,
            owc_moment_nm: f.owc_moment_nm,
            wheel_aero_moment_nm: f.wheel_aero_moment_nm,
            shell_aero_n: f.shell_aero_n,
            throttle_pct: match self.car.electric() {
                Some(e) if self.on => e.throttle * 100.0,
                _ => 0.0,
            },
            power_w: d.electric.battery_w,
            energy_wh: ledger.battery / crate::units::J_PER_WH,
        }
    }

    fn advance(&mut self, s1: f64, v1: f64, l1: Ledger, h: f64) {
        // The load transfer's acceleration for the next step's first stage:
        // this step's end ([`Stages::a_end`]), not its mean (v1 − v)/h,
        // which lags by half a step (a first-order error in the step).
        self.a_prev = self.stages.a_end;
        self.t += h;
        if self.on {
            self.on_time += h;
            self.since_on += h;
        }
        self.s = s1;
        self.v = v1;
        self.ledger = l1;
        self.v_max = self.v_max.max(v1);
    }

    /// Whether the race ends here: finished, or invalid (a non-finite speed,
    /// 10 s at rest, or the time limit).
    fn stops(&mut self, finished: bool, h: f64) -> bool {
        let (s, t) = (self.s, self.t);
        if !self.v.is_finite() {
            self.invalid = Some(format!(
                "the speed became non-finite at {s:.0} m ({t:.1} s)"
            ));
            return true;
        }
        if self.v <= 1e-6 {
            self.v = self.v.max(0.0);
            self.stuck += h;
            if self.stuck > 10.0 {
                // Blame where it lies (issue 31 item 9): a drive that is on
                // and cannot move the car is the sheet's; a car left to coast
                // to a stop is the strategy's.
                self.invalid = Some(if self.on {
                    format!("the car stalled at {s:.0} m ({t:.1} s): the drive cannot overcome the resistance there")
                } else {
                    format!("the car stalled at {s:.0} m ({t:.1} s) {COASTED_TO_A_STOP}: the strategy does not start it again before the car coasts to a stop")
                });
                return true;
            }
        } else {
            self.stuck = 0.0;
        }
        if finished || s >= self.total - 1e-9 {
            return true;
        }
        if t > self.max_time {
            let total = self.total;
            self.invalid = Some(format!(
                "did not finish: {s:.0} of {total:.0} m after {t:.0} s"
            ));
            return true;
        }
        false
    }

    fn result(self) -> RaceResult {
        let (s, t, v) = (self.s, self.t, self.v);
        let kinetic = self.car.vehicle.kinetic_energy(v.max(0.0), self.on);
        let electric = self.car.electric().is_some();
        let energy = energy(&self.ledger, kinetic, electric);
        let fuel_l = self.ledger.fuel;
        let battery_wh = self.ledger.battery / crate::units::J_PER_WH;
        let mean_speed_kmh = if t > 0.0 { s / t * KMH_PER_MPS } else { 0.0 };
        let mut invalid = self.invalid;
        let rule = self.track.min_mean_kmh;
        if invalid.is_none() && mean_speed_kmh < rule {
            invalid = Some(format!(
                "mean speed {mean_speed_kmh:.2} km/h is below the {rule} km/h the rules require"
            ));
        }
        let economy = |used: f64| if used > 0.0 { s / 1000.0 / used } else { 0.0 };
        // A burn still on at the finish has made its kinetic energy so far.
        let ke_final = self.car.vehicle.kinetic_energy(v.max(0.0), false);
        let burn_ke = self.burn_ke + if self.on { ke_final - self.ke_on } else { 0.0 };
        let matched = matched_share(ke_final, burn_ke);
        RaceResult {
            // An electric car burns no fuel: no km/L (null in JSON).
            km_per_l: if electric { f64::NAN } else { economy(fuel_l) },
            km_per_l_matched: if electric {
                f64::NAN
            } else {
                economy(fuel_l * matched)
            },
            fuel_l: if electric { f64::NAN } else { fuel_l },
            energy_wh: electric.then_some(battery_wh),
            km_per_kwh: electric.then(|| economy(battery_wh / 1000.0)),
            km_per_kwh_matched: electric.then(|| economy(battery_wh / 1000.0 * matched)),
            mean_speed_kmh,
            time_s: t,
            distance_m: s,
            engine_starts: self.starts,
            engine_on_s: self.on_time,
            final_speed_kmh: v * KMH_PER_MPS,
            max_speed_kmh: self.v_max * KMH_PER_MPS,
            valid: invalid.is_none(),
            invalid,
            min_mean_kmh: rule,
            energy,
            history: self.history,
        }
    }
}

/// The share of what the race spent that a finish matched to the start's
/// state would have spent: the kinetic energy carried over the line,
/// `ke_final`, is taken off at the race's own cost of a joule of kinetic
/// energy made in its burns (all it spent over `burn_ke`, the kinetic energy
/// the burns made, each burn's end less its start). One more start just
/// before the finish spends about what its kinetic energy is then worth, so
/// km/L matched does not jump with it. The start is standing, so the share
/// is at most 1; 1 where no burn made kinetic energy.
fn matched_share(ke_final: f64, burn_ke: f64) -> f64 {
    if burn_ke > 0.0 {
        (1.0 - ke_final / burn_ke).max(0.0)
    } else {
        1.0
    }
}

/// The ledger at the finish: the engine's work (or the battery's energy),
/// each loss (an extension's only when it acted, the clutch's for an engine
/// car, the pack's, controller's, motor's and idle draw's for an electric
/// one), the final kinetic and potential energy, and how well they close.
fn energy(ledger: &Ledger, kinetic: f64, electric: bool) -> Energy {
    let engine_j = ledger.engine;
    let mut losses = indexmap::IndexMap::new();
    let mut sum = 0.0;
    for (name, val, listed) in ledger.losses() {
        sum += val;
        let shown = match listed {
            Listed::Always => true,
            Listed::Engine => !electric,
            Listed::Electric => electric,
            Listed::Acted => val != 0.0,
        };
        if shown {
            losses.insert(name.to_string(), val);
        }
    }
    let potential = ledger.potential;
    let input = engine_j + ledger.battery;
    let closure_error = if input > 0.0 {
        (input - sum - kinetic - potential) / input
    } else {
        0.0
    };
    Energy {
        engine_j,
        battery_j: electric.then_some(ledger.battery),
        losses,
        kinetic_final_j: kinetic,
        potential_j: potential,
        closure_error,
    }
}

/// The race entry points of a car: the loop of this module under each plan
/// (here, not in `race.rs`, so that the arrow runs one way: the loop uses
/// the car, the car's module does not call the loop).
impl Car {
    /// Race `opts.laps` laps of `track` from a standing start.
    pub fn race(&self, track: &Track, strategy: &Strategy, opts: &RaceOptions) -> RaceResult {
        race(self, track, strategy, None, opts)
    }

    /// The band (`on_kmh`, `off_kmh`) and its `finish` variants, one result
    /// per distance of `finish_m` (0: the plain band), each bit-identical to
    /// its own [`Car::race`]: the band is raced once and every variant
    /// resumes from where its rule can first matter.
    pub fn race_finish_variants(
        &self,
        track: &Track,
        band: (f64, f64),
        finish_m: &[f64],
        opts: &RaceOptions,
    ) -> Vec<RaceResult> {
        race_finish_variants(self, track, band, finish_m, opts)
    }

    /// Race with the engine on exactly over the given race-distance intervals
    /// [from, to) (a burn map), off elsewhere.
    pub fn race_schedule(
        &self,
        track: &Track,
        on_intervals: &[(f64, f64)],
        opts: &RaceOptions,
    ) -> RaceResult {
        race(self, track, &SCHEDULE_BAND, Some(on_intervals), opts)
    }

    /// As [`Car::race_schedule`], an electric car at `throttles[i]` (0–1)
    /// over interval i (an engine car's throttle is 1 throughout).
    pub fn race_schedule_at(
        &self,
        track: &Track,
        on_intervals: &[(f64, f64)],
        throttles: &[f64],
        opts: &RaceOptions,
    ) -> RaceResult {
        race_levels(self, track, on_intervals, throttles, opts)
    }
}

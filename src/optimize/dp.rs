//! Optimal engine on/off control by dynamic programming over (distance,
//! speed, engine state).
//!
//! The race is cut into stations every `station_m`; at each the driver keeps
//! the engine on or off until the next. A reduced model gives, for every
//! station, speed level and decision, the speed at the next station, the
//! time and the fuel (the vehicle's full force model at the station's
//! midpoint, integrated in v² over the station); every off→on switch is
//! charged the fuel per start. The clutch's 0.3 s take-up is left out of the
//! reduced model: it delivers less work at about the same efficiency, so it
//! costs little (charging it half the burn rate, tried, made the schedules
//! worse in the full simulator: 1330 against 1340 km/L). The cost is
//! fuel + λ·time; λ, the price of time, is found by bisection so that the
//! schedule meets the mean-speed limit — in the **full simulator**, which
//! runs every candidate schedule and whose figures are the ones reported.

use super::Evaluated;
use crate::sim::race::{Car, RaceOptions, RaceResult};
use crate::sim::track::Track;
use crate::sim::vehicle::Lean;
use crate::units::KMH_PER_MPS;
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
/// The dynamic programme's race and grid.
pub struct DpOptions {
    pub station_m: f64,
    pub v_max_kmh: f64,
    pub dv_kmh: f64,
    pub laps: u32,
    pub margin_kmh: f64,
    /// A burn lasts at least this far, m (0: one station). A driver cannot
    /// start and stop an engine every 25 m; the DP then keeps the engine on
    /// for at least ⌈min_burn_m/station⌉ stations after every start.
    pub min_burn_m: f64,
    /// The same burn positions every lap after the first: the schedule a
    /// driver can learn (see [`solve_lap_invariant`]).
    pub lap_invariant: bool,
    /// An electric car's second throttle level, 0–1, beside its own: the
    /// decisions are then off, on at the car's throttle, and on at this one
    /// (`None`: off and on only; an engine car has no other level).
    pub second_throttle: Option<f64>,
    /// The station length of the lap-invariant DP, m. A repeated lap
    /// changes every lap at once, so its mean speed moves in steps of one
    /// station's burn × laps; 5 m, from the study in `tests/it/optimize.rs`
    /// (25 / 12.5 / 10 / 5 / 2.5 m: 1215 / 1271 / 1295 / 1286 / 1304 km/L
    /// at 32.3 / 31.0 / 30.7 / 30.8 / 30.4 km/h on Lausitz).
    pub lap_station_m: f64,
}

impl Default for DpOptions {
    fn default() -> Self {
        DpOptions {
            station_m: 25.0,
            v_max_kmh: 45.0,
            dv_kmh: 0.25,
            laps: 7,
            margin_kmh: 0.3,
            min_burn_m: 0.0,
            lap_invariant: false,
            second_throttle: None,
            lap_station_m: 5.0,
        }
    }
}

/// Transition of one station: next speed (m/s), time (s), fuel (L); None = stalls.
#[derive(Debug, Clone, Copy)]
struct Step {
    v_next: f64,
    dt: f64,
    fuel: f64,
}

/// `lean`: the car's per-car force constants, built once per DP, not per transition.
/// Inlined: the table build calls it ~330k times.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn transition(
    car: &Car,
    lean: &Lean,
    track: &Track,
    s_mid: f64,
    ds: f64,
    v0: f64,
    on: bool,
) -> Option<Step> {
    let veh = &car.vehicle;
    let p = track.at(s_mid, 0);
    let lap_x = s_mid.rem_euclid(track.lap_m);
    let accel = |v: f64| -> (f64, f64) {
        let v = v.max(0.0);
        // The clutch long taken up (1e6 s after the start).
        let d = car.drive_at(v, on, 1e6);
        let f = veh.forces_with(lean, v, &p, lap_x, d.wheel_torque_nm, on, 0.0);
        let fuel_rate = d.spend_rate();
        let a = if v <= 0.0 {
            f.accel_mps2.max(0.0)
        } else {
            f.accel_mps2
        };
        (a, fuel_rate)
    };
    // d(v²)/ds = 2a: midpoint rule in v².
    let e0 = v0 * v0;
    let (a0, _) = accel(v0);
    let e_mid = e0 + a0 * ds;
    if e_mid <= 0.0 {
        return None;
    }
    let v_mid = e_mid.sqrt();
    let (a_mid, fuel_rate) = accel(v_mid);
    let e1 = e0 + 2.0 * a_mid * ds;
    if e1 <= 1e-6 {
        return None;
    }
    let v1 = e1.sqrt();
    let dt = 2.0 * ds / (v0 + v1);
    Some(Step {
        v_next: v1,
        dt,
        fuel: fuel_rate * dt,
    })
}

impl DpResult {
    /// The DP's schedule as a plan a race command follows (with its throttles).
    pub fn plan(&self) -> crate::sim::race::Plan {
        crate::sim::race::Plan::Schedule(crate::sim::race::Schedule {
            kind: "schedule".into(),
            on_intervals: self.schedule.clone(),
            throttle_pct: self.throttle_pct.clone(),
        })
    }
}

/// The DP's answer, run in the full simulator.
#[derive(Debug, Clone, Serialize)]
pub struct DpResult {
    /// Engine-on intervals of race distance, m.
    pub schedule: Vec<(f64, f64)>,
    /// An electric car's throttle over each interval, % (with a second
    /// throttle level; absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub throttle_pct: Option<Vec<f64>>,
    /// With `lap_invariant`: the lap driven after the first.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lap_pattern: Option<LapPattern>,
    /// The price of time, L/s (kWh/s for an electric car).
    pub lambda: f64,
    /// The reduced model's own estimate (not reported as the result); null
    /// for an electric car, whose estimate is `reduced_km_per_kwh`.
    pub reduced_km_per_l: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reduced_km_per_kwh: Option<f64>,
    pub evaluated: usize,
    pub seconds: f64,
    pub full: Evaluated,
    #[serde(skip)]
    pub race: Option<RaceResult>,
}

struct Tables {
    n_st: usize,
    n_v: usize,
    dv: f64,
    /// [station][v][u] transitions: u = 0 off, 1 on, 2 on at the second throttle.
    steps: Vec<[Option<Step>; DECISIONS]>,
    /// The car's per-car force constants (the forward pass's live transitions use them too).
    lean: Lean,
    /// The car at the second throttle level (decision 2), if there is one.
    second: Option<Car>,
}

/// Decisions at most: off, on, on at the second throttle.
const DECISIONS: usize = 3;

impl Tables {
    fn idx(&self, i: usize, k: usize) -> usize {
        i * self.n_v + k
    }

    /// How many decisions there are (2 without a second throttle).
    fn decisions(&self) -> usize {
        if self.second.is_some() {
            3
        } else {
            2
        }
    }

    /// The car that decision `u` drives.
    fn car_for<'c>(&'c self, car: &'c Car, u: usize) -> &'c Car {
        match (u, &self.second) {
            (2, Some(c)) => c,
            _ => car,
        }
    }
}

/// The transition tables of `n_st` stations of `ds` from the start line.
fn build(car: &Car, track: &Track, o: &DpOptions, n_st: usize, ds: f64) -> Tables {
    use rayon::prelude::*;
    let dv = o.dv_kmh / KMH_PER_MPS;
    let n_v = (o.v_max_kmh / o.dv_kmh).round() as usize + 1;
    let lean = car.vehicle.lean();
    let second = o
        .second_throttle
        .and_then(|u| car.clone().with_throttle(u).ok())
        .filter(|_| car.electric().is_some());
    let steps: Vec<[Option<Step>; DECISIONS]> = (0..n_st * n_v)
        .into_par_iter()
        .map(|j| {
            let (i, k) = (j / n_v, j % n_v);
            let s_mid = (i as f64 + 0.5) * ds;
            let v = k as f64 * dv;
            [
                transition(car, &lean, track, s_mid, ds, v, false),
                transition(car, &lean, track, s_mid, ds, v, true),
                second
                    .as_ref()
                    .and_then(|c| transition(c, &lean, track, s_mid, ds, v, true)),
            ]
        })
        .collect();
    Tables {
        n_st,
        n_v,
        dv,
        steps,
        lean,
        second,
    }
}

/// Value at an off-grid speed by linear interpolation.
fn interp(j: &[f64], dv: f64, v: f64) -> f64 {
    let x = (v / dv).max(0.0);
    let k = x.floor() as usize;
    if k + 1 >= j.len() {
        return j[j.len() - 1] + 1e3 * (x - (j.len() - 1) as f64).max(0.0);
    }
    let u = x - k as f64;
    j[k] * (1.0 - u) + j[k + 1] * u
}

/// The engine's state in the DP: 0 off; 1..=m on, the count of stations
/// since the start (m: free to stop). With `m` = 1 it is plain on/off.
/// The decision u (0 off, 1 on) allowed in state `e`, and the state it leads to.
fn next_state(e: usize, u: usize, m: usize) -> Option<usize> {
    match (e, u.min(1)) {
        (0, 0) => Some(0),
        (0, 1) => Some(1),
        (e, 0) if e >= m => Some(0),
        (_, 0) => None, // still inside the minimum burn
        (e, _) => Some((e + 1).min(m)),
    }
}

/// Cost to go from each station, state and speed level, given the cost
/// `terminal[e][k]` at the last station: J[i][e][k] = min over u of
/// fuel + λ·dt + (start fuel on an off→on switch) + J[i+1][e'][v_next].
// The loops index several tables with the same station, speed and state indices.
#[allow(clippy::needless_range_loop)]
fn backward(
    t: &Tables,
    start_fuel: f64,
    lambda: f64,
    m: usize,
    terminal: Vec<Vec<f64>>,
) -> Vec<Vec<Vec<f64>>> {
    let states = m + 1;
    let mut j_all = vec![vec![]; t.n_st + 1];
    j_all[t.n_st] = terminal;
    for i in (0..t.n_st).rev() {
        let mut cur = vec![vec![STUCK; t.n_v]; states];
        for k in 0..t.n_v {
            for e in 0..states {
                for u in 0..t.decisions() {
                    let Some(next) = next_state(e, u, m) else {
                        continue;
                    };
                    if let Some(st) = t.steps[t.idx(i, k)][u] {
                        let start = if u >= 1 && e == 0 { start_fuel } else { 0.0 };
                        let c = st.fuel
                            + lambda * st.dt
                            + start
                            + interp(&j_all[i + 1][next], t.dv, st.v_next);
                        if c < cur[e][k] {
                            cur[e][k] = c;
                        }
                    }
                }
            }
        }
        j_all[i] = cur;
    }
    j_all
}

/// Cost of a state that cannot go on (the car stalls).
const STUCK: f64 = 1e9;

/// The car between stations in the forward passes: speed, engine state,
/// reduced-model fuel and time so far.
#[derive(Debug, Clone, Copy, Default)]
struct Rolling {
    v: f64,
    e: usize,
    fuel: f64,
    time: f64,
}

impl Rolling {
    /// One station from `s0` (race distance) with decision `u`; None when
    /// the car stalls or `u` is not allowed in its state.
    fn advance(
        &mut self,
        t: &Tables,
        car: &Car,
        track: &Track,
        (s0, ds): (f64, f64),
        u: usize,
        m: usize,
    ) -> Option<()> {
        let next = next_state(self.e, u, m)?;
        let step = transition(
            t.car_for(car, u),
            &t.lean,
            track,
            s0 + 0.5 * ds,
            ds,
            self.v,
            u >= 1,
        )?;
        self.apply(car, &Decision { u, next, step });
        Some(())
    }

    /// Take decision `d`: its step, the start fuel of an off→on switch, its next state.
    fn apply(&mut self, car: &Car, d: &Decision) {
        self.fuel += d.step.fuel + start_fuel(car, self.e, d.u);
        self.time += d.step.dt;
        self.v = d.step.v_next;
        self.e = d.next;
    }

    /// The decision at station `i` (start `s0`) that minimises the cost to
    /// go `j_next` (the table of station i + 1), decided at the actual
    /// off-grid speed with live transitions.
    #[allow(clippy::too_many_arguments)]
    fn decide(
        &self,
        t: &Tables,
        car: &Car,
        track: &Track,
        (s0, ds): (f64, f64),
        lambda: f64,
        m: usize,
        j_next: &[Vec<f64>],
    ) -> Option<Decision> {
        let mut best: Option<(f64, Decision)> = None;
        for u in 0..t.decisions() {
            let Some(next) = next_state(self.e, u, m) else {
                continue;
            };
            let drives = t.car_for(car, u);
            if let Some(step) =
                transition(drives, &t.lean, track, s0 + 0.5 * ds, ds, self.v, u >= 1)
            {
                let c = step.fuel
                    + lambda * step.dt
                    + start_fuel(car, self.e, u)
                    + interp(&j_next[next], t.dv, step.v_next);
                if best.as_ref().is_none_or(|b| c < b.0) {
                    best = Some((c, Decision { u, next, step }));
                }
            }
        }
        best.map(|b| b.1)
    }
}

/// A decision in the forward pass: `u` (0 off, 1 on), the engine state it
/// leads to, and its step.
struct Decision {
    u: usize,
    next: usize,
    step: Step,
}

/// The fuel charged for decision `u` in engine state `e`: the start fuel on an off→on switch.
fn start_fuel(car: &Car, e: usize, u: usize) -> f64 {
    if u >= 1 && e == 0 {
        car.start_fuel_l()
    } else {
        0.0
    }
}

/// Engine-on intervals of race distance from per-station decisions.
fn intervals(decisions: &[usize], ds: f64) -> Vec<(f64, f64)> {
    intervals_with_levels(decisions, ds).0
}

/// The on intervals and each one's decision (1 or 2: which throttle); a
/// change of throttle while on closes one interval and opens the next.
fn intervals_with_levels(decisions: &[usize], ds: f64) -> (Vec<(f64, f64)>, Vec<usize>) {
    let (mut schedule, mut levels) = (Vec::new(), Vec::new());
    let mut on_from: Option<(f64, usize)> = None;
    for (i, &u) in decisions.iter().enumerate() {
        let s0 = i as f64 * ds;
        match on_from {
            Some((a, level)) if u != level => {
                schedule.push((a, s0));
                levels.push(level);
                on_from = (u >= 1).then_some((s0, u));
            }
            None if u >= 1 => on_from = Some((s0, u)),
            _ => {}
        }
    }
    if let Some((a, level)) = on_from {
        schedule.push((a, decisions.len() as f64 * ds));
        levels.push(level);
    }
    (schedule, levels)
}

/// Backward pass for one λ; then the forward pass from a standing start,
/// deciding at the actual (off-grid) speed with live transitions.
fn solve(
    t: &Tables,
    car: &Car,
    track: &Track,
    ds: f64,
    lambda: f64,
    m: usize,
) -> (Vec<(f64, f64)>, Vec<usize>, f64, f64) {
    let terminal = vec![vec![0.0; t.n_v]; m + 1];
    let j_all = backward(t, car.start_fuel_l(), lambda, m, terminal);
    let mut car_state = Rolling::default();
    let mut decisions = Vec::with_capacity(t.n_st);
    for i in 0..t.n_st {
        let at = (i as f64 * ds, ds);
        let Some(d) = car_state.decide(t, car, track, at, lambda, m, &j_all[i + 1]) else {
            break;
        };
        car_state.apply(car, &d);
        decisions.push(d.u);
    }
    let (schedule, levels) = intervals_with_levels(&decisions, ds);
    (schedule, levels, car_state.fuel, car_state.time)
}

/// What the lap-invariant DP found besides its schedule.
#[derive(Debug, Clone, Serialize)]
pub struct LapPattern {
    /// Engine-on intervals of one lap after the first, lap position in m
    /// (a burn across the line ends past the lap length).
    pub lap_burns: Vec<(f64, f64)>,
    /// The distinct laps the stationary policy drove in `ORBIT_LAPS` laps
    /// after its launch (1: it settled on one), of which this was the best
    /// to repeat.
    pub distinct_laps: usize,
    /// Backward laps of relative value iteration until convergence.
    pub value_iterations: usize,
}

/// Backward laps of value iteration at most.
const VALUE_LAPS: usize = 200;
/// Laps the stationary policy is driven from rest to collect the laps it drives.
const ORBIT_LAPS: usize = 20;

/// The lap-invariant schedule for one λ. The tables hold one lap. Relative
/// value iteration (Puterman 1994, § 8.5.5): the lap's backward pass is
/// repeated, its cost at the lap's start (less its value at rest, engine
/// off) becoming the next pass's cost at the lap's end, until the
/// difference between passes is the same in every reachable state to
/// 1e-9 of a lap's cost: the stationary policy of the least average cost
/// per lap. It is driven from a standing start for `ORBIT_LAPS` laps; the
/// first is the launch, and of the laps after it the one whose repetition
/// costs the race least (fuel + λ·time in the reduced model) is driven on
/// every lap after the first. A burn shorter than the minimum where the
/// launch meets the repeated lap is lengthened to it.
#[allow(clippy::type_complexity)]
fn solve_lap_invariant(
    t: &Tables,
    car: &Car,
    track: &Track,
    ds: f64,
    lambda: f64,
    m: usize,
    laps: u32,
) -> (Vec<(f64, f64)>, Vec<usize>, f64, f64, LapPattern) {
    let start_fuel = car.start_fuel_l();
    let mut end = vec![vec![0.0; t.n_v]; m + 1];
    let mut j_all = backward(t, start_fuel, lambda, m, end.clone());
    let mut value_iterations = 1;
    while value_iterations < VALUE_LAPS {
        let reference = j_all[0][0][0];
        let next_end: Vec<Vec<f64>> = j_all[0]
            .iter()
            .map(|row| row.iter().map(|c| c - reference).collect())
            .collect();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (a, b) in next_end.iter().flatten().zip(end.iter().flatten()) {
            if *a < STUCK / 2.0 && *b < STUCK / 2.0 {
                lo = lo.min(a - b);
                hi = hi.max(a - b);
            }
        }
        end = next_end;
        j_all = backward(t, start_fuel, lambda, m, end.clone());
        value_iterations += 1;
        let lap_cost = (j_all[0][0][0] - end[0][0]).abs();
        if hi - lo <= 1e-9 * lap_cost {
            break;
        }
    }
    // Drive the stationary policy from rest for ORBIT_LAPS laps.
    let n = t.n_st;
    let mut state = Rolling::default();
    let mut lap_decisions: Vec<Vec<usize>> = Vec::new();
    'laps: for _ in 0..ORBIT_LAPS {
        let mut d = Vec::with_capacity(n);
        for i in 0..n {
            let at = (i as f64 * ds, ds);
            let Some(decision) = state.decide(t, car, track, at, lambda, m, &j_all[i + 1]) else {
                break 'laps;
            };
            state.apply(car, &decision);
            d.push(decision.u);
        }
        lap_decisions.push(d);
    }
    let launch = lap_decisions.first().cloned().unwrap_or_default();
    let compose = |repeated: &[usize]| {
        let mut decisions = launch.clone();
        for _ in 1..laps {
            decisions.extend_from_slice(repeated);
        }
        lengthen_short_burns(&mut decisions, m);
        decisions
    };
    // The reduced model along a composed schedule: (fuel, time), None if it stalls.
    let drive = |decisions: &[usize]| {
        let mut state = Rolling::default();
        for (i, &u) in decisions.iter().enumerate() {
            state.advance(t, car, track, ((i % n) as f64 * ds, ds), u, 1)?;
        }
        Some((state.fuel, state.time))
    };
    // The policy need not settle on one lap (it may alternate between
    // patterns): of the distinct laps it drove after the launch, the one
    // whose repetition costs the race least.
    let mut candidates: Vec<&Vec<usize>> = lap_decisions.iter().skip(1).collect();
    candidates.sort();
    candidates.dedup();
    let best = candidates
        .iter()
        .filter_map(|c| {
            let decisions = compose(c);
            let (fuel, time) = drive(&decisions)?;
            Some((fuel + lambda * time, (*c).clone(), decisions, fuel, time))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let (repeated, decisions, fuel, time) = match best {
        Some((_, r, d, f, t)) => (r, d, f, t),
        None => {
            // One lap only, or nothing after the launch drives: the launch alone.
            let d = compose(&[]);
            let (f, t) = drive(&d).unwrap_or((0.0, 0.0));
            (vec![], d, f, t)
        }
    };
    let pattern = LapPattern {
        lap_burns: intervals(&repeated, ds),
        distinct_laps: candidates.len(),
        value_iterations,
    };
    let (schedule, levels) = intervals_with_levels(&decisions, ds);
    (schedule, levels, fuel, time, pattern)
}

/// Every burn lasts at least `m` stations (or runs to the end).
fn lengthen_short_burns(decisions: &mut [usize], m: usize) {
    let mut i = 0;
    while i < decisions.len() {
        if decisions[i] >= 1 && (i == 0 || decisions[i - 1] == 0) {
            let end = (i + m).min(decisions.len());
            let level = decisions[i];
            decisions[i..end]
                .iter_mut()
                .filter(|u| **u == 0)
                .for_each(|u| *u = level);
            i = end;
        } else {
            i += 1;
        }
    }
}

/// (λ, schedule, reduced fuel, full run) of the best admissible schedule.
type Found<S> = (f64, S, f64, RaceResult);

/// The price of time λ: bracketed by doubling until the full race meets the
/// mean speed `target`, bisected, then searched just below the bracket's top
/// (the full simulation's mean speed is a staircase in λ) for the cheapest
/// admissible schedule.
fn search_lambda<S>(
    run: &mut impl FnMut(f64) -> (S, f64, RaceResult),
    target: f64,
) -> Option<Found<S>> {
    // Bracket λ: more expensive time means faster driving.
    let (mut lo, mut hi) = (0.0f64, 1e-6f64);
    let mut best: Option<Found<S>> = None;
    for _ in 0..20 {
        let (sch, fuel, r) = run(hi);
        if r.valid && r.mean_speed_kmh >= target {
            best = Some((hi, sch, fuel, r));
            break;
        }
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        let (sch, fuel, r) = run(mid);
        if r.valid && r.mean_speed_kmh >= target {
            hi = mid;
            if best.as_ref().is_none_or(|b| r.economy() > b.3.economy()) {
                best = Some((mid, sch, fuel, r));
            }
        } else {
            lo = mid;
        }
        if (hi - lo) <= 1e-4 * hi {
            break;
        }
    }
    // The full simulation's mean speed is a staircase in λ: look just below the
    // bracket's top for a cheaper schedule that still meets the limit.
    let top = hi;
    for j in 1..=12 {
        let l = top * (1.0 - 0.004 * j as f64);
        let (sch, fuel, r) = run(l);
        if r.valid
            && r.mean_speed_kmh >= target
            && best.as_ref().is_none_or(|b| r.economy() > b.3.economy())
        {
            best = Some((l, sch, fuel, r));
        }
    }
    best
}

/// Optimize. Returns the schedule whose full-simulator run meets the mean
/// speed limit with the margin at the least fuel the bisection finds.
/// Fails when no price of time makes the car meet the mean-speed limit (a
/// sheet whose car cannot reach 30 km/h).
pub fn optimize(car: &Car, track: &Track, o: &DpOptions) -> Result<DpResult, String> {
    let t0 = std::time::Instant::now();
    let total = o.laps as f64 * track.lap_m;
    // Lap-invariant: a whole number of stations per lap, tables for one lap.
    let (n_st, ds) = if o.lap_invariant {
        let n = (track.lap_m / o.lap_station_m).round().max(1.0) as usize;
        (n, track.lap_m / n as f64)
    } else {
        let n = (total / o.station_m).round().max(1.0) as usize;
        (n, total / n as f64)
    };
    let tables = build(car, track, o, n_st, ds);
    let target = track.min_mean_kmh + o.margin_kmh;
    let opts = RaceOptions {
        laps: o.laps,
        ..RaceOptions::default()
    };
    let mut evaluated = 0;
    let min_stations = ((o.min_burn_m / ds).ceil() as usize).max(1);
    // Decision 1 drives at the car's own throttle, 2 at the second one.
    let own = car.electric().map_or(1.0, |e| e.throttle);
    let throttle_of = |level: usize| match (level, o.second_throttle) {
        (2, Some(u)) => u,
        _ => own,
    };
    let mut run = |lambda: f64| {
        let (sch, levels, fuel, p) = if o.lap_invariant {
            let (sch, levels, fuel, _, p) =
                solve_lap_invariant(&tables, car, track, ds, lambda, min_stations, o.laps);
            (sch, levels, fuel, Some(p))
        } else {
            let (sch, levels, fuel, _) = solve(&tables, car, track, ds, lambda, min_stations);
            (sch, levels, fuel, None)
        };
        let throttles: Option<Vec<f64>> = tables
            .second
            .as_ref()
            .map(|_| levels.iter().map(|&l| throttle_of(l)).collect());
        let r = match &throttles {
            Some(u) => car.race_schedule_at(track, &sch, u, &opts),
            None => car.race_schedule(track, &sch, &opts),
        };
        evaluated += 1;
        ((sch, p, throttles), fuel, r)
    };
    let best = search_lambda(&mut run, target);
    let (lambda, (schedule, lap_pattern, throttles), fuel, race) = best.ok_or_else(|| {
        if min_stations > 1 {
            format!(
                "no engine schedule on {} with burns of at least {} m meets the {target:.1} km/h mean speed: burns that long take the car past the DP's {} km/h speed grid; shorten --min-burn-m",
                track.name, o.min_burn_m, o.v_max_kmh
            )
        } else {
            format!(
                "no engine schedule on {}{} meets the {target:.1} km/h mean speed: the sheet's car is too slow for the rules on this track (check its engine and resistance keys, and the track's altitude)",
                track.name,
                track.file.as_ref().map(|f| format!(" ({f})")).unwrap_or_default()
            )
        }
    })?;
    Ok(DpResult {
        full: Evaluated {
            strategy: crate::sim::race::Strategy::Band {
                on_kmh: 0.0,
                off_kmh: 0.0,
            },
            km_per_l: race.km_per_l,
            km_per_kwh: race.km_per_kwh,
            economy: race.economy(),
            mean_speed_kmh: race.mean_speed_kmh,
            valid: race.valid,
            admissible: race.valid && race.mean_speed_kmh >= target,
        },
        reduced_km_per_l: if race.km_per_kwh.is_some() {
            f64::NAN
        } else {
            total / 1000.0 / fuel
        },
        reduced_km_per_kwh: race.km_per_kwh.map(|_| total / 1000.0 / fuel),
        schedule,
        throttle_pct: throttles.map(|u| u.iter().map(|x| x * 100.0).collect()),
        lap_pattern,
        lambda,
        evaluated,
        seconds: t0.elapsed().as_secs_f64(),
        race: Some(race),
    })
}

/// The burn map: per lap, where to start and stop the engine, with the speeds
/// the full simulation passes there.
#[derive(Debug, Clone, Serialize)]
pub struct Burn {
    pub lap: u32,
    pub start_m: f64,
    pub stop_m: f64,
    pub start_kmh: f64,
    pub stop_kmh: f64,
    /// An electric car's throttle over the burn, % (with throttle levels).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub throttle_pct: Option<f64>,
}

/// The burn map of `schedule`, with the speeds the full `race` (with history) passes at each start and stop.
pub fn burn_map(
    schedule: &[(f64, f64)],
    throttle_pct: Option<&[f64]>,
    track: &Track,
    race: &RaceResult,
) -> Vec<Burn> {
    // The history holds a sample at every switch, so a burn's ends are
    // samples; between samples the speed is interpolated in distance.
    let speed_at = |x: f64| {
        let h = &race.history;
        let k = h.partition_point(|s| s.distance_m < x);
        match (k.checked_sub(1).and_then(|j| h.get(j)), h.get(k)) {
            (Some(a), Some(b)) if b.distance_m > a.distance_m => {
                let u = (x - a.distance_m) / (b.distance_m - a.distance_m);
                a.speed_kmh + u * (b.speed_kmh - a.speed_kmh)
            }
            (_, Some(b)) => b.speed_kmh,
            (Some(a), None) => a.speed_kmh,
            (None, None) => f64::NAN,
        }
    };
    schedule
        .iter()
        .enumerate()
        .map(|(i, &(a, b))| Burn {
            lap: (a / track.lap_m).floor() as u32 + 1,
            start_m: a.rem_euclid(track.lap_m),
            stop_m: b - (a / track.lap_m).floor() * track.lap_m,
            start_kmh: speed_at(a),
            stop_kmh: speed_at(b),
            throttle_pct: throttle_pct.and_then(|u| u.get(i).copied()),
        })
        .collect()
}

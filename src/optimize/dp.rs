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
#[allow(clippy::too_many_arguments)]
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
        let fuel_rate = d.fuel_rate_l_s;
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

/// The DP's answer, run in the full simulator.
#[derive(Debug, Clone, Serialize)]
pub struct DpResult {
    /// Engine-on intervals of race distance, m.
    pub schedule: Vec<(f64, f64)>,
    /// The price of time, L/s.
    pub lambda: f64,
    /// The reduced model's own estimate (not reported as the result).
    pub reduced_km_per_l: f64,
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
    /// [station][v][u] transitions.
    steps: Vec<[Option<Step>; 2]>,
    /// The car's per-car force constants (the forward pass's live transitions use them too).
    lean: Lean,
}

impl Tables {
    fn idx(&self, i: usize, k: usize) -> usize {
        i * self.n_v + k
    }
}

fn build(car: &Car, track: &Track, o: &DpOptions) -> Tables {
    use rayon::prelude::*;
    let total = o.laps as f64 * track.lap_m;
    let n_st = (total / o.station_m).round() as usize;
    let ds = total / n_st as f64;
    let dv = o.dv_kmh / KMH_PER_MPS;
    let n_v = (o.v_max_kmh / o.dv_kmh).round() as usize + 1;
    let lean = car.vehicle.lean();
    let steps: Vec<[Option<Step>; 2]> = (0..n_st * n_v)
        .into_par_iter()
        .map(|j| {
            let (i, k) = (j / n_v, j % n_v);
            let s_mid = (i as f64 + 0.5) * ds;
            let v = k as f64 * dv;
            [
                transition(car, &lean, track, s_mid, ds, v, false),
                transition(car, &lean, track, s_mid, ds, v, true),
            ]
        })
        .collect();
    Tables {
        n_st,
        n_v,
        dv,
        steps,
        lean,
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
    match (e, u) {
        (0, 0) => Some(0),
        (0, 1) => Some(1),
        (e, 0) if e >= m => Some(0),
        (_, 0) => None, // still inside the minimum burn
        (e, _) => Some((e + 1).min(m)),
    }
}

/// Backward pass for one λ; then the forward pass from a standing start,
/// deciding at the actual (off-grid) speed with live transitions.
// The loops index several tables with the same station, speed and state indices.
#[allow(clippy::needless_range_loop)]
fn solve(
    t: &Tables,
    car: &Car,
    track: &Track,
    ds: f64,
    lambda: f64,
    m: usize,
) -> (Vec<(f64, f64)>, f64, f64) {
    const STUCK: f64 = 1e9;
    let start_fuel = car.engine.start_fuel_l;
    let states = m + 1;
    // J[i][e][k]: cost to go from station i at speed level k, engine state e.
    let mut j_all = vec![vec![vec![0.0; t.n_v]; states]; t.n_st + 1];
    for i in (0..t.n_st).rev() {
        let mut cur = vec![vec![STUCK; t.n_v]; states];
        for k in 0..t.n_v {
            for e in 0..states {
                for u in 0..2 {
                    let Some(next) = next_state(e, u, m) else {
                        continue;
                    };
                    if let Some(st) = t.steps[t.idx(i, k)][u] {
                        let start = if u == 1 && e == 0 { start_fuel } else { 0.0 };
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
    let (mut v, mut e, mut fuel, mut time) = (0.0f64, 0usize, 0.0, 0.0);
    let mut on_from: Option<f64> = None;
    let mut schedule = Vec::new();
    for i in 0..t.n_st {
        let s0 = i as f64 * ds;
        let mut best: Option<(f64, usize, usize, Step)> = None;
        for u in 0..2 {
            let Some(next) = next_state(e, u, m) else {
                continue;
            };
            if let Some(st) = transition(car, &t.lean, track, s0 + 0.5 * ds, ds, v, u == 1) {
                let start = if u == 1 && e == 0 { start_fuel } else { 0.0 };
                let c =
                    st.fuel + lambda * st.dt + start + interp(&j_all[i + 1][next], t.dv, st.v_next);
                if best.as_ref().is_none_or(|b| c < b.0) {
                    best = Some((c, u, next, st));
                }
            }
        }
        let Some((_, u, next, st)) = best else { break };
        match (u, on_from) {
            (1, None) => on_from = Some(s0),
            (0, Some(a)) => {
                schedule.push((a, s0));
                on_from = None;
            }
            _ => {}
        }
        fuel += st.fuel + if u == 1 && e == 0 { start_fuel } else { 0.0 };
        time += st.dt;
        v = st.v_next;
        e = next;
    }
    if let Some(a) = on_from {
        schedule.push((a, t.n_st as f64 * ds));
    }
    (schedule, fuel, time)
}

/// (λ, schedule, reduced fuel, full run) of the best admissible schedule.
type Found = (f64, Vec<(f64, f64)>, f64, RaceResult);

/// The price of time λ: bracketed by doubling until the full race meets the
/// mean speed `target`, bisected, then searched just below the bracket's top
/// (the full simulation's mean speed is a staircase in λ) for the cheapest
/// admissible schedule.
fn search_lambda(
    run: &mut impl FnMut(f64) -> (Vec<(f64, f64)>, f64, RaceResult),
    target: f64,
) -> Option<Found> {
    // Bracket λ: more expensive time means faster driving.
    let (mut lo, mut hi) = (0.0f64, 1e-6f64);
    let mut best: Option<Found> = None;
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
            if best.as_ref().is_none_or(|b| r.km_per_l > b.3.km_per_l) {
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
            && best.as_ref().is_none_or(|b| r.km_per_l > b.3.km_per_l)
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
    let tables = build(car, track, o);
    let total = o.laps as f64 * track.lap_m;
    let ds = total / tables.n_st as f64;
    let target = track.min_mean_kmh + o.margin_kmh;
    let opts = RaceOptions {
        laps: o.laps,
        ..RaceOptions::default()
    };
    let mut evaluated = 0;
    let min_stations = ((o.min_burn_m / ds).ceil() as usize).max(1);
    let mut run = |lambda: f64| {
        let (sch, fuel, _) = solve(&tables, car, track, ds, lambda, min_stations);
        let r = car.race_schedule(track, &sch, &opts);
        evaluated += 1;
        (sch, fuel, r)
    };
    let best = search_lambda(&mut run, target);
    let (lambda, schedule, fuel, race) = best.ok_or_else(|| {
        if min_stations > 1 {
            format!(
                "no engine schedule on {} with burns of at least {} m meets the {target:.1} km/h mean speed: burns that long take the car past the DP's {} km/h speed grid; shorten --min-burn-m",
                track.name, o.min_burn_m, o.v_max_kmh
            )
        } else {
            format!(
                "no engine schedule on {} meets the {target:.1} km/h mean speed: the sheet's car is too slow for the rules (check its engine and resistance keys)",
                track.name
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
            mean_speed_kmh: race.mean_speed_kmh,
            valid: race.valid,
            admissible: race.valid && race.mean_speed_kmh >= target,
        },
        reduced_km_per_l: total / 1000.0 / fuel,
        schedule,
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
}

/// The burn map of `schedule`, with the speeds the full `race` (with history) passes at each start and stop.
pub fn burn_map(schedule: &[(f64, f64)], track: &Track, race: &RaceResult) -> Vec<Burn> {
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
        .map(|&(a, b)| Burn {
            lap: (a / track.lap_m).floor() as u32 + 1,
            start_m: a.rem_euclid(track.lap_m),
            stop_m: b - (a / track.lap_m).floor() * track.lap_m,
            start_kmh: speed_at(a),
            stop_kmh: speed_at(b),
        })
        .collect()
}

//! The sheet's intervals through the simulator, and design what-ifs.
//!
//! Each parameter with a 95 % interval is drawn from a **normal distribution**
//! with σ its stored standard uncertainty (or the interval's half-width over
//! 1.96), truncated to the key's physical range (`io::ranges`: a slip or an
//! efficiency within 0–1; an assumed value within its plausible range), and
//! above 1e-3 of its value for quantities that must be positive; parameters a
//! fit reduced together are drawn correlated where the sheet stores their
//! correlation (`correlation: {other_key: ρ}` beside the value). Every draw is
//! a full race. Shares of the km/L variance: the draws' km/L regressed on the
//! standardized draws (km/L ≈ β₀ + Σβᵢ·zᵢ), share_i = βᵢ²/Σβ², and Σβ² is
//! compared with the Monte Carlo variance (their ratio is the linear part);
//! a parameter whose ±σ leaves the race unchanged (it does not enter the
//! model) has share exactly zero. An `assumed` value with an assumed
//! `range: [lo, hi]` (what `init` writes) is drawn too, the range read as a
//! 95 % interval, and its share is listed under the origin `assumed`. An
//! extension in the sheet (what `diagnose --apply` found) with a `ci95` is
//! drawn the same way, unclipped (an effect's value may have either sign),
//! and its share is listed as `extension EFFECT`.

use crate::sheet::Sheet;
use crate::sim::race::{Plan, RaceOptions};
use crate::sim::track::Track;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

/// A parameter with an uncertainty.
#[derive(Debug, Clone, Serialize)]
pub struct Uncertain {
    /// The sheet key, or `extension EFFECT` for an extension.
    pub key: String,
    pub value: f64,
    pub sigma: f64,
    /// The rig that measured it, or the source kind.
    pub origin: String,
    /// The extension's index in the sheet's `extensions` (None: a parameter).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extension: Option<usize>,
    /// Where a draw may fall: an assumed value's plausible range, else the
    /// key's physical range (`io::ranges`); unbounded for an extension.
    #[serde(skip)]
    pub bounds: [f64; 2],
}

impl Uncertain {
    /// `sheet` with this value set to `v` (a positive parameter kept above
    /// 1e-3 of its nominal value; an extension's value as drawn).
    pub(crate) fn set(&self, sheet: &mut Sheet, v: f64) {
        match self.extension {
            Some(i) => {
                if let Some(e) = sheet.extensions.get_mut(i).and_then(|e| e.as_object_mut()) {
                    e.insert("value".into(), v.into());
                }
            }
            None => {
                if let Some(p) = sheet.parameters.get_mut(&self.key) {
                    p.value = if self.value > 0.0 {
                        v.max(self.value * 1e-3)
                    } else {
                        v
                    };
                }
            }
        }
    }
}

/// σ of an assumed value from its assumed `range: [lo, hi]` (what `init`
/// writes), read as a 95 % interval: (hi − lo)/(2·1.96).
fn assumed_sigma(p: &crate::sheet::Parameter) -> Option<f64> {
    assumed_range(p).map(|[lo, hi]| (hi - lo) / (2.0 * 1.96))
}

/// An assumed value's assumed `range: [lo, hi]`, where it has one.
fn assumed_range(p: &crate::sheet::Parameter) -> Option<[f64; 2]> {
    if p.source.kind != crate::sheet::SourceKind::Assumed {
        return None;
    }
    let r = p.extra.get("range")?.as_array()?;
    let (lo, hi) = (r.first()?.as_f64()?, r.get(1)?.as_f64()?);
    (hi > lo).then_some([lo, hi])
}

/// The sheet's values with an uncertainty, each with its σ and origin: a
/// measured or fitted interval, or an assumed value's assumed range (origin
/// `assumed`, so that its share of the variance is listed apart).
pub(crate) fn uncertain_parameters(sheet: &Sheet) -> Vec<Uncertain> {
    let parameters = sheet.parameters.iter().filter_map(|(k, p)| {
        let measured = p.standard_uncertainty();
        let sigma = measured.or_else(|| assumed_sigma(p))?;
        let hard = crate::ranges::sheet_range(k, &p.unit)
            .map_or([f64::NEG_INFINITY, f64::INFINITY], |r| [r.lo, r.hi]);
        let bounds = match (measured, assumed_range(p)) {
            (None, Some([lo, hi])) => [lo.max(hard[0]), hi.min(hard[1])],
            _ => hard,
        };
        (sigma > 0.0 && sigma.is_finite()).then(|| Uncertain {
            bounds,
            key: k.clone(),
            value: p.value,
            sigma,
            origin: {
                let o = p
                    .source
                    .rig
                    .clone()
                    .unwrap_or_else(|| format!("{:?}", p.source.kind).to_lowercase());
                match &p.source.provenance {
                    Some(pr) if p.source.not_measured() => {
                        format!("{o}, {} data", pr.to_uppercase())
                    }
                    _ => o,
                }
            },
            extension: None,
        })
    });
    parameters.chain(uncertain_extensions(sheet)).collect()
}

/// The sheet's extensions with a `ci95`, σ its half-width over 1.96; the
/// origin is the extension's `source.kind` (`fitted` for a diagnosis).
fn uncertain_extensions(sheet: &Sheet) -> impl Iterator<Item = Uncertain> + '_ {
    sheet.extensions.iter().enumerate().filter_map(|(i, e)| {
        let effect = e.get("effect")?.as_str()?;
        let value = e.get("value")?.as_f64()?;
        let ci = e.get("ci95")?.as_array()?;
        let (lo, hi) = (ci.first()?.as_f64()?, ci.get(1)?.as_f64()?);
        let sigma = (hi - lo) / (2.0 * 1.96);
        (sigma > 0.0 && sigma.is_finite()).then(|| Uncertain {
            key: format!("extension {effect}"),
            value,
            sigma,
            origin: e
                .pointer("/source/kind")
                .and_then(|k| k.as_str())
                .unwrap_or("fitted")
                .to_string(),
            extension: Some(i),
            bounds: [f64::NEG_INFINITY, f64::INFINITY],
        })
    })
}

/// Correlations stored in the sheet between uncertain parameters: (i, j, ρ).
fn correlations(sheet: &Sheet, params: &[Uncertain]) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    for (i, u) in params.iter().enumerate() {
        if let Some(map) = sheet
            .get(&u.key)
            .and_then(|p| p.extra.get("correlation"))
            .and_then(|v| v.as_object())
        {
            for (other, rho) in map {
                if let (Some(j), Some(r)) =
                    (params.iter().position(|p| &p.key == other), rho.as_f64())
                {
                    if j != i && r.abs() < 1.0 {
                        // Applied in draw order: the later one is made to follow the earlier.
                        out.push((i.min(j), i.max(j), r));
                    }
                }
            }
        }
    }
    out
}

/// `n` draws of standard-normal vectors with the stored correlations applied.
fn draws(n: usize, params: &[Uncertain], corr: &[(usize, usize, f64)], seed: u64) -> Vec<Vec<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let mut z: Vec<f64> = params
                .iter()
                .map(|_| StandardNormal.sample(&mut rng))
                .collect();
            for &(i, j, r) in corr {
                z[j] = r * z[i] + (1.0 - r * r).sqrt() * z[j];
            }
            truncate(&mut z, params, &mut rng);
            z
        })
        .collect()
}

/// Each standardized draw held to its parameter's bounds (a truncated
/// normal, by rejection: a component outside is drawn again, alone, so a
/// redrawn component loses its stored correlation; after 1000 misses it is
/// held at the nearer bound). A slip or an efficiency is never drawn
/// negative or above 1, an assumed value never outside its plausible range.
fn truncate(z: &mut [f64], params: &[Uncertain], rng: &mut StdRng) {
    for (zi, u) in z.iter_mut().zip(params) {
        let [lo, hi] = u.bounds.map(|b| (b - u.value) / u.sigma);
        if !(lo <= 0.0 && 0.0 <= hi) {
            // The value itself is outside its bounds: leave it to the sheet's check.
            continue;
        }
        let mut tries = 0;
        while !(lo <= *zi && *zi <= hi) && tries < 1000 {
            *zi = StandardNormal.sample(rng);
            tries += 1;
        }
        *zi = zi.clamp(lo, hi);
    }
}

/// A sheet with the draw applied (see [`Uncertain::set`]), each calibrated
/// value following the assumed values it was fitted through
/// ([`follow_calibrations`]); why not, where a calibration cannot follow.
fn drawn_sheet(base: &Sheet, params: &[Uncertain], z: &[f64]) -> Result<Sheet, String> {
    let mut s = base.clone();
    for (u, zi) in params.iter().zip(z) {
        u.set(&mut s, u.value + u.sigma * zi);
    }
    follow_calibrations(&mut s, base)?;
    Ok(s)
}

/// The sheet key of a calibrated value's dependences (`calibrate --log`).
pub const CONDITIONAL_ON: &str = "conditional_on";

/// A calibrated value's dependence on the values it was fitted through
/// (issue 29 item 8): `calibrate --log` fits `engine_efficiency_peak` to the
/// logged fuel *given* the assumed engine shape. Drawn independently, the
/// shape and the calibrated η count the shape's uncertainty twice (the log
/// pins their combination). So the calibration stores how long the log's
/// burns ran at each speed (`conditional_on.burn_time_at_speed`, a
/// sufficient statistic: [`crate::sim::calibrate::burn_time_at_speed`]),
/// and here each value with such a record is scaled by the ratio of the
/// drawn car's full-load fuel at those speeds to the sheet's car's (both
/// at the sheet's η): exactly the η a refit on the same log would give at
/// the drawn shape (up to the 0.5 km/h bins), whatever the keys that moved
/// it (torque curve, efficiency map, gear, wheel, fuel). With a weighed
/// total (`--fuel-ml`) a drawn start fuel moves it too: η ∝ 1/(F − n·s).
/// η's own interval is the fit's, given the shape. A draw whose car burns
/// nothing at those speeds cannot follow: it is dropped with that reason.
pub fn follow_calibrations(sheet: &mut Sheet, base: &Sheet) -> Result<(), String> {
    let mut moves = Vec::new();
    for (k, p) in &base.parameters {
        let Some(dep) = p.extra.get(CONDITIONAL_ON) else {
            continue;
        };
        let Some(profile) = burn_profile(dep) else {
            continue;
        };
        let moved = sheet
            .parameters
            .iter()
            .any(|(x, q)| x != k && base.get(x).is_none_or(|b| b.value != q.value));
        if !moved {
            continue;
        }
        // Both cars at the sheet's η: only the shape differs.
        let mut at_base_eta = sheet.clone();
        if let Some(q) = at_base_eta.parameters.get_mut(k) {
            q.value = p.value;
        }
        let cannot = |why: &str| format!("`{k}` cannot follow this draw: {why}");
        let car =
            crate::sim::car_from_sheet(&at_base_eta, "draw").map_err(|e| cannot(&e.to_string()))?;
        let base_car =
            crate::sim::car_from_sheet(base, "sheet").map_err(|e| cannot(&e.to_string()))?;
        let mut factor =
            crate::sim::calibrate::fuel_ratio_at_burn_speeds(&profile, &car, &base_car)
                .ok_or_else(|| cannot("its car burns nothing at the calibration log's speeds"))?;
        if let Some(w) = dep.get("weighed") {
            let (fuel, starts) = (w["fuel_l"].as_f64(), w["starts"].as_f64());
            if let (Some(f), Some(n)) = (fuel, starts) {
                let (s_new, s_base) = (car.start_fuel_l(), base_car.start_fuel_l());
                let (a, b) = (f - n * s_base, f - n * s_new);
                if !(a > 0.0 && b > 0.0) {
                    return Err(cannot("its start fuel exceeds the weighed total"));
                }
                factor *= a / b;
            }
        }
        moves.push((k.clone(), factor));
    }
    for (k, factor) in moves {
        if let Some(p) = sheet.parameters.get_mut(&k) {
            p.value *= factor;
        }
    }
    Ok(())
}

/// A stored burn profile, (speed m/s, seconds).
fn burn_profile(dep: &serde_json::Value) -> Option<Vec<(f64, f64)>> {
    let b = dep.get("burn_time_at_speed")?;
    let v = b.get("speed_kmh")?.as_array()?;
    let w = b.get("seconds")?.as_array()?;
    (v.len() == w.len() && !v.is_empty()).then(|| {
        v.iter()
            .zip(w)
            .filter_map(|(v, w)| Some((v.as_f64()? / 3.6, w.as_f64()?)))
            .collect()
    })
}

/// The economy (km/kWh for an electric car, km/L otherwise) and mean speed
/// of the sheet's car, or `None` where it cannot race.
fn km_per_l(
    sheet: &Sheet,
    track: &Track,
    strategy: &Plan,
    opts: &RaceOptions,
) -> Option<(f64, f64)> {
    race_of_draw(sheet, track, strategy, opts)
        .ok()
        .map(|r| (r.economy, r.mean_speed_kmh))
}

/// A drawn car's race: its economy, mean speed and whether it met the rules.
#[derive(Debug, Clone, Copy)]
struct Raced {
    economy: f64,
    mean_speed_kmh: f64,
    valid: bool,
}

/// The race of a drawn sheet, or why the draw could not race (issue 29 item
/// 5): its car cannot be built, or the race did not finish (stalled, out of
/// time, a non-finite speed), or it spent nothing. Such a draw has no km/L:
/// it is dropped and counted, never counted as 0.
fn race_of_draw(
    sheet: &Sheet,
    track: &Track,
    strategy: &Plan,
    opts: &RaceOptions,
) -> Result<Raced, String> {
    let car = crate::sim::car_from_sheet(sheet, "draw").map_err(|e| {
        // Grouped by the key at fault, not by the drawn value.
        let e = e.to_string();
        match e.split('`').nth(1) {
            Some(key) => format!("the car cannot be built (`{key}`)"),
            None => format!("the car cannot be built ({})", first_clause(&e)),
        }
    })?;
    let r = car.race_plan(track, strategy, opts);
    if !r.finished(track, opts.laps) {
        let why = r.invalid.as_deref().unwrap_or("did not finish");
        return Err(first_clause(why));
    }
    let k = r.economy();
    if !(k.is_finite() && k > 0.0) {
        return Err("the race spent nothing".into());
    }
    Ok(Raced {
        economy: k,
        mean_speed_kmh: r.mean_speed_kmh,
        valid: r.valid,
    })
}

/// A reason without its place and numbers ("the car stalled at 0 m (10.3 s): …"
/// → "the car stalled"), so that draws failing the same way count together;
/// a stall with the drive off keeps its blame ("… with the drive off").
fn first_clause(why: &str) -> String {
    if why.contains(crate::sim::COASTED_TO_A_STOP) {
        return format!(
            "the car stalled {} (the strategy's burns end too soon)",
            crate::sim::COASTED_TO_A_STOP
        );
    }
    let cut = [" at ", ":", " (", ";"]
        .iter()
        .filter_map(|p| why.find(p))
        .min()
        .unwrap_or(why.len());
    why[..cut].trim().to_string()
}

/// The draws that could not race, by reason.
#[derive(Debug, Clone, Serialize, Default, PartialEq)]
pub struct Dropped {
    pub count: usize,
    /// Each reason and how many draws it dropped, most first.
    pub reasons: Vec<DroppedReason>,
}

/// One reason draws were dropped.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DroppedReason {
    pub reason: String,
    pub draws: usize,
}

impl Dropped {
    fn of(reasons: impl IntoIterator<Item = String>) -> Dropped {
        let mut counts: indexmap::IndexMap<String, usize> = indexmap::IndexMap::new();
        for r in reasons {
            *counts.entry(r).or_default() += 1;
        }
        let mut reasons: Vec<DroppedReason> = counts
            .into_iter()
            .map(|(reason, draws)| DroppedReason { reason, draws })
            .collect();
        reasons.sort_by_key(|r| std::cmp::Reverse(r.draws));
        Dropped {
            count: reasons.iter().map(|r| r.draws).sum(),
            reasons,
        }
    }

    /// "12 of 200 draws could not race (the car stalled: 10, …); they are not in the interval".
    pub fn sentence(&self, asked: usize) -> Option<String> {
        (self.count > 0).then(|| {
            let why: Vec<String> = self
                .reasons
                .iter()
                .map(|r| format!("{}: {}", r.reason, r.draws))
                .collect();
            format!(
                "{} of {asked} draws could not race ({}); they are left out of the interval, which is of the {} that raced",
                self.count,
                why.join(", "),
                asked - self.count
            )
        })
    }
}

/// Whether the sheet's car is electric (its economy in km/kWh).
fn is_electric(sheet: &Sheet) -> bool {
    matches!(
        crate::sim::powertrain_kind(sheet, "sheet"),
        Ok(crate::sim::PowertrainKind::Electric)
    )
}

/// The km/L and mean speed of the sheet's own car, or why there are none,
/// naming what is at fault (the sheet key that breaks the car, or the race).
fn nominal(
    which: &str,
    sheet: &Sheet,
    track: &Track,
    strategy: &Plan,
    opts: &RaceOptions,
) -> Result<(f64, f64), String> {
    let car = crate::sim::car_from_sheet(sheet, "sheet")
        .map_err(|e| format!("the {which} car cannot be built from the sheet: {e}"))?;
    let r = car.race_plan(track, strategy, opts);
    let k = r.economy();
    if k.is_finite() && k > 0.0 {
        Ok((k, r.mean_speed_kmh))
    } else {
        let why = r.invalid.as_deref().unwrap_or("nothing spent");
        let check = if why.contains(crate::sim::COASTED_TO_A_STOP) {
            "check the strategy: its burns end before the car can finish"
        } else {
            "check the sheet's drive and resistance keys, and the track's altitude there"
        };
        Err(format!(
            "the {which} car's race on {}{} gives {k} {} ({why}); {check}",
            track.name,
            track
                .file
                .as_ref()
                .map(|f| format!(" ({f})"))
                .unwrap_or_default(),
            r.economy_unit(),
        ))
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = q * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x.fract());
    if i + 1 < sorted.len() {
        sorted[i] + f * (sorted[i + 1] - sorted[i])
    } else {
        sorted[i]
    }
}

#[derive(Debug, Clone, Serialize)]
/// A nominal value and the 2.5/97.5 % percentiles of the draws.
pub struct Interval {
    pub value: f64,
    /// `null` in JSON where it has no width (nothing was drawn): no interval
    /// is known, and a zero-width one would say the value is exact (issue 29
    /// item 6; INTERFACE.md: "`ci95` is `null` where no interval is known").
    #[serde(serialize_with = "interval_or_null")]
    pub ci95: [f64; 2],
}

fn interval_or_null<S: serde::Serializer>(ci: &[f64; 2], s: S) -> Result<S::Ok, S::Error> {
    (ci[0] != ci[1]).then_some(ci).serialize(s)
}

fn summarize(mut v: Vec<f64>, nominal: f64) -> Interval {
    v.sort_by(f64::total_cmp);
    Interval {
        value: nominal,
        ci95: [percentile(&v, 0.025), percentile(&v, 0.975)],
    }
}

#[derive(Debug, Clone, Serialize)]
/// One parameter's share of the km/L variance.
pub struct Share {
    pub key: String,
    pub origin: String,
    /// Share of the (first-order) km/L variance: sensitivity² over the sum of them.
    pub share: f64,
    /// km/L change for +1σ: the slope of the regression of the draws' km/L on
    /// the standardized draws (the same slope the share is made of).
    pub sensitivity: f64,
    /// km/L change for +1σ at the nominal car alone (central difference at
    /// ±σ): differs from `sensitivity` where km/L is not linear over the
    /// draws' spread.
    pub local_sensitivity: f64,
}

#[derive(Debug, Clone, Serialize)]
/// How much halving one rig's intervals would narrow the km/L interval.
pub struct Improve {
    pub rig: String,
    /// Relative narrowing of the km/L 95 % interval if this rig's intervals were halved.
    pub interval_reduction: f64,
}

#[derive(Debug, Clone, Serialize)]
/// `uncertainty --json`.
pub struct UncertaintyResult {
    pub draws: usize,
    pub distribution: &'static str,
    /// km/L (null for an electric car).
    pub km_per_l: Option<Interval>,
    /// An electric car's km/kWh.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<Interval>,
    /// The economy either is, and its unit.
    #[serde(skip)]
    pub economy: Interval,
    #[serde(skip)]
    pub unit: &'static str,
    pub mean_speed_kmh: Interval,
    /// The draws asked for.
    pub draws_asked: usize,
    /// The draws that could not race, by reason (not in the interval, not in `draws`).
    pub dropped: Dropped,
    /// Of the draws that raced, the share that met the rules' mean speed.
    pub valid_fraction: f64,
    pub shares: Vec<Share>,
    /// Σ first-order variances over the Monte Carlo variance (≈ 1 when linear).
    pub linear_over_mc: f64,
    pub improve: Vec<Improve>,
    pub seconds: f64,
}

/// First-order sensitivities of km/L, per +1σ of each parameter, by central
/// differences at ±σ (the nominal km/L where a shifted sheet does not race).
fn sensitivities(
    sheet: &Sheet,
    track: &Track,
    strategy: &Plan,
    opts: &RaceOptions,
    params: &[Uncertain],
    k0: f64,
) -> Vec<f64> {
    params
        .par_iter()
        .map(|u| {
            let at = |d: f64| {
                let mut s = sheet.clone();
                u.set(&mut s, u.value + d);
                follow_calibrations(&mut s, sheet)
                    .ok()
                    .and_then(|_| km_per_l(&s, track, strategy, opts))
                    .map(|r| r.0)
                    .unwrap_or(k0)
            };
            (at(u.sigma) - at(-u.sigma)) / 2.0
        })
        .collect()
}

/// The regression of km/L on the standardized draws: β in km/L per σ (the
/// central differences where the draws are too few, 0 where a parameter has
/// no effect at all).
fn regression_on_draws(
    params: &[Uncertain],
    ks: &[f64],
    z_ok: &[&Vec<f64>],
    sens: &[f64],
) -> Vec<f64> {
    let np = params.len();
    let beta: Vec<f64> = if np > 0 && ks.len() > np + 2 {
        let x =
            nalgebra::DMatrix::from_fn(
                ks.len(),
                np + 1,
                |r, c| if c == 0 { 1.0 } else { z_ok[r][c - 1] },
            );
        let y = nalgebra::DVector::from_vec(ks.to_vec());
        match crate::fit::linear_least_squares("uncertainty shares", &x, &y) {
            Ok(f) => (0..np).map(|i| f.params[i + 1]).collect(),
            Err(_) => sens.to_vec(),
        }
    } else {
        sens.to_vec()
    };
    beta.iter()
        .zip(sens)
        .map(|(b, d)| if *d == 0.0 { 0.0 } else { *b })
        .collect()
}

/// Each parameter's share of the first-order variance, largest first, and
/// per rig or source the narrowing of the km/L interval if its intervals were halved.
fn shares_and_improve(
    params: &[Uncertain],
    beta: &[f64],
    sens: &[f64],
    total: f64,
) -> (Vec<Share>, Vec<Improve>) {
    let mut shares: Vec<Share> = params
        .iter()
        .zip(beta)
        .zip(sens)
        .map(|((u, b), d)| Share {
            key: u.key.clone(),
            origin: u.origin.clone(),
            share: if total > 0.0 { b * b / total } else { 0.0 },
            sensitivity: *b,
            local_sensitivity: *d,
        })
        .collect();
    shares.sort_by(|a, b| b.share.total_cmp(&a.share));
    let mut rigs: Vec<String> = params.iter().map(|u| u.origin.clone()).collect();
    rigs.sort();
    rigs.dedup();
    let mut improve: Vec<Improve> = rigs
        .into_iter()
        .map(|rig| {
            let own: f64 = params
                .iter()
                .zip(beta)
                .filter(|(u, _)| u.origin == rig)
                .map(|(_, d)| d * d)
                .sum();
            let after = (total - 0.75 * own).max(0.0);
            Improve {
                rig,
                interval_reduction: if total > 0.0 {
                    1.0 - (after / total).sqrt()
                } else {
                    0.0
                },
            }
        })
        .collect();
    improve.sort_by(|a, b| b.interval_reduction.total_cmp(&a.interval_reduction));
    (shares, improve)
}

/// Monte Carlo of `n` races with the sheet's values drawn from their intervals (stored correlations applied).
pub fn propagate(
    sheet: &Sheet,
    track: &Track,
    strategy: &Plan,
    opts: &RaceOptions,
    n: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<UncertaintyResult, String> {
    let t0 = std::time::Instant::now();
    let params = uncertain_parameters(sheet);
    let corr = correlations(sheet, &params);
    let (k0, v0) = nominal("nominal", sheet, track, strategy, opts)?;
    let zs = draws(n, &params, &corr, seed);
    let results: Vec<Result<Raced, String>> = zs
        .par_iter()
        .map(|z| {
            let r = drawn_sheet(sheet, &params, z)
                .and_then(|s| race_of_draw(&s, track, strategy, opts));
            progress();
            r
        })
        .collect();
    let mut dropped = vec![];
    // Each draw that raced, and its standardized draw.
    let mut ok: Vec<Raced> = vec![];
    let mut z_ok: Vec<&Vec<f64>> = vec![];
    for (r, z) in results.into_iter().zip(&zs) {
        match r {
            Ok(r) => {
                ok.push(r);
                z_ok.push(z);
            }
            Err(why) => dropped.push(why),
        }
    }
    let dropped = Dropped::of(dropped);
    let ks: Vec<f64> = ok.iter().map(|r| r.economy).collect();
    let vs: Vec<f64> = ok.iter().map(|r| r.mean_speed_kmh).collect();
    let valid_fraction = ok.iter().filter(|r| r.valid).count() as f64 / ok.len().max(1) as f64;
    // Equal draws have no spread: their sum's rounding (a mean of 20 equal
    // numbers need not be that number) must not make one.
    let spread = ks.iter().any(|&k| k != ks[0]);
    let var_mc = if ks.len() > 1 && spread {
        crate::fit::std_dev(&ks).powi(2)
    } else {
        0.0
    };
    let sens = sensitivities(sheet, track, strategy, opts, &params, k0);
    let beta = regression_on_draws(&params, &ks, &z_ok, &sens);
    let total: f64 = beta.iter().map(|b| b * b).sum();
    let (shares, improve) = shares_and_improve(&params, &beta, &sens, total);
    let economy = summarize(ks, k0);
    let electric = is_electric(sheet);
    Ok(UncertaintyResult {
        draws: ok.len(),
        distribution: "normal with σ = the stored standard uncertainty (or ci95 half-width / 1.96), truncated to the key's physical range (an assumed value to its plausible range); stored correlations applied",
        km_per_l: (!electric).then(|| economy.clone()),
        km_per_kwh: electric.then(|| economy.clone()),
        economy,
        unit: crate::sim::race::economy_unit(electric),
        mean_speed_kmh: summarize(vs, v0),
        draws_asked: n,
        dropped,
        valid_fraction,
        shares,
        linear_over_mc: if var_mc > 0.0 { total / var_mc } else { f64::NAN },
        improve,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

#[derive(Debug, Clone, Serialize)]
/// `whatif --json`: the change's paired km/L gain.
pub struct WhatIf {
    /// km/L before and after (null for an electric car).
    pub km_per_l_base: f64,
    pub km_per_l: f64,
    /// An electric car's km/kWh before and after.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh_base: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub km_per_kwh: Option<f64>,
    /// The economy (km/kWh or km/L) before and after, and its unit.
    #[serde(skip)]
    pub economy_base: f64,
    #[serde(skip)]
    pub economy: f64,
    #[serde(skip)]
    pub unit: &'static str,
    pub mean_speed_kmh_base: f64,
    pub mean_speed_kmh: f64,
    /// Fractional km/L change, with its interval over paired draws.
    pub gain: Interval,
    pub draws: usize,
    pub draws_asked: usize,
    /// The draw pairs where either car could not race, by reason (not in the interval).
    pub dropped: Dropped,
}

/// km/L change of `changed` against `base`, both under the same draws of the base's uncertainties.
pub fn what_if(
    base: &Sheet,
    changed: &Sheet,
    track: &Track,
    strategy: &Plan,
    opts: &RaceOptions,
    n: usize,
    seed: u64,
) -> Result<WhatIf, String> {
    let params = uncertain_parameters(base);
    let corr = correlations(base, &params);
    let (kb, vb) = nominal("current", base, track, strategy, opts)?;
    let (kc, vc) = nominal("changed", changed, track, strategy, opts)?;
    let zs = draws(n, &params, &corr, seed);
    // The changed keys keep their new value in every draw.
    let fixed: Vec<&str> = changed
        .parameters
        .iter()
        .filter(|(k, p)| base.get(k).map(|b| b.value != p.value).unwrap_or(true))
        .map(|(k, _)| k.as_str())
        .collect();
    let pairs: Vec<Result<f64, String>> = zs
        .par_iter()
        .map(|z| {
            let b = drawn_sheet(base, &params, z).map_err(|e| format!("current car: {e}"))?;
            let mut c =
                drawn_sheet(changed, &params, z).map_err(|e| format!("changed car: {e}"))?;
            for k in &fixed {
                if let (Some(p), Some(v)) = (c.parameters.get_mut(*k), changed.get(k)) {
                    p.value = v.value;
                }
            }
            let kb = race_of_draw(&b, track, strategy, opts)
                .map_err(|e| format!("current car: {e}"))?
                .economy;
            let kc = race_of_draw(&c, track, strategy, opts)
                .map_err(|e| format!("changed car: {e}"))?
                .economy;
            Ok(kc / kb - 1.0)
        })
        .collect();
    let (mut gains, mut why) = (vec![], vec![]);
    for p in pairs {
        match p {
            Ok(g) => gains.push(g),
            Err(e) => why.push(e),
        }
    }
    let n_ok = gains.len();
    let electric = is_electric(base);
    let l = |x: f64| if electric { f64::NAN } else { x };
    Ok(WhatIf {
        km_per_l_base: l(kb),
        km_per_l: l(kc),
        km_per_kwh_base: electric.then_some(kb),
        km_per_kwh: electric.then_some(kc),
        economy_base: kb,
        economy: kc,
        unit: crate::sim::race::economy_unit(electric),
        mean_speed_kmh_base: vb,
        mean_speed_kmh: vc,
        gain: summarize(gains, kc / kb - 1.0),
        draws: n_ok,
        draws_asked: n,
        dropped: Dropped::of(why),
    })
}

/// One sheet value that differs between two sheets, and what it alone does to km/L.
#[derive(Debug, Clone, Serialize)]
pub struct Move {
    pub key: String,
    pub unit: String,
    pub from: f64,
    pub to: f64,
    /// km/L of `base` with this one key set to `to`, less `base`'s km/L.
    pub km_per_l_change: f64,
}

/// Which values of `to_sheet` move km/L away from `base`'s, one at a time:
/// each key the simulator reads whose value differs, set alone in `base`,
/// largest change first. With the total (every key at once), the sum of the
/// single changes says how far the effects add.
pub fn sheet_moves(
    base: &Sheet,
    to_sheet: &Sheet,
    track: &Track,
    plan: &Plan,
    opts: &RaceOptions,
) -> Result<(f64, f64, Vec<Move>), String> {
    let (k_base, _) = nominal("report's", base, track, plan, opts)?;
    let (k_to, _) = nominal("measured", to_sheet, track, plan, opts)?;
    let keys: Vec<_> = crate::sim::keys::all_keys().collect();
    let mut moves: Vec<Move> = keys
        .par_iter()
        .filter_map(|spec| {
            let (a, b) = (base.get(spec.key)?, to_sheet.get(spec.key)?);
            if a.value == b.value || a.unit != b.unit {
                return None;
            }
            let mut one = base.clone();
            one.parameters.get_mut(spec.key)?.value = b.value;
            let k = km_per_l(&one, track, plan, opts)?.0;
            Some(Move {
                key: spec.key.into(),
                unit: a.unit.clone(),
                from: a.value,
                to: b.value,
                km_per_l_change: k - k_base,
            })
        })
        .collect();
    moves.sort_by(|x, y| y.km_per_l_change.abs().total_cmp(&x.km_per_l_change.abs()));
    Ok((k_base, k_to, moves))
}

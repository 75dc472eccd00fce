//! `vera-rig diagnose LOG`: where the sheet's model disagrees with a measured
//! run, the effect of the vocabulary that explains it, and the gain on laps
//! the fit did not see (issue 9).

use super::context::{display, Parameters};
use super::Output;
use crate::cli::Common;
use crate::diagnose::replay::{self, BeforeAfter, BeforeAfterMeasured};
use crate::diagnose::run::{self as dr, RunDiagnosis};
use crate::diagnose::Diagnosis;
use crate::io::measurements::{self, RunLog};
use crate::render::plot::Figure;
use crate::sheet::Sheet;
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

pub use crate::details::diagnose::*;

/// `diagnose --json`.
#[derive(Debug, Serialize)]
pub struct DiagnoseResult {
    pub command: &'static str,
    pub input: String,
    pub track: String,
    pub parameters: Parameters,
    pub diagnosis: Diagnosis,
    pub details: DiagnoseDetails,
}

/// Diagnose the run log `file` on `track_path`; with `apply` its effects go into the sheet's extensions.
pub fn run(
    common: &Common,
    file: &Path,
    track_path: &Path,
    apply: bool,
    columns: Option<&[String]>,
) -> Result<Output> {
    let input = display(file);
    let mut sheet = Sheet::read(&common.data)?;
    // Diagnose against the model without what an earlier run of this log added:
    // `--apply` replaces those extensions, it does not stack on them.
    sheet.extensions.retain(|e| {
        let source = e.get("source").and_then(|s| s.get("input"));
        source.and_then(|i| i.as_str()) != Some(input.as_str())
    });
    let car = crate::sim::check::checked_car(&sheet, &display(&common.data))
        .map_err(anyhow::Error::msg)?;
    let track = crate::io::read_track(track_path)?;
    let mut drive_notes = Vec::new();
    let (car, electric) = match car.electric() {
        Some(_) => {
            let (e, read_notes) =
                crate::powerlog::electric::read_electric_run(file, columns, || Ok(track.clone()))?;
            drive_notes.extend(read_notes);
            let (car, note) = car_at_log_throttle(&car, &e, file)?;
            drive_notes.extend(note);
            (car, Some(e))
        }
        None => {
            super::context::refuse_electric_log(common, file, columns)?;
            (car, None)
        }
    };
    let crate::gpslog::RaceLog { log, gps } = match &electric {
        Some(e) => crate::gpslog::RaceLog {
            log: e.run_log(),
            gps: None,
        },
        None => crate::gpslog::read_race_log(file, columns, &car, || Ok(track.clone()))?,
    };
    let electric_energy_wh = electric.as_ref().and(log.energy_between_gaps_wh());
    let d = dr::diagnose_run(&car, &track, &log, &input).map_err(|e| {
        // A model that cannot replay the log may be the sheet's fault: it is named too.
        if e.contains("the sheet's") {
            anyhow::anyhow!("{input}: {e} (the sheet: {})", display(&common.data))
        } else {
            anyhow::anyhow!("{input}: {e}")
        }
    })?;
    // Free replays with the fitted switch times: the sheet's model and the extended one.
    let switches = Some(d.switch_times.as_slice());
    let before = replay::replay(&car, &track, &log, &d.alignment, switches);
    let after = replay::replay(&d.extended_car, &track, &log, &d.alignment, switches);
    let race = replay::race_with_inferred_band(&car, &track, &log, &d);
    let details = DiagnoseDetails {
        method: "multiple shooting: every logged sample, arcs of about 20 s from fitted start speeds, switch times fitted inside their logged second",
        alignment: d.alignment.clone(),
        arcs: d.arcs,
        samples: d.samples,
        mean_speed_kmh: d.mean_speed_mps * 3.6,
        residual_rmse_kmh: d.residual_rmse_kmh,
        warnings: {
            let mut w = warnings(
                &d,
                &log,
                gps.as_ref(),
                track.plane.is_some() && track.curvature_se.is_none(),
            );
            w.extend(logged_drive_notes(d.logged_drive.as_ref()));
            w.append(&mut drive_notes);
            w
        },
        gps,
        log: log.summary(),
        cannot_show: d.cannot_show.clone(),
        replay: replay_details(&d, &log, &before, &after, electric_energy_wh),
        race,
        residual_speed_by_position_kmh: d.residual_by_position.clone(),
        trials: d.trials.clone(),
        extensions: d.extensions.clone(),
    };
    let track_name = display(track_path);
    let text = crate::render::text::diagnose_run(&input, &track_name, &d.diagnosis, &details);
    let figures = figures(&car, &track, log, &d, before, after);
    let result = DiagnoseResult {
        command: "diagnose",
        input: input.clone(),
        track: track_name,
        parameters: Parameters::new(),
        diagnosis: d.diagnosis.clone(),
        details,
    };
    let mut out = Output::new(&result, text)?.with_figures(figures);
    out.extensions = apply.then_some((input, d.extensions));
    Ok(out)
}

/// The diagnosis's four figures: every lap, where on the lap the found
/// forces act, the speeds, and the residual by lap position.
fn figures(
    car: &crate::sim::race::Car,
    track: &crate::sim::track::Track,
    log: RunLog,
    d: &RunDiagnosis,
    before: replay::Replay,
    after: replay::Replay,
) -> Vec<(String, Figure)> {
    let forces = replay::where_on_the_lap(car, &d.extended_car, track, &log, &d.alignment, 50.0);
    let named = d.diagnosis.effect_names();
    let effects = if named.is_empty() {
        "no effect found (the line: zero)".to_string()
    } else {
        named.join(" + ")
    };
    vec![
        (
            "diagnose-laps.svg".into(),
            Figure::DiagnoseLaps {
                log: log.clone(),
                alignment: d.alignment.clone(),
                before: before.clone(),
                after: after.clone(),
                lap_m: track.lap_m,
            },
        ),
        (
            "diagnose-where.svg".into(),
            Figure::DiagnoseWhere { forces, effects },
        ),
        (
            "diagnose-speed.svg".into(),
            Figure::DiagnoseSpeed {
                log,
                alignment: d.alignment.clone(),
                before,
                after,
            },
        ),
        (
            "diagnose-residual.svg".into(),
            Figure::DiagnoseResidual(d.residual_by_position.clone()),
        ),
    ]
}

/// The diagnosis's warnings and what the log reader left out.
fn warnings(
    d: &RunDiagnosis,
    log: &RunLog,
    gps: Option<&crate::gpslog::GpsSummary>,
    built_without_se: bool,
) -> Vec<String> {
    let mut w = gps.map(|g| g.notes()).unwrap_or_default();
    w.extend(d.warnings.iter().cloned());
    let cornering = d
        .diagnosis
        .effects
        .iter()
        .any(|e| e.effect == crate::diagnose::Effect::Cornering);
    if built_without_se && cornering {
        w.push("cornering on a track built from a trace of one lap (no curvature_se): its interval holds the log's noise only, not the built radii's own error (k scales as R²; README, \"Race logs from GPS\"); build the track from two laps or more".into());
    }
    if log.spikes_excluded > 0 {
        w.push(format!(
            "{} rows left out as GPS speed spikes (> {} m/s² between samples)",
            log.spikes_excluded,
            measurements::MAX_LOG_ACCEL_MPS2
        ));
    }
    if !log.gaps.is_empty() {
        w.push(format!(
            "{} time gaps over {} s: no arc spans them",
            log.gaps.len(),
            measurements::MAX_LOG_GAP_S
        ));
    }
    w
}

fn replay_details(
    d: &RunDiagnosis,
    log: &RunLog,
    before: &replay::Replay,
    after: &replay::Replay,
    electric_energy_wh: Option<f64>,
) -> ReplayDetails {
    let measured = replay::logged_fuel(log, &d.alignment);
    let [fuel_before, fuel_after] = d.fuel_fitted_l;
    let km = |fuel| replay::km_per_l_of(log, &d.alignment, fuel);
    let speed_rmse = BeforeAfter {
        before: before.speed_rmse_kmh,
        after: after.speed_rmse_kmh,
    };
    let per_lap = BeforeAfter {
        before: before.per_lap_rmse_kmh.clone(),
        after: after.per_lap_rmse_kmh.clone(),
    };
    if let Some(wh) = electric_energy_wh {
        // An electric car's arcs spend kWh (`Car::advance`): its own fields, km/L null.
        let nan = BeforeAfterMeasured {
            before: f64::NAN,
            after: f64::NAN,
            measured: None,
        };
        return ReplayDetails {
            speed_rmse_kmh: speed_rmse.clone(),
            per_lap_rmse_kmh: per_lap.clone(),
            method: "the battery energy the fitted arcs draw (every arc from its fitted start speed, switches at their fitted times) against the log's energy over the same stretches (its energy_wh counter, else power_w by the trapezoid; gaps in time left out); free_laps: every lap replayed freely from its logged start",
            km_per_l: nan.clone(),
            fuel_l: nan,
            energy_wh: Some(BeforeAfterMeasured {
                before: fuel_before * 1000.0,
                after: fuel_after * 1000.0,
                measured: Some(wh),
            }),
            km_per_kwh: Some(BeforeAfterMeasured {
                before: km(fuel_before),
                after: km(fuel_after),
                measured: Some(km(wh / 1000.0)),
            }),
            free_laps: FreeLaps {
                km_per_l: BeforeAfter {
                    before: f64::NAN,
                    after: f64::NAN,
                },
                fuel_l: BeforeAfter {
                    before: f64::NAN,
                    after: f64::NAN,
                },
            },
        };
    }
    ReplayDetails {
        speed_rmse_kmh: speed_rmse,
        per_lap_rmse_kmh: per_lap,
        method: "the fuel the fitted arcs burn (every arc from its fitted start speed, switches at their fitted times); free_laps: every lap replayed freely from its logged start",
        km_per_l: BeforeAfterMeasured {
            before: km(fuel_before),
            after: km(fuel_after),
            measured: measured.map(|m| m.1),
        },
        fuel_l: BeforeAfterMeasured {
            before: fuel_before,
            after: fuel_after,
            measured: measured.map(|m| m.0),
        },
        free_laps: FreeLaps {
            km_per_l: BeforeAfter {
                before: before.km_per_l,
                after: after.km_per_l,
            },
            fuel_l: BeforeAfter {
                before: before.fuel_l,
                after: after.fuel_l,
            },
        },
        energy_wh: None,
        km_per_kwh: None,
    }
}

/// What an electric log's drive input means for the verdict: the arcs are
/// driven by the logged power through the sheet's pack, controller and
/// motor, and the samples the controller's ramp adds after a release.
fn logged_drive_notes(drive: Option<&dr::LoggedDrive>) -> Vec<String> {
    let Some(d) = drive else {
        return vec![];
    };
    let mut w = vec!["the arcs are driven by the logged battery power (the motor current it implies through the sheet's pack, controller_efficiency, idle_power and motor), so the road-side effects are judged against what the motor delivered; a controller_efficiency or idle_power that is off shows here as `drivetrain` (battery to wheel): run `calibrate --log` on this log first, which fits both from its energy".to_string()];
    if d.ramp_samples > 0 {
        w.push(format!(
            "{} samples after a throttle release still drive the car (their power above the glide's by more than 3σ: the controller ramping its current down); the model's races release at once",
            d.ramp_samples
        ));
    }
    w
}

/// The car at the throttle an electric log drives with: the median throttle
/// while driving. The diagnosis's arcs are driven by the logged power
/// ([`dr::logged_drive`]), so a throttle that varies is no obstacle to the
/// fit; only the race comparison and the replays' band use this one
/// throttle, and a log whose throttle varies by more than 2 points says so.
fn car_at_log_throttle(
    car: &crate::sim::race::Car,
    log: &crate::io::measurements::ElectricLog,
    file: &Path,
) -> Result<(crate::sim::race::Car, Option<String>)> {
    let mut on: Vec<f64> = (0..log.t_s.len())
        .filter(|&k| log.driving(k))
        .map(|k| log.throttle[k])
        .collect();
    if on.is_empty() {
        anyhow::bail!(
            "{}: the throttle is 0 throughout: nothing drives the car in this log",
            display(file)
        );
    }
    on.sort_by(f64::total_cmp);
    let (lo, hi) = (on[0], on[on.len() - 1]);
    let throttle = on[on.len() / 2];
    let note = (hi - lo > 0.02).then(|| {
        format!(
            "the throttle varies while driving ({:.0}–{:.0} %): the fit follows the logged power, but the race comparison drives the band at the median throttle, {:.0} %",
            lo * 100.0,
            hi * 100.0,
            throttle * 100.0
        )
    });
    let car = car
        .clone()
        .with_throttle(throttle)
        .map_err(anyhow::Error::msg)?;
    Ok((car, note))
}

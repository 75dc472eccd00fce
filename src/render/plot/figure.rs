//! Every figure a command draws, as a value: the data it shows, drawn by
//! [`Figure::draw`] when (and only when) the outputs are written.

use super::{diagnosis, rigs, strategy, track, PlotError};
use crate::diagnose::replay::Replay;
use crate::diagnose::run::Alignment;
use crate::diagnose::TraceDiagnosis;
use crate::io::measurements::RunLog;
use crate::optimize::Evaluated;
use crate::rig::coastdown::CoastData;
use crate::rig::inertia::InertiaReduction;
use crate::rig::pendulum::PendulumReduction;
use crate::rig::spindown::{EnergySplit, SpinData};
use crate::sim::race::RaceResult;
use crate::uncertainty::Share;
use std::path::Path;

/// One figure and the data it shows.
#[derive(Debug, Clone)]
pub enum Figure {
    /// Coefficient per pendulum test with the protocol means.
    Pendulum {
        reduction: PendulumReduction,
        title: String,
    },
    InertiaDrops(InertiaReduction),
    InertiaTorque(InertiaReduction),
    /// ω(t) of every spin-down run with both methods' fits; `method1` is (B, C).
    SpindownOmega {
        data: SpinData,
        diagnosis: TraceDiagnosis,
        method1: (f64, f64),
    },
    SpindownMoment {
        data: SpinData,
        diagnosis: TraceDiagnosis,
    },
    EnergyBars(Vec<EnergySplit>),
    /// A trace fit's residuals against time and against speed, per run.
    Residuals {
        diagnosis: TraceDiagnosis,
        times: Vec<Vec<f64>>,
        speeds: Vec<Vec<f64>>,
        y_label: &'static str,
        speed_label: &'static str,
    },
    /// Road load: the logged altitude beside the one the fitted balance implies (Chung), per arc.
    VirtualElevation {
        times: Vec<Vec<f64>>,
        logged: Vec<Option<Vec<f64>>>,
        virtual_m: Vec<Vec<f64>>,
    },
    CoastdownForce {
        model: CoastData,
        diagnosis: TraceDiagnosis,
    },
    DiagnoseSpeed {
        log: RunLog,
        alignment: Alignment,
        before: Replay,
        after: Replay,
    },
    /// (lap position m, residual km/h) of the race diagnosis.
    DiagnoseResidual(Vec<(f64, f64)>),
    /// The race diagnosis lap by lap.
    DiagnoseLaps {
        log: RunLog,
        alignment: Alignment,
        before: Replay,
        after: Replay,
        lap_m: f64,
    },
    /// Where on the lap the model misses force, with the found effects' signature.
    DiagnoseWhere {
        forces: crate::diagnose::replay::WhereOnTheLap,
        effects: String,
    },
    OptimizeGrid {
        bands: Vec<Evaluated>,
        best: Option<Evaluated>,
    },
    DpSpeed {
        dp: RaceResult,
        band: RaceResult,
        band_label: String,
    },
    /// Each key's share of the economy's variance, and the economy's unit (km/L or km/kWh).
    Tornado(Vec<Share>, &'static str),
    /// A built lap: stations in the plane and their curvature, 1/m.
    TrackMap {
        xy: Vec<[f64; 2]>,
        curvature: Vec<f64>,
    },
    /// A built lap's altitude at stations `step_m` apart.
    TrackAltitude {
        step_m: f64,
        altitude: Vec<f64>,
    },
    /// The energy flow of races side by side (label, race), fuel J/L.
    EnergyFlow {
        races: Vec<(String, RaceResult)>,
        fuel_j_per_l: f64,
    },
    /// A race's mean speed and burns on the lap's map.
    RaceMap {
        track: crate::sim::track::Track,
        race: RaceResult,
        title: String,
    },
}

impl Figure {
    /// Draw the figure into `path` (SVG).
    pub(crate) fn draw(&self, path: &Path) -> Result<(), PlotError> {
        let drawn = match self {
            Figure::Pendulum { reduction, title } => rigs::pendulum(reduction, title, path),
            Figure::InertiaDrops(r) => rigs::inertia_drops(r, path),
            Figure::InertiaTorque(r) => rigs::inertia_torque(r, path),
            Figure::SpindownOmega {
                data,
                diagnosis,
                method1,
            } => rigs::spindown_omega(data, diagnosis, *method1, path),
            Figure::SpindownMoment { data, diagnosis } => {
                rigs::spindown_moment(data, diagnosis, path)
            }
            Figure::EnergyBars(splits) => rigs::energy_bars(splits, path),
            Figure::Residuals {
                diagnosis,
                times,
                speeds,
                y_label,
                speed_label,
            } => rigs::residuals(diagnosis, times, speeds, y_label, speed_label, path),
            Figure::VirtualElevation {
                times,
                logged,
                virtual_m,
            } => rigs::virtual_elevation(times, logged, virtual_m, path),
            Figure::CoastdownForce { model, diagnosis } => {
                rigs::coastdown_force(model, diagnosis, path)
            }
            Figure::DiagnoseSpeed {
                log,
                alignment,
                before,
                after,
            } => diagnosis::diagnose_speed(log, alignment, before, after, path),
            Figure::DiagnoseResidual(points) => diagnosis::diagnose_residual(points, path),
            Figure::DiagnoseLaps {
                log,
                alignment,
                before,
                after,
                lap_m,
            } => diagnosis::diagnose_laps(log, alignment, before, after, *lap_m, path),
            Figure::DiagnoseWhere { forces, effects } => {
                diagnosis::diagnose_where(forces, effects, path)
            }
            Figure::OptimizeGrid { bands, best } => {
                strategy::optimize_grid(bands, best.as_ref(), path)
            }
            Figure::DpSpeed {
                dp,
                band,
                band_label,
            } => strategy::dp_speed(dp, band, band_label, path),
            Figure::Tornado(shares, unit) => strategy::tornado(shares, unit, path),
            Figure::TrackMap { xy, curvature } => track::track_map(xy, curvature, path),
            Figure::TrackAltitude { step_m, altitude } => {
                track::track_altitude(*step_m, altitude, path)
            }
            Figure::EnergyFlow {
                races,
                fuel_j_per_l,
            } => super::race::energy_flow(races, *fuel_j_per_l, path),
            Figure::RaceMap { track, race, title } => {
                track::race_map(track, &race.history, title, path)
            }
        };
        drawn.map_err(|e| e.at(path))
    }
}

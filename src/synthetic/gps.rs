//! SYNTHETIC GPS data (not measured): a lap of known geometry, a GPS walk of
//! it, and a race's log as a GPS logger exports it (latitude, longitude,
//! Doppler speed), for the tests and the power study of issue 16.
//!
//! GPS-like noise: a receiver's position error wanders slowly (multipath,
//! atmosphere: σ per axis, AR(1) with a correlation time) plus a small
//! white jitter from fix to fix; its Doppler speed has a white error.

use crate::gpslog::read::GpsExport;
use crate::io::measurements::RunLog;
use crate::sim::track::Track;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::FRAC_PI_2;

/// A lap of straights and 90° left arcs, from the origin heading east:
/// (straight before the arc, arc radius), four times. Closing needs
/// L3 = L1 + R1 − R2 − R3 + R4 and L4 = R1 + L2 + R2 − R3 − R4.
#[derive(Debug, Clone)]
pub struct ArcLap {
    pub legs: [(f64, f64); 4],
}

impl ArcLap {
    /// The closed lap with straights `l1`, `l2` and arc radii `r`.
    pub fn new(l1: f64, l2: f64, r: [f64; 4]) -> ArcLap {
        let l3 = l1 + r[0] - r[1] - r[2] + r[3];
        let l4 = r[0] + l2 + r[1] - r[2] - r[3];
        ArcLap {
            legs: [(l1, r[0]), (l2, r[1]), (l3, r[2]), (l4, r[3])],
        }
    }

    /// The study's lap: 300 m and 150 m straights, arcs of 30, 80, 50 and 60 m (1206 m).
    pub fn study() -> ArcLap {
        ArcLap::new(300.0, 150.0, [30.0, 80.0, 50.0, 60.0])
    }

    pub fn length(&self) -> f64 {
        self.legs.iter().map(|(l, r)| l + FRAC_PI_2 * r).sum()
    }

    /// The point at path distance s (mod the lap), and the radius there (0: straight).
    pub fn at(&self, s: f64) -> ([f64; 2], f64) {
        let mut s = s.rem_euclid(self.length());
        let (mut p, mut heading) = ([0.0f64, 0.0f64], 0.0f64);
        for &(l, r) in &self.legs {
            if s <= l {
                return ([p[0] + s * heading.cos(), p[1] + s * heading.sin()], 0.0);
            }
            p = [p[0] + l * heading.cos(), p[1] + l * heading.sin()];
            s -= l;
            let arc = FRAC_PI_2 * r;
            // The arc's centre lies r to the left.
            let c = [p[0] - r * heading.sin(), p[1] + r * heading.cos()];
            let a = s.min(arc) / r;
            let h = heading + a;
            let q = [c[0] + r * h.sin(), c[1] - r * h.cos()];
            if s <= arc {
                return (q, r);
            }
            p = q;
            heading += FRAC_PI_2;
            s -= arc;
        }
        (p, 0.0)
    }
}

/// A receiver's position error: per axis AR(1) of marginal σ `wander_m`
/// and correlation time `tau_s`, plus white `jitter_m`.
#[derive(Debug, Clone, Copy)]
pub struct GpsError {
    pub wander_m: f64,
    pub tau_s: f64,
    pub jitter_m: f64,
}

impl GpsError {
    /// A consumer receiver: 1.5 m wandering over a minute, 0.3 m jitter.
    pub const CONSUMER: GpsError = GpsError {
        wander_m: 1.5,
        tau_s: 60.0,
        jitter_m: 0.3,
    };

    /// The errors at times `t` (s), seeded.
    pub fn draw(&self, t: &[f64], seed: u64) -> Vec<[f64; 2]> {
        let mut rng = StdRng::seed_from_u64(seed);
        let z = Normal::new(0.0, 1.0).expect("σ = 1");
        let mut slow = [
            self.wander_m * z.sample(&mut rng),
            self.wander_m * z.sample(&mut rng),
        ];
        let mut prev = t.first().copied().unwrap_or(0.0);
        t.iter()
            .map(|&ti| {
                let rho = f64::exp(-(ti - prev) / self.tau_s);
                prev = ti;
                for e in slow.iter_mut() {
                    *e = rho * *e + (1.0 - rho * rho).sqrt() * self.wander_m * z.sample(&mut rng);
                }
                [
                    slow[0] + self.jitter_m * z.sample(&mut rng),
                    slow[1] + self.jitter_m * z.sample(&mut rng),
                ]
            })
            .collect()
    }
}

/// A GPS walk of `lap`: a fix every 2.5 m of path (5 Hz at 45 km/h), `laps`
/// laps and 40 m on past the start, with the receiver error `e` (its time
/// one fix per 0.2 s).
pub fn gps_walk(lap: &ArcLap, seed: u64, e: &GpsError, laps: f64) -> Vec<[f64; 2]> {
    let n = ((laps * lap.length() + 40.0) / 2.5) as usize;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.2).collect();
    let err = e.draw(&t, seed);
    (0..n)
        .map(|i| {
            let (p, _) = lap.at(i as f64 * 2.5);
            [p[0] + err[i][0], p[1] + err[i][1]]
        })
        .collect()
}

/// Latitude and longitude of plane points about `origin` (the inverse of
/// [`crate::trackmaker::project_about`]).
pub fn unproject(xy: &[[f64; 2]], origin: [f64; 2]) -> Vec<[f64; 2]> {
    let r = crate::trackmaker::EARTH_RADIUS_M;
    let k = origin[0].to_radians().cos();
    xy.iter()
        .map(|p| {
            [
                origin[0] + (p[1] / r).to_degrees(),
                origin[1] + (p[0] / (r * k)).to_degrees(),
            ]
        })
        .collect()
}

/// What the synthetic GPS logger exports besides the fixes.
#[derive(Debug, Clone, Copy)]
pub struct GpsLogger {
    pub error: GpsError,
    /// White error of the Doppler speed, km/h; `None`: no speed column.
    pub speed_noise_kmh: Option<f64>,
    pub engine: bool,
    pub fuel: bool,
    pub seed: u64,
}

/// A race's exact log (`Logger::exact`) as a GPS logger on `track` (which
/// has a plane and an origin) exports it.
pub fn gps_export(truth: &RunLog, track: &Track, logger: &GpsLogger) -> GpsExport {
    let origin = track
        .plane
        .as_ref()
        .and_then(|p| p.origin)
        .expect("a track built from GPS");
    let err = logger.error.draw(&truth.t_s, logger.seed);
    let xy: Vec<[f64; 2]> = truth
        .distance_m
        .iter()
        .zip(&err)
        .map(|(&d, e)| {
            let p = track.plane_point(d).expect("a track with a plane");
            [p[0] + e[0], p[1] + e[1]]
        })
        .collect();
    let mut rng = StdRng::seed_from_u64(logger.seed ^ 0x5eed);
    let speed = logger.speed_noise_kmh.map(|s| {
        let z = Normal::new(0.0, s.max(1e-12)).expect("σ > 0");
        truth
            .speed_mps
            .iter()
            .map(|v| (v + z.sample(&mut rng) / 3.6).max(0.0))
            .collect()
    });
    GpsExport {
        file: "synthetic GPS log".into(),
        format: "CSV",
        t_s: truth.t_s.clone(),
        lat_lon_deg: unproject(&xy, origin),
        speed_mps: speed,
        engine: logger.engine.then(|| truth.engine.clone()),
        fuel_ml: if logger.fuel {
            truth.fuel_ml.clone()
        } else {
            None
        },
        line: (0..truth.t_s.len() as u64).map(|i| i + 3).collect(),
    }
}

/// A GPS export as the CSV a logger writes (`t_s,lat_deg,lon_deg[,speed_kmh][,engine][,fuel_ml]`).
pub fn export_csv(g: &GpsExport, comment: &str) -> String {
    let mut s = crate::io::comment_lines(comment);
    s.push_str("t_s,lat_deg,lon_deg");
    for (has, name) in [
        (g.speed_mps.is_some(), ",speed_kmh"),
        (g.engine.is_some(), ",engine"),
        (g.fuel_ml.is_some(), ",fuel_ml"),
    ] {
        if has {
            s.push_str(name);
        }
    }
    s.push('\n');
    for i in 0..g.t_s.len() {
        s.push_str(&format!(
            "{:.3},{:.8},{:.8}",
            g.t_s[i], g.lat_lon_deg[i][0], g.lat_lon_deg[i][1]
        ));
        if let Some(v) = &g.speed_mps {
            s.push_str(&format!(",{:.2}", v[i] * 3.6));
        }
        if let Some(e) = &g.engine {
            s.push_str(&format!(",{}", e[i] as u8));
        }
        if let Some(f) = &g.fuel_ml {
            s.push_str(&format!(",{:.6}", f[i]));
        }
        s.push('\n');
    }
    s
}

/// The origin the synthetic GPS laps are placed at (a car park at 45° N,
/// 7° E: any point does; SYNTHETIC).
pub const SYNTHETIC_ORIGIN: [f64; 2] = [45.0, 7.0];

/// A track as a team makes it: `laps` GPS laps of `lap` walked with the
/// error `e` (placed at [`SYNTHETIC_ORIGIN`]), written as `walk.csv` in
/// `dir` and built as `vera-rig track` builds it into `dir/walked.csv`, read back.
pub fn walked_track(
    lap: &ArcLap,
    seed: u64,
    e: &GpsError,
    laps: f64,
    dir: &std::path::Path,
) -> anyhow::Result<Track> {
    let fixes = unproject(&gps_walk(lap, seed, e, laps), SYNTHETIC_ORIGIN);
    let mut csv = String::from(
        "# SYNTHETIC: a GPS walk of a lap of known geometry (vera_rig::synthetic::gps)\nlat_deg,lon_deg\n",
    );
    for f in &fixes {
        csv.push_str(&format!("{:.8},{:.8}\n", f[0], f[1]));
    }
    let walk = dir.join("walk.csv");
    std::fs::write(&walk, csv)?;
    let out = dir.join("walked.csv");
    let spec = crate::trackmaker::file::TrackSpec {
        file: walk,
        out: Some(out.clone()),
        smooth_m: crate::trackmaker::BuildOptions::default().smooth_m,
        step_m: crate::trackmaker::BuildOptions::default().step_m,
        straight_m: crate::trackmaker::BuildOptions::default().straight_m,
        altitude: None,
        columns: None,
        note: Some("SYNTHETIC: built from a synthetic GPS walk".into()),
    };
    let made = crate::trackmaker::file::make_track_file(&spec)?;
    std::fs::write(&out, &made.csv)?;
    Ok(made.track)
}

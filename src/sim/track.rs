//! A lap: altitude, curve radius and banking against distance.
//!
//! Altitude is interpolated by a periodic cubic Hermite spline whose slopes
//! are the three-point (non-uniform) derivative at each survey point, so the
//! slope is continuous, as the car feels it. Radius and banking hold from one
//! row to the next. The heading follows by integrating the curvature 1/R.

use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
/// A track: the lap's profile and curvature, sampled along the distance.
/// [`Track::at`] reads a per-segment copy of the rows made by [`Track::new`]
/// (one cache line a lookup): a changed track is built anew, not edited.
pub struct Track {
    pub name: String,
    pub lap_m: f64,
    pub distance_m: Vec<f64>,
    pub altitude_m: Vec<f64>,
    /// dz/ds at each point.
    pub slope: Vec<f64>,
    pub radius_m: Vec<f64>,
    pub bank_rad: Vec<f64>,
    /// Heading at each point, rad, 0 = the track's +x axis, counter-clockwise.
    pub heading_rad: Vec<f64>,
    /// The event's rule: the least mean speed a valid race keeps, km/h (the
    /// Shell Eco-marathon's 30 km/h unless the track file's `# rules:` line says otherwise).
    pub min_mean_kmh: f64,
    /// Where the lap lies in a plane (a track built by `vera-rig track`):
    /// what a GPS log is matched onto. `None` for a typed track.
    #[serde(skip)]
    pub plane: Option<Plane>,
    /// The standard error of each row's curvature, 1/m, where the track file
    /// gives it (`curvature_se`: a track built from several GPS laps).
    #[serde(skip)]
    pub curvature_se: Option<Vec<f64>>,
    /// The file the track was read from (errors that may be the track's name it).
    #[serde(skip)]
    pub file: Option<String>,
    /// Per segment, for [`Track::at`]: 1/length, curvature 1/R (0 straight)
    /// and sin of the banking, computed once here instead of per lookup.
    #[serde(skip)]
    segments: Vec<Segment>,
    /// 1/lap, 1/m.
    #[serde(skip)]
    inv_lap: f64,
    /// Lap positions where the radius or the banking changes (the model's
    /// forces jump there), ascending, in [0, lap).
    #[serde(skip)]
    breaks: Vec<f64>,
}

/// A track's rows in a plane, m: x east and y north of a GPS origin when
/// the track was built from GPS (its `# origin:` line), else the centre
/// line's own axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    /// One point per track row (the last closes the lap).
    pub xy: Vec<[f64; 2]>,
    /// The latitude and longitude (degrees) x = y = 0 stands for, equirectangular.
    pub origin: Option<[f64; 2]>,
    /// The track's width, m, and whether it was given (the `width_m` column) or assumed.
    pub width_m: f64,
    pub width_given: bool,
}

/// The width assumed where a track file gives none, m: a GPS fix further
/// than this from the centre line is off the track (ASSUMED: Shell
/// Eco-marathon tracks are 6 to 15 m wide; GPS adds a few metres).
pub const ASSUMED_WIDTH_M: f64 = 10.0;

/// The constants of one segment (row i to row i + 1) that every lookup needs.
#[derive(Debug, Clone, Copy)]
struct Segment {
    /// The segment's start on the lap, m, and 1/length, 1/m.
    s0: f64,
    inv_length: f64,
    /// The altitude's Hermite data: z at both ends, m, and the slopes
    /// times the length (h·m_i, h·m_{i+1}), m.
    z0: f64,
    z1: f64,
    m0: f64,
    m1: f64,
    /// The row's radius, curvature and banking.
    lateral: Region,
    /// The heading at the segment's start, rad.
    heading0: f64,
}

/// The Shell Eco-marathon's least mean speed, km/h (a track file's
/// `# rules: min_mean_kmh=X` line replaces it for its event).
pub const DEFAULT_MIN_MEAN_KMH: f64 = 30.0;

/// The lateral side of a break region ([`StepStart::lateral`]): what a
/// [`TrackPoint`] holds constant between two breaks. Signed radius, m
/// (0 straight), 1/R, 1/m, banking, rad, and its sin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    pub radius_m: f64,
    pub curvature: f64,
    pub bank_rad: f64,
    pub sin_bank: f64,
}

/// What a race step needs of the track where it starts ([`Track::step_start`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStart {
    /// Position on the lap, m (of the start plus [`BREAK_TOL_M`]).
    pub lap_x: f64,
    /// The break region the step lies in: a step never crosses a break (the
    /// race locates each), so every stage of it takes the region's lateral
    /// values, also a last stage that lands a hair past the step's end.
    pub lateral: Region,
    /// The race distance of the next track row, m: where the altitude's
    /// cubic changes, so that the grade's rate of change may jump.
    pub next_row: f64,
    /// The largest |d²z/ds²| of the altitude's cubic on the segment, 1/m:
    /// how fast the grade changes there. d²z/du² = (12u − 6)·z₀ +
    /// (6u − 4)·M₀ + (6 − 12u)·z₁ + (6u − 2)·M₁ (M the end slopes times the
    /// length) is linear in u, so its largest size is at an end; over the
    /// length squared.
    pub grade_rate: f64,
    /// The segment, a hint for the next lookup.
    pub segment: usize,
}

/// A break (where the radius or the banking changes) nearer than this ahead
/// of a position counts as passed: [`Track::next_break`] looks beyond it and
/// [`Track::step_start`] reports the region and row after it, m.
pub const BREAK_TOL_M: f64 = 1e-6;

/// What the car sees at one position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub altitude_m: f64,
    /// Position on the lap, m (the race distance modulo the lap).
    pub lap_x: f64,
    /// sinθ and cosθ of the road inclination θ (positive uphill), computed
    /// once here, not per use.
    pub sin_grade: f64,
    pub cos_grade: f64,
    /// Signed radius, m (positive left, 0 straight).
    pub radius_m: f64,
    /// 1/R, 1/m (0 straight).
    pub curvature: f64,
    pub bank_rad: f64,
    /// sin of the banking.
    pub sin_bank: f64,
    pub heading_rad: f64,
    /// Index of the segment, a hint for the next lookup.
    pub segment: usize,
}

impl TrackPoint {
    /// This point with a break region's radius, curvature and banking (an
    /// RK4 stage of a race step: [`StepStart::lateral`] of the step's start).
    #[inline(always)]
    pub fn in_region(mut self, r: &Region) -> TrackPoint {
        self.radius_m = r.radius_m;
        self.curvature = r.curvature;
        self.bank_rad = r.bank_rad;
        self.sin_bank = r.sin_bank;
        self
    }
}

#[derive(Debug, Clone, thiserror::Error, PartialEq)]
/// Why a track file cannot be used.
pub enum TrackError {
    #[error("line {line}: distance {distance} m does not increase (previous {previous} m); a track's distance_m must increase")]
    NotIncreasing {
        line: u64,
        distance: f64,
        previous: f64,
    },
    #[error("a track needs at least 3 rows, the first at distance 0; got {0}")]
    TooShort(usize),
    #[error("line {line}: radius {radius} m is not allowed; expected 0 (straight) or a radius of at least 1 m")]
    BadRadius { line: u64, radius: f64 },
    #[error("line {line}: a lap of {length} m; a track may be at most {cap} m long (a lap, not a journey)")]
    TooLong { line: u64, length: f64, cap: f64 },
}

impl TrackPoint {
    /// Road inclination θ (positive uphill), rad (the simulator needs only sinθ, cosθ).
    pub fn grade_rad(&self) -> f64 {
        self.sin_grade.atan2(self.cos_grade)
    }
}

impl Track {
    /// Build from rows (distance, altitude, radius, bank in degrees, line).
    /// The last row closes the lap: its distance is the lap length.
    pub fn new(name: &str, rows: &[(f64, f64, f64, f64, u64)]) -> Result<Track, TrackError> {
        if rows.len() < 3 || rows[0].0 != 0.0 {
            return Err(TrackError::TooShort(rows.len()));
        }
        for w in rows.windows(2) {
            if w[1].0 <= w[0].0 {
                return Err(TrackError::NotIncreasing {
                    line: w[1].4,
                    distance: w[1].0,
                    previous: w[0].0,
                });
            }
        }
        let last = rows[rows.len() - 1];
        let cap = crate::ranges::caps::TRACK_LENGTH_M;
        if last.0 > cap {
            return Err(TrackError::TooLong {
                line: last.4,
                length: last.0,
                cap,
            });
        }
        for r in rows {
            if r.2 != 0.0 && r.2.abs() < 1.0 {
                return Err(TrackError::BadRadius {
                    line: r.4,
                    radius: r.2,
                });
            }
        }
        let n = rows.len();
        let s: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let z: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let lap = s[n - 1];
        // Periodic three-point derivative; the last point is the first one again.
        let m = n - 1;
        let slope: Vec<f64> = (0..n)
            .map(|i| {
                let i = i % m;
                let (ip, im) = ((i + 1) % m, (i + m - 1) % m);
                let hp = if ip > i {
                    s[ip] - s[i]
                } else {
                    s[ip] + lap - s[i]
                };
                let hm = if im < i {
                    s[i] - s[im]
                } else {
                    s[i] + lap - s[im]
                };
                let dp = (z[ip] - z[i]) / hp;
                let dm = (z[i] - z[im]) / hm;
                (hm * dp + hp * dm) / (hp + hm)
            })
            .collect();
        let radius: Vec<f64> = rows.iter().map(|r| r.2).collect();
        let mut heading = vec![0.0; n];
        for i in 1..n {
            let k = if radius[i - 1] != 0.0 {
                1.0 / radius[i - 1]
            } else {
                0.0
            };
            heading[i] = heading[i - 1] + k * (s[i] - s[i - 1]);
        }
        let bank_rad: Vec<f64> = rows.iter().map(|r| r.3.to_radians()).collect();
        let segments = (0..n - 1)
            .map(|i| {
                let h = s[i + 1] - s[i];
                Segment {
                    s0: s[i],
                    inv_length: 1.0 / h,
                    z0: z[i],
                    z1: z[i + 1],
                    m0: slope[i] * h,
                    m1: slope[i + 1] * h,
                    lateral: Region {
                        radius_m: radius[i],
                        curvature: if radius[i] != 0.0 {
                            1.0 / radius[i]
                        } else {
                            0.0
                        },
                        bank_rad: bank_rad[i],
                        sin_bank: bank_rad[i].sin(),
                    },
                    heading0: heading[i],
                }
            })
            .collect();
        let breaks = breaks(&s, &radius, &bank_rad);
        Ok(Track {
            min_mean_kmh: DEFAULT_MIN_MEAN_KMH,
            plane: None,
            curvature_se: None,
            file: None,
            breaks,
            name: name.into(),
            lap_m: lap,
            distance_m: s,
            altitude_m: z,
            slope,
            radius_m: radius,
            bank_rad,
            heading_rad: heading,
            segments,
            inv_lap: 1.0 / lap,
        })
    }

    /// The track laid in `plane` (one point per row). The heading then
    /// counts from the plane's +x axis (east for a GPS track), as a wind's
    /// direction does (INTERFACE.md, `wind`): the first segment's direction
    /// is added to the integrated curvature.
    pub fn with_plane(mut self, plane: Plane) -> Track {
        let p = &plane.xy;
        if p.len() == self.distance_m.len() && p.len() >= 2 {
            let start = (p[1][1] - p[0][1]).atan2(p[1][0] - p[0][0]);
            let half_step = 0.5 * self.segments[0].lateral.curvature / self.segments[0].inv_length;
            let offset = start - half_step;
            for h in self.heading_rad.iter_mut() {
                *h += offset;
            }
            for seg in self.segments.iter_mut() {
                seg.heading0 += offset;
            }
        }
        self.plane = Some(plane);
        self
    }

    /// The curvature 1/R of segment `i` (row i to row i + 1), 1/m, signed
    /// (+ left, 0 straight).
    pub fn curvature(&self, i: usize) -> f64 {
        self.segments[i].lateral.curvature
    }

    /// The point of race distance `d` (any number of laps) in the track's
    /// plane, linear between rows; `None` for a track without one.
    pub fn plane_point(&self, d: f64) -> Option<[f64; 2]> {
        let p = &self.plane.as_ref()?.xy;
        let x = d.rem_euclid(self.lap_m);
        let s = &self.distance_m;
        let i = s.partition_point(|&v| v <= x).clamp(1, s.len() - 1) - 1;
        let u = (x - s[i]) / (s[i + 1] - s[i]);
        Some([
            p[i][0] + u * (p[i + 1][0] - p[i][0]),
            p[i][1] + u * (p[i + 1][1] - p[i][1]),
        ])
    }

    /// The first race distance after `d` (by more than 1 µm) where the
    /// radius or the banking changes: the race loop ends a step there, so
    /// that no step integrates across a jump of the forces.
    pub fn next_break(&self, d: f64) -> Option<f64> {
        let first = *self.breaks.first()?;
        let x = self.lap_position(d);
        let lap_start = d - x;
        let next = self.breaks.partition_point(|&b| b <= x + BREAK_TOL_M);
        Some(match self.breaks.get(next) {
            Some(&b) => lap_start + b,
            None => lap_start + self.lap_m + first,
        })
    }

    /// What a race step that starts at `d` needs of the track, from one
    /// segment lookup ([`StepStart`]); a row or break within [`BREAK_TOL_M`]
    /// ahead counts as passed, as for [`Track::next_break`]. `hint` carries
    /// the segment, as in [`Track::at`].
    #[inline(always)]
    pub fn step_start(&self, d: f64, hint: usize) -> StepStart {
        let ahead = d + BREAK_TOL_M;
        let lap_x = self.lap_position(ahead);
        let segment = self.segment(lap_x, hint);
        let g = &self.segments[segment];
        let dz = g.z1 - g.z0;
        let at_start = 6.0 * dz - 4.0 * g.m0 - 2.0 * g.m1;
        let at_end = -6.0 * dz + 2.0 * g.m0 + 4.0 * g.m1;
        StepStart {
            lap_x,
            lateral: g.lateral,
            next_row: ahead - lap_x + self.distance_m[segment + 1],
            grade_rate: at_start.abs().max(at_end.abs()) * g.inv_length * g.inv_length,
            segment,
        }
    }

    /// Segment i with distance_m[i] ≤ x < distance_m[i+1], x in [0, lap).
    fn segment(&self, x: f64, hint: usize) -> usize {
        let n = self.distance_m.len() - 1;
        let mut i = hint.min(n - 1);
        if self.distance_m[i] > x {
            i = 0;
        }
        while i + 1 < n && self.distance_m[i + 1] <= x {
            i += 1;
        }
        i
    }

    /// Position on the lap of race distance `d`, m, in [0, lap): `d` less
    /// whole laps (exact for the laps of a race: Sterbenz), fmod only for a
    /// distance before the start.
    pub(crate) fn lap_position(&self, d: f64) -> f64 {
        let lap = self.lap_m;
        if d < 0.0 {
            return d.rem_euclid(lap);
        }
        // Truncation is floor for d ≥ 0 (and a plain conversion, where floor
        // is a libm call); through i64, one instruction each way (u64 takes a
        // dozen on x86-64), exact below 2⁶³ laps.
        let mut x = d - ((d * self.inv_lap) as i64) as f64 * lap;
        if x >= lap {
            x -= lap;
        } else if x < 0.0 {
            x += lap;
        }
        x.max(0.0)
    }

    /// The track at race distance `d` (any number of laps): the altitude's
    /// cubic Hermite on the segment, u = (x − s_i)/h_i,
    /// z = h00·z_i + h10·h·m_i + h01·z_{i+1} + h11·h·m_{i+1}, and its derivative.
    #[inline(always)]
    pub fn at(&self, d: f64, hint: usize) -> TrackPoint {
        let x = self.lap_position(d);
        let i = self.segment(x, hint);
        let seg = &self.segments[i];
        let dx = x - seg.s0;
        let u = dx * seg.inv_length;
        let (z0, z1, m0, m1) = (seg.z0, seg.z1, seg.m0, seg.m1);
        let (u2, u3) = (u * u, u * u * u);
        let z = (2.0 * u3 - 3.0 * u2 + 1.0) * z0
            + (u3 - 2.0 * u2 + u) * m0
            + (-2.0 * u3 + 3.0 * u2) * z1
            + (u3 - u2) * m1;
        let dz = ((6.0 * u2 - 6.0 * u) * (z0 - z1)
            + (3.0 * u2 - 4.0 * u + 1.0) * m0
            + (3.0 * u2 - 2.0 * u) * m1)
            * seg.inv_length;
        let inv = 1.0 / (1.0 + dz * dz).sqrt();
        TrackPoint {
            altitude_m: z,
            lap_x: x,
            sin_grade: dz * inv,
            cos_grade: inv,
            radius_m: seg.lateral.radius_m,
            curvature: seg.lateral.curvature,
            bank_rad: seg.lateral.bank_rad,
            sin_bank: seg.lateral.sin_bank,
            heading_rad: seg.heading0 + dx * seg.lateral.curvature,
            segment: i,
        }
    }
}

/// The lap positions where row i's radius or banking differs from the row
/// before (the lap's start too, when the last segment differs from the first).
fn breaks(s: &[f64], radius: &[f64], bank: &[f64]) -> Vec<f64> {
    let m = s.len() - 1; // segments
    (0..m)
        .filter(|&i| {
            let before = if i == 0 { m - 1 } else { i - 1 };
            radius[i] != radius[before] || bank[i] != bank[before]
        })
        .map(|i| s[i])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn rows(z: &[f64]) -> Vec<(f64, f64, f64, f64, u64)> {
        z.iter()
            .enumerate()
            .map(|(i, &z)| (i as f64 * 100.0, z, 0.0, 0.0, i as u64 + 2))
            .collect()
    }

    #[test]
    fn interpolates_through_points_with_continuous_slope() {
        let t = Track::new("t", &rows(&[0.0, 1.0, 3.0, 2.0, 0.0])).unwrap();
        assert_relative_eq!(t.at(100.0, 0).altitude_m, 1.0, epsilon = 1e-12);
        assert_relative_eq!(t.at(250.0, 0).altitude_m, t.at(250.0, 3).altitude_m);
        // Slope continuous across a point: left and right limits agree.
        let l = t.at(200.0 - 1e-7, 0).grade_rad();
        let r = t.at(200.0 + 1e-7, 0).grade_rad();
        assert_relative_eq!(l, r, epsilon = 1e-6);
        // Periodic: the next lap repeats.
        assert_relative_eq!(
            t.at(450.0, 0).altitude_m,
            t.at(50.0, 0).altitude_m,
            epsilon = 1e-12
        );
    }

    /// The grade's rate of change against the altitude's own second
    /// difference, (z(x − δ) − 2z(x) + z(x + δ))/δ², the largest over each
    /// segment (greatest at an end: the cubic's second derivative is linear).
    #[test]
    fn the_grade_rate_is_the_altitudes_largest_bend_on_the_segment() {
        let t = Track::new("t", &rows(&[0.0, 1.0, 3.0, 2.0, 0.0])).unwrap();
        let z = |x: f64| t.at(x, 0).altitude_m;
        let delta = 0.01;
        for seg in 0..4 {
            let start = seg as f64 * 100.0;
            let fd = (1..100)
                .map(|j| {
                    let x = start + j as f64;
                    ((z(x - delta) - 2.0 * z(x) + z(x + delta)) / (delta * delta)).abs()
                })
                .fold(0.0, f64::max);
            let k = t.step_start(start + 50.0, 0).grade_rate;
            // The samples stop 1 m (1 % of the segment) short of each end,
            // where the linear bend is within 2 % of the largest.
            assert!(
                k >= fd - 1e-9 && k <= fd * 1.03 + 1e-9,
                "segment {seg}: {k} against {fd}"
            );
        }
        // A flat track does not bend.
        let flat = Track::new("t", &rows(&[5.0, 5.0, 5.0])).unwrap();
        assert_eq!(flat.step_start(30.0, 0).grade_rate, 0.0);
    }

    #[test]
    fn the_next_row_is_ahead_on_any_lap() {
        let t = Track::new("t", &rows(&[0.0, 1.0, 3.0, 2.0, 0.0])).unwrap();
        assert_eq!(t.lap_m, 400.0);
        assert_relative_eq!(t.step_start(50.0, 0).next_row, 100.0);
        // A row within 1 µm is behind: the next is the one after.
        assert_relative_eq!(t.step_start(100.0, 0).next_row, 200.0);
        assert_relative_eq!(t.step_start(200.0 - 1e-7, 0).next_row, 300.0);
        // The lap's last row is the next lap's first: then its second.
        assert_relative_eq!(
            t.step_start(400.0 - 1e-7, 3).next_row,
            500.0,
            epsilon = 1e-6
        );
        assert_relative_eq!(t.step_start(450.0, 0).next_row, 500.0, epsilon = 1e-9);
        assert_relative_eq!(
            t.step_start(2.0 * 400.0 + 350.0, 0).next_row,
            1200.0,
            epsilon = 1e-9
        );
    }

    #[test]
    fn heading_integrates_curvature() {
        // A 100 m straight then a left turn of radius 100/π·... : quarter circle of R = 200 m.
        let q = std::f64::consts::FRAC_PI_2 * 200.0;
        let t = Track::new(
            "t",
            &[
                (0.0, 0.0, 0.0, 0.0, 2),
                (100.0, 0.0, 200.0, 0.0, 3),
                (100.0 + q, 0.0, 0.0, 0.0, 4),
                (200.0 + q, 0.0, 0.0, 0.0, 5),
            ],
        )
        .unwrap();
        assert_relative_eq!(
            t.at(100.0 + q + 1.0, 0).heading_rad,
            std::f64::consts::FRAC_PI_2,
            epsilon = 1e-12
        );
    }

    #[test]
    fn breaks_are_where_the_radius_changes() {
        // Straight 0–100, left R 200 from 100 to 150, straight to 300: breaks at 100 and 150.
        let t = Track::new(
            "t",
            &[
                (0.0, 0.0, 0.0, 0.0, 2),
                (100.0, 0.0, 200.0, 0.0, 3),
                (150.0, 0.0, 0.0, 0.0, 4),
                (300.0, 0.0, 0.0, 0.0, 5),
            ],
        )
        .unwrap();
        assert_eq!(t.next_break(0.0), Some(100.0));
        assert_eq!(t.next_break(100.0), Some(150.0));
        assert_eq!(t.next_break(120.0), Some(150.0));
        // After the last break of a lap: the first of the next lap.
        assert_eq!(t.next_break(200.0), Some(400.0));
        assert_eq!(t.next_break(700.0), Some(750.0));
        // A track without curves has none.
        let flat = Track::new("t", &rows(&[0.0, 1.0, 0.0])).unwrap();
        assert_eq!(flat.next_break(10.0), None);
    }

    #[test]
    fn distance_must_increase() {
        let mut r = rows(&[0.0, 1.0, 2.0, 0.0]);
        r[2].0 = 100.0;
        assert!(matches!(
            Track::new("t", &r),
            Err(TrackError::NotIncreasing { line: 4, .. })
        ));
    }
}

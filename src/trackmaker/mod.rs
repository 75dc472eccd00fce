//! A track file from a centre line or a GPS lap (`vera-rig track`).
//!
//! The steps, each a function below:
//! 1. latitude/longitude projected to a local plane ([`project`]);
//! 2. the lap closed: a GPS lap that runs past its start is cut where it
//!    comes back nearest to it ([`close_lap`]);
//! 3. resampled every `step` metres of path ([`resample_closed`]);
//! 4. smoothed, periodically, by a Whittaker–Henderson smoother
//!    ([`smooth_periodic`]: a penalised spline on the samples);
//! 5. the signed curvature of each three consecutive stations (the circle
//!    through them; positive: a left turn) and its radius 1/κ; the heading's
//!    total change must be ±360°.

pub mod file;
pub mod read;

use thiserror::Error;

/// Why a trace cannot become a track.
#[derive(Debug, Error, PartialEq)]
pub enum BuildError {
    #[error("{file}: the trace does not close: its end is {gap_m:.0} m from its start at the nearest (at most 50 m; record or draw the whole lap)")]
    Open { file: String, gap_m: f64 },
    #[error("{file}: {points} points on the lap; at least 50 are needed to follow its curves")]
    TooFewPoints { file: String, points: usize },
    #[error("{file}: the heading turns by {turn_deg:.0}° over the lap after smoothing; a closed lap turns by ±360° (a figure-of-eight, a trace that doubles back, or a --smooth too long for the curves)")]
    Heading { file: String, turn_deg: f64 },
    #[error("{file}: {rows} rows of {step_m} m on a {length_m:.0} m lap; at most {MAX_STATIONS} (more than any lap needs): use a longer --step")]
    TooManyRows {
        file: String,
        rows: usize,
        step_m: f64,
        length_m: f64,
    },
    #[error("{file}: the points make a path of {length_m:.0} m inside a box of {extent_m:.0} m perimeter (over {MAX_LENGTH_PER_EXTENT}×): the points are out of order (sorted by something other than the way round the lap?)")]
    OutOfOrder {
        file: String,
        length_m: f64,
        extent_m: f64,
    },
    #[error("{file}: the lap is {length_m:.1} m long; a track is at least 100 m (x_m, y_m given in degrees? GPS traces use lat_deg, lon_deg)")]
    TooShort { file: String, length_m: f64 },
}

/// Stations on a lap at most (20 km at 1 m).
pub const MAX_STATIONS: usize = 20_000;

/// The longest a lap's path may be against the perimeter of its bounding
/// box: a circle's is π/4 of it, a street circuit's switchbacks a few times
/// it; far beyond, the points are out of order.
pub const MAX_LENGTH_PER_EXTENT: f64 = 10.0;

/// Mean Earth radius, m (IUGG).
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

/// Local plane coordinates (x east, y north, m) of latitude/longitude in
/// degrees: the equirectangular projection about the trace's mean latitude
/// φ₀, x = R·cos φ₀·(λ − λ₀), y = R·(φ − φ₀). Over a few kilometres its
/// scale error is below 1e-6 per metre of north–south extent (a lap's).
pub fn project(lat_lon_deg: &[[f64; 2]]) -> Vec<[f64; 2]> {
    project_about(lat_lon_deg, projection_origin(lat_lon_deg))
}

/// The origin [`project`] uses: the mean latitude and longitude, degrees.
pub fn projection_origin(lat_lon_deg: &[[f64; 2]]) -> [f64; 2] {
    let n = lat_lon_deg.len().max(1) as f64;
    [
        lat_lon_deg.iter().map(|p| p[0]).sum::<f64>() / n,
        lat_lon_deg.iter().map(|p| p[1]).sum::<f64>() / n,
    ]
}

/// [`project`] about a given origin (latitude, longitude in degrees): a GPS
/// log is projected about its track's origin to be matched onto it.
pub fn project_about(lat_lon_deg: &[[f64; 2]], origin: [f64; 2]) -> Vec<[f64; 2]> {
    let [lat0, lon0] = origin;
    let k = lat0.to_radians().cos();
    lat_lon_deg
        .iter()
        .map(|p| {
            [
                EARTH_RADIUS_M * k * (p[1] - lon0).to_radians(),
                EARTH_RADIUS_M * (p[0] - lat0).to_radians(),
            ]
        })
        .collect()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The length of the open path through `points`, m.
fn path_length(points: &[[f64; 2]]) -> f64 {
    points.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// The index one past the lap's last point. Once the trace has gone more
/// than 2·`max_gap_m` from its start, its first return within `max_gap_m`
/// ends the lap at the point nearest the start (a GPS lap that ran past its
/// start, or went round again, is cut there). A trace that never goes that
/// far (a centre line that stops just short of its start, a small lap)
/// ends at its nearest point to the start in the second half of its path.
/// The end must come within `max_gap_m` of the start.
pub fn close_lap(points: &[[f64; 2]], max_gap_m: f64, file: &str) -> Result<usize, BuildError> {
    let from_start: Vec<f64> = points.iter().map(|p| dist(*p, points[0])).collect();
    // The direction of travel at i: towards the first point 10 m on.
    let direction = |i: usize| {
        let j = (i + 1..points.len()).find(|&j| dist(points[j], points[i]) >= 10.0)?;
        let d = dist(points[j], points[i]);
        Some([
            (points[j][0] - points[i][0]) / d,
            (points[j][1] - points[i][1]) / d,
        ])
    };
    let start_direction = direction(0);
    // Back at the start going the same way (within 45°): not a neighbouring
    // stretch of the lap that passes the start line the other way.
    let same_way = |i: usize| match (start_direction, direction(i)) {
        (Some(a), Some(b)) => a[0] * b[0] + a[1] * b[1] > std::f64::consts::FRAC_1_SQRT_2,
        _ => true,
    };
    let returned = from_start
        .iter()
        .position(|&d| d > 2.0 * max_gap_m)
        .and_then(|away| {
            let back = away
                + (away..points.len()).position(|i| from_start[i] < max_gap_m && same_way(i))?;
            // Down to the nearest point of this approach.
            let mut end = back;
            while end + 1 < points.len() && from_start[end + 1] <= from_start[end] {
                end += 1;
            }
            Some((end, from_start[end]))
        });
    let (best, gap) = match returned {
        Some(found) => found,
        None => {
            let mut path = vec![0.0; points.len()];
            for i in 1..points.len() {
                path[i] = path[i - 1] + dist(points[i - 1], points[i]);
            }
            let total = path.last().copied().unwrap_or(0.0);
            (0..points.len())
                .filter(|&i| path[i] > 0.5 * total)
                .map(|i| (i, from_start[i]))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, f64::INFINITY))
        }
    };
    if gap > max_gap_m {
        return Err(BuildError::Open {
            file: file.into(),
            gap_m: gap,
        });
    }
    // A point back at the start (within a metre) is the start again: drop it.
    Ok(if gap < 1.0 { best } else { best + 1 })
}

/// `n` points evenly spaced along the closed polygon `points` (its last
/// point joined to its first), with the values of `extra` (altitude)
/// interpolated linearly along the path. Returns the points, the values
/// and the polygon's length.
pub fn resample_closed(
    points: &[[f64; 2]],
    extra: Option<&[f64]>,
    n: usize,
) -> (Vec<[f64; 2]>, Option<Vec<f64>>, f64) {
    let m = points.len();
    let mut path = vec![0.0; m + 1];
    for i in 0..m {
        path[i + 1] = path[i] + dist(points[i], points[(i + 1) % m]);
    }
    let total = path[m];
    let (mut out, mut vals) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut j = 0;
    for k in 0..n {
        let s = total * k as f64 / n as f64;
        while j + 1 < m && path[j + 1] <= s {
            j += 1;
        }
        let len = path[j + 1] - path[j];
        let u = if len > 0.0 { (s - path[j]) / len } else { 0.0 };
        let (a, b) = (points[j], points[(j + 1) % m]);
        out.push([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
        if let Some(e) = extra {
            vals.push(e[j] + u * (e[(j + 1) % m] - e[j]));
        }
    }
    (out, extra.map(|_| vals), total)
}

/// The periodic Whittaker–Henderson smoother (Whittaker 1923; Eilers 2003,
/// "A perfect smoother"): z minimises Σ(zᵢ − yᵢ)² + λ·Σ(Δ²zᵢ)² on a closed
/// lap, the second differences taken round the lap. The system
/// (I + λ·DᵀD) z = y is circulant, so in the discrete Fourier basis
/// ẑ_k = ŷ_k / (1 + λ·(2 − 2 cos(2πk/n))²). A wave of wavelength `length`
/// samples is halved when λ = (length/2π)⁴: `length` is the smoothing length
/// in samples (0: no smoothing).
///
/// Solved in O(n) by the spectral factorisation of its symbol (the recursive
/// form of smoothing splines, Unser, Aldroubi & Eden 1993): with
/// q = 2 − z − z⁻¹, 1 + λq² = (1 + i√λ·q)(1 − i√λ·q), and
/// 1 + i√λ·q = (i√λ/r)(1 − r z⁻¹)(1 − r z) where r (|r| < 1) is a root of
/// z² − (2 − i/√λ) z + 1. So (I + λDᵀD)⁻¹ = |1 − r|⁴·H·H̃ (the constant from
/// the symbol at z = 1): H the causal recursion with the poles r, r̄, H̃ the
/// same run backwards, each with the periodic start that closes the lap
/// ([`periodic_recursion`]). The recursion is kept in e = 1 − r, computed
/// without cancellation, so that a long smoothing (r within 10⁻⁴ of 1) keeps
/// its digits. The Fourier form, O(n²), is the test's reference
/// (`smooth_periodic_by_dft`, built for the tests) and was the method before issue 31 (2–3 s on
/// a scrambled trace of a few thousand rows).
pub fn smooth_periodic(y: &[f64], length: f64) -> Vec<f64> {
    let n = y.len();
    if n < 3 || length <= 0.0 {
        return y.to_vec();
    }
    let lambda = (length / std::f64::consts::TAU).powi(4);
    type C = nalgebra::Complex<f64>;
    // c − 2 = −i/√λ; the roots R = (c ± d)/2 with d² = (c − 2)(c + 2).
    let c_minus_2 = C::new(0.0, -1.0 / lambda.sqrt());
    let d = (c_minus_2 * (c_minus_2 + 4.0)).sqrt();
    let roots = [(c_minus_2 + d) / 2.0, (c_minus_2 - d) / 2.0]; // R − 1
                                                                // The root outside the unit circle, R; r = 1/R inside; e = 1 − r = (R − 1)/R.
    let big = roots
        .into_iter()
        .max_by(|a, b| (*a + 1.0).norm().total_cmp(&(*b + 1.0).norm()))
        .expect("two roots");
    let e = big / (big + 1.0);
    // (1 − r z⁻¹)(1 − r̄ z⁻¹) = 1 − (2 − 2ρ) z⁻¹ + (1 − 2ρ + σ) z⁻², ρ = Re e, σ = |e|².
    let (rho, sigma) = (e.re, e.norm_sqr());
    let w = periodic_recursion(y.iter().copied(), n, rho, sigma);
    let mut v = periodic_recursion(w.into_iter().rev(), n, rho, sigma);
    v.reverse();
    v.iter().map(|x| x * sigma * sigma).collect()
}

/// The periodic solution of wₖ = xₖ + (2 − 2ρ)·wₖ₋₁ − (1 − 2ρ + σ)·wₖ₋₂ on a
/// sequence of `n` (indices round the lap; the roots inside the unit circle),
/// run in differences δₖ = wₖ − wₖ₋₁ = xₖ + (1 − 2ρ)·δₖ₋₁ − σ·wₖ₋₂, whose
/// steady state x/σ is exact however small σ. One pass from rest ends in the
/// state p; the state after n steps from a start s is Mⁿs + p (M the
/// recursion's 2 × 2 matrix), so the start that closes the lap solves
/// (I − Mⁿ)s = p; a second pass from s is the answer.
fn periodic_recursion(
    x: impl Iterator<Item = f64> + Clone,
    n: usize,
    rho: f64,
    sigma: f64,
) -> Vec<f64> {
    let k = 1.0 - 2.0 * rho;
    // The state: [wₖ₋₁, δₖ₋₁] (so wₖ₋₂ = wₖ₋₁ − δₖ₋₁).
    let pass =
        |input: &mut dyn Iterator<Item = f64>, mut s: [f64; 2], mut out: Option<&mut Vec<f64>>| {
            for xk in input {
                let delta = xk + k * s[1] - sigma * (s[0] - s[1]);
                let w = s[0] + delta;
                s = [w, delta];
                if let Some(o) = out.as_deref_mut() {
                    o.push(w);
                }
            }
            s
        };
    let p = pass(&mut x.clone(), [0.0, 0.0], None);
    let zeros = || std::iter::repeat_n(0.0, n);
    let m1 = pass(&mut zeros(), [1.0, 0.0], None);
    let m2 = pass(&mut zeros(), [0.0, 1.0], None);
    // (I − Mⁿ) s = p, Mⁿ's columns m1, m2.
    let (a, b, c, d) = (1.0 - m1[0], -m2[0], -m1[1], 1.0 - m2[1]);
    let det = a * d - b * c;
    let s = [(d * p[0] - b * p[1]) / det, (a * p[1] - c * p[0]) / det];
    let mut out = Vec::with_capacity(n);
    pass(&mut x.clone(), s, Some(&mut out));
    out
}

/// The periodic Whittaker smoother by the direct discrete Fourier transform,
/// O(n²): the reference [`smooth_periodic`] is tested against.
#[cfg(test)]
fn smooth_periodic_by_dft(y: &[f64], length: f64) -> Vec<f64> {
    let n = y.len();
    if n < 3 || length <= 0.0 {
        return y.to_vec();
    }
    let lambda = (length / std::f64::consts::TAU).powi(4);
    let w = std::f64::consts::TAU / n as f64;
    let (cos, sin): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|j| ((w * j as f64).cos(), (w * j as f64).sin()))
        .unzip();
    let mut spectrum = vec![(0.0, 0.0); n];
    for (k, s) in spectrum.iter_mut().enumerate() {
        let (mut re, mut im) = (0.0, 0.0);
        for (i, yi) in y.iter().enumerate() {
            let j = (k * i) % n;
            re += yi * cos[j];
            im -= yi * sin[j];
        }
        let d = 2.0 - 2.0 * cos[k];
        let gain = 1.0 / (1.0 + lambda * d * d);
        *s = (re * gain, im * gain);
    }
    (0..n)
        .map(|i| {
            spectrum
                .iter()
                .enumerate()
                .map(|(k, (re, im))| {
                    let j = (k * i) % n;
                    re * cos[j] - im * sin[j]
                })
                .sum::<f64>()
                / n as f64
        })
        .collect()
}

/// Signed curvature at each sample of a closed curve: the Menger curvature
/// of the sample and its two neighbours, the inverse radius of the circle
/// through the three, κ = 2·((b − a) × (c − b))/(|b − a|·|c − b|·|c − a|),
/// 1/m, positive turning left. Exact on a circle at any spacing (central
/// differences of x(s), y(s) are off by about (Δs/R)², 2.8 % for 5 m on 30 m).
pub fn curvature(p: &[[f64; 2]]) -> Vec<f64> {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b, c) = (p[(i + n - 1) % n], p[i], p[(i + 1) % n]);
            let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            2.0 * cross / (dist(a, b) * dist(b, c) * dist(a, c))
        })
        .collect()
}

/// The heading's total change around a closed polygon, radians (the sum of
/// each turn between consecutive segments, wrapped to (−π, π]).
pub fn total_turn(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    let heading = |i: usize| {
        let (a, b) = (p[i], p[(i + 1) % n]);
        (b[1] - a[1]).atan2(b[0] - a[0])
    };
    (0..n)
        .map(|i| {
            let d = heading((i + 1) % n) - heading(i);
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        })
        .sum()
}

/// How to build.
#[derive(Debug, Clone, Copy)]
pub struct BuildOptions {
    /// Row spacing of the track file, m.
    pub step_m: f64,
    /// Smoothing length, m (a wave this long is halved; 0: none).
    pub smooth_m: f64,
    /// A radius above this is written as a straight (0), m.
    pub straight_m: f64,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            step_m: 5.0,
            smooth_m: 40.0,
            straight_m: 1000.0,
        }
    }
}

/// A built lap: stations every `step_m` from the start line.
#[derive(Debug, Clone)]
pub struct Built {
    pub lap_m: f64,
    pub step_m: f64,
    /// Smoothed positions, m.
    pub xy: Vec<[f64; 2]>,
    /// Signed curvature, 1/m.
    pub curvature: Vec<f64>,
    /// Altitude, m (smoothed), when the trace has one.
    pub altitude: Option<Vec<f64>>,
    /// Total heading change, degrees (±360 for a lap).
    pub turn_deg: f64,
    /// Points of the (first) lap as given (after closing).
    pub points_in: usize,
    /// Laps in the trace, averaged.
    pub laps: usize,
    /// With two laps or more: the standard error of each station's
    /// curvature, 1/m, from the laps' scatter: sd over the laps of each
    /// lap's own smoothed curvature, over √laps.
    pub curvature_se: Option<Vec<f64>>,
}

impl Built {
    /// The tightest radius on the lap, m (infinite on a lap with no curve).
    pub fn tightest_radius_m(&self) -> f64 {
        1.0 / self.curvature.iter().fold(0.0f64, |m, k| m.max(k.abs()))
    }

    /// The signed radius written for station `i`: 1/κ, or 0 (straight)
    /// where the radius exceeds `straight_m`.
    pub fn radius_m(&self, i: usize, straight_m: f64) -> f64 {
        let k = self.curvature[i];
        if k.abs() * straight_m < 1.0 {
            0.0
        } else {
            1.0 / k
        }
    }
}

/// The cyclic shift δ (in stations, fractional) that lays the closed curve
/// `q` onto `reference` (same number of stations): the least squared
/// distance over integer shifts within ±10 stations, refined by a parabola
/// through the best and its neighbours.
fn best_shift(q: &[[f64; 2]], reference: &[[f64; 2]]) -> f64 {
    let n = q.len() as i64;
    let sse = |d: i64| -> f64 {
        (0..n)
            .map(|i| dist(q[(i + d).rem_euclid(n) as usize], reference[i as usize]).powi(2))
            .sum()
    };
    let best = (-10..=10)
        .min_by(|&a, &b| sse(a).total_cmp(&sse(b)))
        .unwrap_or(0);
    let (a, b, c) = (sse(best - 1), sse(best), sse(best + 1));
    let curv = a - 2.0 * b + c;
    let frac = if curv > 0.0 {
        0.5 * (a - c) / curv
    } else {
        0.0
    };
    best as f64 + frac.clamp(-0.5, 0.5)
}

/// `v` (cyclic) read at i + δ for each station i, linear between stations.
fn shifted(v: &[f64], delta: f64) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|i| {
            let x = (i as f64 + delta).rem_euclid(n as f64);
            let (k, u) = (x.floor() as usize % n, x.fract());
            v[k] * (1.0 - u) + v[(k + 1) % n] * u
        })
        .collect()
}

/// The laps of a trace, as index ranges: the first closed by
/// [`close_lap`], each next one starting where the last ended and closed the
/// same way, as long as a whole lap (90 % of the first's path) is left.
pub fn split_laps(
    points: &[[f64; 2]],
    max_gap_m: f64,
    file: &str,
) -> Result<Vec<std::ops::Range<usize>>, BuildError> {
    let first_end = close_lap(points, max_gap_m, file)?;
    let first_length = path_length(&points[..first_end]);
    let mut laps = Vec::new();
    laps.push(0..first_end);
    let mut start = first_end;
    while start + 2 < points.len() && path_length(&points[start..]) > 0.9 * first_length {
        match close_lap(&points[start..], max_gap_m, file) {
            Ok(end) if end > 2 => {
                laps.push(start..start + end);
                start += end;
            }
            _ => break,
        }
    }
    Ok(laps)
}

/// Build a lap from `points` (m, in the plane) and an optional altitude per
/// point. A trace of several laps is cut into laps ([`split_laps`]), each
/// resampled to the same stations from its own start, and the laps are
/// averaged station by station before smoothing: a receiver's slowly
/// wandering error differs from lap to lap and averages down.
pub fn build(
    points: &[[f64; 2]],
    altitude: Option<&[f64]>,
    o: &BuildOptions,
    file: &str,
) -> Result<Built, BuildError> {
    let laps = split_laps(points, 50.0, file)?;
    let lap = &points[laps[0].clone()];
    if lap.len() < 50 {
        return Err(BuildError::TooFewPoints {
            file: file.into(),
            points: lap.len(),
        });
    }
    // The closed polygon's length: the path and the segment back to its start.
    let raw_length = path_length(lap) + dist(lap[lap.len() - 1], lap[0]);
    if raw_length < 100.0 {
        return Err(BuildError::TooShort {
            file: file.into(),
            length_m: raw_length,
        });
    }
    // A lap winds, but not back and forth across its own extent dozens of
    // times: such a path is points out of order (a scrambled centre line of
    // 400 points made a 79 km "lap" whose smoothing took 13.9 s).
    let (lo, hi) = lap.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    let extent_m = 2.0 * ((hi[0] - lo[0]) + (hi[1] - lo[1]));
    if raw_length > MAX_LENGTH_PER_EXTENT * extent_m {
        return Err(BuildError::OutOfOrder {
            file: file.into(),
            length_m: raw_length,
            extent_m,
        });
    }
    let n = (raw_length / o.step_m).round().max(3.0) as usize;
    if n > MAX_STATIONS {
        return Err(BuildError::TooManyRows {
            file: file.into(),
            rows: n,
            step_m: o.step_m,
            length_m: raw_length,
        });
    }
    let mut xy = vec![[0.0; 2]; n];
    let mut alt = altitude.map(|_| vec![0.0; n]);
    let mut per_lap: Vec<Vec<[f64; 2]>> = Vec::with_capacity(laps.len());
    for range in &laps {
        let (p, a, _) = resample_closed(
            &points[range.clone()],
            altitude.map(|a| &a[range.clone()]),
            n,
        );
        per_lap.push(p.clone());
        for (sum, q) in xy.iter_mut().zip(&p) {
            sum[0] += q[0] / laps.len() as f64;
            sum[1] += q[1] / laps.len() as f64;
        }
        if let (Some(sum), Some(a)) = (alt.as_mut(), a) {
            for (s, v) in sum.iter_mut().zip(a) {
                *s += v / laps.len() as f64;
            }
        }
    }
    let (_, _, length) = resample_closed(&xy, None, n);
    let ds = length / n as f64;
    let smooth = o.smooth_m / ds;
    // Smoothed, then resampled to the smoothed curve's own length and even spacing.
    let smoothed_lap = |xy: &[[f64; 2]]| {
        let xs = smooth_periodic(&xy.iter().map(|p| p[0]).collect::<Vec<_>>(), smooth);
        let ys = smooth_periodic(&xy.iter().map(|p| p[1]).collect::<Vec<_>>(), smooth);
        let smoothed: Vec<[f64; 2]> = xs.into_iter().zip(ys).map(|(x, y)| [x, y]).collect();
        resample_closed(&smoothed, None, n)
    };
    let (xy, _, lap_m) = smoothed_lap(&xy);
    let curvature_se = (per_lap.len() >= 2).then(|| {
        // Each lap's curvature at the built lap's stations: each lap starts
        // where its own trace closed, a few metres from the others, so it is
        // first shifted onto the built lap (where the curvature changes
        // quickly, a shift of metres alone would read as scatter).
        let kappas: Vec<Vec<f64>> = per_lap
            .iter()
            .map(|p| {
                let (q, _, _) = smoothed_lap(p);
                shifted(&curvature(&q), best_shift(&q, &xy))
            })
            .collect();
        let l = kappas.len() as f64;
        (0..n)
            .map(|i| {
                let mean = kappas.iter().map(|k| k[i]).sum::<f64>() / l;
                let var = kappas.iter().map(|k| (k[i] - mean).powi(2)).sum::<f64>() / (l - 1.0);
                (var / l).sqrt()
            })
            .collect()
    });
    let turn_deg = total_turn(&xy).to_degrees();
    if (turn_deg.abs() - 360.0).abs() > 10.0 {
        return Err(BuildError::Heading {
            file: file.into(),
            turn_deg,
        });
    }
    let step_m = lap_m / n as f64;
    Ok(Built {
        curvature: curvature(&xy),
        altitude: alt.map(|a| smooth_periodic(&a, smooth)),
        lap_m,
        step_m,
        xy,
        turn_deg,
        points_in: lap.len(),
        laps: laps.len(),
        curvature_se,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn a_circle_by_hand() {
        // 4000 points on a circle of radius 100 m, counter-clockwise: length
        // 2π·100 = 628.3 m, curvature +0.01 /m everywhere, heading +360°.
        // The stations lie on the 4000-gon's chords, inside the circle by up
        // to R·(1 − cos(π/4000)) = 3e-5 m: a curvature error of at most
        // 8·3e-5/5² ≈ 1e-5 /m, 0.1 % (on a 400-gon it was 1 %).
        let p: Vec<[f64; 2]> = (0..4000)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 4000.0;
                [100.0 * a.cos(), 100.0 * a.sin()]
            })
            .collect();
        let b = build(&p, None, &BuildOptions::default(), "circle").unwrap();
        assert_relative_eq!(b.lap_m, 628.3, max_relative = 1e-3);
        assert_relative_eq!(b.turn_deg, 360.0, epsilon = 1e-9);
        // The smoother halves a 40 m wave; the circle's 628 m one keeps
        // 1/(1 + (40/628)⁴) = 1 − 1.6e-5 of its radius.
        for k in &b.curvature {
            assert_relative_eq!(*k, 0.01, max_relative = 1e-3);
        }
    }

    #[test]
    fn the_smoother_halves_a_wave_of_the_smoothing_length() {
        // A cosine of 40 samples' wavelength on 400 samples, smoothing length 40:
        // gain 1/(1 + λ(2 − 2cos(2π/40))²) with λ = (40/2π)⁴; (2 − 2cos w) ≈ w²,
        // so λ·w⁴ = 1 and the gain is ½ to O(w²).
        let y: Vec<f64> = (0..400)
            .map(|i| (std::f64::consts::TAU * i as f64 / 40.0).cos())
            .collect();
        let z = smooth_periodic(&y, 40.0);
        let w = std::f64::consts::TAU / 40.0;
        let lambda = (40.0 / std::f64::consts::TAU).powi(4);
        let gain = 1.0 / (1.0 + lambda * (2.0 - 2.0 * w.cos()).powi(2));
        assert_relative_eq!(gain, 0.5, max_relative = 0.02);
        for (a, b) in z.iter().zip(&y) {
            assert_relative_eq!(*a, gain * b, epsilon = 1e-9);
        }
        // A constant passes unchanged.
        let c = smooth_periodic(&[3.0; 50], 40.0);
        assert!(c.iter().all(|v| (v - 3.0).abs() < 1e-12));
    }

    #[test]
    fn the_linear_time_smoother_is_the_fourier_one() {
        // Noisy laps of every size the builder meets (3 rows to 20,000), with
        // a smoothing length from a fraction of a row to 25 times the lap
        // (λ up to 2.5·10¹³). Worst difference from the Fourier form, printed.
        let mut rng = 12345u64;
        let mut noise = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut worst = 0.0f64;
        for n in [3, 4, 6, 7, 10, 57, 400, 2001] {
            // Coordinates of a lap: 1 km across, a metre of noise.
            let y: Vec<f64> = (0..n)
                .map(|i| {
                    500.0 * (std::f64::consts::TAU * i as f64 / n as f64).sin() + 300.0 + noise()
                })
                .collect();
            for length in [0.3, 4.0, 40.0, 400.0, 10_000.0] {
                let fast = smooth_periodic(&y, length);
                let reference = smooth_periodic_by_dft(&y, length);
                for (a, b) in fast.iter().zip(&reference) {
                    worst = worst.max((a - b).abs());
                }
            }
        }
        eprintln!("worst difference {worst:e} m");
        // Measured: 7e-11 m (1e-13 of the lap's size); a track needs millimetres.
        assert!(worst < 1e-9, "{worst:e} m");
        // A constant passes unchanged.
        let c = smooth_periodic(&[3.0; 50], 40.0);
        assert!(c.iter().all(|v| (v - 3.0).abs() < 1e-12), "{c:?}");
    }

    #[test]
    fn a_gps_lap_past_its_start_is_cut_where_it_returns() {
        // A square of 400 m sides, walked once and 30 m on.
        let mut p = vec![];
        for (x0, y0, dx, dy) in [
            (0.0, 0.0, 1.0, 0.0),
            (100.0, 0.0, 0.0, 1.0),
            (100.0, 100.0, -1.0, 0.0),
            (0.0, 100.0, 0.0, -1.0),
        ] {
            for i in 0..100 {
                p.push([x0 + dx * i as f64, y0 + dy * i as f64]);
            }
        }
        for i in 0..30 {
            p.push([i as f64, 0.0]);
        }
        assert_eq!(close_lap(&p, 50.0, "sq").unwrap(), 400);
        // Stopped 80 m short: open.
        let short = &p[..320];
        assert!(matches!(
            close_lap(short, 50.0, "sq"),
            Err(BuildError::Open { .. })
        ));
    }

    #[test]
    fn a_stretch_passing_the_start_the_other_way_does_not_close_the_lap() {
        // A hairpin stadium: 400 m straights 30 m apart joined by 15 m
        // semicircles, started mid-straight; the return straight passes
        // 30 m from the start, heading the other way.
        let mut p = vec![];
        for i in 0..200 {
            p.push([200.0 + i as f64, 0.0]);
        }
        for i in 0..47 {
            let a = std::f64::consts::PI * i as f64 / 47.0;
            p.push([400.0 + 15.0 * a.sin(), 15.0 - 15.0 * a.cos()]);
        }
        for i in 0..400 {
            p.push([400.0 - i as f64, 30.0]);
        }
        for i in 0..47 {
            let a = std::f64::consts::PI * i as f64 / 47.0;
            p.push([-15.0 * a.sin(), 15.0 + 15.0 * a.cos()]);
        }
        for i in 0..200 {
            p.push([i as f64, 0.0]);
        }
        assert_eq!(close_lap(&p, 50.0, "hairpin").unwrap(), p.len());
    }

    #[test]
    fn projection_by_hand() {
        // 0.001° of latitude is R·π/180·0.001 = 111.195 m; of longitude at
        // 60° N, half that.
        let p = project(&[[60.0, 10.0], [60.001, 10.0], [60.0, 10.001]]);
        assert_relative_eq!(dist(p[0], p[1]), 111.195, max_relative = 1e-4);
        assert_relative_eq!(dist(p[0], p[2]), 55.60, max_relative = 1e-3);
    }
}

//! Map-matching GPS fixes onto a track's plane: each fix's nearest point on
//! the track's polyline, searched a little behind and ahead of the last
//! match (so that where two parts of the lap pass close, the fix stays on
//! the part the car is on), unwrapped into a race distance.

use super::read::GpsExport;
use crate::io::InputError;
use crate::sim::track::{Plane, Track};

/// The fixes matched onto the lap.
#[derive(Debug, Clone)]
pub struct Matched {
    /// The export's index of each fix kept.
    pub kept: Vec<usize>,
    /// Race distance of each kept fix from the track's start line, m, never
    /// decreasing (a fix that falls back by GPS noise is held).
    pub distance_m: Vec<f64>,
    /// The same, not held: the matched positions as they fell (for speeds by differences).
    pub raw_m: Vec<f64>,
    /// Each kept fix's distance from the centre line, m.
    pub offset_m: Vec<f64>,
    /// Isolated fixes further than the width from the line, left out.
    pub dropped: usize,
}

/// A fix further than the track's width from its centre line is off the
/// track; so many in a row, or so long a time, is a stretch that does not
/// match (an error), fewer are GPS glitches left out.
pub const OFF_STRETCH_FIXES: usize = 5;
pub const OFF_STRETCH_S: f64 = 5.0;
/// The fastest a car is assumed to move between fixes when the search
/// window ahead of the last match is sized, m/s.
const MAX_SPEED_MPS: f64 = 30.0;
/// How far behind the last match the search reaches (GPS noise), m.
const BEHIND_M: f64 = 15.0;

/// The nearest point of segment i to `q`: its lap position and distance.
fn on_segment(track: &Track, xy: &[[f64; 2]], i: usize, q: [f64; 2]) -> (f64, f64) {
    let (a, b) = (xy[i], xy[i + 1]);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let u = if len2 > 0.0 {
        (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (px, py) = (a[0] + u * dx, a[1] + u * dy);
    let s = track.distance_m[i] + u * (track.distance_m[i + 1] - track.distance_m[i]);
    (s, ((q[0] - px).powi(2) + (q[1] - py).powi(2)).sqrt())
}

/// The nearest point over the segments `segments`: (lap position, distance).
fn nearest(
    track: &Track,
    xy: &[[f64; 2]],
    q: [f64; 2],
    segments: impl Iterator<Item = usize>,
) -> (f64, f64) {
    segments
        .map(|i| on_segment(track, xy, i, q))
        .fold(
            (0.0, f64::INFINITY),
            |best, c| if c.1 < best.1 { c } else { best },
        )
}

/// The segments from `behind` m behind lap position `s` to `ahead` m ahead, wrapping.
fn window(track: &Track, s: f64, behind: f64, ahead: f64) -> Vec<usize> {
    let m = track.distance_m.len() - 1;
    let lap = track.lap_m;
    let here = track
        .distance_m
        .partition_point(|&d| d <= s.rem_euclid(lap))
        .saturating_sub(1)
        .min(m - 1);
    let step = lap / m as f64;
    let (back, fwd) = (
        ((behind / step).ceil() as usize + 1).min(m),
        ((ahead / step).ceil() as usize + 1).min(m),
    );
    (0..back + fwd).map(|k| (here + m + k - back) % m).collect()
}

/// The plane of `track`, or why a GPS log cannot be matched onto it.
pub fn plane_of<'t>(track: &'t Track, file: &str) -> Result<(&'t Plane, [f64; 2]), InputError> {
    let Some(plane) = track.plane.as_ref() else {
        return Err(InputError::TooFew {
            file: file.into(),
            what: format!(
                "a GPS log (latitude, longitude) is matched onto a track that lies in a plane, and the track `{}` has no x_m,y_m columns: build the track from a GPS trace of the lap with `vera-rig track` and pass it with --track",
                track.name
            ),
        });
    };
    let Some(origin) = plane.origin else {
        return Err(InputError::TooFew {
            file: file.into(),
            what: format!(
                "the track `{}` lies in a centre line's own plane (x_m,y_m without an `# origin: lat_deg=…, lon_deg=…` line), so latitude and longitude cannot be placed on it: build the track from a GPS trace of the lap with `vera-rig track`",
                track.name
            ),
        });
    };
    Ok((plane, origin))
}

/// Match every fix of `g` onto `track` (INTERFACE.md, "run log": a GPS export).
pub fn map_match(g: &GpsExport, track: &Track) -> Result<Matched, InputError> {
    let (plane, origin) = plane_of(track, &g.file)?;
    let q = crate::trackmaker::project_about(&g.lat_lon_deg, origin);
    let xy = &plane.xy;
    let lap = track.lap_m;
    let all = 0..xy.len() - 1;
    let mut m = Matched {
        kept: vec![],
        distance_m: vec![],
        raw_m: vec![],
        offset_m: vec![],
        dropped: 0,
    };
    let mut off: Vec<(usize, f64, f64)> = vec![];
    let mut last: Option<(f64, f64)> = None; // (time, lap position) of the last match
    let mut raw = 0.0;
    for (j, &p) in q.iter().enumerate() {
        let t = g.t_s[j];
        let (s, d) = match last {
            Some((t0, s0)) if t - t0 <= crate::io::measurements::MAX_LOG_GAP_S => {
                let ahead = 10.0 + MAX_SPEED_MPS * (t - t0);
                nearest(track, xy, p, window(track, s0, BEHIND_M, ahead).into_iter())
            }
            _ => nearest(track, xy, p, all.clone()),
        };
        if d > plane.width_m {
            off.push((j, d, s));
            continue;
        }
        settle_off_stretch(g, track, plane, &mut off, &mut m)?;
        raw = match last {
            None if s >= lap - 20.0 => s - lap,
            None => s,
            Some((_, s0)) => {
                let ds = (s - s0 + 0.5 * lap).rem_euclid(lap) - 0.5 * lap;
                raw + ds
            }
        };
        last = Some((t, s));
        let held = m.distance_m.last().map_or(raw, |&prev: &f64| prev.max(raw));
        m.kept.push(j);
        m.distance_m.push(held);
        m.raw_m.push(raw);
        m.offset_m.push(d);
    }
    settle_off_stretch(g, track, plane, &mut off, &mut m)?;
    Ok(m)
}

/// Fixes off the track in a row: a few are left out (counted); a stretch
/// of [`OFF_STRETCH_FIXES`] or [`OFF_STRETCH_S`] is an error that names it.
fn settle_off_stretch(
    g: &GpsExport,
    track: &Track,
    plane: &Plane,
    off: &mut Vec<(usize, f64, f64)>,
    m: &mut Matched,
) -> Result<(), InputError> {
    let (Some(&(a, _, s_a)), Some(&(b, _, _))) = (off.first(), off.last()) else {
        return Ok(());
    };
    if off.len() >= OFF_STRETCH_FIXES || g.t_s[b] - g.t_s[a] >= OFF_STRETCH_S {
        let worst = off.iter().map(|o| o.1).fold(0.0, f64::max);
        return Err(InputError::Rule {
            file: g.file.clone(),
            line: g.line[a] as usize,
            msg: format!(
                "{} fixes in a row (to line {}, t = {:.1} to {:.1} s) lie off the track `{}`{}: up to {:.0} m from its centre line, more than its width of {:.0} m{} (nearest lap position {:.0} m). The log does not follow this track there: another track, another event's origin, or a lost fix",
                off.len(),
                g.line[b],
                g.t_s[a],
                g.t_s[b],
                track.name,
                track.file.as_ref().map(|f| format!(" ({f})")).unwrap_or_default(),
                worst,
                plane.width_m,
                if plane.width_given { "" } else { ", assumed" },
                s_a
            ),
        });
    }
    m.dropped += off.len();
    off.clear();
    Ok(())
}

//! A track's own curvature error in the cornering interval. The cornering
//! resistance is k·m·a_y²/g with a_y = v²κ, so at each logged sample it
//! acts with weight c_i = v_i⁴κ_i²Δt_i; a relative curvature error δκ/κ
//! there moves the fitted k by −2·δκ/κ in proportion to that weight:
//! δk/k = −2 Σ_s W_s·δκ_s/κ_s, W_s the stations' shares of Σc. A whole arc
//! (a run of rows turning the same way) is taken to err together and arcs
//! independently: var(δk/k) = 4 Σ_arcs (Σ_{s∈arc} W_s·se_s/|κ_s|)², se_s
//! the track file's `curvature_se` (the scatter of the laps it was built from).

use super::Alignment;
use crate::diagnose::{Diagnosis, Effect};
use crate::io::measurements::RunLog;
use crate::sim::track::Track;

/// The relative standard error of a fitted cornering k from the track's
/// curvature errors, or `None` when the track file gives none.
pub(crate) fn cornering_k_rel_se(track: &Track, log: &RunLog, al: &Alignment) -> Option<f64> {
    let se = track.curvature_se.as_ref()?;
    let rows = track.distance_m.len() - 1;
    let mut w = vec![0.0; rows];
    let mut hint = 0;
    for i in 1..log.t_s.len() {
        let p = track.at(al.x[i], hint);
        hint = p.segment;
        let v = log.speed_mps[i];
        w[p.segment] += v.powi(4) * p.curvature * p.curvature * (log.t_s[i] - log.t_s[i - 1]);
    }
    let total: f64 = w.iter().sum();
    if total <= 0.0 {
        return None;
    }
    // Arcs: runs of rows with the same sign of curvature (straights apart).
    let kappa = |s: usize| track.curvature(s);
    let mut var = 0.0;
    let mut arc = 0.0;
    for s in 0..rows {
        let k = kappa(s);
        let same = s > 0 && k != 0.0 && kappa(s - 1).signum() == k.signum() && kappa(s - 1) != 0.0;
        if !same {
            var += arc * arc;
            arc = 0.0;
        }
        if k != 0.0 {
            arc += w[s] / total * se[s] / k.abs();
        }
    }
    var += arc * arc;
    Some(2.0 * var.sqrt())
}

/// Widen a named cornering's interval (in the diagnosis and in its
/// extension) by the track's term, 1.96·k·rel_se, in quadrature on each
/// side. Returns the term's relative half-width when it was applied.
pub(crate) fn widen_cornering(
    diagnosis: &mut Diagnosis,
    extensions: &mut [serde_json::Value],
    rel_se: f64,
) -> Option<f64> {
    let e = diagnosis
        .effects
        .iter_mut()
        .find(|e| e.effect == Effect::Cornering)?;
    let h = 1.96 * rel_se * e.value.abs();
    let widen = |ci: [f64; 2], v: f64| {
        [
            v - ((v - ci[0]).powi(2) + h * h).sqrt(),
            v + ((ci[1] - v).powi(2) + h * h).sqrt(),
        ]
    };
    if let Some(ci) = e.ci95 {
        e.ci95 = Some(widen(ci, e.value));
    }
    for x in extensions.iter_mut() {
        if x["effect"] == "cornering" {
            if let (Some(lo), Some(hi), Some(v)) = (
                x["ci95"][0].as_f64(),
                x["ci95"][1].as_f64(),
                x["value"].as_f64(),
            ) {
                x["ci95"] = serde_json::json!(widen([lo, hi], v));
            }
        }
    }
    Some(1.96 * rel_se)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_arc_with_five_percent_curvature_error_gives_ten_percent_on_k() {
        // A lap of a 100 m straight and a 100 m arc of R = 50 m, rows every
        // 10 m, each arc row's curvature known to 5 % (se = 0.05/50): the
        // whole weight lies on the arc, so δk/k = 2·0.05 = 0.10.
        let rows: Vec<(f64, f64, f64, f64, u64)> = (0..=20)
            .map(|i| {
                let d = 10.0 * i as f64;
                (
                    d,
                    0.0,
                    if (10..20).contains(&i) { 50.0 } else { 0.0 },
                    0.0,
                    i as u64,
                )
            })
            .collect();
        let mut track = Track::new("t", &rows).unwrap();
        track.curvature_se = Some(vec![0.05 / 50.0; 21]);
        // A car at 8 m/s for two laps, sampled every second.
        let n = 51;
        let log = RunLog {
            t_s: (0..n).map(|i| i as f64).collect(),
            distance_m: (0..n).map(|i| 8.0 * i as f64).collect(),
            speed_mps: vec![8.0; n],
            ..RunLog::empty(false, false, 0.0)
        };
        let al = Alignment {
            laps: 2,
            scale_bounds: [1.0, 1.0],
            lap_m_logged: vec![],
            scale: vec![1.0],
            x: log.distance_m.clone(),
            lap_of: vec![0; n],
            starts: vec![0],
        };
        let rel = cornering_k_rel_se(&track, &log, &al).unwrap();
        assert!((rel - 0.10).abs() < 1e-12, "{rel}");
        // Two equal arcs erring independently: 2·√(2·(½·0.05)²) = 0.0707.
        let rows: Vec<(f64, f64, f64, f64, u64)> = (0..=20)
            .map(|i| {
                let r = match i {
                    0..=4 => 50.0,
                    10..=14 => -50.0,
                    _ => 0.0,
                };
                (10.0 * i as f64, 0.0, r, 0.0, i as u64)
            })
            .collect();
        let mut two = Track::new("t", &rows).unwrap();
        two.curvature_se = Some(vec![0.05 / 50.0; 21]);
        let rel = cornering_k_rel_se(&two, &log, &al).unwrap();
        assert!(
            (rel - 2.0 * (2.0f64 * 0.025 * 0.025).sqrt()).abs() < 2e-3,
            "{rel}"
        );
        // No curvature_se: no term.
        track.curvature_se = None;
        assert!(cornering_k_rel_se(&track, &log, &al).is_none());
    }
}

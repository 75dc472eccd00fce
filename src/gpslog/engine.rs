//! Engine on/off from the acceleration, for a log without an `engine`
//! column. Between two samples the car accelerates as the model coasts
//! (a_c) or drives (a_e); the fraction of the interval the engine was on is
//! f = (Δv/Δt − a_c)/(a_e − a_c). Smoothed over [`SMOOTH_S`], f > ½ marks
//! a burn; runs shorter than [`MIN_RUN_S`] are noise. Each switch time then
//! comes from the speed change across a window around it, in which the
//! fractions telescope: the engine's time in the window is
//! t_on = (v_b − v_a − ∫a_c dt)/mean(a_e − a_c), so only the two end
//! speeds' noise enters: σ_τ ≈ √2·σ_v/(a_e − a_c).

use crate::sim::race::Car;
use crate::sim::track::Track;

/// What was inferred.
#[derive(Debug, Clone)]
pub struct Inferred {
    /// The state at each sample.
    pub engine: Vec<bool>,
    pub burns: usize,
    /// The switch times' standard error, s (from the speeds' sample-to-sample noise).
    pub switch_sigma_s: f64,
}

/// The box the on-fractions are averaged over before the threshold, s.
pub const SMOOTH_S: f64 = 3.0;
/// A run of one state shorter than this is noise, s.
pub const MIN_RUN_S: f64 = 2.0;
/// Half the window each switch time is measured over, s.
pub const SWITCH_HALF_WINDOW_S: f64 = 2.0;
/// The time since the engine started assumed for its steady drive, s.
const STEADY_S: f64 = 10.0;

/// Per interval k (sample k to k + 1): the coasting and driving accelerations
/// at its mean speed and position.
fn model_accelerations(car: &Car, track: &Track, x: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
    let mut hint = 0;
    (0..x.len() - 1)
        .map(|k| {
            let (s, u) = (0.5 * (x[k] + x[k + 1]), 0.5 * (v[k] + v[k + 1]).max(0.0));
            let coast = car
                .instant(track, &mut hint, s, u, false, 1e3, 0.0)
                .accel_mps2;
            let drive = car
                .instant(track, &mut hint, s, u, true, STEADY_S, 0.0)
                .accel_mps2;
            (coast, drive)
        })
        .collect()
}

/// Infer the engine state at each sample from times `t`, race positions `x`, speeds `v`.
pub fn infer_engine(car: &Car, track: &Track, t: &[f64], x: &[f64], v: &[f64]) -> Inferred {
    let n = t.len();
    let acc = model_accelerations(car, track, x, v);
    let dt: Vec<f64> = (0..n - 1).map(|k| t[k + 1] - t[k]).collect();
    let gain = |k: usize| (acc[k].1 - acc[k].0).max(1e-3);
    let f: Vec<f64> = (0..n - 1)
        .map(|k| ((v[k + 1] - v[k]) / dt[k] - acc[k].0) / gain(k))
        .collect();
    let period = (t[n - 1] - t[0]) / (n - 1) as f64;
    let half = ((0.5 * SMOOTH_S / period).round() as usize).max(1);
    let mut on: Vec<bool> = (0..f.len())
        .map(|k| {
            let (a, b) = (k.saturating_sub(half), (k + half + 1).min(f.len()));
            f[a..b].iter().sum::<f64>() / (b - a) as f64 > 0.5
        })
        .collect();
    drop_short_runs(&mut on, &dt);
    // Switch times: at each change of state, from the speeds around it.
    let changes: Vec<usize> = (1..on.len()).filter(|&k| on[k] != on[k - 1]).collect();
    let w = ((SWITCH_HALF_WINDOW_S / period).round() as usize).max(1);
    let mut switches = Vec::with_capacity(changes.len());
    for (c, &k) in changes.iter().enumerate() {
        // The window [a, b] in samples, within the neighbouring runs.
        let lo = if c > 0 { (changes[c - 1] + k) / 2 } else { 0 };
        let hi = changes.get(c + 1).map_or(n - 1, |&next| (k + next) / 2 + 1);
        let (a, b) = (k.saturating_sub(w).max(lo), (k + w).min(hi).min(n - 1));
        let coast: f64 = (a..b).map(|i| acc[i].0 * dt[i]).sum();
        let mean_gain = (a..b).map(gain).sum::<f64>() / (b - a) as f64;
        let t_on = ((v[b] - v[a] - coast) / mean_gain).clamp(0.0, t[b] - t[a]);
        let tau = if on[k] { t[b] - t_on } else { t[a] + t_on };
        switches.push((tau, on[k]));
    }
    // The state at each sample: the first interval's, then each switch's.
    let mut engine = Vec::with_capacity(n);
    let mut state = on.first().copied().unwrap_or(false);
    let mut next = 0;
    for &ti in t {
        while next < switches.len() && switches[next].0 < ti {
            state = switches[next].1;
            next += 1;
        }
        engine.push(state);
    }
    let burns = crate::sim::calibrate::burns_of(&engine).len();
    // The speeds' noise from their second differences (a smooth speed has
    // none): var(v_{i+1} − 2v_i + v_{i−1}) = 6σ² for white noise.
    let mut d2: Vec<f64> = (1..n - 1)
        .map(|i| (v[i + 1] - 2.0 * v[i] + v[i - 1]).abs())
        .collect();
    d2.sort_by(f64::total_cmp);
    // The median absolute value of a normal is 0.674σ.
    let sigma_v = d2.get(d2.len() / 2).copied().unwrap_or(0.0) / 0.674 / 6f64.sqrt();
    let mean_gain = (0..n - 1).map(gain).sum::<f64>() / (n - 1) as f64;
    Inferred {
        engine,
        burns,
        switch_sigma_s: 2f64.sqrt() * sigma_v / mean_gain,
    }
}

/// Flip runs of one state shorter than [`MIN_RUN_S`], shortest first (a
/// flicker inside a burn is part of the burn).
fn drop_short_runs(on: &mut [bool], dt: &[f64]) {
    loop {
        let mut runs = vec![];
        let mut a = 0;
        for k in 1..=on.len() {
            if k == on.len() || on[k] != on[a] {
                runs.push((a, k, dt[a..k].iter().sum::<f64>()));
                a = k;
            }
        }
        // The first and last runs may be cut by the log's ends: kept.
        let shortest = runs
            .iter()
            .enumerate()
            .filter(|&(i, r)| i > 0 && i + 1 < runs.len() && r.2 < MIN_RUN_S)
            .min_by(|x, y| x.1 .2.total_cmp(&y.1 .2));
        let Some((_, &(a, b, _))) = shortest else {
            return;
        };
        for x in &mut on[a..b] {
            *x = !*x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flicker_inside_a_burn_is_part_of_it() {
        let mut on = [
            false, false, false, true, true, false, true, true, true, false, false, false,
        ];
        drop_short_runs(&mut on, &[1.0; 12]);
        assert_eq!(
            on,
            [false, false, false, true, true, true, true, true, true, false, false, false]
        );
    }
}

//! An electric log's drive as the motor delivered it: the diagnosis's arcs
//! are driven by the logged battery power, not by the model's throttle law,
//! so the road-side effects are judged against what really reached the
//! shaft (issue 26).
//!
//! At each sample the logged power P_k (V₀·I_b, instantaneous) is turned
//! into the motor current it implies at the logged speed
//! ([`Electric::current_for_power`], the inverse of the drive's own
//! equations with the sheet's pack, controller, motor and idle). Over an
//! interval k → k+1 with the drive on at both ends the current is that of
//! the interval's mean power: ΔE/Δt of the cumulative `energy_wh` where the
//! log has it (exact whatever the power did inside, a ramp or a release
//! included), else the mean of the two ends' currents (the trapezoid). Where
//! the drive is on at one end only, the switch falls inside the interval (at
//! the fitted switch time) and the current is that end's.
//!
//! [`Electric::current_for_power`]: crate::sim::electric::Electric::current_for_power
//!
//! The drive is on where the throttle is open, and after a release for as
//! long as the power stays above the glide's: a controller ramps its current
//! down over a second or two (the real log in `../shared/real/README.md`
//! decays to idle over about 2 s), and that energy still drives the car. The
//! glide's level is the median power of the samples with the throttle shut,
//! its scatter σ = 1.4826 × their median absolute deviation; a sample after a
//! release is still driving while its power exceeds the median by more than
//! 3σ (a 0.13 % one-sided false rate for Gaussian noise).

use crate::fit::median;
use crate::io::measurements::RunLog;
use crate::sim::race::Car;

/// The drive an electric log records, per kept sample.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedDrive {
    /// Whether the motor drives (the throttle open, or its current ramping down).
    pub on: Vec<bool>,
    /// The motor current over each sample interval k → k+1 while the drive
    /// is on in it, A (n − 1 of them; 0 where it is off throughout).
    pub current_a: Vec<f64>,
    /// Samples after a throttle release still driving (the controller's ramp).
    pub ramp_samples: usize,
}

/// How far above the glide's median power a sample after a release must be
/// to count as still driving, in the glide's σ.
const RAMP_SIGMAS: f64 = 3.0;

/// The logged drive of an electric car's log (None for an engine car, or a
/// log without power).
pub fn logged_drive(car: &Car, log: &RunLog) -> Option<LoggedDrive> {
    let e = car.electric()?;
    let power = log.power_w.as_ref()?;
    let n = log.t_s.len();
    let mut glide: Vec<f64> = (0..n)
        .filter(|&k| !log.engine[k])
        .map(|k| power[k])
        .collect();
    let level = match glide.len() {
        0 => f64::INFINITY,
        _ => {
            let med = median(&mut glide);
            let mut dev: Vec<f64> = glide.iter().map(|p| (p - med).abs()).collect();
            med + RAMP_SIGMAS * 1.4826 * median(&mut dev)
        }
    };
    let mut on = vec![false; n];
    let mut ramp_samples = 0;
    for k in 0..n {
        let after_gap = log.gaps.contains(&k);
        on[k] = log.engine[k];
        if !on[k] && k > 0 && on[k - 1] && !after_gap && power[k] > level {
            on[k] = true;
            ramp_samples += 1;
        }
    }
    let at = |p: f64, v: f64| e.current_for_power(p, car.motor_radps(v));
    let current_a = (0..n.saturating_sub(1))
        .map(|k| match (on[k], on[k + 1]) {
            (true, true) => match &log.energy_wh {
                Some(wh) => {
                    let p = (wh[k + 1] - wh[k]) * crate::units::J_PER_WH
                        / (log.t_s[k + 1] - log.t_s[k]);
                    at(p, 0.5 * (log.speed_mps[k] + log.speed_mps[k + 1]))
                }
                None => {
                    0.5 * (at(power[k], log.speed_mps[k]) + at(power[k + 1], log.speed_mps[k + 1]))
                }
            },
            (false, true) => at(power[k + 1], log.speed_mps[k + 1]),
            (true, false) => at(power[k], log.speed_mps[k]),
            (false, false) => 0.0,
        })
        .collect();
    Some(LoggedDrive {
        on,
        current_a,
        ramp_samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn electric_car() -> Car {
        let sheet = crate::sim::keys::template_sheet(crate::sim::PowertrainKind::Electric);
        crate::sim::car_from_sheet(&sheet, "electric template").unwrap()
    }

    #[test]
    fn the_ramp_after_a_release_drives_until_the_power_falls_to_the_glide() {
        let car = electric_car();
        let e = *car.electric().unwrap();
        // Ten samples: off, off, on ×3, released with 400 and 120 W still
        // flowing, then the glide at the idle draw ± 0.2 W.
        let mut log = RunLog::empty(false, false, 0.0);
        let power = [8.1, 7.9, 600.0, 590.0, 580.0, 400.0, 120.0, 8.2, 7.8, 8.0];
        for k in 0..power.len() {
            let on = (2..5).contains(&k);
            assert!(log.push_sample(k as f64, 7.0 * k as f64, 7.0, on, None, None));
        }
        log.power_w = Some(power.to_vec());
        let d = logged_drive(&car, &log).unwrap();
        let want = [
            false, false, true, true, true, true, true, false, false, false,
        ];
        assert_eq!(d.on, want);
        assert_eq!(d.ramp_samples, 2);
        // The currents are the drive's own inverse at the logged speed: the
        // trapezoid inside a stretch, the on end's at a switch, none gliding.
        let i = |p: f64| e.current_for_power(p, car.motor_radps(7.0));
        assert_eq!(d.current_a.len(), 9);
        assert_eq!(d.current_a[2], 0.5 * (i(600.0) + i(590.0)));
        assert_eq!(d.current_a[1], i(600.0));
        assert_eq!(d.current_a[6], i(120.0));
        assert_eq!(d.current_a[7], 0.0);
        assert!(d.current_a[5] < d.current_a[4] && d.current_a[6] > 0.0);
        // With the cumulative energy logged, an interval's current is its mean
        // power's: 0.15 Wh over 1 s is 540 W.
        let mut wh = vec![0.0; 10];
        for k in 1..10 {
            wh[k] = wh[k - 1] + if k == 4 { 0.15 } else { 0.002 };
        }
        log.energy_wh = Some(wh);
        let d = logged_drive(&car, &log).unwrap();
        assert!((d.current_a[3] - i(540.0)).abs() < 1e-9);
        assert_eq!(d.current_a[1], i(600.0));
    }

    #[test]
    fn an_engine_car_or_a_log_without_power_has_no_logged_drive() {
        let vera = crate::sim::car_from_sheet(
            &crate::sheet::Sheet::read(std::path::Path::new("data/vera-data.json")).unwrap(),
            "vera",
        )
        .unwrap();
        let mut log = RunLog::empty(false, false, 0.0);
        log.push_sample(0.0, 0.0, 7.0, true, None, None);
        log.power_w = Some(vec![500.0]);
        assert!(logged_drive(&vera, &log).is_none());
        log.power_w = None;
        assert!(logged_drive(&electric_car(), &log).is_none());
    }
}

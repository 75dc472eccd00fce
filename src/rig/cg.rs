//! Centre of gravity by axle tilt (report section C.1).
//!
//! Flat: the axle loads give the CG along the ground. With φ = W_f/W the front
//! share of the weight, moments about the rear contact point give
//! W_f·L = W·l_r, so **l_r = φ·L** and **l_f = (1 − φ)·L = W_r·L/W**.
//! The report prints l_f = W_f·L/W; that is swapped — its own numbers
//! (481 mm = 249 N·1410 mm/731 N) use W_r.
//!
//! Raised: the front wheel centres are lifted p above the rear ones, so the
//! body pitches by θ = asin(p/L). Take x horizontal from the rear contact
//! point. The CG sits l_r along the wheel-centre line and (h − R) above it, so
//! x_CG = l_r·cosθ − (h − R)·sinθ, while the front contact point (directly under
//! the front wheel centre on the level scale) is at L·cosθ. Moments about the
//! rear contact point: W_f*·L·cosθ = W·x_CG, hence
//!
//! **h = R + (l_r − φ*·L)·cotθ = R + L·(φ − φ*)/tanθ**, φ* = W_f*/W*.
//!
//! The report prints h = W(l_f·cotθ + R) − W_f*·L·cotθ, which adds a length times
//! a force to a length (dimensionally inconsistent: its value changes with the
//! unit of W), and uses l_f where l_r belongs. Its 223 mm does not follow from
//! its own tables: they give about 288 mm with its rounded newtons, 255 mm from
//! the per-test readings. We use each condition's own front share φ, φ*
//! (dividing by that condition's total), so a scale offset common to both
//! weighings cancels; the raised totals in the report are 0.6 kg lighter than
//! the flat ones.
//!
//! Uncertainty: linear propagation (GUM). Inputs are the mean front shares of
//! the flat and the raised tests, each with a type-A standard error s/√n
//! (ν = n − 1) and a type-B scale-resolution term (each reading uniform in
//! ±res/2, not reduced by repetition since repeated readings of one load round
//! alike), and L, p, R with the ruler's resolution (uniform). The 95 % interval
//! is t_{ν_eff}·u with ν_eff by Welch–Satterthwaite.
//!
//! Shell: the report weighed the car without its shell and added the shell's
//! axle loads afterwards, assuming its CG at the same height; `shell_front_kg`
//! and `shell_rear_kg` of the rig file do the same, so `mass_total` is the laden
//! car with driver and shell.

use crate::fit::{mean, std_dev, welch_satterthwaite, Estimate};
use crate::io::measurements::{CgTest, Condition};
use crate::io::rigfile::CgRig;
use serde::Serialize;

/// Standard uncertainty of a value known to ±res/2 (uniform distribution).
fn resolution_u(res: f64) -> f64 {
    res / 12f64.sqrt()
}

/// Per-condition summary of the scale readings.
#[derive(Debug, Clone, Serialize)]
pub struct ConditionSummary {
    pub n: usize,
    pub mean_front_left_kg: f64,
    pub mean_front_right_kg: f64,
    pub mean_rear_kg: f64,
    pub mean_total_kg: f64,
    /// Mean front share φ of the weight.
    pub front_share: f64,
    /// Sample standard deviation of φ across tests.
    pub front_share_sd: f64,
    /// Standard error of φ from the scatter (s/√n).
    pub front_share_u_scatter: f64,
    /// Standard uncertainty of φ from the scale resolution.
    pub front_share_u_resolution: f64,
}

fn summarise(tests: &[&CgTest], res_kg: f64) -> ConditionSummary {
    let n = tests.len();
    let fl: Vec<f64> = tests.iter().map(|t| t.front_left_kg).collect();
    let fr: Vec<f64> = tests.iter().map(|t| t.front_right_kg).collect();
    let r: Vec<f64> = tests.iter().map(|t| t.rear_kg).collect();
    let shares: Vec<f64> = tests
        .iter()
        .map(|t| {
            (t.front_left_kg + t.front_right_kg) / (t.front_left_kg + t.front_right_kg + t.rear_kg)
        })
        .collect();
    let (mfl, mfr, mr) = (mean(&fl), mean(&fr), mean(&r));
    let total = mfl + mfr + mr;
    // ∂φ/∂fl = ∂φ/∂fr = rear/T², ∂φ/∂rear = −front/T².
    let d_front = mr / (total * total);
    let d_rear = (mfl + mfr) / (total * total);
    let u_res = resolution_u(res_kg) * (2.0 * d_front * d_front + d_rear * d_rear).sqrt();
    ConditionSummary {
        n,
        mean_front_left_kg: mfl,
        mean_front_right_kg: mfr,
        mean_rear_kg: mr,
        mean_total_kg: total,
        front_share: mean(&shares),
        front_share_sd: std_dev(&shares),
        front_share_u_scatter: std_dev(&shares) / (n as f64).sqrt(),
        front_share_u_resolution: u_res,
    }
}

/// The result of the CG reduction.
#[derive(Debug, Clone, Serialize)]
pub struct CgReduction {
    pub flat: ConditionSummary,
    pub raised: ConditionSummary,
    /// Rise p of the front wheel centres used, m.
    pub raise_m: f64,
    /// Pitch angle θ = asin(p/L), degrees.
    pub tilt_deg: f64,
    pub mass_total_kg: Estimate,
    /// Front share with the shell added.
    pub front_share_laden: f64,
    pub cg_lf_m: Estimate,
    pub cg_lr_m: Estimate,
    pub cg_height_m: Estimate,
    /// Rise p that would give a ±10 mm (95 %) height interval with the same
    /// scales and scatter, m; `None` if no rise below the wheelbase can.
    pub raise_for_10mm_m: Option<f64>,
    /// The tilt that rise means, degrees.
    pub tilt_for_10mm_deg: Option<f64>,
}

/// CG height from the front shares flat (φ) and raised (φ*), by the
/// derivation in the module doc: h = R + L·(φ − φ*)/tanθ, θ = asin(p/L).
pub fn cg_height(l_m: f64, p_m: f64, r_m: f64, share_flat: f64, share_raised: f64) -> f64 {
    let theta = (p_m / l_m).asin();
    r_m + l_m * (share_flat - share_raised) / theta.tan()
}

/// The report's printed formula, h = W(l_f·cotθ + R) − W_f*·L·cotθ, kept only
/// to show in a test that it is dimensionally inconsistent.
#[cfg(test)]
fn report_printed_height(w: f64, l_f: f64, r: f64, w_f_raised: f64, l: f64, theta: f64) -> f64 {
    let cot = 1.0 / theta.tan();
    w * (l_f * cot + r) - w_f_raised * l * cot
}

/// Reduce the flat and raised readings: mass, l_f, l_r and height with their intervals.
pub fn reduce(tests: &[CgTest], rig: &CgRig) -> CgReduction {
    let flat_t: Vec<&CgTest> = tests
        .iter()
        .filter(|t| t.condition == Condition::Flat)
        .collect();
    let raised_t: Vec<&CgTest> = tests
        .iter()
        .filter(|t| t.condition == Condition::Raised)
        .collect();
    let flat = summarise(&flat_t, rig.scale_resolution_kg);
    let raised = summarise(&raised_t, rig.scale_resolution_kg);
    let (l, p) = (rig.wheelbase_m, rig.raise_m);
    let theta = (p / l).asin();
    let cg_height_m = height(&flat, &raised, rig);
    let (mass_total_kg, mass) = total_mass(&flat_t, rig);
    let (share_laden, cg_lf_m, cg_lr_m) = along_the_ground(&flat, rig, mass);
    let (raise_for_10mm_m, tilt_for_10mm_deg) = raise_for_10mm(&cg_height_m, rig);
    CgReduction {
        flat,
        raised,
        raise_m: p,
        tilt_deg: theta.to_degrees(),
        mass_total_kg,
        front_share_laden: share_laden,
        cg_lf_m,
        cg_lr_m,
        cg_height_m,
        raise_for_10mm_m,
        tilt_for_10mm_deg,
    }
}

/// Height: h = R + L·Δφ·√(L² − p²)/p, with the shares' scatter and
/// resolution and the rulers' resolution on L, p and R (GUM, linear).
fn height(flat: &ConditionSummary, raised: &ConditionSummary, rig: &CgRig) -> Estimate {
    let (l, p, r) = (rig.wheelbase_m, rig.raise_m, rig.loaded_radius_m);
    let u_len = resolution_u(rig.length_resolution_m);
    let (nu_flat, nu_raised) = ((flat.n - 1) as f64, (raised.n - 1) as f64);
    let dphi = flat.front_share - raised.front_share;
    let c = (l * l - p * p).sqrt();
    let k = l * c / p; // ∂h/∂φ
    let dh_dl = dphi * (c + l * l / c) / p;
    let dh_dp = dphi * l * (-c / (p * p) - 1.0 / c);
    let h_terms = [
        (k * flat.front_share_u_scatter, nu_flat),
        (k * raised.front_share_u_scatter, nu_raised),
        (k * flat.front_share_u_resolution, f64::INFINITY),
        (k * raised.front_share_u_resolution, f64::INFINITY),
        (u_len, f64::INFINITY),
        (dh_dl.abs() * u_len, f64::INFINITY),
        (dh_dp.abs() * u_len, f64::INFINITY),
    ];
    combine(
        cg_height(l, p, r, flat.front_share, raised.front_share),
        &h_terms,
    )
}

/// Mass: flat totals plus the shell; scatter of the totals and 3 (+2)
/// rounded readings. Returns the estimate and the laden mass.
fn total_mass(flat_t: &[&CgTest], rig: &CgRig) -> (Estimate, f64) {
    let nu_flat = (flat_t.len() - 1) as f64;
    let totals: Vec<f64> = flat_t
        .iter()
        .map(|t| t.front_left_kg + t.front_right_kg + t.rear_kg)
        .collect();
    let shell = rig.shell_front_kg + rig.shell_rear_kg;
    let n_readings: f64 = 3.0 + if shell > 0.0 { 2.0 } else { 0.0 };
    let mass = mean(&totals) + shell;
    let mass_terms = [
        (std_dev(&totals) / (totals.len() as f64).sqrt(), nu_flat),
        (
            resolution_u(rig.scale_resolution_kg) * n_readings.sqrt(),
            f64::INFINITY,
        ),
    ];
    (combine(mass, &mass_terms), mass)
}

/// Along the ground, with the shell: φ_laden = (front + shell_f)/(total +
/// shell), l_r = φ·L and l_f = (1 − φ)·L. Returns (φ_laden, l_f, l_r).
fn along_the_ground(flat: &ConditionSummary, rig: &CgRig, mass: f64) -> (f64, Estimate, Estimate) {
    let l = rig.wheelbase_m;
    let u_len = resolution_u(rig.length_resolution_m);
    let nu_flat = (flat.n - 1) as f64;
    let shell = rig.shell_front_kg + rig.shell_rear_kg;
    let front = flat.mean_front_left_kg + flat.mean_front_right_kg + rig.shell_front_kg;
    let share_laden = front / mass;
    // u(φ_laden): the flat share's scatter scaled by the mass ratio, plus resolution.
    let scale = (flat.mean_total_kg) / mass;
    let share_terms = [
        (scale * flat.front_share_u_scatter, nu_flat),
        (
            (scale * flat.front_share_u_resolution).hypot(if shell > 0.0 {
                resolution_u(rig.scale_resolution_kg) * 2f64.sqrt() / mass
            } else {
                0.0
            }),
            f64::INFINITY,
        ),
    ];
    let lr_terms: Vec<(f64, f64)> = share_terms
        .iter()
        .map(|(u, nu)| (u * l, *nu))
        .chain([(share_laden * u_len, f64::INFINITY)])
        .collect();
    let lf_terms: Vec<(f64, f64)> = share_terms
        .iter()
        .map(|(u, nu)| (u * l, *nu))
        .chain([((1.0 - share_laden) * u_len, f64::INFINITY)])
        .collect();
    let cg_lr_m = combine(share_laden * l, &lr_terms);
    let cg_lf_m = combine((1.0 - share_laden) * l, &lf_terms);
    (share_laden, cg_lf_m, cg_lr_m)
}

/// The raise (and tilt) that would give the height a ±10 mm interval: the
/// interval scales as 1/tanθ (the share uncertainty does not depend on θ).
fn raise_for_10mm(h: &Estimate, rig: &CgRig) -> (Option<f64>, Option<f64>) {
    let (l, p) = (rig.wheelbase_m, rig.raise_m);
    let theta = (p / l).asin();
    let hw = h.half_width();
    if hw <= 0.010 {
        (Some(p), Some(theta.to_degrees()))
    } else {
        let tan_needed = theta.tan() * hw / 0.010;
        let th = tan_needed.atan();
        (Some(l * th.sin()), Some(th.to_degrees()))
    }
}

/// Combine independent contributions (uᵢ, νᵢ) into one estimate.
fn combine(value: f64, terms: &[(f64, f64)]) -> Estimate {
    let u = terms.iter().map(|(u, _)| u * u).sum::<f64>().sqrt();
    Estimate {
        value,
        std_err: u,
        dof: welch_satterthwaite(terms),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn rig() -> CgRig {
        CgRig {
            wheelbase_m: 1.41,
            raise_m: 0.3,
            loaded_radius_m: 0.236,
            scale_resolution_kg: 0.1,
            length_resolution_m: 0.0,
            shell_front_kg: 0.0,
            shell_rear_kg: 0.0,
            note: None,
        }
    }

    #[test]
    fn height_formula_by_hand() {
        // L = 1.41, p = 0.3: θ = asin(0.212766) = 0.214405 rad, tanθ = 0.217752.
        // φ − φ* = 0.01 → h = 0.236 + 1.41·0.01/0.217752 = 0.236 + 0.064753 = 0.300753.
        assert_relative_eq!(
            cg_height(1.41, 0.3, 0.236, 0.66, 0.65),
            0.300753,
            max_relative = 1e-5
        );
        // No load shift → CG at the wheel-centre height.
        assert_relative_eq!(cg_height(1.41, 0.3, 0.236, 0.6, 0.6), 0.236);
    }

    #[test]
    fn height_formula_against_geometry() {
        // Place a CG at (l_r, h) and compute the raised front load by rigid-body
        // rotation, independently of the closed form.
        let (l, p, r, l_r, h): (f64, f64, f64, f64, f64) = (1.41, 0.3, 0.236, 0.93, 0.26);
        let th = (p / l).asin();
        // Vector from the rear wheel centre to the CG, rotated by θ.
        let x_cg = l_r * th.cos() - (h - r) * th.sin();
        let share_raised = x_cg / (l * th.cos());
        let share_flat = l_r / l;
        assert_relative_eq!(
            cg_height(l, p, r, share_flat, share_raised),
            h,
            max_relative = 1e-12
        );
    }

    #[test]
    fn report_lf_formula_is_swapped() {
        // Report C.1 table: W_f = 482 N, W_r = 249 N, L = 1410 mm, l_f = 481 mm.
        let (wf, wr, l) = (482.0, 249.0, 1410.0);
        let printed = wf * l / (wf + wr); // the printed l_f = W_f·L/W
        let corrected = wr * l / (wf + wr);
        assert_relative_eq!(printed, 929.7, max_relative = 1e-3); // that is l_r
        assert_relative_eq!(corrected, 480.3, max_relative = 1e-3); // the report's 481 mm
    }

    #[test]
    fn report_height_formula_is_dimensionally_wrong_and_223_does_not_follow() {
        let th = (0.3f64 / 1.41).asin();
        // Same physical state, W in newtons and in kilogram-force: a correct formula
        // gives one height; the printed one gives two different numbers.
        let in_n = report_printed_height(731.0, 0.481, 0.236, 476.0, 1.41, th);
        let in_kgf = report_printed_height(731.0 / 9.81, 0.481, 0.236, 476.0 / 9.81, 1.41, th);
        assert!((in_n - in_kgf).abs() > 1.0, "{in_n} vs {in_kgf}");
        // The corrected formula on the report's own rounded loads (W_f 482 N,
        // W_f* 476 N, W 731 N): h ≈ 0.288 m, not the printed 0.223 m.
        let h = cg_height(1.41, 0.3, 0.236, 482.0 / 731.0, 476.0 / 731.0);
        assert_relative_eq!(h, 0.2890, max_relative = 2e-3);
        assert!((h - 0.223).abs() > 0.05);
    }

    fn tests_from(rows: &[(Condition, f64, f64, f64)]) -> Vec<CgTest> {
        rows.iter()
            .enumerate()
            .map(|(i, &(c, a, b, d))| CgTest {
                test: i.to_string(),
                condition: c,
                front_left_kg: a,
                front_right_kg: b,
                rear_kg: d,
                line: 0,
            })
            .collect()
    }

    #[test]
    fn report_tables_by_hand() {
        use Condition::*;
        // Report C.1 tables.
        let t = tests_from(&[
            (Flat, 24.8, 24.4, 25.2),
            (Flat, 24.1, 25.0, 25.5),
            (Flat, 24.1, 25.0, 25.5),
            (Raised, 24.7, 24.0, 25.2),
            (Raised, 24.3, 24.1, 25.5),
            (Raised, 24.3, 24.1, 25.5),
        ]);
        let red = reduce(&t, &rig());
        // Flat shares: 49.2/74.4, 49.1/74.6 (×2) → mean 0.659216.
        assert_relative_eq!(
            red.flat.front_share,
            (49.2 / 74.4 + 2.0 * 49.1 / 74.6) / 3.0,
            max_relative = 1e-12
        );
        // Raised shares: 48.7/73.9, 48.4/73.9 (×2).
        assert_relative_eq!(
            red.raised.front_share,
            (48.7 + 2.0 * 48.4) / 3.0 / 73.9,
            max_relative = 1e-12
        );
        // l_r = 1.41·φ ≈ 0.9295 m, the report's 929 mm (without shell).
        assert_relative_eq!(red.cg_lr_m.value, 0.9295, max_relative = 1e-3);
        assert_relative_eq!(red.cg_lf_m.value, 0.4805, max_relative = 2e-3);
        assert_relative_eq!(
            red.mass_total_kg.value,
            (74.4 + 74.6 * 2.0) / 3.0,
            max_relative = 1e-12
        );
        // h = 0.236 + 1.41·(0.659216 − 0.656292)/0.21777 ≈ 0.2549 m.
        assert_relative_eq!(red.cg_height_m.value, 0.2549, max_relative = 2e-3);
        // Needing ±10 mm takes a steeper tilt than the 12.3° used.
        assert!(red.tilt_for_10mm_deg.unwrap() > red.tilt_deg);
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// For any CG position and any tilt, the raised load computed by rigid-body
        /// rotation gives back the height exactly.
        #[test]
        fn height_round_trip(l_r in 0.3f64..1.2, h in 0.15f64..0.6, p in 0.05f64..0.9) {
            let (l, r) = (1.41, 0.236);
            let th = (p / l).asin();
            let x_cg = l_r * th.cos() - (h - r) * th.sin();
            let h_back = cg_height(l, p, r, l_r / l, x_cg / (l * th.cos()));
            prop_assert!((h_back - h).abs() < 1e-12);
        }
    }
}

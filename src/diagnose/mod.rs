//! The diagnosis engine: fit a baseline model to traces, test whether its
//! residuals are structured, try each candidate effect of the vocabulary as a
//! nested extension, name the ones the data demand (or none, or an
//! `undecidable` group), and check the gain on runs the fit did not see.
//!
//! A model is anything that implements [`TraceModel`]: baseline physics
//! parameters shared by all runs, one parameter per active candidate effect,
//! and per-run nuisance parameters (an initial state), with residuals
//! (measured − model) per run. Every fit is an integrated-model fit by
//! Levenberg–Marquardt with covariance (JᵀJ)⁻¹·s².
//!
//! Selection, fixed in advance:
//! 1. AICc falls when the candidate is added,
//! 2. the nested F-test rejects the smaller model at p < 0.001, and
//! 3. its coefficient keeps its sign when any one run is left out (checked
//!    when there are at least three runs, so that each refit still has two).
//!
//! Several passing candidates are resolved by forward selection (add the one
//! that lowers AICc most, then test the others given it). Two candidates that
//! each pass alone but of which, fitted jointly, neither keeps an interval
//! excluding zero — or whose joint fit is singular — are `undecidable`: both
//! are reported as a group and neither is kept. A high correlation alone is
//! not a verdict.

mod model;
pub mod replay;
mod residuals;
pub mod run;
mod selection;
pub mod shooting;
mod trace_noise;
pub mod verdict;
mod whiten;

pub use model::*;
pub use residuals::*;
pub use selection::*;
pub use whiten::*;

pub use verdict::{
    Detectable, Diagnosis, Effect, FitSummary, FoundEffect, Heldout, NoiseModel, Undecidable,
};

/// Significance level of the nested F-test.
pub const F_TEST_ALPHA: f64 = 0.001;

/// The contract's name of an effect.
pub(crate) fn effect_name(e: Effect) -> String {
    serde_json::to_value(e)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The physical limits of a race diagnosis's effect values: the simulator's
/// own limits of an extension ([`crate::sim::extension_limit`]).
pub(crate) fn run_limit(e: Effect) -> (f64, f64, &'static str) {
    crate::sim::extension_limit(&effect_name(e)).unwrap_or((f64::NEG_INFINITY, f64::INFINITY, ""))
}

/// Why a race diagnosis's value of `e` cannot be named (issue 29 item 2):
/// it lies beyond the effect's physical limit, so the fit ran into what the
/// data cannot tell, not into the car. `None` inside the limits.
pub(crate) fn beyond_run_limit(e: Effect, value: f64) -> Option<String> {
    let (lo, hi, unit) = run_limit(e);
    (!(lo..=hi).contains(&value)).then(|| {
        let limit = if value > hi { hi } else { lo };
        format!(
            "cannot be identified: the fit runs into the limit of {} ({value:.4} beyond {limit} {unit}); not named, not applied",
            effect_name(e)
        )
    })
}

impl Diagnosis {
    /// The names of the effects found, in the contract's vocabulary.
    pub fn effect_names(&self) -> Vec<String> {
        self.effects.iter().map(|e| effect_name(e.effect)).collect()
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_value_beyond_its_physical_limit_is_not_named() {
        // The case: a relabelled mass made the fit name 109 m/s and 830 (an efficiency).
        assert!(beyond_run_limit(Effect::Wind, 109.0)
            .unwrap()
            .contains("limit of wind"));
        assert!(beyond_run_limit(Effect::Drivetrain, 830.0).is_some());
        assert!(beyond_run_limit(Effect::Drivetrain, 1.0001).is_some());
        assert!(beyond_run_limit(Effect::Drivetrain, -0.2).is_some());
        assert!(beyond_run_limit(Effect::Grade, -0.12).is_some());
        for (e, v) in [
            (Effect::Wind, 24.9),
            (Effect::Drivetrain, 0.93),
            (Effect::Grade, 0.05),
            (Effect::ConstantDrag, -3.0),
            (Effect::Cornering, 0.3),
        ] {
            assert_eq!(beyond_run_limit(e, v), None, "{e:?} {v}");
        }
    }

    use super::*;

    #[test]
    fn runs_test_and_durbin_watson_by_hand() {
        // Alternating signs: the most runs possible, DW near 4, r₁ near −1.
        let r = vec![vec![1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0]];
        let s = vec![vec![0.0; 8]];
        let t = residual_tests(&r, &s, 2);
        // n+ = n− = 4: μ = 2·16/8 + 1 = 5, σ² = 2·16·(32 − 8)/(64·7) = 1.714; R = 8 → z = 2.291.
        assert!((t.runs_test_z - 2.2913).abs() < 1e-3, "{}", t.runs_test_z);
        // DW = Σ(Δe)²/Σe² = 7·4/8 = 3.5.
        assert!((t.durbin_watson - 3.5).abs() < 1e-12);
        // r₁ = Σ e_t e_{t−1}/Σe² = −7/8.
        assert!((t.lag1_autocorrelation + 0.875).abs() < 1e-12);
        assert_eq!(t.bins.len(), 2);
    }
}

//! Power studies of the trace diagnoses: over many seeds of SYNTHETIC data
//! ([`super::rigs`]), how often an effect is named, how often its interval
//! holds the truth, how often something else is named, and the size the
//! diagnosis says it could have seen. Used by the hidden-effect tests and
//! by `examples/rig_power.rs`, which prints the README's table.

use crate::diagnose::Effect;
use crate::diagnose::{diagnose, TraceModel};
use crate::fit::median;
use rayon::prelude::*;
use statrs::distribution::{Binomial, DiscreteCDF};

/// What a study counted.
#[derive(Debug, Clone, PartialEq)]
pub struct Rates {
    pub seeds: usize,
    /// Seeds where the hidden effect was named (clean data: where anything
    /// was named or called undecidable — a false finding).
    pub named: usize,
    /// Of those, seeds whose 95 % interval held the truth.
    pub covered: usize,
    /// Seeds where another effect was named, or an undecidable pair given.
    pub other: usize,
    /// Seeds whose noise was read as AR(1).
    pub ar1: usize,
    /// Median estimated lag-1 correlation.
    pub rho_median: f64,
    /// Per candidate not named: the median of the detectable size.
    pub detectable: Vec<(Effect, f64)>,
}

/// Diagnose `make(base + k)` for k < `seeds`. `hidden`: the effect and its
/// true value, or `None` for clean data.
pub fn study<M: TraceModel>(
    seeds: u64,
    base: u64,
    make: impl Fn(u64) -> M + Sync,
    hidden: Option<(Effect, f64)>,
) -> Rates {
    struct One {
        named: bool,
        covered: bool,
        other: bool,
        rho: f64,
        detectable: Vec<(Effect, f64)>,
    }
    let runs: Vec<One> = (0..seeds)
        .into_par_iter()
        .map(|k| {
            let data = make(base + k);
            let out = diagnose(&data, None).expect("synthetic data fit");
            let d = &out.diagnosis;
            let rho = d.noise.as_ref().map_or(0.0, |n| n.rho);
            let detectable = d
                .detectable
                .iter()
                .map(|x| (x.effect, x.min_value))
                .collect();
            match hidden {
                None => One {
                    named: !(d.effects.is_empty() && d.undecidable.is_empty()),
                    covered: false,
                    other: false,
                    rho,
                    detectable,
                },
                Some((effect, truth)) => {
                    let hit = d.effects.iter().find(|e| e.effect == effect);
                    One {
                        named: hit.is_some(),
                        covered: hit
                            .and_then(|e| e.ci95)
                            .is_some_and(|ci| ci[0] <= truth && truth <= ci[1]),
                        other: d.effects.iter().any(|e| e.effect != effect)
                            || !d.undecidable.is_empty(),
                        rho,
                        detectable,
                    }
                }
            }
        })
        .collect();
    let mut rhos: Vec<f64> = runs.iter().map(|r| r.rho).collect();
    let mut effects: Vec<Effect> = Vec::new();
    for e in runs.iter().flat_map(|r| r.detectable.iter().map(|d| d.0)) {
        if !effects.contains(&e) {
            effects.push(e);
        }
    }
    let detectable = effects
        .into_iter()
        .map(|e| {
            let mut v: Vec<f64> = runs
                .iter()
                .flat_map(|r| r.detectable.iter().filter(|d| d.0 == e).map(|d| d.1))
                .collect();
            (e, median(&mut v))
        })
        .collect();
    Rates {
        seeds: runs.len(),
        named: runs.iter().filter(|r| r.named).count(),
        covered: runs.iter().filter(|r| r.covered).count(),
        other: runs.iter().filter(|r| r.other).count(),
        ar1: runs.iter().filter(|r| r.rho > 0.0).count(),
        rho_median: median(&mut rhos),
        detectable,
    }
}

/// The fewest successes in `n` trials that a method whose true rate is `p`
/// still reaches with probability ≥ 1 − `alpha`: the largest k with
/// P(X < k) ≤ α, X ~ Binomial(n, p). A test asserting "rate ≥ p" with this
/// bound fails a method at the target by chance at most α of the time.
pub fn fewest_at_rate(n: usize, p: f64, alpha: f64) -> usize {
    if n == 0 {
        return 0;
    }
    let b = Binomial::new(p, n as u64).expect("0 ≤ p ≤ 1");
    (0..=n)
        .rev()
        .find(|&k| k == 0 || b.cdf(k as u64 - 1) <= alpha)
        .unwrap_or(0)
}

/// The most events in `n` trials that a method whose true rate is `p` stays
/// within with probability ≥ 1 − `alpha`: the smallest k with P(X > k) ≤ α.
pub fn most_at_rate(n: usize, p: f64, alpha: f64) -> usize {
    let b = Binomial::new(p, n as u64).expect("0 ≤ p ≤ 1");
    (0..=n)
        .find(|&k| 1.0 - b.cdf(k as u64) <= alpha)
        .unwrap_or(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binomial_bounds_by_hand() {
        // n = 100, p = 0.9: P(X ≤ 81) = 0.00458, P(X ≤ 82) = 0.01001 (summed
        // by hand from C(n, k)·pᵏ·(1 − p)ⁿ⁻ᵏ), so at α = 1 % the fewest is 82.
        assert_eq!(fewest_at_rate(100, 0.9, 0.01), 82);
        // n = 100, p = 0.05: P(X > 10) = 0.0115, P(X > 11) = 0.00427: 11.
        assert_eq!(most_at_rate(100, 0.05, 0.01), 11);
        assert_eq!(fewest_at_rate(0, 0.9, 0.01), 0);
    }
}

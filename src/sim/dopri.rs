//! The race's adaptive step: the Dormand–Prince 5(4) pair with its
//! embedded error estimate and dense output (Dormand & Prince 1980; Hairer,
//! Nørsett & Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! table II.5.2 and the dense output of their code DOPRI5, II.6).
//!
//! The state is (s, v): ds/dt = v, dv/dt = a(s, v). The energy ledger is a
//! quadrature of its rates, summed with the same fifth-order weights as the
//! motion, in place, as each stage comes.

use super::ledger::Ledger;
use super::race::Car;
use super::track::Track;
use super::vehicle::Lean;

/// The nodes c_i.
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];

/// The stage matrix a_ij (row i, the stages before it).
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    // The seventh row is the fifth-order solution itself (b): its stage is f(y₁).
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];

/// The fifth-order weights b_i (b₇ = 0).
const B: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];

/// b_i − b̂_i: the fifth-order solution less the embedded fourth-order one.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// DOPRI5's dense-output coefficients d_i (its `CONTD5`, a fourth-order
/// interpolant through both ends of the step).
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// One Dormand–Prince step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Step {
    pub s1: f64,
    pub v1: f64,
    pub ledger: Ledger,
    /// The embedded error estimates |s₅ − s₄|, m, and |v₅ − v₄|, m/s.
    pub err_s: f64,
    pub err_v: f64,
    /// Per stage: ds/dt (the stage's speed), dv/dt, the fuel rate (L/s)
    /// and the battery power (W): what the dense output interpolates.
    stages: [[f64; 4]; 7],
    s0: f64,
    v0: f64,
    fuel0: f64,
    battery0: f64,
    h: f64,
}

/// What a history sample needs at an instant inside a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Dense {
    pub s: f64,
    pub v: f64,
    pub fuel: f64,
    pub battery: f64,
}

impl Step {
    /// dv/dt at the step's end, m/s² (its seventh stage: f(y₁)).
    pub fn accel_end(&self) -> f64 {
        self.stages[6][1]
    }

    /// The state at fraction θ ∈ [0, 1] of the step (DOPRI5's `CONTD5`):
    /// y(θ) = y₀ + θ(Δ + (1 − θ)(r₃ + θ(r₄ + (1 − θ)r₅))), with Δ = y₁ − y₀,
    /// r₃ = h·k₁ − Δ, r₄ = Δ − h·k₇ − r₃, r₅ = h·Σ d_i k_i.
    pub fn at(&self, theta: f64) -> Dense {
        let h = self.h;
        let y0 = [self.s0, self.v0, self.fuel0, self.battery0];
        let y1 = [self.s1, self.v1, self.ledger.fuel, self.ledger.battery];
        let mut out = [0.0; 4];
        let t1 = 1.0 - theta;
        for c in 0..4 {
            let diff = y1[c] - y0[c];
            let r3 = h * self.stages[0][c] - diff;
            let r4 = diff - h * self.stages[6][c] - r3;
            let r5 = h * (0..7).map(|i| D[i] * self.stages[i][c]).sum::<f64>();
            out[c] = y0[c] + theta * (diff + t1 * (r3 + theta * (r4 + t1 * r5)));
        }
        Dense {
            s: out[0],
            v: out[1],
            fuel: out[2],
            battery: out[3],
        }
    }
}

impl Car {
    /// One Dormand–Prince 5(4) step of length `h` from (s, v, ledger), the
    /// drive held as it is (`on`), `since_on` advancing with the stages and
    /// the load transfer read at `a_prev`, as the fixed RK4 step does.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn dopri_step(
        &self,
        k: &Lean,
        track: &Track,
        hint: &mut usize,
        s: f64,
        v: f64,
        ledger: &Ledger,
        on: bool,
        since_on: f64,
        a_prev: f64,
        h: f64,
    ) -> Step {
        let mut vs = [0.0; 7];
        let mut dv = [0.0; 7];
        let mut stages = [[0.0; 4]; 7];
        let mut out = *ledger;
        for i in 0..7 {
            let (mut si, mut vi) = (s, v);
            for j in 0..i {
                si += h * A[i][j] * vs[j];
                vi += h * A[i][j] * dv[j];
            }
            let d = self.deriv(k, track, hint, si, vi, on, since_on + C[i] * h, a_prev);
            vs[i] = vi;
            dv[i] = d.dv;
            stages[i] = [vi, d.dv, d.rates.fuel, d.rates.battery];
            if B[i] != 0.0 {
                out.add_scaled(h * B[i], &d.rates);
            }
        }
        // The seventh stage's input is the fifth-order solution itself.
        let (s1, v1) = (s + h * (0..6).map(|j| A[6][j] * vs[j]).sum::<f64>(), vs[6]);
        let err_s = (h * (0..7).map(|i| E[i] * vs[i]).sum::<f64>()).abs();
        let err_v = (h * (0..7).map(|i| E[i] * dv[i]).sum::<f64>()).abs();
        Step {
            s1,
            v1,
            ledger: out,
            err_s,
            err_v,
            stages,
            s0: s,
            v0: v,
            fuel0: ledger.fuel,
            battery0: ledger.battery,
            h,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tableau's order conditions by hand: Σb = 1, Σb·c = 1/2,
    /// Σb·c² = 1/3, Σb·c³ = 1/4, Σb·c⁴ = 1/5; each row of A sums to its
    /// node; the error weights sum to 0 (both solutions are consistent).
    #[test]
    fn the_tableau_meets_its_order_conditions() {
        for (p, want) in [(0, 1.0), (1, 0.5), (2, 1.0 / 3.0), (3, 0.25), (4, 0.2)] {
            let got: f64 = (0..7).map(|i| B[i] * C[i].powi(p)).sum();
            assert!((got - want).abs() < 1e-14, "Σ b c^{p} = {got}");
        }
        for i in 1..7 {
            let row: f64 = A[i].iter().sum();
            assert!((row - C[i]).abs() < 1e-14, "row {i}: {row} vs {}", C[i]);
        }
        assert!(E.iter().sum::<f64>().abs() < 1e-15);
        // The dense output's weights sum to 0 too: r₅ vanishes on a constant rate.
        assert!(D.iter().sum::<f64>().abs() < 1e-12);
    }

    /// The dense output on y′ = cos t (y = sin t): exact at both ends of the
    /// step, and fourth order inside it: halving the step divides the
    /// largest error inside it by about 2⁵ = 32 (at least 20 asked here).
    #[test]
    fn dense_output_is_fourth_order_inside_the_step() {
        let worst = |h: f64| {
            let mut stages = [[0.0; 4]; 7];
            for (i, st) in stages.iter_mut().enumerate() {
                st[0] = (C[i] * h).cos();
            }
            let s1 = (0..7).map(|i| h * B[i] * stages[i][0]).sum::<f64>();
            let step = Step {
                s1,
                v1: 0.0,
                ledger: Ledger::default(),
                err_s: 0.0,
                err_v: 0.0,
                stages,
                s0: 0.0,
                v0: 0.0,
                fuel0: 0.0,
                battery0: 0.0,
                h,
            };
            assert_eq!(step.at(1.0).s, s1);
            assert_eq!(step.at(0.0).s, 0.0);
            (1..10)
                .map(|k| {
                    let th = k as f64 / 10.0;
                    (step.at(th).s - (th * h).sin()).abs()
                })
                .fold(0.0, f64::max)
        };
        let (coarse, fine) = (worst(0.5), worst(0.25));
        assert!(coarse < 1e-5, "{coarse}");
        assert!(coarse / fine > 20.0, "order: {coarse:e} / {fine:e}");
    }
}

//! One shooting arc integrated by the simulator, with the variational
//! equation for its sensitivities.

use super::*;
use crate::sim::race::Car;
use crate::sim::track::Track;

/// One integrated arc.
#[derive(Debug, Clone)]
pub struct Shot {
    /// Model speed at each sample first..=last, m/s.
    pub v: Vec<f64>,
    pub fuel_l: f64,
    /// Sensitivity of each sample's speed to v₀ and to the start position x₀
    /// (per m), then to each candidate column.
    pub d_v0: Vec<f64>,
    pub d_x0: Vec<f64>,
    pub cols: Vec<Vec<f64>>,
}

/// The candidate accelerations per unit coefficient at one instant.
fn forcing(
    car: &Car,
    inst: &crate::sim::race::Instant,
    v: f64,
    on: bool,
    lap_x: f64,
    u: &mut [f64],
) {
    let veh = &car.vehicle;
    let (m, g, me) = (veh.mass_kg, veh.g_mps2, inst.mass_eff_kg);
    let p = &inst.point;
    u[C_SPEED] = -v * m * g * p.cos_grade / me;
    u[C_CONST] = -1.0 / me;
    u[C_QUAD] = -0.5 * veh.air_density * v * v / me;
    let ay = if p.radius_m != 0.0 {
        v * v / p.radius_m - g * p.bank_rad.sin()
    } else {
        0.0
    };
    u[C_CORNER] = -m * ay * ay / g / me;
    u[C_DRIVE] = if on { inst.drive_per_eta_n / me } else { 0.0 };
    let air = match veh.ext.wind {
        Some((w, from)) => v + w * (p.heading_rad - from).cos(),
        None => v,
    };
    let k = 2.0 * 0.5 * veh.air_density * veh.drag_area_m2 * air.abs() / me;
    u[C_WX] = -k * p.heading_rad.cos();
    u[C_WY] = -k * p.heading_rad.sin();
    u[C_ODO] = 0.0;
    for x in u[C_BIN0..].iter_mut() {
        *x = 0.0;
    }
    let n_bins = u.len() - C_BIN0;
    if n_bins > 0 {
        let b = ((lap_x / BIN_M).floor() as usize).min(n_bins - 1);
        u[C_BIN0 + b] = -m * g / me;
    }
}

/// The car's state along an arc.
struct Motion {
    x: f64,
    v: f64,
    on: bool,
    /// Time since the last engine start, s.
    since_on: f64,
    /// The last step's acceleration (the simulator's clutch and slip use it).
    a_prev: f64,
    /// The track segment last found (a search hint).
    hint: usize,
}

/// The variational state (δx, δv) of each candidate column, then v₀'s and x₀'s.
struct Variations {
    n_cols: usize,
    dx: Vec<f64>,
    dv: Vec<f64>,
    u: Vec<f64>,
}

impl Variations {
    fn new(n_cols: usize) -> Variations {
        let mut dx = vec![0.0; n_cols + 2];
        let mut dv = vec![0.0; n_cols + 2];
        dv[n_cols] = 1.0;
        dx[n_cols + 1] = 1.0;
        Variations {
            n_cols,
            dx,
            dv,
            u: vec![0.0; n_cols + 2],
        }
    }

    /// One Heun step of δx' = δv, δv' = λ_x·δx + λ_v·δv + u_c, the Jacobian
    /// frozen over the step (central differences: ±1e-4 m/s, and over the
    /// step's own length in x so that a curve's start is seen).
    fn step(&mut self, car: &Car, track: &Track, m: &mut Motion, h: f64) {
        let (x, v, on, since_on, a_prev) = (m.x, m.v, m.on, m.since_on, m.a_prev);
        let hint = &mut m.hint;
        let i1 = car.instant(track, hint, x, v, on, since_on, a_prev);
        let ev = 1e-4;
        let a = |xx: f64, vv: f64, hint: &mut usize| {
            car.instant(track, hint, xx, vv, on, since_on, a_prev)
                .accel_mps2
        };
        let lv =
            (a(x, v + ev, hint) - a(x, (v - ev).max(0.0), hint)) / (v + ev - (v - ev).max(0.0));
        let ex = (0.5 * h * v).max(0.5);
        let lx = (a(x + ex, v, hint) - a(x - ex, v, hint)) / (2.0 * ex);
        let n_cols = self.n_cols;
        forcing(
            car,
            &i1,
            v,
            on,
            x.rem_euclid(track.lap_m),
            &mut self.u[..n_cols],
        );
        for c in 0..n_cols + 2 {
            let (x0, v0, uc) = (self.dx[c], self.dv[c], self.u[c]);
            let (k1x, k1v) = (v0, lx * x0 + lv * v0 + uc);
            let (x2, v2) = (x0 + h * k1x, v0 + h * k1v);
            let (k2x, k2v) = (v2, lx * x2 + lv * v2 + uc);
            self.dx[c] = x0 + 0.5 * h * (k1x + k2x);
            self.dv[c] = v0 + 0.5 * h * (k1v + k2v);
        }
    }
}

impl Shot {
    fn new(samples: usize, n_cols: usize) -> Shot {
        let sens = if n_cols > 0 { samples } else { 0 };
        Shot {
            v: Vec::with_capacity(samples),
            fuel_l: 0.0,
            d_v0: Vec::with_capacity(sens),
            d_x0: Vec::with_capacity(sens),
            cols: vec![Vec::with_capacity(samples); n_cols],
        }
    }

    /// The speed at a sample and, with columns, its sensitivities.
    fn record(&mut self, v: f64, var: &Variations) {
        self.v.push(v);
        let n_cols = var.n_cols;
        if n_cols > 0 {
            self.d_v0.push(var.dv[n_cols]);
            self.d_x0.push(var.dv[n_cols + 1]);
            for (c, x) in self.cols.iter_mut().zip(&var.dv) {
                c.push(*x);
            }
        }
    }
}

/// The stretches of the sample interval k → k+1 with their engine states:
/// split at the fitted switch time where the logged state changes.
fn pieces(s: &Samples, taus: &[f64], k: usize) -> [(f64, f64, bool); 2] {
    let (ta, tb) = (s.t[k], s.t[k + 1]);
    if s.engine[k + 1] != s.engine[k] {
        let tau = taus[k + 1].clamp(ta, tb);
        [(ta, tau, s.engine[k]), (tau, tb, s.engine[k + 1])]
    } else {
        [(ta, tb, s.engine[k]), (tb, tb, s.engine[k])]
    }
}

/// Integrate from sample `first` (position `x0`, speed `v0`, engine as logged there,
/// `since_on0` s after the last start) to sample `last`, switching at the
/// times `taus[k]` (t_{k−1} < τ ≤ t_k for a change at sample k); with `n_cols` > 0 also the sensitivities.
#[allow(clippy::too_many_arguments)]
pub(crate) fn shoot(
    car: &Car,
    track: &Track,
    s: &Samples,
    first: usize,
    last: usize,
    x0: f64,
    v0: f64,
    since_on0: f64,
    taus: &[f64],
    n_cols: usize,
) -> Shot {
    let slip = car.take_up_s();
    let (x, v, on) = (x0, v0.max(0.0), s.engine[first]);
    let mut hint = 0usize;
    let a_prev = car
        .instant(track, &mut hint, x, v, on, since_on0, 0.0)
        .accel_mps2;
    let mut m = Motion {
        x,
        v,
        on,
        since_on: since_on0,
        a_prev,
        hint,
    };
    let mut fuel = 0.0;
    let mut shot = Shot::new(last - first + 1, n_cols);
    let mut var = Variations::new(n_cols);
    shot.record(m.v, &var);
    // An electric log's drive: the car with the interval's motor current.
    let mut driven = s.drive_a.map(|_| car.clone());
    for k in first..last {
        if let (Some(c), Some(i)) = (driven.as_mut(), s.drive_a) {
            c.command_current(i[k]);
        }
        let car = driven.as_ref().unwrap_or(car);
        for (a, b, state) in pieces(s, taus, k) {
            if state != m.on {
                m.on = state;
                if m.on {
                    m.since_on = 0.0;
                    fuel += car.start_fuel_l();
                }
            }
            let mut rem = b - a;
            while rem > 1e-12 {
                let mut h = rem.min(ARC_STEP_S);
                if m.on && m.since_on < slip {
                    h = h.min(slip / 10.0).min(slip - m.since_on).max(1e-9);
                }
                if n_cols > 0 {
                    var.step(car, track, &mut m, h);
                }
                let (x1, v1, f) =
                    car.advance(track, &mut m.hint, m.x, m.v, m.on, m.since_on, m.a_prev, h);
                m.a_prev = (v1 - m.v) / h;
                m.x = x1;
                m.v = v1.max(0.0);
                fuel += f;
                if m.on {
                    m.since_on += h;
                }
                rem -= h;
            }
        }
        shot.record(m.v, &var);
    }
    shot.fuel_l = fuel;
    shot
}

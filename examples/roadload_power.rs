//! The power study of `roadload` on SYNTHETIC rides from the independent
//! generator (`synthetic::powerride`): over many seeds, (1) a ride at five
//! speeds with coasting between them (separable: C_rr, CdA and η covered?),
//! (2) a ride at one speed without coasting (not separable: said so?), and
//! (3) two configurations 0.01 m² apart at three speeds (the difference named
//! and covered?). The truth's mass, ρ and η are the assumed values given; the
//! held C_rr is 10 % off the truth.
//!
//! `cargo run --release --example roadload_power [-- --seeds N]`

use vera_rig::rig::roadload::reduce::{reduce, Assumed, Assumptions};
use vera_rig::rig::roadload::{Held, RoadArc, RoadLoadData, RoadVehicle};
use vera_rig::synthetic::powerride::{protocol, ride, RideTruth, Samples, Sensor};

const TRUTH: RideTruth = RideTruth::STUDY;

fn assumed(key: &'static str, value: f64, rel: f64) -> Assumed {
    Assumed {
        key,
        value,
        std_uncertainty: rel * value,
        source: "study".into(),
    }
}

/// The generator's samples as arcs, one per lap (as the reader would cut them: ≤ 60 s).
fn arcs(samples: &Samples, config: usize) -> Vec<RoadArc> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < samples.len() {
        let lap = samples[k].3;
        let mut j = k;
        while j < samples.len() && samples[j].3 == lap && j - k < 60 {
            j += 1;
        }
        if j - k >= 10 {
            let s = &samples[k..j];
            out.push(RoadArc {
                t_s: s.iter().map(|x| x.0).collect(),
                v_mps: s.iter().map(|x| x.1).collect(),
                power_w: s.iter().map(|x| x.2).collect(),
                altitude_m: None,
                config,
                file: config,
                lap,
                line: k + 1,
            });
        }
        k = j;
    }
    out
}

fn data(arcs: Vec<RoadArc>, configs: usize) -> RoadLoadData {
    RoadLoadData {
        arcs,
        vehicle: RoadVehicle {
            mass_kg: TRUTH.mass_kg,
            rotating_kg: TRUTH.rotating_kg,
            air_density: TRUTH.air_density,
        },
        configs,
        rolling: Held::Free,
        efficiency: Held::Free,
        profile_rho: 0.0,
    }
}

fn holds(e: &vera_rig::fit::Estimate, x: f64) -> bool {
    let [lo, hi] = e.ci95();
    lo <= x && x <= hi
}

fn main() -> anyhow::Result<()> {
    let argv: Vec<String> = std::env::args().collect();
    let seeds: u64 = argv
        .iter()
        .position(|a| a == "--seeds")
        .map_or(50, |i| argv[i + 1].parse().unwrap());
    let sensor = Sensor::STUDY;
    let a = Assumptions {
        mass: assumed("mass_total", TRUTH.mass_kg, 0.02),
        rotating_kg: TRUTH.rotating_kg,
        air_density: assumed("air_density", TRUTH.air_density, 0.02),
        rolling: assumed("rolling_resistance", 0.0045, 0.25),
        efficiency: assumed("transmission_efficiency", TRUTH.efficiency, 0.02),
    };
    let (mut sep_said, mut crr_cov, mut cda_cov, mut eta_cov) = (0, 0, 0, 0);
    let (mut insep_said, mut insep_cov) = (0, 0);
    let (mut named, mut diff_cov, mut other) = (0, 0, 0);
    for seed in 0..seeds {
        let five = ride(
            &TRUTH,
            &protocol(&[4.0, 6.0, 8.0, 10.0, 12.0], 60.0, 20.0),
            &sensor,
            1000 + seed,
        );
        let r = reduce(&data(arcs(&five, 0), 1), &a)?;
        if r.separability.separable {
            sep_said += 1;
            crr_cov += usize::from(holds(&r.rolling, TRUTH.rolling_resistance));
            cda_cov += usize::from(holds(&r.drag_areas[0], TRUTH.drag_area_m2));
            eta_cov += usize::from(holds(&r.efficiency, TRUTH.efficiency));
        }
        other += r.diagnosis.diagnosis.effects.len().min(1);
        let one = ride(&TRUTH, &protocol(&[10.0], 360.0, 0.0), &sensor, 2000 + seed);
        let r = reduce(&data(arcs(&one, 0), 1), &a)?;
        if !r.separability.separable {
            insep_said += 1;
            insep_cov += usize::from(holds(&r.drag_areas[0], TRUTH.drag_area_m2));
        }
        let mut pair = Vec::new();
        for (k, cda) in [0.30, 0.31].iter().enumerate() {
            let t = RideTruth {
                drag_area_m2: *cda,
                ..TRUTH
            };
            pair.extend(arcs(
                &ride(
                    &t,
                    &protocol(&[8.0, 10.0, 12.0], 200.0, 0.0),
                    &sensor,
                    3000 + 2 * seed + k as u64,
                ),
                k,
            ));
        }
        let r = reduce(&data(pair, 2), &a)?;
        let d = r.differences[0];
        let [lo, _] = d.ci95();
        named += usize::from(lo > 0.0);
        diff_cov += usize::from(holds(&d, 0.01));
    }
    let pct = |k: usize, n: usize| {
        if n == 0 {
            "–".to_string()
        } else {
            format!("{:.0}", 100.0 * k as f64 / n as f64)
        }
    };
    let n = seeds as usize;
    println!("| design ({seeds} seeds) | separability said right % | C_rr covered % | CdA covered % | η covered % | named % | coverage % |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| five speeds, coasting (separable) | {} | {} | {} | {} | – | – |",
        pct(sep_said, n),
        pct(crr_cov, sep_said),
        pct(cda_cov, sep_said),
        pct(eta_cov, sep_said)
    );
    println!(
        "| one speed, no coasting (not separable) | {} | held | {} | held | – | – |",
        pct(insep_said, n),
        pct(insep_cov, insep_said)
    );
    println!(
        "| two configurations, ΔCdA 0.01 m² | – | – | – | – | {} | {} |",
        pct(named, n),
        pct(diff_cov, n)
    );
    println!();
    println!(
        "an effect named on the clean separable rides: {} %",
        pct(other, n)
    );
    Ok(())
}

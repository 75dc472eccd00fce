//! `calibrate --log`'s coverage study (issue 29 item 3): SYNTHETIC 1 Hz logs
//! of three laps of Lausitz in the 26–36 km/h band, from a car whose engine
//! is 10 % less efficient than the sheet says (the bundled sheet's car, its
//! `engine_efficiency_peak` × 0.9), read by the issue-11 GPS logger (0.2 km/h
//! speed noise, white or AR(1) ρ = 0.8; 0.1 km/h display; 0.3 % odometer
//! drift; 0.5 m jitter), calibrated from the log's `fuel_ml` readings and
//! from the weighed total (`--fuel-ml`). Prints, per row: how often the 95 %
//! interval holds the truth, the median relative error and half-width, and
//! the worst error.
//!
//! Run: `cargo run --release --example calibrate_power [-- --seeds 100]`.

use vera_rig::sim::calibrate::from_log;
use vera_rig::sim::race::Strategy;
use vera_rig::synthetic::{race_log, Logger};

const BAND: Strategy = Strategy::Band {
    on_kmh: 26.0,
    off_kmh: 36.0,
};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args
        .iter()
        .position(|a| a == "--seeds")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(100);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let sheet = vera_rig::sheet::Sheet::read(&root.join("data/vera-data.json"))?;
    let sheet_car = vera_rig::sim::car_from_sheet(&sheet, "sheet")?;
    // `--exact`: a perfect 1 Hz logger (no noise, no drift): what is left is the method's own bias.
    let exact = args.iter().any(|a| a == "--exact");
    // `--fixed-phase`: every log sampled at the same phase (as before the phase was varied).
    let fixed_phase = args.iter().any(|a| a == "--fixed-phase");
    let mut truth = sheet_car.clone();
    truth
        .engine_mut()
        .ok_or_else(|| anyhow::anyhow!("an engine car"))?
        .efficiency_peak *= 0.9;
    let eta = truth
        .engine()
        .map(|e| e.efficiency_peak)
        .unwrap_or(f64::NAN);
    let track = vera_rig::io::read_track(std::path::Path::new("lausitz"))?;
    println!(
        "calibrate --log coverage, {seeds} seeds per row, true efficiency {eta:.4} (the sheet's × 0.9)"
    );
    println!("| noise | fuel from | covered | median error | median half-width | worst error | mean error |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for (noise, rho) in [("white", 0.0), ("AR(1) ρ 0.8", 0.8)] {
        for weighed in [false, true] {
            let (mut covered, mut err, mut half, mut signed) = (0, vec![], vec![], vec![]);
            for seed in 0..seeds {
                // Each seed its own sampling phase against the race's switches
                // (golden-ratio steps through the second): the race itself is
                // deterministic, so without it every seed shares one phase.
                let phase = (seed as f64 * 0.618_034).fract();
                let logger = if exact {
                    Logger::exact(1.0)
                } else {
                    Logger::gps(seed, 0.003).with_ar1(rho)
                }
                .with_phase(if fixed_phase { 0.0 } else { phase });
                let log = race_log(&truth, &track, &BAND, 3, &logger);
                let total = weighed
                    .then(|| log.fuel_ml.as_ref().map(|f| f[f.len() - 1] - f[0]))
                    .flatten();
                let c = from_log(&sheet_car, &log, total).map_err(anyhow::Error::msg)?;
                covered += (c.ci95[0] <= eta && eta <= c.ci95[1]) as usize;
                err.push((c.efficiency_peak / eta - 1.0).abs());
                signed.push(c.efficiency_peak / eta - 1.0);
                half.push(0.5 * (c.ci95[1] - c.ci95[0]) / c.efficiency_peak);
            }
            let worst = err.iter().cloned().fold(0.0, f64::max);
            let bias = signed.iter().sum::<f64>() / signed.len() as f64;
            println!(
                "| {noise} | {} | {:.0} % | {:.3} % | {:.3} % | {:.3} % | {:+.3} % |",
                if weighed {
                    "weighed total"
                } else {
                    "fuel_ml readings"
                },
                100.0 * covered as f64 / seeds as f64,
                100.0 * median(err),
                100.0 * median(half),
                100.0 * worst,
                100.0 * bias
            );
        }
    }
    Ok(())
}

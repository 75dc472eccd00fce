//! Fits `engine_efficiency_peak` and prints the report's strategy-0 table
//! beside the simulator's (the same as `vera-rig calibrate --dry-run`).
//! Run: `cargo run --release --example strategy_table`.
fn main() {
    let sheet = vera_rig::sheet::Sheet::read(std::path::Path::new("data/vera-data.json")).unwrap();
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(std::path::Path::new("data/tracks/lausitz.csv")).unwrap();
    let t0 = std::time::Instant::now();
    let c = vera_rig::sim::calibrate::calibrate(&car, &track, &Default::default()).unwrap();
    println!(
        "efficiency {:.6} ({:.2} s)",
        c.efficiency_peak,
        t0.elapsed().as_secs_f64()
    );
    print!("{}", vera_rig::render::text::calibration_table(&c.rows));
}

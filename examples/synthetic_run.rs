//! Makes `data/runs/lausitz-synthetic.csv`: a SYNTHETIC race log (7 laps of
//! the Lausitz approximation, band 26–36 km/h) made with the simulator and
//! the bundled sheet plus one hidden effect (named in data/README.md, not in
//! the file), logged at 1 Hz with 0.2 km/h speed noise, a 0.1 km/h display
//! and a +0.8 % odometer drift (wheel circumference).
//! Run: `cargo run --release --example synthetic_run`.

#[path = "../tests/support/runlog.rs"]
mod runlog;

use std::fmt::Write;
use std::path::Path;

fn main() {
    let mut sheet = vera_rig::sheet::Sheet::read(Path::new("data/vera-data.json")).unwrap();
    sheet
        .extensions
        .push(serde_json::json!({"effect": "wind", "value": 2.5, "from_deg": 120.0}));
    let car = vera_rig::sim::car_from_sheet(&sheet, "sheet").unwrap();
    let track = vera_rig::io::read_track(Path::new("data/tracks/lausitz.csv")).unwrap();
    let strategy = vera_rig::sim::race::Strategy::Band {
        on_kmh: 26.0,
        off_kmh: 36.0,
    };
    let log = runlog::race_log(
        &car,
        &track,
        &strategy,
        7,
        &runlog::Logger {
            speed_noise_kmh: 0.2,
            distance_drift: 0.008,
            seed: 2009,
        },
    );
    let mut s = String::from(
        "# SYNTHETIC race log, not measured: made by examples/synthetic_run.rs with the simulator, the bundled sheet\n\
         # and one hidden effect (see data/README.md); 7 laps of data/tracks/lausitz.csv, band 26-36 km/h,\n\
         # 1 Hz, 0.2 km/h speed noise, +0.8 % odometer drift.\n\
         t_s,distance_m,speed_kmh,engine,lap,fuel_ml\n",
    );
    for i in 0..log.t_s.len() {
        let _ = writeln!(
            s,
            "{:.0},{:.1},{:.1},{},{},{:.4}",
            log.t_s[i],
            log.distance_m[i],
            log.speed_mps[i] * 3.6,
            log.engine[i] as u8,
            log.lap.as_ref().unwrap()[i],
            log.fuel_ml.as_ref().unwrap()[i]
        );
    }
    std::fs::create_dir_all("data/runs").unwrap();
    std::fs::write("data/runs/lausitz-synthetic.csv", s).unwrap();
    println!(
        "wrote data/runs/lausitz-synthetic.csv ({} rows)",
        log.t_s.len()
    );
}

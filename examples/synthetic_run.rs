//! Makes `data/runs/lausitz-synthetic.csv`: a SYNTHETIC race log (7 laps of
//! the Lausitz approximation, band 26–36 km/h) made with the simulator and
//! the bundled sheet plus one hidden effect (named in data/README.md, not in
//! the file), logged as `vera_rig::synthetic::Logger::gps` logs: 1 Hz,
//! 0.2 km/h speed noise on a 0.1 km/h display, 0.5 m distance jitter, and a
//! +0.8 % odometer drift (wheel circumference).
//! Run: `cargo run --release --example synthetic_run`.

use std::path::Path;
use vera_rig::synthetic::{race_log, to_csv, Logger};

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
    let log = race_log(&car, &track, &strategy, 7, &Logger::gps(2009, 0.008));
    let s = to_csv(
        &log,
        "SYNTHETIC race log, not measured: made by examples/synthetic_run.rs with the simulator, the bundled sheet\n\
         provenance: synthetic\n\
         and one hidden effect (see data/README.md); 7 laps of data/tracks/lausitz.csv, band 26-36 km/h,\n\
         1 Hz, 0.2 km/h speed noise (0.1 km/h display), 0.5 m distance jitter, +0.8 % odometer drift.",
    );
    std::fs::create_dir_all("data/runs").unwrap();
    std::fs::write("data/runs/lausitz-synthetic.csv", s).unwrap();
    println!(
        "wrote data/runs/lausitz-synthetic.csv ({} rows)",
        log.t_s.len()
    );
}

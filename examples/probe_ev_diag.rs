use serde_json::json;
use vera_rig::sim::race::{RaceOptions, Strategy};
fn main() {
    let sheet = vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric);
    let model = vera_rig::sim::car_from_sheet(&sheet, "s").unwrap();
    let t = vera_rig::io::read_track(std::path::Path::new("data/tracks/lausitz.csv")).unwrap();
    for (label, hidden) in [
        ("clean", vec![]),
        (
            "constant-drag 1.5 N",
            vec![json!({"effect":"constant-drag","value":1.5})],
        ),
        (
            "drivetrain 0.80",
            vec![json!({"effect":"drivetrain","value":0.80})],
        ),
    ] {
        let mut ts = sheet.clone();
        ts.extensions = hidden;
        let truth = vera_rig::sim::car_from_sheet(&ts, "t").unwrap();
        for seed in 0..3 {
            let logger = vera_rig::synthetic::Logger::gps(1000 + seed, 0.003);
            let log = vera_rig::synthetic::race_log(
                &truth,
                &t,
                &Strategy::Band {
                    on_kmh: 26.0,
                    off_kmh: 36.0,
                },
                7,
                &logger,
            );
            let t0 = std::time::Instant::now();
            match vera_rig::diagnose::run::diagnose_run(&model, &t, &log, "x") {
                Ok(d) => println!(
                    "{label} seed {seed}: named {:?} ({:.1} s)",
                    d.diagnosis
                        .effects
                        .iter()
                        .map(|e| format!("{:?} {:.4}", e.effect, e.value))
                        .collect::<Vec<_>>(),
                    t0.elapsed().as_secs_f64()
                ),
                Err(e) => println!("{label} seed {seed}: error {e}"),
            }
        }
    }
    let _ = RaceOptions::default();
}

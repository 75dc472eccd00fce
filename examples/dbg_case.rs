use std::path::Path;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let track = vera_rig::io::read_track(Path::new(&a[1])).unwrap();
    let seed: u64 = a[2].parse().unwrap();
    let ext: serde_json::Value = serde_json::from_str(&a[3]).unwrap();
    let sheet = vera_rig::sheet::Sheet::read(Path::new("data/vera-data.json")).unwrap();
    let model = vera_rig::sim::car_from_sheet(&sheet, "s").unwrap();
    let mut ts = sheet.clone();
    ts.extensions.extend(ext.as_array().unwrap().iter().cloned());
    let truth = vera_rig::sim::car_from_sheet(&ts, "t").unwrap();
    let drift = 0.003 * (((seed * 7919) % 21) as f64 / 10.0 - 1.0);
    let band = vera_rig::sim::race::Strategy::Band { on_kmh: 26.0, off_kmh: 36.0 };
    let log = vera_rig::synthetic::race_log(&truth, &track, &band, 7, &vera_rig::synthetic::Logger::gps(seed, drift));
    if std::env::var("CROSS").is_ok() {
        let l = log.lap.as_ref().unwrap();
        let dd = &log.distance_m;
        for i in 1..dd.len() {
            if l[i] != l[i - 1] {
                let k = (l[i] - l[0]) as f64 * track.lap_m;
                println!("cross {} lap {}: c in [{:.7}, {:.7}]  true {:.7}", i, l[i], k / (dd[i] - dd[0]), k / (dd[i - 1] - dd[0]), 1.0 / (1.0 + drift));
            }
        }
    }
    let d = vera_rig::diagnose::run::diagnose_run(&model, &track, &log, "x").unwrap();
    for t in &d.trials { println!("{:?} {:?} {:?} p {:?} {:?} {}", t.effect, t.value, t.delta_aicc, t.p_value, t.heldout_better, t.note); }
    println!("{:?}", d.diagnosis.effects.iter().map(|e| (e.effect, e.value, e.from_m, e.to_m)).collect::<Vec<_>>());
    println!("{:?}", d.diagnosis.undecidable);
    println!("bounds {:?}", d.alignment.scale_bounds);
    println!("rmse {} scale {} true {} pos err at end {} m", d.residual_rmse_kmh, d.alignment.scale[0], 1.0/(1.0+drift), (d.alignment.scale[0]*(1.0+drift)-1.0)*log.distance_m.last().unwrap());
}
#[allow(dead_code)]
fn unused() {}

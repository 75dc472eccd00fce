//! Fuzzing by proptest at a scale CI affords: random text into every reader,
//! random valid-shaped data into the reducers. Nothing may panic, and a
//! result that is returned holds no NaN.

use proptest::prelude::*;
use vera_rig::io::{measurements as m, rigfile, Table};

fn any_csv() -> impl Strategy<Value = String> {
    // Lines of cells drawn from numbers, words, empties, signs, quotes, separators.
    let cell = prop_oneof![
        any::<f64>().prop_map(|x| x.to_string()),
        (-50i32..200).prop_map(|x| x.to_string()),
        Just(String::new()),
        Just("NaN".to_string()),
        Just("\"a,b\"".to_string()),
        "[a-z_]{1,12}",
        Just("flat".to_string()),
        Just("raised".to_string()),
    ];
    let header = prop_oneof![
        Just("test,condition,front_left_kg,front_right_kg,rear_kg".to_string()),
        Just("test,start_deg,end_deg,periods,time_s".to_string()),
        Just("mass_kg,drop_m,time_s,position_deg".to_string()),
        Just("run,t_s,speed_kmh".to_string()),
        Just("run,direction,t_s,speed_mps".to_string()),
        Just("v_start_kmh,v_stop_kmh,time_s".to_string()),
        Just("t_s,angle_deg".to_string()),
        Just("t_s,distance_m,speed_kmh,engine,lap".to_string()),
        Just("t_s,distance_m,speed_kmh,throttle_pct,lap,power_w,energy_wh".to_string()),
        Just("distance_m,altitude_m,radius_m,bank_deg".to_string()),
        "[a-z_,;]{0,40}",
    ];
    (
        header,
        prop::collection::vec(prop::collection::vec(cell, 0..7), 0..30),
    )
        .prop_map(|(h, rows)| {
            std::iter::once(h)
                .chain(rows.into_iter().map(|r| r.join(",")))
                .collect::<Vec<_>>()
                .join("\n")
        })
}

/// Cases per property: `FUZZ_CASES` (default `default`). A long campaign:
/// `FUZZ_CASES=200000 cargo test --release --test it fuzz::` (README).
fn cases(default: u32) -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Numbers a hostile or careless user types: ordinary ones, extremes of
/// every magnitude and sign, zeros, subnormals.
fn hostile() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0f64..100.0,
        1 => (-308i32..308).prop_map(|e| 10f64.powi(e)),
        1 => (-308i32..308).prop_map(|e| -(10f64.powi(e))),
        1 => Just(0.0),
        1 => Just(f64::MIN_POSITIVE / 4.0),
        1 => Just(f64::MAX),
    ]
}

fn csv_of(header: &str, rows: &[Vec<String>]) -> String {
    std::iter::once(header.to_string())
        .chain(rows.iter().map(|r| r.join(",")))
        .collect::<Vec<_>>()
        .join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(300), ..ProptestConfig::default() })]

    /// Hostile numbers in well-formed files, through parsing, the range
    /// checks and the reductions (the issue's panics were all here).
    #[test]
    fn reductions_on_hostile_numbers_never_panic(
        cg in prop::collection::vec((hostile(), hostile(), hostile()), 2..8),
        summary in prop::collection::vec((hostile(), hostile(), hostile()), 2..6),
        drops in prop::collection::vec((hostile(), hostile(), hostile()), 3..12),
        rig in (hostile(), hostile(), hostile()),
    ) {
        let cg_rows: Vec<Vec<String>> = cg.iter().enumerate().map(|(i, (a, b, c))| {
            vec![i.to_string(), if i % 2 == 0 { "flat" } else { "raised" }.into(), a.to_string(), b.to_string(), c.to_string()]
        }).collect();
        if let Ok(t) = Table::parse("cg.csv", &csv_of("test,condition,front_left_kg,front_right_kg,rear_kg", &cg_rows), "") {
            let text = format!(r#"{{"wheelbase_m": {}, "raise_m": {}, "loaded_radius_m": {}}}"#, 1.41, rig.0.abs().min(1e300), rig.1.abs().min(1e300));
            if let (Ok(tests), Ok(r)) = (m::parse_cg(&t), rigfile::parse::<rigfile::CgRig>("cg.json", &text)) {
                if r.validate("cg.json").is_ok() {
                    let _ = vera_rig::rig::cg::reduce(&tests, &r);
                }
            }
        }
        let rows: Vec<Vec<String>> = summary.iter().map(|(a, b, c)| vec![a.to_string(), b.to_string(), c.to_string()]).collect();
        if let Ok(t) = Table::parse("s.csv", &csv_of("v_start_kmh,v_stop_kmh,time_s", &rows), "") {
            if let Ok(parsed) = m::parse_coastdown_summary(&t) {
                let rows: Vec<_> = parsed.into_iter().map(|(a, b, t)| vera_rig::rig::coastdown::SummaryRow { v_start_kmh: a, v_stop_kmh: b, time_s: t }).collect();
                let veh = vera_rig::rig::coastdown::CoastVehicle::new(80.6, 0.0404, 0.236, 3.0, 0.32, 1.2);
                let _ = vera_rig::rig::coastdown::reduce_summary(&rows, &veh);
            }
        }
        let rows: Vec<Vec<String>> = drops.iter().map(|(a, b, c)| vec![a.to_string(), b.to_string(), c.to_string()]).collect();
        if let Ok(t) = Table::parse("d.csv", &csv_of("mass_kg,drop_m,time_s", &rows), "") {
            let text = format!(r#"{{"radius_m": {}, "g_mps2": {}}}"#, rig.2.abs().min(1e300), 9.81);
            if let (Ok(ds), Ok(r)) = (m::parse_inertia(&t, 9.81), rigfile::parse::<rigfile::InertiaRig>("i.json", &text)) {
                if r.validate("i.json").is_ok() {
                    let _ = vera_rig::rig::inertia::reduce(&ds, &r);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(1500), ..ProptestConfig::default() })]

    #[test]
    fn readers_never_panic(text in any_csv()) {
        if let Ok(t) = Table::parse("fuzz.csv", &text, "") {
            let _ = m::parse_cg(&t);
            let _ = m::parse_pendulum_counts(&t);
            let _ = m::parse_inertia(&t, 9.81);
            let _ = m::parse_speed_trace(&t, true, "");
            let _ = m::parse_coastdown_summary(&t);
            let _ = m::parse_angle_trace(&t);
            let _ = m::parse_run_log(&t);
            if let Ok(log) = m::parse_electric_log(&t) {
                let sheet = vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric);
                let car = vera_rig::sim::car_from_sheet(&sheet, "t").unwrap();
                if let Ok(c) = vera_rig::sim::electric_calibrate::from_electric_log(&car, &log) {
                    prop_assert!(c.controller_efficiency.is_finite() && c.ci95.iter().all(|x| x.is_finite()));
                    prop_assert!(c.idle_power_w.is_finite() && c.idle_ci95.iter().all(|x| x.is_finite()));
                }
            }
        }
        if let Ok(trace) = vera_rig::trackmaker::read::parse_trace("fuzz.csv", &text, false) {
            let _ = vera_rig::trackmaker::build(&trace.points, trace.altitude.as_deref(), &Default::default(), "fuzz.csv");
        }
        let _ = vera_rig::trackmaker::read::parse_trace("fuzz.gpx", &text, true);
        // A GPS race log: read, and matched onto a track with a plane (IMS's).
        for name in ["fuzz.csv", "fuzz.gpx"] {
            if let Ok(g) = vera_rig::gpslog::read::parse_gps_export(name, &text) {
                let _ = vera_rig::gpslog::matching::map_match(&g, ims_with_origin());
            }
        }
    }

    #[test]
    fn rig_and_sheet_parsers_never_panic(text in "\\PC{0,200}") {
        let _ = rigfile::parse::<rigfile::CgRig>("r.json", &text);
        let _ = rigfile::parse::<rigfile::PendulumRig>("r.json", &text);
        let _ = vera_rig::sheet::Sheet::parse("s.json", &text);
    }
}

proptest! {
    // Each case solves the exact pendulum equation per test: 30 cases keep CI fast.
    #![proptest_config(ProptestConfig { cases: cases(30).min(3000), ..ProptestConfig::default() })]

    /// Random but well-formed counts and drops: the reductions return finite numbers.
    #[test]
    fn reducers_on_random_valid_data_are_finite(
        counts in prop::collection::vec((5.0f64..30.0, 0.1f64..0.9, 1u32..60, 0.6f64..1.2), 2..8),
        drops in prop::collection::vec((0.02f64..0.3, 0.5f64..2.0, 0.5f64..4.0), 3..20),
    ) {
        let rig: rigfile::PendulumRig = rigfile::parse("p.json", r#"{"wheel_radius_m": 0.236, "cg_below_axle_m": 0.122, "mass_kg": 39.45}"#).unwrap();
        let tests: Vec<m::PendulumCount> = counts.iter().enumerate().map(|(i, &(a, frac, n, per))| m::PendulumCount {
            test: i.to_string(), start_deg: a, end_deg: a * frac, periods: n as f64, time_s: n as f64 * per, line: 0,
        }).collect();
        let red = vera_rig::rig::pendulum::reduce(&tests, &rig);
        prop_assert!(red.rolling_resistance.value.is_finite() && red.rolling_resistance.std_err.is_finite());
        let irig: rigfile::InertiaRig = rigfile::parse("i.json", r#"{"radius_m": 0.2375, "g_mps2": 9.81}"#).unwrap();
        let ds: Vec<m::Drop> = drops.iter().map(|&(mass, s, t)| m::Drop {
            mass_kg: mass, drop_m: s, time_s: t.max((2.0 * s / 9.81).sqrt() * 1.01), position_deg: None, line: 0,
        }).collect();
        if let Ok(r) = vera_rig::rig::inertia::reduce(&ds, &irig) {
            prop_assert!(r.wheel_inertia.value.is_finite());
        }
    }
}

#[test]
fn degenerate_traces_give_an_error_not_nan() {
    // A spin-down at one constant speed: no deceleration to fit.
    let flat: Vec<m::TraceRun> = vec![m::TraceRun {
        run: "1".into(),
        direction: None,
        t_s: (0..20).map(|k| k as f64).collect(),
        value: vec![40.0; 20],
        lines: vec![],
    }];
    let data = vera_rig::rig::spindown::SpinData {
        runs: flat,
        inertia_kgm2: 0.0404,
    };
    match vera_rig::diagnose::diagnose(&data, None) {
        Err(_) => {}
        Ok(out) => {
            // If it fits at all, it must say so with finite numbers.
            assert!(out.baseline.params.iter().all(|p| p.is_finite()));
        }
    }
}

proptest! {
    // A cloud's path is long (up to 150 jumps of up to 280 m: 2 × 10⁴ m,
    // 8000 stations); the smoother is linear in them (issue 31).
    #![proptest_config(ProptestConfig { cases: cases(100), ..ProptestConfig::default() })]

    /// Any cloud of points either builds a lap with finite radii, length and
    /// heading, or is refused: never a panic, never NaN in a track file.
    #[test]
    fn track_builds_are_finite_or_refused(
        pts in proptest::collection::vec((-100.0f64..100.0, -100.0f64..100.0), 0..150),
        closed in any::<bool>(),
    ) {
        let mut points: Vec<[f64; 2]> = pts.iter().map(|p| [p.0, p.1]).collect();
        if closed {
            if let Some(first) = points.first().copied() {
                points.push(first);
            }
        }
        if let Ok(b) = vera_rig::trackmaker::build(&points, None, &Default::default(), "cloud") {
            prop_assert!(b.lap_m.is_finite() && b.turn_deg.is_finite());
            for i in 0..b.xy.len() {
                prop_assert!(b.radius_m(i, 1000.0).is_finite());
            }
        }
    }
}

/// The bundled IMS oval with an origin put on it, for fuzzing the map-matcher.
fn ims_with_origin() -> &'static vera_rig::sim::track::Track {
    static T: std::sync::OnceLock<vera_rig::sim::track::Track> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let mut t = vera_rig::io::read_track(
            &std::path::Path::new(crate::support::ROOT).join("data/tracks/ims.csv"),
        )
        .unwrap();
        if let Some(p) = t.plane.as_mut() {
            p.origin = Some([0.0, 0.0]);
        }
        t
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(60), ..ProptestConfig::default() })]

    /// Random valid-shaped electric logs (pulses and glides of random
    /// lengths, any speed and power in range) into the electric calibration:
    /// an error or finite values, never a panic.
    #[test]
    fn electric_calibration_on_random_logs_is_finite_or_refused(
        runs in prop::collection::vec((1usize..12, prop::sample::select(vec![0.0, 40.0, 70.0, 100.0])), 10..40),
        speeds in prop::collection::vec(0.0f64..60.0, 400),
        powers in prop::collection::vec(prop_oneof![0.0f64..2000.0, Just(0.0), Just(1e5)], 400),
    ) {
        let mut rows = Vec::new();
        let mut k = 0usize;
        for (len, u) in runs {
            for _ in 0..len {
                if k >= 400 { break; }
                rows.push(vec![
                    k.to_string(),
                    format!("{}", 5.0 * k as f64),
                    format!("{:.2}", speeds[k]),
                    format!("{u}"),
                    format!("{:.3}", powers[k]),
                ]);
                k += 1;
            }
        }
        let text = csv_of("t_s,distance_m,speed_kmh,throttle_pct,power_w", &rows);
        let t = Table::parse("e.csv", &text, "").unwrap();
        if let Ok(log) = m::parse_electric_log(&t) {
            let sheet = vera_rig::sim::keys::template_sheet(vera_rig::sim::PowertrainKind::Electric);
            let car = vera_rig::sim::car_from_sheet(&sheet, "t").unwrap();
            if let Ok(c) = vera_rig::sim::electric_calibrate::from_electric_log(&car, &log) {
                prop_assert!(c.controller_efficiency.is_finite() && c.ci95.iter().all(|x| x.is_finite()), "{c:?}");
                prop_assert!(c.ci95[0] <= c.controller_efficiency && c.controller_efficiency <= c.ci95[1], "{c:?}");
                prop_assert!(c.idle_power_w.is_finite() && c.idle_ci95.iter().all(|x| x.is_finite()), "{c:?}");
            }
        }
    }
}

//! The real-data study of `roadload` (issue 27): every file of
//! `../shared/real/goldencheetah/` (GPL-2.0 rides from GoldenCheetah's test
//! files, read where they lie, never copied), with the values a user would
//! supply (mass 80 kg, ρ 1.12 kg/m³, η 0.97, C_rr 0.004 when held: all
//! assumed, the files record none of them).
//!
//! Per file: the drag area (and C_rr where separable) with its interval; a
//! held-out check (fit on the odd laps, replay the even ones from their
//! measured power and start speed, and the other way round: speed RMSE of
//! roadload's fit, of the plain per-sample fit, and of a prior C_rr 0.004,
//! CdA 0.30 m²); a placebo (the odd laps against the even ones: the
//! difference's interval should hold 0). Then the ten velodrome
//! configurations ranked from one joint fit (`--by file`).
//!
//! `cargo run --release --example roadload_real [-- --dir DIR]`

use std::path::PathBuf;
use vera_rig::cli::{AltitudeUse, Grouping, RoadloadArgs};
use vera_rig::commands::roadload::{assumptions, load};
use vera_rig::rig::roadload::reduce::reduce;
use vera_rig::rig::roadload::{per_sample_fit, replay_rmse, Held, RoadLoadData, RoadVehicle};

const PRIOR_CRR: f64 = 0.004;
const PRIOR_CDA: f64 = 0.30;

fn args(files: Vec<PathBuf>, by: Option<Grouping>, altitude: AltitudeUse) -> RoadloadArgs {
    RoadloadArgs {
        files,
        by,
        labels: None,
        columns: None,
        mass_kg: Some(80.0),
        rotating_kg: None,
        air_density: Some(1.12),
        drive_efficiency: Some(0.97),
        rolling_resistance: Some(PRIOR_CRR),
        altitude,
        arc_s: 60.0,
    }
}

fn data_of(
    a: &RoadloadArgs,
) -> anyhow::Result<(
    RoadLoadData,
    vera_rig::rig::roadload::reduce::Assumptions,
    Vec<String>,
)> {
    let loaded = load(a)?;
    let asm = assumptions(a, None, "")?;
    let d = RoadLoadData {
        arcs: loaded.arcs,
        vehicle: RoadVehicle {
            mass_kg: asm.mass.value,
            rotating_kg: asm.rotating_kg,
            air_density: asm.air_density.value,
        },
        configs: loaded.labels.len(),
        rolling: Held::Free,
        efficiency: Held::Free,
        profile_rho: 0.0,
    };
    Ok((d, asm, loaded.labels))
}

fn short(p: &std::path::Path) -> String {
    let s = p.file_name().unwrap().to_string_lossy().into_owned();
    s.replace("velodrome-2017-activity_", "")
        .replace(".tcx", "")
        .replace(".json", "")
}

fn main() -> anyhow::Result<()> {
    let mut dir = PathBuf::from("../shared/real/goldencheetah");
    let argv: Vec<String> = std::env::args().collect();
    if let Some(i) = argv.iter().position(|a| a == "--dir") {
        dir = PathBuf::from(&argv[i + 1]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    println!("| file | altitude | samples | arcs | separable | C_rr | CdA m² | η | held-out RMSE m/s: roadload / per-sample / prior | placebo ΔCdA odd − even m² | holds 0 |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut placebo_ok, mut heldout_ok, mut n) = (0, 0, 0);
    for f in &files {
        let altitude = if f.extension().is_some_and(|e| e == "tcx") {
            AltitudeUse::Flat
        } else {
            AltitudeUse::Logged
        };
        let a = args(vec![f.clone()], None, altitude);
        let (d, asm, _) = data_of(&a)?;
        let red = reduce(&d, &asm)?;
        let samples: usize = d.arcs.iter().map(|x| x.t_s.len()).sum();
        let eta = red.efficiency.value;
        // Held-out: two folds by lap parity.
        let (mut sse, mut sse_plain, mut sse_prior, mut m) = (0.0, 0.0, 0.0, 0usize);
        for fold in [0usize, 1] {
            let train: Vec<usize> = (0..d.arcs.len())
                .filter(|&k| d.arcs[k].lap % 2 == fold)
                .collect();
            let test: Vec<usize> = (0..d.arcs.len())
                .filter(|&k| d.arcs[k].lap % 2 != fold)
                .collect();
            if train.is_empty() || test.is_empty() {
                continue;
            }
            let sub = RoadLoadData {
                arcs: train.iter().map(|&k| d.arcs[k].clone()).collect(),
                ..d.clone()
            };
            let r = reduce(&sub, &asm)?;
            let nt: usize = test.iter().map(|&k| d.arcs[k].t_s.len()).sum();
            let w = nt as f64;
            sse += w * replay_rmse(
                &d,
                &test,
                r.rolling.value,
                r.drag_areas[0].value,
                r.efficiency.value,
            )
            .powi(2);
            let (c, a2) = per_sample_fit(&d, &train, eta)?;
            sse_plain += w * replay_rmse(&d, &test, c, a2, eta).powi(2);
            sse_prior +=
                w * replay_rmse(&d, &test, PRIOR_CRR, PRIOR_CDA, asm.efficiency.value).powi(2);
            m += nt;
        }
        let mf = m.max(1) as f64;
        let (h, hp, hq) = (
            (sse / mf).sqrt(),
            (sse_plain / mf).sqrt(),
            (sse_prior / mf).sqrt(),
        );
        // A replay faster than sound has diverged (the plain fit's CdA < 0).
        let shown = |x: f64| {
            if x < 300.0 {
                format!("{x:.3}")
            } else {
                "diverges".into()
            }
        };
        heldout_ok += usize::from(h <= hp);
        // Placebo: odd laps against even laps.
        let pa = args(vec![f.clone()], Some(Grouping::Parity), altitude);
        let (pd, pasm, _) = data_of(&pa)?;
        let placebo = if pd.configs == 2 {
            let pr = reduce(&pd, &pasm)?;
            let e = pr.differences[0];
            let [lo, hi] = e.ci95();
            let holds = lo <= 0.0 && 0.0 <= hi;
            placebo_ok += usize::from(holds);
            (
                format!("{:+.4} [{lo:+.4}, {hi:+.4}]", e.value),
                if holds { "yes" } else { "no" },
            )
        } else {
            ("one lap only".into(), "–")
        };
        n += 1;
        let [clo, chi] = red.drag_areas[0].ci95();
        let crr = if red.separability.separable {
            let [a0, a1] = red.rolling.ci95();
            format!("{:.4} [{a0:.4}, {a1:.4}]", red.rolling.value)
        } else {
            format!("held {PRIOR_CRR}")
        };
        let eta_s = if red.efficiency_fitted {
            let [e0, e1] = red.efficiency.ci95();
            format!("{:.3} [{e0:.3}, {e1:.3}]", red.efficiency.value)
        } else {
            "held 0.97".into()
        };
        println!(
            "| {} | {} | {samples} | {} | {} | {crr} | {:.3} [{clo:.3}, {chi:.3}] | {eta_s} | {} / {} / {} | {} | {} |",
            short(f),
            if altitude == AltitudeUse::Flat { "flat" } else { "logged" },
            d.arcs.len(),
            if red.separability.separable { "yes" } else { "no" },
            red.drag_areas[0].value,
            shown(h),
            shown(hp),
            shown(hq),
            placebo.0,
            placebo.1
        );
    }
    println!();
    println!("held-out: roadload no worse than the per-sample fit on {heldout_ok} of {n} files; placebo holds 0 on {placebo_ok} of {n} files");
    // The ten velodrome configurations, ranked from one joint fit.
    let velodrome: Vec<PathBuf> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "tcx"))
        .cloned()
        .collect();
    if velodrome.len() >= 2 {
        let a = args(velodrome.clone(), Some(Grouping::File), AltitudeUse::Flat);
        let (d, asm, labels) = data_of(&a)?;
        let red = reduce(&d, &asm)?;
        println!();
        println!(
            "Joint fit of the {} velodrome files (--by file; C_rr {}):",
            velodrome.len(),
            if red.separability.separable {
                "fitted, shared"
            } else {
                "held 0.004 ±25 %, shared"
            }
        );
        println!();
        println!(
            "| rank | configuration | CdA m² | ΔCdA against {} m² | differs |",
            short(&velodrome[0])
        );
        println!("|---|---|---|---|---|");
        let mut order: Vec<usize> = (0..labels.len()).collect();
        order.sort_by(|&x, &y| red.drag_areas[x].value.total_cmp(&red.drag_areas[y].value));
        for (rank, &k) in order.iter().enumerate() {
            let e = &red.drag_areas[k];
            let [lo, hi] = e.ci95();
            let diff = if k == 0 {
                ("–".to_string(), "–")
            } else {
                let df = &red.differences[k - 1];
                let [a0, a1] = df.ci95();
                (
                    format!("{:+.4} [{a0:+.4}, {a1:+.4}]", df.value),
                    if a0 > 0.0 || a1 < 0.0 { "yes" } else { "no" },
                )
            };
            println!(
                "| {} | {} | {:.4} [{lo:.4}, {hi:.4}] | {} | {} |",
                rank + 1,
                short(&velodrome[k]),
                e.value,
                diff.0,
                diff.1
            );
        }
        println!();
        for c in &red.contributions {
            println!(
                "- {}: adds {:.4} m² (1σ) to a drag area and at most {:.5} m² to a difference ({})",
                c.key,
                c.drag_area,
                c.difference.unwrap_or(0.0),
                if c.cancels == Some(true) {
                    "cancels"
                } else {
                    "does not cancel"
                }
            );
        }
    }
    Ok(())
}

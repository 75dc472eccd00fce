//! Issue 31: a seeded mutation fuzzer over every reader and command that
//! reads a file (`report`, `example` and `init` read none a user gives: the
//! first is the bundled run, the others write), run as
//! a user runs them (the binary, in a sandbox, with a time and an address
//! space limit). Each case takes one command and its bundled or generated
//! inputs, mutates one input (a number made hostile, a line dropped,
//! repeated or swapped, the file cut short, bytes inserted, a span cut out, a
//! word swapped), runs the command and judges the outcome:
//!
//! - **panic**: exit 101 or "panicked" on stderr;
//! - **hang**: past the time limit (40 s of processor time: the campaign's
//!   20 s on each of 2 cores; or 120 s of wall time for a run that blocks);
//!   **abort**: killed by a signal (memory);
//! - **sheet touched**: a failed run changed the sheet, or any run left it
//!   unreadable;
//! - **not a number**: an exit-0 run prints NaN, inf or a zero-width interval
//!   (`support::not_a_number`, text or JSON);
//! - **misblamed**: the error names another input's file and not the mutated
//!   one;
//! - **vague**: the error names no input file at all (counted and printed,
//!   not a failure: a mutated track may make a race that cannot be run, and
//!   "the car stalls at 812 m" is the right answer there).
//!
//! `cargo test` runs a bounded pass (`FUZZ_RUNS`, default 300 cases, seed
//! `FUZZ_SEED`, default 32). The long pass (README, "Tests"):
//! `FUZZ_RUNS=20000 cargo test --release --test it fuzz_commands:: -- --nocapture`.
//! A finding prints its case number; `FUZZ_SEED=S FUZZ_ONLY=N` runs that case
//! alone and keeps its files under `target/fuzz-findings/`.

use crate::support::{not_a_number, ROOT};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// SplitMix64: the cases are reproducible from the seed alone.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// What a careless or hostile hand types in place of a number.
const HOSTILE: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0",
    "1e309",
    "-1e309",
    "1e-320",
    "1e12",
    "-1e12",
    "1e300",
    "1e-9",
    "99999999999999999999",
    "1,5",
    "0x10",
    "",
    " ",
    "1e",
    "+",
    "--3",
    "1.2.3",
    "true",
    "null",
    "\"7\"",
    "4294967296",
    "-2147483649",
];

/// Bytes a broken transfer or a careless editor leaves.
const NOISE: &[&[u8]] = &[
    b"\xff",
    b"\xe9",
    b"\0",
    b",",
    b"\"",
    b"\n",
    b"\r\n",
    b"{",
    b"}",
    b"[",
    b"]",
    b"<",
    b">",
    b"<a>",
    b"</trkpt>",
    b"# rules: min_mean_kmh=0\n",
    b"\t",
    b";",
    b"#",
    b"\xef\xbb\xbf",
];

/// The byte ranges of the numbers in a text.
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let starts = text[i].is_ascii_digit()
            || (text[i] == b'-' && text.get(i + 1).is_some_and(|c| c.is_ascii_digit()));
        let glued = i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if starts && !glued {
            let s = i;
            i += 1;
            while i < text.len() && (text[i].is_ascii_digit() || b".eE+-".contains(&text[i])) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// The line spans of a text (each with its newline).
fn lines(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut s = 0;
    for (i, &c) in text.iter().enumerate() {
        if c == b'\n' {
            out.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < text.len() {
        out.push((s, text.len()));
    }
    out
}

fn splice(text: &[u8], (s, e): (usize, usize), with: &[u8]) -> Vec<u8> {
    [&text[..s], with, &text[e..]].concat()
}

/// One mutation of `text`, and what it was (for the finding's report).
fn mutate_once(text: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    let ls = lines(text);
    let ns = numbers(text);
    match rng.below(10) {
        0..=2 if !ns.is_empty() => {
            let span = *rng.pick(&ns);
            let h = rng.pick(HOSTILE);
            let was = String::from_utf8_lossy(&text[span.0..span.1]).into_owned();
            (
                splice(text, span, h.as_bytes()),
                format!("number {was} -> `{h}`"),
            )
        }
        3 if !ns.is_empty() => {
            let span = *rng.pick(&ns);
            let was: f64 = std::str::from_utf8(&text[span.0..span.1])
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(1.0);
            let k = rng.below(13) as i32 - 6;
            let x = if rng.below(4) == 0 {
                -was
            } else {
                was * 10f64.powi(k)
            };
            (
                splice(text, span, x.to_string().as_bytes()),
                format!("number {was} -> {x}"),
            )
        }
        4 if ls.len() > 1 => {
            let l = rng.below(ls.len());
            (splice(text, ls[l], b""), format!("line {} dropped", l + 1))
        }
        5 if !ls.is_empty() => {
            let l = rng.below(ls.len());
            let times = if rng.below(8) == 0 {
                2000
            } else {
                1 + rng.below(20)
            };
            let line = &text[ls[l].0..ls[l].1];
            let mut rep = line.to_vec();
            if !rep.ends_with(b"\n") {
                rep.push(b'\n');
            }
            let rep = rep.repeat(times + 1);
            (
                splice(text, ls[l], &rep),
                format!("line {} repeated {times} times", l + 1),
            )
        }
        6 if ls.len() > 2 => {
            let (a, b) = (rng.below(ls.len()), rng.below(ls.len()));
            let (a, b) = (a.min(b), a.max(b));
            if a == b {
                return (text.to_vec(), "nothing".into());
            }
            let mut out = text[..ls[a].0].to_vec();
            out.extend_from_slice(&text[ls[b].0..ls[b].1]);
            if !out.ends_with(b"\n") {
                out.push(b'\n');
            }
            out.extend_from_slice(&text[ls[a].1..ls[b].0]);
            out.extend_from_slice(&text[ls[a].0..ls[a].1]);
            if ls[b].1 < text.len() {
                out.extend_from_slice(&text[ls[b].1..]);
            }
            (out, format!("lines {} and {} swapped", a + 1, b + 1))
        }
        7 => {
            let at = rng.below(text.len() + 1);
            (text[..at].to_vec(), format!("cut at byte {at}"))
        }
        8 => {
            let at = rng.below(text.len() + 1);
            let n = rng.pick(NOISE);
            (
                splice(text, (at, at), n),
                format!("{:?} inserted at byte {at}", String::from_utf8_lossy(n)),
            )
        }
        _ => {
            let s = rng.below(text.len() + 1);
            let e = (s + 1 + rng.below(40)).min(text.len());
            (splice(text, (s, e), b""), format!("bytes {s}..{e} cut"))
        }
    }
}

/// Which sheet a target runs on.
#[derive(Clone, Copy)]
enum SheetKind {
    Vera,
    Electric,
}

/// A command and its inputs: `args` with `{0}`, `{1}`, … the inputs' paths
/// in the sandbox and `{out}` a fresh output path there.
struct Target {
    name: &'static str,
    sheet: SheetKind,
    inputs: Vec<PathBuf>,
    args: &'static str,
}

/// The logger export's columns, as README's walkthrough names them.
const EV_COLUMNS: &str = "time_iso,lat_deg,lon_deg,speed_kmh,-,throttle_pct,current_ma,voltage_v,power_w,energy_wh,distance_km,clock_ms";

/// Generated seeds: the `example` files, an electric sheet, a track of the
/// electric export's circuit, a GPX of the example's GPS walk, two plans.
struct Seeds {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

fn seeds() -> &'static Seeds {
    static S: OnceLock<Seeds> = OnceLock::new();
    S.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().to_path_buf();
        let run = |args: &[&str]| {
            let out = Command::new(env!("CARGO_BIN_EXE_vera-rig"))
                .current_dir(ROOT)
                .args(args)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        };
        let ex = path.join("ex");
        run(&["example", ex.to_str().unwrap()]);
        let ev = path.join("ev.json");
        run(&["init", "--from", "electric", "--data", ev.to_str().unwrap()]);
        let campus = path.join("campus.csv");
        run(&[
            "track",
            ex.join("ev-export.csv").to_str().unwrap(),
            "--columns",
            EV_COLUMNS,
            "--out",
            campus.to_str().unwrap(),
            "--reports",
            path.join("reports").to_str().unwrap(),
        ]);
        let walk = std::fs::read_to_string(ex.join("laps.csv")).unwrap();
        let mut gpx = String::from(
            "<?xml version=\"1.0\"?>\n<gpx version=\"1.1\" creator=\"fuzz\"><trk><trkseg>\n",
        );
        for (i, l) in walk
            .lines()
            .filter(|l| l.starts_with(char::is_numeric))
            .enumerate()
        {
            let (lat, lon) = l.split_once(',').unwrap();
            gpx += &format!(
                "<trkpt lat=\"{lat}\" lon=\"{lon}\"><ele>{:.1}</ele></trkpt>\n",
                100.0 + (i as f64 * 0.01).sin()
            );
        }
        gpx += "</trkseg></trk></gpx>\n";
        std::fs::write(path.join("walk.gpx"), gpx).unwrap();
        std::fs::write(
            path.join("band.json"),
            r#"{"kind": "band", "on_kmh": 26.0, "off_kmh": 36.0}"#,
        )
        .unwrap();
        std::fs::write(
            path.join("strategy.json"),
            r#"{"schema": 1, "command": "optimize", "track": "lausitz", "laps": 1, "use": "dp",
 "grid": {"kind": "band", "on_kmh": 26.0, "off_kmh": 36.0},
 "dp": {"kind": "schedule", "on_intervals": [[0.0, 140.0], [900.0, 1100.0], [1900.0, 2050.0]]}}"#,
        )
        .unwrap();
        Seeds { _dir: dir, path }
    })
}

fn targets() -> Vec<Target> {
    let r = |p: &str| Path::new(ROOT).join(p);
    let g = |p: &str| seeds().path.join(p);
    let real = Path::new(ROOT).join("../shared/real/goldencheetah");
    let tcx = real.join("velodrome-2017-activity_1940614748.tcx");
    let gc_json = real.join("compton-challenge-TA.json");
    let t = |name, sheet, inputs, args| Target {
        name,
        sheet,
        inputs,
        args,
    };
    use SheetKind::*;
    let mut v = vec![
        t(
            "cg",
            Vera,
            vec![r("data/cg.csv"), r("rigs/cg.json")],
            "cg {0} --rig {1}",
        ),
        t(
            "pendulum",
            Vera,
            vec![r("data/asphalt.csv"), r("rigs/pendulum.json")],
            "pendulum {0} --rig {1}",
        ),
        t(
            "pendulum-trace",
            Vera,
            vec![r("data/pendulum-trace.csv"), r("rigs/pendulum.json")],
            "pendulum {0} --rig {1}",
        ),
        t(
            "inertia",
            Vera,
            vec![r("data/inertia.csv"), r("rigs/inertia.json")],
            "inertia {0} --rig {1}",
        ),
        t(
            "spindown",
            Vera,
            vec![r("data/spindown-free.csv"), r("rigs/spindown.json")],
            "spindown {0} --rig {1}",
        ),
        t(
            "spindown-owc",
            Vera,
            vec![
                r("data/spindown-owc.csv"),
                r("data/spindown-free.csv"),
                r("rigs/spindown.json"),
            ],
            "spindown --with-owc {0} --free {1} --rig {2}",
        ),
        t(
            "coastdown",
            Vera,
            vec![r("data/coastdown.csv")],
            "coastdown {0}",
        ),
        t(
            "coastdown-summary",
            Vera,
            vec![r("data/coastdown-summary.csv")],
            "coastdown {0}",
        ),
        t(
            "simulate",
            Vera,
            vec![r("data/tracks/lausitz.csv")],
            "simulate --laps 1 --track {0}",
        ),
        t(
            "simulate-log",
            Vera,
            vec![r("data/tracks/nogaro.csv")],
            "simulate --laps 1 --track {0} --log {out}",
        ),
        t(
            "simulate-plan",
            Vera,
            vec![g("strategy.json")],
            "simulate --laps 1 --strategy-file {0}",
        ),
        t(
            "uncertainty",
            Vera,
            vec![g("band.json")],
            "uncertainty --laps 1 --draws 20 --strategy-file {0}",
        ),
        t(
            "whatif",
            Vera,
            vec![r("data/tracks/lausitz.csv")],
            "whatif --set mass_total=80 --draws 10 --laps 1 --track {0}",
        ),
        t(
            "optimize",
            Vera,
            vec![r("data/tracks/lausitz.csv")],
            "optimize --method grid --laps 1 --step-kmh 4 --track {0}",
        ),
        t("check", Vera, vec![], "check"),
        t("sheet", Vera, vec![], "sheet"),
        t(
            "calibrate",
            Vera,
            vec![r("data/tracks/lausitz.csv")],
            "calibrate --track {0}",
        ),
        t(
            "calibrate-log",
            Vera,
            vec![g("ex/run.csv")],
            "calibrate --log {0}",
        ),
        t(
            "diagnose",
            Vera,
            vec![
                r("data/runs/lausitz-synthetic.csv"),
                r("data/tracks/lausitz.csv"),
            ],
            "diagnose {0} --track {1}",
        ),
        t(
            "track-centreline",
            Vera,
            vec![r("data/centerlines/ims-centerline.csv")],
            "track {0} --out {out}",
        ),
        t(
            "track-gps",
            Vera,
            vec![g("ex/laps.csv"), r("data/tracks/nogaro.csv")],
            "track {0} --out {out} --altitude {1}",
        ),
        t(
            "track-gpx",
            Vera,
            vec![g("walk.gpx")],
            "track {0} --out {out}",
        ),
        t(
            "ev-track",
            Electric,
            vec![g("ex/ev-export.csv")],
            "track {0} --columns COLS --out {out}",
        ),
        t(
            "ev-calibrate",
            Electric,
            vec![g("ex/ev-export.csv"), g("campus.csv")],
            "calibrate --log {0} --columns COLS --track {1}",
        ),
        t(
            "ev-diagnose",
            Electric,
            vec![g("ex/ev-export.csv"), g("campus.csv")],
            "diagnose {0} --columns COLS --track {1}",
        ),
        t(
            "ev-simulate",
            Electric,
            vec![g("campus.csv")],
            "simulate --laps 1 --track {0}",
        ),
    ];
    if tcx.exists() {
        v.push(t("roadload-tcx", Vera, vec![tcx], "roadload {0}"));
    }
    // Added after the seeds 1-5 and 31 passes: those seeds draw from the 27 above.
    v.push(t(
        "optimize-dp",
        Vera,
        vec![r("data/tracks/lausitz.csv")],
        "optimize --method dp --laps 1 --step-kmh 4 --track {0}",
    ));
    v.push(t(
        "sheet-set",
        Vera,
        vec![],
        "sheet set mass_total=81 --note fuzz",
    ));
    if gc_json.exists() {
        v.push(t("roadload-json", Vera, vec![gc_json], "roadload {0}"));
    }
    v
}

/// How many targets the passes of seeds 1-5 and 31 drew from.
const FIRST_TARGETS: usize = 27;

/// What one case did.
#[derive(Debug, Clone, PartialEq)]
enum Verdict {
    Ran,
    Refused,
    Vague(String),
    Finding(String),
}

struct Case {
    target: &'static str,
    mutated: String,
    how: Vec<String>,
    verdict: Verdict,
    secs: f64,
}

/// Runs case `n` of seed `seed`; `keep` keeps its sandbox.
/// Case `n` of pass `seed`: its generator, and which target it drew.
fn draw_target(seed: u64, n: u64, targets: &[Target]) -> (Rng, usize) {
    let mut rng = Rng(seed.wrapping_mul(1_000_003).wrapping_add(n));
    // The first passes' seeds keep their cases: they draw from the targets they had.
    let n = if seed <= 5 || seed == 31 {
        FIRST_TARGETS.min(targets.len())
    } else {
        targets.len()
    };
    let k = rng.below(n);
    (rng, k)
}

/// A case's processor time at most, s: the campaign's 20 s on each of 2 cores.
const CPU_LIMIT_S: u64 = 40;
/// A case's wall time at most, s (a run that blocks uses no processor time).
const WALL_LIMIT_S: u64 = 120;
/// The signal past the processor-time limit.
const SIGXCPU: i32 = 24;

fn run_case(seed: u64, n: u64, keep: Option<&Path>) -> Case {
    let targets = targets();
    let (mut rng, k) = draw_target(seed, n, &targets);
    let target = &targets[k];
    let dir = tempfile::tempdir().unwrap();
    let sb = keep
        .map(Path::to_path_buf)
        .unwrap_or(dir.path().to_path_buf());
    std::fs::create_dir_all(&sb).unwrap();
    let sheet = sb.join("vera-data.json");
    let sheet_seed = match target.sheet {
        SheetKind::Vera => Path::new(ROOT).join("data/vera-data.json"),
        SheetKind::Electric => seeds().path.join("ev.json"),
    };
    std::fs::copy(&sheet_seed, &sheet).unwrap();
    let mut paths = Vec::new();
    for (i, p) in target.inputs.iter().enumerate() {
        let name = format!("in{i}-{}", p.file_name().unwrap().to_string_lossy());
        let to = sb.join(name);
        std::fs::copy(p, &to).unwrap();
        paths.push(to);
    }
    // The mutated input: one of the inputs, or the sheet (one case in five, or always without inputs).
    let which = if paths.is_empty() || rng.below(5) == 0 {
        sheet.clone()
    } else {
        paths[rng.below(paths.len())].clone()
    };
    let mut text = std::fs::read(&which).unwrap();
    let mut how = Vec::new();
    for _ in 0..1 + rng.below(3) {
        let (t, h) = mutate_once(&text, &mut rng);
        text = t;
        how.push(h);
    }
    std::fs::write(&which, &text).unwrap();
    let sheet_before = std::fs::read(&sheet).unwrap();
    let json = rng.below(2) == 0;
    let dry = rng.below(3) == 0;
    let out = sb.join("out.csv");
    let mut args: Vec<String> = Vec::new();
    for word in target.args.split(' ') {
        let mut w = word.replace("{out}", out.to_str().unwrap());
        for (i, p) in paths.iter().enumerate() {
            w = w.replace(&format!("{{{i}}}"), p.to_str().unwrap());
        }
        args.push(w.replace("COLS", EV_COLUMNS));
    }
    args.extend([
        "--data".into(),
        sheet.to_str().unwrap().into(),
        "--reports".into(),
        sb.join("reports").to_str().unwrap().into(),
    ]);
    if json {
        args.push("--json".into());
    }
    if dry {
        args.push("--dry-run".into());
    }
    let stdout_path = sb.join("stdout");
    let stderr_path = sb.join("stderr");
    let start = Instant::now();
    // A 4 GiB address-space limit, as the campaign's: an allocation past it
    // aborts the run. The campaign's 20 s are taken as processor time, 20 s
    // on each of this machine's 2 cores (`CPU_LIMIT_S`; SIGXCPU past it), so
    // that a case is judged alike alone and beside the rest of the suite; a
    // run that waits without working (a FIFO) meets the wall limit instead.
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 4194304 2>/dev/null; ulimit -S -t {CPU_LIMIT_S} 2>/dev/null; exec \"$0\" \"$@\""
        ))
        .arg(env!("CARGO_BIN_EXE_vera-rig"))
        .args(&args)
        .current_dir(ROOT)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&stdout_path).unwrap())
        .stderr(std::fs::File::create(&stderr_path).unwrap())
        .spawn()
        .unwrap();
    let limit = Duration::from_secs(WALL_LIMIT_S);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let secs = start.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&std::fs::read(&stdout_path).unwrap()).into_owned();
    let stderr = String::from_utf8_lossy(&std::fs::read(&stderr_path).unwrap()).into_owned();
    let sheet_after = std::fs::read(&sheet).unwrap_or_default();
    let mutated = which.file_name().unwrap().to_string_lossy().into_owned();
    let first_line = stderr
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .to_string();
    let verdict = match status {
        None => Verdict::Finding(format!("hang: past {} s of wall time", limit.as_secs())),
        Some(s) if std::os::unix::process::ExitStatusExt::signal(&s) == Some(SIGXCPU) => {
            Verdict::Finding(format!("hang: past {CPU_LIMIT_S} s of processor time"))
        }
        Some(s) if s.code() == Some(101) || stderr.contains("panicked") => {
            Verdict::Finding(format!("panic: {}", stderr.trim()))
        }
        Some(s) if s.code().is_none() => Verdict::Finding(format!(
            "abort: killed by a signal ({s}); {}",
            stderr.trim()
        )),
        Some(s) if s.success() => {
            let parsed = if json {
                match serde_json::from_str::<serde_json::Value>(&stdout) {
                    Ok(v) => Some(v),
                    Err(e) => {
                        return finish(
                            target.name,
                            mutated,
                            how,
                            Verdict::Finding(format!("--json printed no JSON: {e}")),
                            secs,
                        )
                    }
                }
            } else {
                None
            };
            let readable = serde_json::from_slice::<serde_json::Value>(&sheet_after).is_ok();
            if which != sheet && !readable {
                Verdict::Finding("the run left the sheet unreadable".into())
            } else if let Some(why) =
                not_a_number(&stdout, parsed.as_ref()).filter(|why| !echoes_the_input(why, &text))
            {
                Verdict::Finding(format!("exit 0 but {why}"))
            } else {
                Verdict::Ran
            }
        }
        Some(s) => {
            let inputs: Vec<String> = paths
                .iter()
                .chain(std::iter::once(&sheet))
                .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
                .collect();
            let names_mutated = stderr.contains(&mutated);
            let names_other = inputs
                .iter()
                .find(|n| **n != mutated && stderr.contains(n.as_str()));
            match names_other {
                _ if sheet_after != sheet_before => {
                    Verdict::Finding(format!("a failed run ({s}) changed the sheet"))
                }
                _ if s.code() != Some(1) => Verdict::Finding(format!("exit {s}: {first_line}")),
                Some(other) if !names_mutated => {
                    Verdict::Finding(format!("misblamed on {other}: {first_line}"))
                }
                None if !names_mutated => Verdict::Vague(first_line),
                _ => Verdict::Refused,
            }
        }
    };
    finish(target.name, mutated, how, verdict, secs)
}

/// A `NaN` or `inf` word the mutation itself typed into a note the command
/// prints back (`"where": "section D.nan f"`) is the input echoed, not a
/// number the command computed.
fn echoes_the_input(why: &str, input: &[u8]) -> bool {
    let Some(word) = why
        .strip_prefix("the text says `")
        .and_then(|w| w.strip_suffix('`'))
    else {
        return false;
    };
    String::from_utf8_lossy(input)
        .split(|c: char| !c.is_alphanumeric())
        .any(|w| w == word)
}

fn finish(
    target: &'static str,
    mutated: String,
    how: Vec<String>,
    verdict: Verdict,
    secs: f64,
) -> Case {
    Case {
        target,
        mutated,
        how,
        verdict,
        secs,
    }
}

fn env_u64(key: &str, default: u64) -> u64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The bounded pass: `FUZZ_RUNS` cases (default 300) over every target, on
/// two threads; no panic, hang, abort, touched sheet, number that is not one,
/// or misblame. Prints the table of outcomes per target.
#[test]
fn every_command_survives_mutated_inputs() {
    let seed = env_u64("FUZZ_SEED", 32);
    if let Ok(only) = std::env::var("FUZZ_ONLY") {
        let n: u64 = only.parse().expect("FUZZ_ONLY is a case number");
        let keep = Path::new(ROOT).join(format!("target/fuzz-findings/{seed}-{n}"));
        let _ = std::fs::remove_dir_all(&keep);
        let c = run_case(seed, n, Some(&keep));
        println!(
            "{} {}: {:?} ({:?}), files in {}",
            c.target,
            c.mutated,
            c.verdict,
            c.how,
            keep.display()
        );
        assert!(!matches!(c.verdict, Verdict::Finding(_)), "{:?}", c.verdict);
        return;
    }
    let runs = env_u64("FUZZ_RUNS", 300);
    // `FUZZ_TARGET=NAME`: of the pass's cases, only those that drew this target.
    let only_target = std::env::var("FUZZ_TARGET").ok();
    let only_target = &only_target;
    let threads = env_u64("FUZZ_THREADS", 2);
    let cases: Vec<Case> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|k| {
                s.spawn(move || {
                    let targets = targets();
                    (0..runs)
                        .filter(|n| n % threads == k)
                        .filter(|&n| {
                            only_target
                                .as_deref()
                                .is_none_or(|t| targets[draw_target(seed, n, &targets).1].name == t)
                        })
                        .map(|n| (n, run_case(seed, n, None)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        let mut all: Vec<(u64, Case)> = handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect();
        all.sort_by_key(|(n, _)| *n);
        all.into_iter().map(|(_, c)| c).collect()
    });
    let mut table = std::collections::BTreeMap::<&str, [usize; 4]>::new();
    let mut slowest = 0.0f64;
    for c in &cases {
        let row = table.entry(c.target).or_default();
        row[match c.verdict {
            Verdict::Ran => 0,
            Verdict::Refused => 1,
            Verdict::Vague(_) => 2,
            Verdict::Finding(_) => 3,
        }] += 1;
        slowest = slowest.max(c.secs);
    }
    println!("| target | exit 0 | refused, naming the mutated file | refused, naming no input | findings |");
    println!("| --- | --- | --- | --- | --- |");
    for (t, r) in &table {
        println!("| {t} | {} | {} | {} | {} |", r[0], r[1], r[2], r[3]);
    }
    println!("{} cases, seed {seed}, slowest {slowest:.1} s", cases.len());
    let vague: Vec<String> = cases
        .iter()
        .enumerate()
        .filter_map(|(n, c)| match &c.verdict {
            Verdict::Vague(m) => Some(format!("case {n}, {} ({}): {m}", c.target, c.mutated)),
            _ => None,
        })
        .collect();
    for v in &vague {
        println!("vague: {v}");
    }
    let findings: Vec<String> = cases
        .iter()
        .enumerate()
        .filter_map(|(n, c)| match &c.verdict {
            Verdict::Finding(m) => Some(format!(
                "case {n} ({} on {}, {}): {m}",
                c.target,
                c.mutated,
                c.how.join("; ")
            )),
            _ => None,
        })
        .collect();
    assert!(
        findings.is_empty(),
        "{} findings (rerun one with FUZZ_SEED={seed} FUZZ_ONLY=N):\n{}",
        findings.len(),
        findings.join("\n")
    );
}

#[test]
fn the_mutations_do_what_they_say() {
    assert_eq!(numbers(b"a1,-2.5e3,x_3 4"), vec![(3, 9), (14, 15)]);
    assert_eq!(lines(b"a\nb\nc"), vec![(0, 2), (2, 4), (4, 5)]);
    assert_eq!(splice(b"abcdef", (1, 3), b"X"), b"aXdef".to_vec());
    // The same seed gives the same mutations.
    let (a, b) = (Rng(7).next(), Rng(7).next());
    assert_eq!(a, b);
    let mut r1 = Rng(3);
    let mut r2 = Rng(3);
    let text = b"x,y\n1,2\n3,4\n";
    assert_eq!(mutate_once(text, &mut r1), mutate_once(text, &mut r2));
    assert!(echoes_the_input(
        "the text says `nan`",
        b"{\"where\": \"D.nan f\"}"
    ));
    assert!(!echoes_the_input("the text says `NaN`", b"{\"value\": 2}"));
}

/// The command fuzzer's findings (seed 1, 3,000 cases), each as its
/// reproducer: a two-row coast-down summary printed a zero-width interval
/// and judged it "DISAGREES" (case 160 of seed 31); a pendulum table of 2,006
/// rows ran 52 s (case 2667); a log off a truncated track named the log, not
/// the track file (case 755).
#[test]
fn the_fuzzers_findings_stay_fixed() {
    let sb = crate::support::Sandbox::new();
    let summary = sb.write(
        "two-rows.csv",
        "v_start_kmh,v_stop_kmh,time_s\n50,47,11.6\n16,13,36.0\n",
    );
    let j = sb.json(&["coastdown", summary.to_str().unwrap(), "--dry-run"]);
    assert!(
        j["parameters"]["coastdown_rolling_resistance"]["ci95"].is_null(),
        "{j}"
    );
    assert!(
        j["details"]["components"]["rolling"]["agrees"].is_null(),
        "{j}"
    );
    let text = sb
        .cmd(&["coastdown", summary.to_str().unwrap(), "--dry-run"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(not_a_number(&text, None).is_none(), "{text}");
    assert!(
        text.contains("(no interval)") && !text.contains("DISAGREES"),
        "{text}"
    );

    let rows = "1,20,10,10,8.45\n".repeat(201);
    let big = sb.write(
        "many.csv",
        &format!("test,start_deg,end_deg,periods,time_s\n{rows}"),
    );
    let start = Instant::now();
    let e = sb.fails(&["pendulum", big.to_str().unwrap(), "--dry-run"]);
    assert!(
        e.contains("many.csv") && e.contains("201 tests") && e.contains("at most 200"),
        "{e}"
    );
    assert!(start.elapsed() < Duration::from_secs(5));

    let s = seeds();
    let campus = std::fs::read_to_string(s.path.join("campus.csv")).unwrap();
    let keep = campus.lines().count() * 45 / 100;
    let cut: String = campus
        .lines()
        .take(keep)
        .map(|l| format!("{l}\n"))
        .collect();
    let short = sb.write("short-campus.csv", &cut);
    std::fs::copy(s.path.join("ev.json"), sb.sheet()).unwrap();
    let e = sb.fails(&[
        "diagnose",
        s.path.join("ex/ev-export.csv").to_str().unwrap(),
        "--columns",
        EV_COLUMNS,
        "--track",
        short.to_str().unwrap(),
    ]);
    assert!(
        e.contains("lie off the track") && e.contains("short-campus.csv"),
        "{e}"
    );
}

/// Every case the long passes found, run again by its seed and number (the
/// mutation is a function of the seed, the case number and the bundled
/// files): none is a finding now. Seed 1 (3,000 cases): a track file cut
/// short named only the log (755), a NaN typed into a note (1612, the
/// input echoed, not a finding), 2,006 pendulum tests ran 52 s (2667).
/// Seed 2 (10,000 cases): a held-out RMSE printed as NaN (1509, 5491), a
/// lap length mismatch and a failed calibration named the log or the sheet
/// but not the track (5180, 6350), ΔAICc printed as inf (6964). Seed 3
/// (10,000 cases): a 1 m radius typed into a built track made the run
/// diagnosis's sensitivities 10⁴⁹ and its intervals zero-width (2684, now
/// refused naming the arc and the track), a 1000 m altitude step gave a
/// NaN residual (7035, now refused by the track reader: a grade over 35 %).
/// Seed 4 (10,000 cases): an altitude survey with a wall blamed on the GPS
/// trace the track was built from (1702; 7 cases), a 7 m radius whose
/// selected model's sensitivities reached 1e108 (3294), a rig's CG depth that
/// no period fits blamed on the trace (7693), a race that spent nothing
/// printed NaN % shares (9418). Seed 5 (20,000 cases): uncertainty's
/// stalled nominal race (2563) and a diagnosis whose sheet's model cannot
/// replay the log (19012) not naming the sheet file, a track a strategy
/// file names not naming that file (18065). Seed 6 (20,000 cases, 30
/// targets): a car of 0.08 g raced to NaN (2602, now refused: mass_total at
/// least 1 kg), the DP's "too slow for the rules" on a broken track naming
/// only the sheet (14796), a real ride with one sample dropped whose road-load
/// fit crept along its valley past 20 s (938, 18.9 s; now 3.9 s with the
/// LM's pattern move and damped stop; 10 more cases like it), and two that
/// this had hidden:
/// η fitted to 1.06 and the sheet then refused (4885, now held and said) and
/// an η interval printed as [1.330, 1.330] (5544, now with the digits that
/// show its width). Seed 7 (20,000 cases): a strategy that covers nothing
/// printed a robustness loss of NaN % (13585, now "—"), and a two-speed
/// summary's row pasted 20 times gave a zero-width interval (16944: rows given
/// twice now count once).
#[test]
fn the_long_passes_cases_are_no_longer_findings() {
    let cases: [(u64, u64); 25] = [
        (31, 160),
        (1, 755),
        (1, 1612),
        (1, 2667),
        (2, 1509),
        (2, 5180),
        (2, 5491),
        (2, 6350),
        (2, 6964),
        (3, 2684),
        (3, 7035),
        (4, 1702),
        (4, 3294),
        (4, 7693),
        (4, 9418),
        (5, 2563),
        (5, 18065),
        (5, 19012),
        (6, 938),
        (6, 2602),
        (6, 4885),
        (6, 5544),
        (6, 14796),
        (7, 13585),
        (7, 16944),
    ];
    // One after the other: the road-load cases take 2–4 s alone, and the
    // rest of the suite runs beside this test.
    let results = cases
        .iter()
        .map(|&(seed, n)| (seed, n, run_case(seed, n, None)));
    for (seed, n, c) in results {
        assert!(
            !matches!(c.verdict, Verdict::Finding(_) | Verdict::Vague(_)),
            "seed {seed} case {n} ({} on {}, {:?}): {:?}",
            c.target,
            c.mutated,
            c.how,
            c.verdict
        );
    }
}

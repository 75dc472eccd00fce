//! One module per command: each loads its inputs (through [`context`]),
//! calls the physics in `rig/`, `sim/`, `diagnose/`, and returns an
//! [`Output`]: its typed result serialised for `--json`, the same result
//! rendered as text, the figures and files to write, and the sheet keys to
//! merge. [`run`] validates the output paths, dispatches, writes (the sheet
//! last, nothing with `--dry-run`) and prints.

pub mod calibrate;
pub mod cg;
pub mod check;
pub mod coastdown;
pub mod context;
pub mod diagnose;
pub mod example;
pub mod inertia;
pub mod init;
pub mod optimize;
pub mod output;
pub mod pendulum;
pub mod report;
pub mod roadload;
pub mod sheet;
pub mod simulate;
pub mod spindown;
pub mod track;
pub mod uncertainty;
pub mod whatif;

pub use output::Output;

use crate::cli::{Cli, Command, Common};
use anyhow::{bail, Result};
use context::display;

/// Refused before any work: a reports path that is a file, and any output
/// path that is the sheet or its lock.
fn refuse_output_paths(cli: &Cli) -> Result<()> {
    let common = &cli.common;
    if !common.dry_run && common.reports.exists() && !common.reports.is_dir() {
        bail!(
            "--reports {}: not a directory (plots and tables go into a directory)",
            display(&common.reports)
        );
    }
    if let Command::Simulate {
        log: Some(log),
        race,
        ..
    } = &cli.command
    {
        output::refuse_sheet_path(log, &common.data, "--log")?;
        let inputs = [
            ("--track", race.track.as_ref()),
            ("--strategy-file", race.strategy_file.as_ref()),
        ];
        refuse_writing_an_input(log, "--log", &inputs)?;
    }
    if let Command::Track {
        file,
        out: Some(out),
        altitude,
        ..
    } = &cli.command
    {
        refuse_writing_an_input(
            out,
            "--out",
            &[("the trace", Some(file)), ("--altitude", altitude.as_ref())],
        )?;
    }
    if crate::sheet::is_sheet_or_lock(&common.reports, &common.data) {
        bail!(
            "--reports {} is the parameter sheet (refused)",
            display(&common.reports)
        );
    }
    Ok(())
}

/// No command writes over a file it reads (issue 31 item 5): `out` is
/// refused where it is one of `inputs` (the same path, a link or a hard link),
/// or one of the project's bundled tracks (issue 30 item 2).
fn refuse_writing_an_input(
    out: &std::path::Path,
    flag: &str,
    inputs: &[(&str, Option<&std::path::PathBuf>)],
) -> Result<()> {
    if std::fs::metadata(out).is_ok_and(|m| !m.is_file()) {
        bail!(
            "{flag} {}: not a regular file (a directory, a FIFO or a device); expected a file to write (refused, nothing written)",
            display(out)
        );
    }
    if crate::io::is_bundled_track(out) {
        bail!(
            "{flag} {}: that is one of the project's bundled tracks (refused, nothing written); write your own track elsewhere, e.g. --out our-track.csv",
            display(out)
        );
    }
    for (what, input) in inputs {
        if let Some(input) = input {
            if crate::sheet::is_same_file(out, input) {
                bail!(
                    "{flag} {}: that is the file this command reads as {what} (refused, nothing written)",
                    display(out)
                );
            }
        }
    }
    Ok(())
}

/// A run log's `--columns`, checked.
fn run_log_columns(columns: &Option<String>) -> Result<Option<Vec<String>>> {
    columns
        .as_deref()
        .map(crate::gpslog::run_log_columns)
        .transpose()
        .map_err(anyhow::Error::msg)
}

/// The command's output, computed; nothing written yet.
fn dispatch(command: &Command, common: &Common) -> Result<Output> {
    match command {
        Command::Cg { file, rig } => cg::run(file, rig),
        Command::Pendulum { file, rig, key } => pendulum::run(file, rig, key),
        Command::Inertia { file, rig } => inertia::run(file, rig),
        Command::Spindown {
            file,
            rig,
            with_owc,
            free,
        } => spindown::run_command(common, file.as_deref(), rig, *with_owc, free.as_deref()),
        Command::Coastdown { file, effects } => coastdown::run_command(common, file, effects),
        Command::Simulate {
            race,
            log,
            log_hz,
            plots,
        } => simulate::run(common, race, log.as_deref(), *log_hz, plots.as_deref()),
        Command::Calibrate {
            track,
            log: Some(log),
            fuel_ml,
            columns,
        } => calibrate::run_log(
            common,
            log,
            track,
            *fuel_ml,
            run_log_columns(columns)?.as_deref(),
        ),
        Command::Calibrate {
            track, log: None, ..
        } => calibrate::run(common, track),
        Command::Uncertainty { race, draws, seed } => uncertainty::run(common, race, *draws, *seed),
        Command::Whatif {
            race,
            set,
            extension,
            draws,
            seed,
        } => whatif::run(common, race, set, extension, *draws, *seed),
        Command::Optimize {
            method,
            track,
            laps,
            margin_kmh,
            step_kmh,
            strategy_file,
            min_burn_m,
            lap_invariant,
            throttle,
        } => {
            let spec = optimize::OptimizeSpec {
                throttle: throttle / 100.0,
                dp: *method == crate::cli::OptimizeMethod::Dp,
                track: track.clone(),
                laps: *laps,
                margin_kmh: *margin_kmh,
                step_kmh: *step_kmh,
                strategy_file: strategy_file.clone(),
                min_burn_m: *min_burn_m,
                lap_invariant: *lap_invariant,
            };
            optimize::run(common, &spec)
        }
        Command::Diagnose {
            file,
            track,
            apply,
            columns,
        } => diagnose::run(
            common,
            file,
            track,
            *apply,
            run_log_columns(columns)?.as_deref(),
        ),
        Command::Sheet { action: None } => sheet::run(&common.data),
        Command::Sheet {
            action: Some(crate::cli::SheetAction::Set(args)),
        } => sheet::set(common, args),
        Command::Init { from } => init::run(common, from.as_deref()),
        Command::Example { dir, seed } => example::run(dir, *seed),
        Command::Roadload(args) => roadload::run(common, args),
        Command::Check => check::run(common),
        Command::Track {
            file,
            out,
            smooth,
            step,
            straight_m,
            altitude,
            note,
            columns,
        } => track::run(&track::TrackSpec {
            file: file.clone(),
            out: out.clone(),
            smooth_m: *smooth,
            step_m: *step,
            straight_m: *straight_m,
            altitude: altitude.clone(),
            note: note.clone(),
            columns: run_log_columns(columns)?,
        }),
        Command::Report => report::run(&common.data, &common.reports),
    }
}

/// Run one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    refuse_output_paths(&cli)?;
    let common = &cli.common;
    let out = dispatch(&cli.command, common)?;
    let written = if common.dry_run {
        // A dry run refuses what the real run would (a result out of its range).
        crate::sheet::check_updates(&out.updates)?;
        vec![]
    } else {
        output::write(common, &out)?
    };
    let text = output::printed(common, out, &written)?;
    // A closed pipe (`| head`) is not an error of ours: stop quietly.
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

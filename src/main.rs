//! The `vera-rig` command: parse the command line, run it, print the error.

fn main() {
    let cli = vera_rig::cli::Cli::parse_resolved();
    if let Err(e) = vera_rig::commands::run(cli) {
        eprintln!("Error: {e:#}");
        std::process::exit(1);
    }
}

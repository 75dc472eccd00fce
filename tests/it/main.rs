//! The integration tests, one binary (one link instead of thirteen): each
//! file an area, `support` the shared sandbox and bundled outputs.
//! `cargo test --test it <area>::` runs one area, e.g. `cargo test --test it fuzz::`.

mod bad_inputs;
mod cli;
mod commands;
mod convergence;
mod electric;
mod fuzz;
mod fuzz_commands;
mod gps_log;
mod hardening;
mod hidden_effects;
mod hidden_run;
mod json_golden;
mod new_team;
mod optimize;
mod readme_figures;
mod readme_walkthrough;
mod report_tables;
mod roadload;
mod simulator;
mod support;
mod synthetic;
mod track_build;
mod uncertainty;

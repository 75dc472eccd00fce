//! vera-rig: lab-rig reductions for the Shell Eco-marathon prototype Vera
//! (Chalmers TME180 report), feeding one parameter sheet with 95 % intervals
//! and provenance.
//!
//! Data flow: files → typed measurements ([`io`]) → pure reductions ([`rig`])
//! → the parameter sheet ([`sheet`]) → reports ([`report`]).

pub mod cli;
pub mod commands;
pub mod details;
pub mod diagnose;
pub mod fit;
pub mod gpslog;
pub mod io;
pub mod optimize;
pub mod paper;
pub mod powerlog;
pub mod ranges;
pub mod render;
pub mod rig;
pub mod sheet;
pub mod sim;
pub mod synthetic;
pub mod trackmaker;
pub mod uncertainty;
pub mod units;

//! One module per rig, each a pure `reduce()` from typed measurements and the
//! rig's constants to a typed result: no file access, printing or plotting.

pub mod cg;
pub mod coastdown;
pub mod inertia;
pub mod pendulum;
pub mod pendulum_trace;
pub mod roadload;
pub mod spindown;

//! The `details` blocks of the commands' JSON (INTERFACE.md), a floor below
//! both the commands that fill them and the text that prints them
//! (`render::text`), so that every import points down (issue 29 item 9).

pub mod coastdown;
pub mod diagnose;
pub mod pendulum;
pub mod roadload;
pub mod spindown;

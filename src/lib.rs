//! falltool: the library behind the `falltool` command line.
//!
//! Domain modules (`reliability`, …) hold the science and know nothing about files or flags;
//! `commands` wires files to them; `cli` defines the command line; `io` is the shared plumbing
//! (manifests, atomic outputs, progress bars); `docs` renders man pages and completions.

pub mod align;
pub mod bag;
pub mod classification;
pub mod cli;
pub mod commands;
pub mod docs;
pub mod fl;
pub mod formats;
pub mod fuzzing;
pub mod imu;
pub mod io;
pub mod learn;
pub mod localize;
pub mod map;
pub mod pipeline;
pub mod plot;
pub mod reliability;
pub mod scaling;
pub mod stats;
pub mod vision;

//! End-to-end tests of the built `falltool` binary, one module per subcommand.

mod combine_reliability;
mod common;
mod conventions;
mod generated;
mod heatmap;
mod sisfall_prep;

//! End-to-end tests of the built `falltool` binary, one module per subcommand.

mod combine_reliability;
mod common;
mod conventions;
mod sisfall_prep;
mod generated;

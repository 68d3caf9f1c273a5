//! End-to-end tests of the built `falltool` binary, one module per subcommand.

mod combine_reliability;
mod common;
mod conventions;
mod eval_vision;
mod generated;
mod heatmap;
mod yolo_convert;

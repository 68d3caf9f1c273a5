//! End-to-end tests of the built `falltool` binary, one module per subcommand.

mod bag_to_fingerprint;
mod combine_reliability;
mod common;
mod conventions;
mod fl_sim;
mod eval_vision;
mod generated;
mod heatmap;
mod yolo_convert;
mod train_localizer;
mod sisfall_prep;

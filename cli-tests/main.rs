//! End-to-end tests of the built `falltool` binary, one module per subcommand.

mod authors_protocol;
mod bad_inputs;
mod bag_conformance;
mod bag_to_fingerprint;
mod benchmark_tables;
mod combine_reliability;
mod common;
mod conventions;
mod crash_safety;
mod eval_vision;
mod fl_client;
mod fl_sim;
mod fl_train_local;
mod flower;
mod generated;
mod heatmap;
mod pipeline_recordings;
mod pipeline_run;
mod sisfall_prep;
mod snapshots;
mod train_localizer;
mod yolo_convert;

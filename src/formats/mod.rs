//! One module per file format that more than one subcommand reads or writes: the reader and
//! the writer live together, with one set of validation rules and error locations, so a file
//! written by one subcommand is read back by every other one the same way.

pub mod features;
pub mod fingerprint;
pub mod images;
pub mod onnx;
pub mod scenario;
pub mod windows;
pub mod yolo;

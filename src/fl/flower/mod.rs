//! A native Flower SuperNode (`falltool fl-client`): the Fleet API of flwr 1.42 spoken
//! directly, so an edge device trains in a Flower federation with this one binary and no
//! Python. The protocol is internal to Flower; it was read from flwr 1.42.0's source and is
//! tested against that release's real SuperLink. A Flower upgrade means regenerating
//! [`proto`] (flower/proto-gen/generate.sh) and rerunning the Flower tests.
//!
//! - [`proto`]: the Fleet API's protobuf types, generated from the flwr wheel's descriptors.
//! - [`auth`]: the node's P-384 key and the signature every request carries.
//! - [`fleet`]: the HTTP transport, retries, and what the SuperLink's refusals mean.
//! - [`objects`]: the content-addressed objects a message travels as.
//! - [`run_config`]: a run's config (the FAB's defaults and the run's overrides).
//! - [`supernode`]: register, activate, heartbeat, pull, answer, push, deactivate.
//! - [`app`]: falltool's ClientApp (the Python `falltool_flower.client_app`'s twin).

pub mod app;
pub mod auth;
pub mod fleet;
pub mod objects;
#[rustfmt::skip]
pub mod proto;
pub mod run_config;
pub mod supernode;

pub use proto::FLWR_VERSION;

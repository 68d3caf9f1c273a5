//! The RSSI topic's flags, shared by bag-to-fingerprint (the survey) and pipeline-run (a
//! trial recording), so that one bag layout is named the same way in both. The defaults are
//! the layout of `sample-data/ble-bag` (`ble_survey_msgs/msg/BleScan`).

use serde::Serialize;

#[derive(Debug, Clone, clap::Args, Serialize)]
pub struct RssiArgs {
    /// RSSI topic (any CDR message type the bag defines; in pipeline-run also a
    /// std_msgs/msg/String holding a JSON object of dBm by anchor id).
    #[arg(long, default_value = "/ble_scan", value_name = "TOPIC")]
    pub rssi_topic: String,

    /// Field path of the anchor id (MAC) in the RSSI message; `[]` reads every element of an
    /// array, for messages with several anchors (readings[].mac).
    #[arg(long, default_value = "readings[].anchor_id", value_name = "PATH")]
    pub rssi_id_field: String,

    /// Field path of the RSSI value in dBm (`rssi` for one anchor per message).
    #[arg(long, default_value = "readings[].rssi", value_name = "PATH")]
    pub rssi_value_field: String,

    /// Field path of the RSSI message's stamp (used with --time header).
    #[arg(long, default_value = "header.stamp", value_name = "PATH")]
    pub rssi_stamp_field: String,
}

impl RssiArgs {
    /// The flag that names `value` (a topic or a field path), for errors about it.
    pub fn flag_naming(&self, value: &str) -> Option<&'static str> {
        [
            (&self.rssi_topic, "--rssi-topic"),
            (&self.rssi_id_field, "--rssi-id-field"),
            (&self.rssi_value_field, "--rssi-value-field"),
            (&self.rssi_stamp_field, "--rssi-stamp-field"),
        ]
        .into_iter()
        .find(|(v, _)| *v == value)
        .map(|(_, flag)| flag)
    }
}

//! The SLAM drift's flags (the map→odom transform on TF), shared by bag-to-fingerprint (the
//! survey) and pipeline-run (a trial recording), so that one bag layout is named the same way
//! in both.

use serde::Serialize;

#[derive(Debug, Clone, clap::Args, Serialize)]
pub struct DriftArgs {
    /// TF topic carrying map→odom (the drift SLAM publishes), composed with the odometry;
    /// "none": map = odom. pipeline-run also reads a recording without the topic as map = odom.
    #[arg(long, default_value = "/tf", value_name = "TOPIC")]
    pub tf_topic: String,

    /// Map frame id of the drift transform.
    #[arg(long, default_value = "map", value_name = "FRAME")]
    pub map_frame: String,

    /// Odometry frame id of the drift transform.
    #[arg(long, default_value = "odom", value_name = "FRAME")]
    pub odom_frame: String,
}

impl DriftArgs {
    /// The TF topic to read, unless "none".
    pub fn tf_topic(&self) -> Option<&str> {
        (self.tf_topic != "none").then_some(self.tf_topic.as_str())
    }
}

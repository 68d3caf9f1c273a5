//! The wearable's IMU stream, prepared exactly as sisfall-prep prepared the training data, and
//! cut into the windows the detector sees, each stamped with the time its last needed sample
//! arrives in a packet.
//!
//! The chain is run once over the whole stream. With the paper's chain (linear resampling and
//! a recursive EWM) every output row depends only on the past, so this equals processing the
//! packets as they come. Savitzky–Golay and polyphase resampling look ahead; a window is then
//! only available once the samples its filters read have arrived, which is the latency a live
//! system pays for them.

use serde::Serialize;

use crate::imu::{Preprocessing, ProcessedTrial, Resampling, SignalError, Smoother};

use super::scenario::ImuStream;

/// One window of the prepared stream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StreamWindow {
    pub index: usize,
    /// First row in the resampled series.
    pub start_row: usize,
    /// Scenario time of the window's last row.
    pub end_s: f64,
    /// Scenario time at which the packet holding its last needed sample has arrived.
    pub available_s: f64,
}

/// The prepared stream: the windows and their unscaled values (`window × channels` each,
/// time-major).
#[derive(Debug, Clone)]
pub struct PreparedStream {
    pub windows: Vec<StreamWindow>,
    pub values: Vec<f32>,
    pub window_len: usize,
    /// Scenario time at which the last packet arrives.
    pub end_s: f64,
    pub packet_s: f64,
}

impl PreparedStream {
    pub fn window_values(&self, w: usize) -> &[f32] {
        &self.values[w * self.window_len..(w + 1) * self.window_len]
    }
}

/// Seconds of input a resampled, smoothed row needs beyond its own time.
pub fn lookahead_s(p: &Preprocessing) -> f64 {
    let mut s = match p.resampling {
        // Interpolating at t needs the next raw sample.
        Resampling::Linear | Resampling::LinearInt16 => 1.0 / p.source_rate_hz,
        Resampling::Poly => match crate::imu::signal::poly_ratio(p.source_rate_hz, p.rate_hz) {
            // scipy's filter half-length: 10·max(up, down) taps at the upsampled rate.
            Ok((up, down)) => (10 * up.max(down)) as f64 / (p.source_rate_hz * up as f64),
            Err(_) => 0.0,
        },
    };
    for f in &p.smoothing {
        if let Smoother::Savgol { window, .. } = f {
            s += (window / 2) as f64 / p.rate_hz;
        }
    }
    s
}

/// Prepares `stream` with the detector's chain `p` (its source rate replaced by the stream's)
/// and stamps each window with its availability in packets of `packet_s`.
pub fn prepare(
    stream: &ImuStream,
    p: &Preprocessing,
    packet_s: f64,
) -> Result<PreparedStream, SignalError> {
    let mut chain = p.for_live_stream();
    chain.source_rate_hz = stream.rate_hz;
    let trial: ProcessedTrial = crate::imu::process_physical(&stream.channels, false, &chain)?;
    let channels = crate::imu::CHANNELS;
    let window_len = chain.window * channels;
    let n_raw = stream.len();
    let samples_per_packet = ((packet_s * stream.rate_hz).round() as usize).max(1);
    let last_packet_end = n_raw.div_ceil(samples_per_packet) as f64 * packet_s;
    let ahead = lookahead_s(&chain);
    let mut windows = Vec::with_capacity(trial.n_windows);
    let mut values = Vec::with_capacity(trial.n_windows * window_len);
    for w in 0..trial.n_windows {
        let start_row = w * chain.step;
        let end_s = (start_row + chain.window - 1) as f64 / chain.rate_hz;
        let needed = (((end_s + ahead) * stream.rate_hz - 1e-9).ceil().max(0.0) as usize)
            .min(n_raw.saturating_sub(1));
        let packet = needed / samples_per_packet;
        let available_s = ((packet + 1) as f64 * packet_s).min(last_packet_end);
        windows.push(StreamWindow {
            index: w,
            start_row,
            end_s,
            available_s,
        });
        for row in trial.window(w, &chain) {
            values.extend(row.iter().map(|&v| v as f32));
        }
    }
    Ok(PreparedStream {
        windows,
        values,
        window_len,
        end_s: last_packet_end,
        packet_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_arrive_with_the_packet_of_their_last_sample() {
        let p = Preprocessing::paper();
        // 10 s at 200 Hz: 200 rows at 20 Hz, windows of 40 every 10 → 17 windows.
        let n = 2000;
        let ramp: Vec<f64> = (0..n).map(|i| i as f64 / 200.0).collect();
        let stream = ImuStream {
            rate_hz: 200.0,
            channels: std::array::from_fn(|_| ramp.clone()),
        };
        let s = prepare(&stream, &p, 0.5).unwrap();
        assert_eq!(s.windows.len(), 17);
        // Window 0 ends at row 39 = 1.95 s and needs the raw sample at 1.955 s: packet [1.5, 2).
        assert!((s.windows[0].end_s - 1.95).abs() < 1e-12);
        assert_eq!(s.windows[0].available_s, 2.0);
        // Every later window is 0.5 s later: one per packet.
        for w in s.windows.windows(2) {
            assert!((w[1].available_s - w[0].available_s - 0.5).abs() < 1e-12);
        }
        assert_eq!(s.end_s, 10.0);
        assert_eq!(s.values.len(), 17 * 240);
        // The chain really ran: EWM of a ramp lags it.
        assert!(s.window_values(0)[6 * 39] < 1.95);
    }

    #[test]
    fn look_ahead_filters_delay_availability() {
        let mut p = Preprocessing::paper();
        p.smoothing.push(Smoother::Savgol {
            window: 11,
            order: 2,
        });
        assert!((lookahead_s(&p) - (0.005 + 5.0 / 20.0)).abs() < 1e-12);
        let stream = ImuStream {
            rate_hz: 200.0,
            channels: std::array::from_fn(|_| vec![0.0; 2000]),
        };
        let s = prepare(&stream, &p, 0.5).unwrap();
        assert_eq!(s.windows[0].available_s, 2.5);
    }
}

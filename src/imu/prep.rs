//! One trial through the preprocessing chain: units, resampling, smoothing, windows and the
//! authors' momentum rule for fall windows.

use serde::{Deserialize, Serialize};

use super::parse::{COLUMNS, ParseError, parse_sisfall, parse_sisfall_rows};
use super::signal::{self, Ewm, SignalError};

/// SisFall's sampling rate.
pub const SISFALL_RATE_HZ: f64 = 200.0;

/// Channels per sample: accelerometer x y z [g], gyroscope x y z [°/s].
pub const CHANNELS: usize = 6;

pub const CHANNEL_NAMES: [&str; CHANNELS] = [
    "acc_x_g",
    "acc_y_g",
    "acc_z_g",
    "gyro_x_dps",
    "gyro_y_dps",
    "gyro_z_dps",
];

/// Which SisFall accelerometer provides the three acceleration channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Accel {
    /// ADXL345 (columns 1–3), 13 bit over ±16 g: what the authors used.
    Adxl345,
    /// MMA8451Q (columns 7–9), 14 bit over ±8 g.
    Mma8451q,
}

impl Accel {
    /// First column of this accelerometer in a SisFall record, and its g per count.
    fn column_and_scale(self) -> (usize, f64) {
        match self {
            // g = raw · (2 · range) / 2^bits
            Accel::Adxl345 => (0, 2.0 * 16.0 / 8192.0),
            Accel::Mma8451q => (6, 2.0 * 8.0 / 16384.0),
        }
    }
}

/// ITG3200: 16 bit over ±2000 °/s.
const GYRO_DPS_PER_COUNT: f64 = 2.0 * 2000.0 / 65536.0;

/// Resampling method for `--resample`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Resampling {
    /// Linear interpolation on the new time grid (the authors' code); for integer ratios this
    /// is taking every k-th sample, which aliases.
    Linear,
    /// Polyphase FIR resampling, as scipy.signal.resample_poly (anti-aliased).
    Poly,
    /// Linear, on the authors' int16 millisecond stamps, which wrap after 32.767 s (their
    /// code's overflow, replayed for `--preset authors-exact`; see
    /// [`signal::Int16StampResampler`]). A live stream is resampled as `linear`.
    #[serde(rename = "linear-int16")]
    LinearInt16,
}

/// One smoothing step, applied per channel in the order given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "filter", rename_all = "lowercase")]
pub enum Smoother {
    /// pandas `ewm(alpha, adjust).mean()`.
    Ewm(Ewm),
    /// scipy `savgol_filter(window, order)`, mode 'interp'. Series shorter than the window
    /// are left unsmoothed (they are also shorter than any useful window).
    Savgol { window: usize, order: usize },
}

/// Which windows of fall trials are kept (`--fall-windows`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "lowercase")]
pub enum FallWindows {
    All,
    /// The authors' momentum rule (see [`momentum_kept_windows`]).
    Momentum {
        threshold: f64,
    },
    /// The momentum rule as the authors' Flower App applies it (`two_class=True`): both tests,
    /// no fall-back, so a fall whose two momenta peak in different windows keeps none.
    #[serde(rename = "momentum-both")]
    MomentumBoth {
        threshold: f64,
    },
}

/// Every preprocessing parameter (recorded in the manifest so that a consumer can apply the
/// same chain to a live stream).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preprocessing {
    pub accel: Accel,
    pub source_rate_hz: f64,
    pub rate_hz: f64,
    pub resampling: Resampling,
    pub smoothing: Vec<Smoother>,
    pub window: usize,
    pub step: usize,
    pub fall_windows: FallWindows,
}

impl Preprocessing {
    /// The authors' published settings: ADXL345 + gyro, 20 Hz by linear interpolation on a
    /// 50 ms grid (40 rows × 50 ms = the paper's 2 s window; the paper's "50 Hz" does not match
    /// their code), pandas ewm(span=5, adjust=False), no Savitzky–Golay, windows of 40 rows
    /// every 10, momentum fall windows with threshold 0.7.
    pub fn paper() -> Self {
        Self {
            accel: Accel::Adxl345,
            source_rate_hz: SISFALL_RATE_HZ,
            rate_hz: 20.0,
            resampling: Resampling::Linear,
            smoothing: vec![Smoother::Ewm(Ewm {
                alpha: 2.0 / 6.0,
                adjust: false,
            })],
            window: 40,
            step: 10,
            fall_windows: FallWindows::Momentum { threshold: 0.7 },
        }
    }

    /// The authors' data as their code produced it (issue 26): [`Preprocessing::paper`] with
    /// the int16 stamps that wrap ([`Resampling::LinearInt16`]) and the two-class momentum
    /// rule without its fall-back ([`FallWindows::MomentumBoth`]).
    pub fn authors_exact() -> Self {
        Self {
            resampling: Resampling::LinearInt16,
            fall_windows: FallWindows::MomentumBoth { threshold: 0.7 },
            ..Self::paper()
        }
    }

    /// The chain a live stream gets: the same, except that stamps do not wrap (a detector
    /// trained on `--preset authors-exact` data meets real time stamps in a deployment).
    pub fn for_live_stream(&self) -> Self {
        let mut p = self.clone();
        if p.resampling == Resampling::LinearInt16 {
            p.resampling = Resampling::Linear;
        }
        p
    }
}

impl Preprocessing {
    /// Parses a SisFall file for this chain into `raw`: every line is checked, but with linear
    /// resampling only the records the new grid reads get their values (the others stay zero
    /// and [`process_trial`] never reads them).
    pub fn parse(&self, text: &[u8], raw: &mut Vec<[i32; COLUMNS]>) -> Result<(), ParseError> {
        match self.resampling {
            Resampling::Poly | Resampling::LinearInt16 => parse_sisfall(text, raw),
            Resampling::Linear => {
                let mut grid = signal::LinearGridReads::new(self.source_rate_hz, self.rate_hz);
                parse_sisfall_rows(text, raw, |row| grid.reads(row))
            }
        }
    }
}

/// One trial after preprocessing, before scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessedTrial {
    /// The resampled, smoothed series, one `[acc x y z, gyro x y z]` per row.
    pub series: Vec<[f64; CHANNELS]>,
    /// ⌊(N − window)/step⌋ + 1, or 0 for a trial shorter than one window.
    pub n_windows: usize,
    /// Indices of the windows kept (all for ADLs and `--fall-windows all`).
    pub kept: Vec<usize>,
}

impl ProcessedTrial {
    /// The rows of window `w` (which starts at row `w · step`).
    pub fn window(&self, w: usize, p: &Preprocessing) -> &[[f64; CHANNELS]] {
        &self.series[w * p.step..w * p.step + p.window]
    }
}

/// Number of windows of `window` rows every `step` rows in `n` rows: ⌊(n − window)/step⌋ + 1,
/// and 0 when n < window.
pub fn window_count(n: usize, window: usize, step: usize) -> usize {
    if n < window || window == 0 || step == 0 {
        0
    } else {
        (n - window) / step + 1
    }
}

/// Raw column and physical units per count of each of the 6 channels.
fn channel_columns(accel: Accel) -> [(usize, f64); CHANNELS] {
    let (a0, g_per_count) = accel.column_and_scale();
    std::array::from_fn(|c| {
        if c < 3 {
            (a0 + c, g_per_count)
        } else {
            (c, GYRO_DPS_PER_COUNT)
        }
    })
}

/// Converts raw records to the 6 channels in physical units (channel-major).
pub fn to_physical(raw: &[[i32; COLUMNS]], accel: Accel) -> [Vec<f64>; CHANNELS] {
    channel_columns(accel)
        .map(|(col, per_count)| raw.iter().map(|r| f64::from(r[col]) * per_count).collect())
}

/// The authors' fall-window rule (their code; the paper's Section on the classifier calls it
/// a momentum-based calculation that trims the data after the fall). For each window, the
/// momentum of a channel group is the sum over time of |value|, averaged over the group's
/// channels. A window is kept when both its gyroscope momentum (channels 3..5) and its
/// accelerometer momentum (channels 0..2) exceed min + threshold·(max − min) over the trial's
/// windows; if no window passes both, those passing the gyroscope test alone are kept when
/// `fall_back` (none otherwise, as in the authors' Flower App).
pub fn momentum_kept_windows(
    series: &[[f64; CHANNELS]],
    n_windows: usize,
    window: usize,
    step: usize,
    threshold: f64,
    fall_back: bool,
) -> Vec<usize> {
    let momentum = |w: usize, channels: std::ops::Range<usize>| -> f64 {
        let rows = &series[w * step..w * step + window];
        let width = channels.len() as f64;
        channels
            .map(|c| rows.iter().map(|r| r[c].abs()).sum::<f64>())
            .sum::<f64>()
            / width
    };
    let gyro: Vec<f64> = (0..n_windows).map(|w| momentum(w, 3..6)).collect();
    let acc: Vec<f64> = (0..n_windows).map(|w| momentum(w, 0..3)).collect();
    let cut = |m: &[f64]| {
        let lo = m.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = m.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        lo + threshold * (hi - lo)
    };
    if n_windows == 0 {
        return Vec::new();
    }
    let (g_cut, a_cut) = (cut(&gyro), cut(&acc));
    let both: Vec<usize> = (0..n_windows)
        .filter(|&w| gyro[w] > g_cut && acc[w] > a_cut)
        .collect();
    if !both.is_empty() || !fall_back {
        return both;
    }
    (0..n_windows).filter(|&w| gyro[w] > g_cut).collect()
}

/// Runs one trial through the chain of `p`. `is_fall` selects the fall-window rule.
pub fn process_trial(
    raw: &[[i32; COLUMNS]],
    is_fall: bool,
    p: &Preprocessing,
) -> Result<ProcessedTrial, SignalError> {
    let columns = channel_columns(p.accel);
    process_samples(
        raw.len(),
        |c, i| {
            let (col, per_count) = columns[c];
            f64::from(raw[i][col]) * per_count
        },
        is_fall,
        p,
    )
}

/// Runs series already in physical units (channel-major, at `p.source_rate_hz`) through the
/// chain of `p`: what pipeline-run does to a wearable's stream.
pub fn process_physical(
    channels: &[Vec<f64>; CHANNELS],
    is_fall: bool,
    p: &Preprocessing,
) -> Result<ProcessedTrial, SignalError> {
    process_samples(channels[0].len(), |c, i| channels[c][i], is_fall, p)
}

/// The chain on `n_raw` samples per channel, `sample(channel, index)` in physical units.
fn process_samples(
    n_raw: usize,
    sample: impl Fn(usize, usize) -> f64,
    is_fall: bool,
    p: &Preprocessing,
) -> Result<ProcessedTrial, SignalError> {
    enum Resampler {
        Linear,
        Poly(usize, usize),
        Int16Stamps(signal::Int16StampResampler),
    }
    let resampler = match p.resampling {
        Resampling::Linear => Resampler::Linear,
        Resampling::Poly => {
            let (up, down) = signal::poly_ratio(p.source_rate_hz, p.rate_hz)?;
            Resampler::Poly(up, down)
        }
        Resampling::LinearInt16 => Resampler::Int16Stamps(signal::Int16StampResampler::new(
            n_raw,
            p.source_rate_hz,
            p.rate_hz,
        )?),
    };
    let mut out: [Vec<f64>; CHANNELS] = Default::default();
    for (c, y) in out.iter_mut().enumerate() {
        // Linear resampling converts only the raw samples the new grid reads.
        let physical = |i: usize| sample(c, i);
        *y = match &resampler {
            Resampler::Poly(up, down) => {
                let x: Vec<f64> = (0..n_raw).map(physical).collect();
                signal::resample_poly(&x, *up, *down)
            }
            Resampler::Linear => {
                signal::resample_linear_by(n_raw, physical, p.source_rate_hz, p.rate_hz)?
            }
            Resampler::Int16Stamps(r) => r.apply(physical),
        };
    }
    // Channels are smoothed independently, each step in order (EWM on all 6 at once).
    for s in &p.smoothing {
        match *s {
            Smoother::Ewm(e) => out = signal::ewm_mean_many(out.each_ref().map(Vec::as_slice), e),
            Smoother::Savgol { window, order } => {
                // Validate the shape even when the series is too short to filter.
                if window.is_multiple_of(2) || order >= window {
                    return Err(SignalError::SavgolShape { window, order });
                }
                for y in &mut out {
                    if y.len() >= window {
                        *y = signal::savgol_filter(y, window, order)?;
                    }
                }
            }
        }
    }
    let n = out[0].len();
    let series: Vec<[f64; CHANNELS]> = (0..n).map(|i| std::array::from_fn(|c| out[c][i])).collect();
    let n_windows = window_count(n, p.window, p.step);
    let kept = match (is_fall, p.fall_windows) {
        (true, FallWindows::Momentum { threshold }) => {
            momentum_kept_windows(&series, n_windows, p.window, p.step, threshold, true)
        }
        (true, FallWindows::MomentumBoth { threshold }) => {
            momentum_kept_windows(&series, n_windows, p.window, p.step, threshold, false)
        }
        _ => (0..n_windows).collect(),
    };
    Ok(ProcessedTrial {
        series,
        n_windows,
        kept,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu::parse::parse_sisfall;

    fn shared(rel: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared")
            .join(rel)
    }

    #[test]
    fn window_count_has_no_off_by_one() {
        assert_eq!(window_count(300, 40, 10), 27);
        assert_eq!(window_count(40, 40, 10), 1);
        assert_eq!(window_count(49, 40, 10), 1);
        assert_eq!(window_count(50, 40, 10), 2);
        assert_eq!(window_count(39, 40, 10), 0);
        assert_eq!(window_count(0, 40, 10), 0);
    }

    #[test]
    fn units_follow_range_and_resolution() {
        let raw = [[8192 / 32, 0, -256, 16384, 0, 0, 1024, 0, 0]];
        let ch = to_physical(&raw, Accel::Adxl345);
        assert_eq!(ch[0][0], 1.0);
        assert_eq!(ch[2][0], -1.0);
        assert_eq!(ch[3][0], 1000.0);
        let ch = to_physical(&raw, Accel::Mma8451q);
        assert_eq!(ch[0][0], 1.0);
    }

    /// The paper preset on the four real trials of `sisfall_paper_preset.json`: row and window
    /// counts, kept fall windows, and the first and last window (pre-scaling) to 1e-9.
    #[test]
    fn paper_preset_matches_the_authors_pipeline_on_real_trials() {
        let fx: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(shared("fixtures/sisfall_paper_preset.json")).unwrap(),
        )
        .unwrap();
        let p = Preprocessing::paper();
        let mut raw = Vec::new();
        let mut checked = 0;
        for (name, g) in fx.as_object().unwrap() {
            if name == "note" {
                continue;
            }
            let bytes = std::fs::read(shared(&format!("data/sisfall/subset/{name}"))).unwrap();
            parse_sisfall(&bytes, &mut raw).unwrap();
            assert_eq!(raw.len() as u64, g["raw_rows"].as_u64().unwrap(), "{name}");
            let is_fall = name.contains("/F");
            let t = process_trial(&raw, is_fall, &p).unwrap();
            assert_eq!(t.series.len() as u64, g["rows_20hz"].as_u64().unwrap());
            assert_eq!(t.n_windows as u64, g["n_windows"].as_u64().unwrap());
            let kept: Vec<u64> = t.kept.iter().map(|&k| k as u64).collect();
            let want: Vec<u64> = g["kept_windows"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap())
                .collect();
            assert_eq!(kept, want, "{name}");
            for (key, w) in [("window0", 0), ("window_last", t.n_windows - 1)] {
                let rows = t.window(w, &p);
                let want = g[key].as_array().unwrap();
                assert_eq!(rows.len(), want.len());
                for (r, (row, wrow)) in rows.iter().zip(want).enumerate() {
                    for c in 0..CHANNELS {
                        let e = wrow[c].as_f64().unwrap();
                        assert!(
                            (row[c] - e).abs() <= 1e-9,
                            "{name} {key} row {r} ch {c}: {} vs {e}",
                            row[c]
                        );
                    }
                }
            }
            checked += 1;
        }
        assert_eq!(checked, 4);
    }

    /// `--preset authors-exact` against pandas 2.0.3 running the authors' loading steps
    /// (`bench/sisfall/authors_int16.py`, `cli-tests/fixtures/authors_int16/windows.json`): two
    /// 100 s trials whose int16 stamps wrap and one short fall, window counts and the first
    /// and last window (after the EWM, before scaling) to 1e-9.
    #[test]
    fn authors_exact_matches_pandas_on_wrapped_stamps() {
        let fixture = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("cli-tests/fixtures/authors_int16/windows.json");
        let fx: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(fixture).unwrap()).unwrap();
        let p = Preprocessing::authors_exact();
        let mut raw = Vec::new();
        for (name, g) in fx.as_object().unwrap() {
            let text = std::fs::read(shared("data/sisfall/subset").join(name)).unwrap();
            p.parse(&text, &mut raw).unwrap();
            let t = process_trial(&raw, name.contains("/F"), &p).unwrap();
            // Where the stamps wrap, the first is −32768 ms, and pandas' frame keeps the 50 ms
            // label before it (NaN, dropped with its row).
            let wrapped = raw.len() * 5 > i16::MAX as usize;
            let pandas_rows = g["rows"].as_u64().unwrap() as usize;
            assert_eq!(t.series.len() + usize::from(wrapped), pandas_rows, "{name}");
            assert_eq!(t.n_windows as u64, g["windows"].as_u64().unwrap(), "{name}");
            for (key, w) in [("first", 0), ("last", t.n_windows - 1)] {
                let want = g[key].as_array().unwrap();
                for (r, (row, wrow)) in t.window(w, &p).iter().zip(want).enumerate() {
                    for (c, (&got, e)) in row.iter().zip(wrow.as_array().unwrap()).enumerate() {
                        let e = e.as_f64().unwrap();
                        assert!(
                            (got - e).abs() <= 1e-9,
                            "{name} {key} row {r} ch {c}: {got} vs {e}"
                        );
                    }
                }
            }
        }
        // A trial under 32.768 s is what plain linear resampling makes of it.
        let text = std::fs::read(shared("data/sisfall/subset/SA01/F01_SA01_R01.txt")).unwrap();
        p.parse(&text, &mut raw).unwrap();
        let exact = process_trial(&raw, false, &p).unwrap();
        Preprocessing::paper().parse(&text, &mut raw).unwrap();
        let linear = process_trial(&raw, false, &Preprocessing::paper()).unwrap();
        assert_eq!(exact.series, linear.series);
    }

    /// Reading only the records linear resampling needs changes nothing, at integer and
    /// non-integer ratios, up- and downsampling.
    #[test]
    fn sparse_parse_gives_the_same_trials() {
        let mut full = Vec::new();
        let mut sparse = Vec::new();
        for name in [
            "SA01/F01_SA01_R01.txt",
            "SE06/D05_SE06_R02.txt",
            "SA01/D17_SA01_R05.txt",
        ] {
            let bytes = std::fs::read(shared(&format!("data/sisfall/subset/{name}"))).unwrap();
            parse_sisfall(&bytes, &mut full).unwrap();
            for rate in [20.0, 30.0, 50.0, 80.0, 200.0, 333.0, 7.3] {
                let p = Preprocessing {
                    rate_hz: rate,
                    ..Preprocessing::paper()
                };
                p.parse(&bytes, &mut sparse).unwrap();
                assert_eq!(sparse.len(), full.len());
                let a = process_trial(&full, true, &p).unwrap();
                let b = process_trial(&sparse, true, &p).unwrap();
                assert_eq!(a, b, "{name} at {rate} Hz");
            }
        }
    }

    #[test]
    fn momentum_falls_back_to_gyro_alone() {
        // Window 1 has the most rotation, window 0 the most acceleration: no window passes
        // both tests, so the gyroscope test alone decides.
        let mut series = vec![[0.0; CHANNELS]; 30];
        for r in &mut series[0..10] {
            r[0] = 5.0;
        }
        for r in &mut series[10..20] {
            r[3] = 5.0;
        }
        assert_eq!(
            momentum_kept_windows(&series, 3, 10, 10, 0.7, true),
            vec![1]
        );
        for r in &mut series[10..20] {
            r[0] = 9.0;
        }
        assert_eq!(
            momentum_kept_windows(&series, 3, 10, 10, 0.7, true),
            vec![1]
        );
        assert!(momentum_kept_windows(&series, 0, 10, 10, 0.7, true).is_empty());
    }
}

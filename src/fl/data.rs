//! Windows of the sisfall-prep contract, as plain vectors, and the prep folder they come in.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::formats::windows::{self, WindowsError};
pub use crate::imu::Split;
use crate::imu::folder::{self, Durations, FolderError};
use crate::scaling::MinMaxScaler;

/// Where a window comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WindowMeta {
    pub subject: String,
    pub age_group: String,
    pub activity: String,
    pub trial: String,
    pub start_row: u32,
    /// 1 fall, 0 ADL.
    pub label: u8,
    pub split: Split,
}

/// All windows: `values` holds `window × channels` floats per window, time-major.
#[derive(Debug, Clone)]
pub struct WindowSet {
    pub window: usize,
    pub channels: usize,
    pub meta: Vec<WindowMeta>,
    pub values: Vec<f32>,
}

impl WindowSet {
    pub fn len(&self) -> usize {
        self.meta.len()
    }

    pub fn is_empty(&self) -> bool {
        self.meta.is_empty()
    }

    pub fn window_values(&self, i: usize) -> &[f32] {
        let w = self.window * self.channels;
        &self.values[i * w..(i + 1) * w]
    }

    /// The windows `idx` as a time-major batch `[T, B, C]`, flattened.
    pub fn time_major(&self, idx: &[usize]) -> Vec<f32> {
        let (t, c, b) = (self.window, self.channels, idx.len());
        let mut out = vec![0f32; t * b * c];
        for (j, &i) in idx.iter().enumerate() {
            let w = self.window_values(i);
            for s in 0..t {
                out[(s * b + j) * c..(s * b + j + 1) * c].copy_from_slice(&w[s * c..(s + 1) * c]);
            }
        }
        out
    }

    /// Indices of the windows that satisfy `keep`, in file order.
    pub fn select(&self, keep: impl Fn(&WindowMeta) -> bool) -> Vec<usize> {
        select_rows(&self.meta, keep)
    }
}

/// Indices into `meta` of the windows that satisfy `keep`, in order: [`WindowSet::select`] on
/// the metadata alone, before any window's values are read.
pub fn select_rows(meta: &[WindowMeta], keep: impl Fn(&WindowMeta) -> bool) -> Vec<usize> {
    (0..meta.len()).filter(|&i| keep(&meta[i])).collect()
}

/// What sisfall-prep wrote: the windows, the scaler, the preprocessing chain and the trials.
#[derive(Debug, Clone)]
pub struct PrepFolder {
    pub set: WindowSet,
    /// Windows with a description (the activity table was applied).
    pub descriptions: usize,
    pub scaling: MinMaxScaler,
    /// scaler.json as written.
    pub scaler: serde_json::Value,
    /// The effective chain (imu::Preprocessing) sisfall-prep recorded.
    pub preprocessing: serde_json::Value,
    pub durations: Durations,
    /// Seconds to each fall trial's impact (trials.csv's impact_s).
    pub impacts: Durations,
    /// Every window of every fall trial (fall_trials.parquet), for streaming evaluation;
    /// None in folders written before it existed.
    pub fall_trials: Option<WindowSet>,
    /// D_train subjects by trials.csv (some may have no window).
    pub d_train_subjects: BTreeSet<String>,
    /// The split mode sisfall-prep recorded (`subjects`, `windows`, `authors`), if any.
    pub split: Option<String>,
}

/// Why a sisfall-prep folder cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PrepError {
    #[error("{} is missing (is {} a sisfall-prep output folder?)", file.display(), dir.display())]
    Missing { file: PathBuf, dir: PathBuf },
    #[error(transparent)]
    Windows(#[from] WindowsError),
    #[error(transparent)]
    Folder(#[from] FolderError),
}

/// The window length the prep manifest declares, if it names one.
fn declared_window(manifest: &serde_json::Value) -> Option<usize> {
    let params = manifest.get("parameters").unwrap_or(manifest);
    ["window", "window_size", "window_rows"]
        .iter()
        .find_map(|k| params.get(*k).and_then(|v| v.as_u64()))
        .map(|w| w as usize)
}

fn every_window(meta: &[WindowMeta], _: &BTreeSet<String>) -> Vec<usize> {
    (0..meta.len()).collect()
}

impl PrepFolder {
    /// The files of a prep folder fl-sim reads, each checked to exist.
    pub fn files(dir: &Path) -> Result<[PathBuf; 4], PrepError> {
        let files = [
            "windows.parquet",
            "scaler.json",
            "manifest.json",
            "trials.csv",
        ]
        .map(|f| dir.join(f));
        if let Some(file) = files.iter().find(|p| !p.is_file()) {
            return Err(PrepError::Missing {
                file: file.clone(),
                dir: dir.to_path_buf(),
            });
        }
        Ok(files)
    }

    /// The whole folder, fall_trials.parquet (fl-sim's streaming evaluation) included.
    pub fn read(dir: &Path) -> Result<Self, PrepError> {
        Self::read_with(dir, true, every_window)
    }

    /// The folder with only the windows `select` picks (ascending row numbers of
    /// windows.parquet, chosen from every window's metadata and the D_train subjects), and
    /// without fall_trials.parquet, which only streaming evaluation reads: what one FL client
    /// needs. Only the row groups holding the windows are decoded.
    pub fn read_selected(
        dir: &Path,
        select: impl FnOnce(&[WindowMeta], &BTreeSet<String>) -> Vec<usize>,
    ) -> Result<Self, PrepError> {
        Self::read_with(dir, false, select)
    }

    fn read_with(
        dir: &Path,
        with_fall_trials: bool,
        select: impl FnOnce(&[WindowMeta], &BTreeSet<String>) -> Vec<usize>,
    ) -> Result<Self, PrepError> {
        let [windows_p, scaler_p, manifest_p, trials_p] = Self::files(dir)?;
        let prep_manifest = folder::read_json(&manifest_p)?;
        // The effective chain that sisfall-prep recorded, which pipeline-run applies to a
        // live stream; older manifests only have the flags.
        let preprocessing = prep_manifest
            .pointer("/details/preprocessing")
            .or_else(|| prep_manifest.get("parameters"))
            .cloned()
            .unwrap_or(prep_manifest.clone());
        let (scaling, scaler) = folder::read_scaler(&scaler_p)?;
        let trials = folder::read_trials(&trials_p)?;
        let declared = declared_window(&prep_manifest);
        let windows = windows::read_selected(&windows_p, declared, |meta| {
            select(meta, &trials.d_train_subjects)
        })?;
        let fall_trials_p = dir.join("fall_trials.parquet");
        let fall_trials = match with_fall_trials && fall_trials_p.is_file() {
            true => Some(windows::read(&fall_trials_p, declared)?.set),
            false => None,
        };
        let split = prep_manifest
            .pointer("/details/split")
            .and_then(|v| v.as_str())
            .map(String::from);
        Ok(Self {
            split,
            set: windows.set,
            descriptions: windows.described,
            scaling,
            scaler,
            preprocessing,
            durations: trials.durations,
            impacts: trials.impacts,
            d_train_subjects: trials.d_train_subjects,
            fall_trials,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn declared_window_reads_parameters_or_the_top_level() {
        let m = serde_json::json!({"parameters": {"window": 40}});
        assert_eq!(declared_window(&m), Some(40));
        assert_eq!(
            declared_window(&serde_json::json!({"window_rows": 8})),
            Some(8)
        );
        assert_eq!(declared_window(&serde_json::json!({"rate": 20})), None);
    }

    #[test]
    fn missing_files_name_the_folder() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("windows.parquet"), b"").unwrap();
        let err = PrepFolder::read(dir.path()).unwrap_err().to_string();
        assert!(err.contains("scaler.json is missing (is "), "{err}");
    }

    #[test]
    fn time_major_interleaves_windows_per_step() {
        let set = WindowSet {
            window: 2,
            channels: 1,
            meta: Vec::new(),
            values: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        };
        assert_eq!(set.time_major(&[0, 2]), [1.0, 5.0, 2.0, 6.0]);
    }
}

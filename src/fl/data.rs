//! Windows of the sisfall-prep contract, as plain vectors.

use serde::Serialize;

/// The subject split of sisfall-prep: the cloud's labelled set L, and the users' data D split
/// into D_train (trains the autoencoder) and D_test (validation during training).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Labeled,
    DTrain,
    DTest,
}

impl Split {
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "labeled" => Some(Self::Labeled),
            "d_train" => Some(Self::DTrain),
            "d_test" => Some(Self::DTest),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Labeled => "labeled",
            Self::DTrain => "d_train",
            Self::DTest => "d_test",
        }
    }
}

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
        (0..self.len()).filter(|&i| keep(&self.meta[i])).collect()
    }
}

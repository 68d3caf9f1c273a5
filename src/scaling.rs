//! Min-max scaling to a feature range, with scikit-learn `MinMaxScaler` semantics. The paper
//! scales both the IMU channels (sisfall-prep, fl-sim's loader) and the RSSI features
//! (train-localizer) to [−1, 1]; all of them use this one scaler.

use serde::{Deserialize, Serialize};

/// A fitted `MinMaxScaler`: x' = x · scale + min, scale = (hi − lo) / (data_max − data_min),
/// min = lo − data_min · scale; a constant feature gets range 1 (scikit-learn's rule), so it
/// maps to `lo`. Values outside the fitted range leave the feature range (no clipping).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMaxScaler {
    pub feature_range: (f64, f64),
    pub data_min: Vec<f64>,
    pub data_max: Vec<f64>,
    pub scale: Vec<f64>,
    pub min: Vec<f64>,
    /// Samples (rows) the scaler was fitted on.
    pub n_samples_seen: u64,
}

impl MinMaxScaler {
    /// An unfitted scaler over `features` features (min +∞, max −∞).
    pub fn new(features: usize, feature_range: (f64, f64)) -> Self {
        Self {
            feature_range,
            data_min: vec![f64::INFINITY; features],
            data_max: vec![f64::NEG_INFINITY; features],
            scale: vec![1.0; features],
            min: vec![0.0; features],
            n_samples_seen: 0,
        }
    }

    /// Updates the running minima and maxima with one sample (like `partial_fit`).
    pub fn observe(&mut self, row: &[f64]) {
        for ((lo, hi), &v) in self.data_min.iter_mut().zip(&mut self.data_max).zip(row) {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
        self.n_samples_seen += 1;
    }

    /// Merges another partial fit (for parallel fitting; min/max is order-independent).
    pub fn merge(&mut self, other: &Self) {
        for i in 0..self.data_min.len() {
            self.data_min[i] = self.data_min[i].min(other.data_min[i]);
            self.data_max[i] = self.data_max[i].max(other.data_max[i]);
        }
        self.n_samples_seen += other.n_samples_seen;
    }

    /// Computes scale and offset from the observed range.
    pub fn finish(&mut self) {
        let (lo, hi) = self.feature_range;
        for i in 0..self.data_min.len() {
            let mut range = self.data_max[i] - self.data_min[i];
            if range == 0.0 || !range.is_finite() {
                range = 1.0;
            }
            self.scale[i] = (hi - lo) / range;
            self.min[i] = lo - self.data_min[i] * self.scale[i];
            if !self.data_min[i].is_finite() {
                self.min[i] = lo;
            }
        }
    }

    /// Fits on rows of samples.
    pub fn fit<'a>(
        rows: impl IntoIterator<Item = &'a [f64]>,
        features: usize,
        range: (f64, f64),
    ) -> Self {
        let mut s = Self::new(features, range);
        for r in rows {
            s.observe(r);
        }
        s.finish();
        s
    }

    /// A scaler from a known range (e.g. read back from sisfall-prep's `scaler.json`).
    pub fn from_range(data_min: Vec<f64>, data_max: Vec<f64>, feature_range: (f64, f64)) -> Self {
        let mut s = Self::new(data_min.len(), feature_range);
        s.data_min = data_min;
        s.data_max = data_max;
        s.finish();
        s
    }

    /// Fits on a row-major matrix of `features` columns.
    pub fn fit_flat(x: &[f64], features: usize, range: (f64, f64)) -> Self {
        Self::fit(x.chunks(features.max(1)), features, range)
    }

    /// Features whose fitted range is zero (they all map to the lower bound).
    pub fn constant_columns(&self) -> Vec<usize> {
        (0..self.data_min.len())
            .filter(|&j| self.data_max[j] - self.data_min[j] == 0.0)
            .collect()
    }

    /// Checks a scaler read from a file against the `features` it must scale: every array of
    /// that length, every number finite ([`Self::transform_value`] indexes them by feature).
    pub fn check(&self, features: usize) -> Result<(), String> {
        for (name, values) in [
            ("data_min", &self.data_min),
            ("data_max", &self.data_max),
            ("scale", &self.scale),
            ("min", &self.min),
        ] {
            if values.len() != features {
                return Err(format!(
                    "{name} has {} values for {features} features",
                    values.len()
                ));
            }
            if name != "data_min" && name != "data_max" && values.iter().any(|v| !v.is_finite()) {
                return Err(format!("{name} holds a number that is not finite"));
            }
        }
        Ok(())
    }

    #[inline]
    pub fn transform_value(&self, feature: usize, x: f64) -> f64 {
        x * self.scale[feature] + self.min[feature]
    }

    /// Scales a row-major matrix in place.
    pub fn transform_in_place(&self, x: &mut [f64]) {
        let p = self.scale.len().max(1);
        for row in x.chunks_mut(p) {
            for (j, v) in row.iter_mut().enumerate() {
                *v = self.transform_value(j, *v);
            }
        }
    }

    /// Scales channel-interleaved samples (time-major windows) into a new f32 buffer.
    pub fn transform_f32(&self, x: &[f32]) -> Vec<f32> {
        let p = self.scale.len().max(1);
        x.iter()
            .enumerate()
            .map(|(k, &v)| self.transform_value(k % p, f64::from(v)) as f32)
            .collect()
    }
}

/// Per-feature standardisation with scikit-learn's `StandardScaler` semantics: mean and
/// population standard deviation (ddof 0) fitted on rows; a constant feature gets scale 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StandardScaler {
    pub mean: Vec<f64>,
    pub scale: Vec<f64>,
}

impl StandardScaler {
    /// Fits on `x`, rows of `features` values.
    pub fn fit_f32(x: &[f32], features: usize) -> Self {
        let n = (x.len() / features.max(1)).max(1) as f64;
        let mut mean = vec![0f64; features];
        for row in x.chunks_exact(features) {
            mean.iter_mut()
                .zip(row)
                .for_each(|(m, &v)| *m += f64::from(v));
        }
        mean.iter_mut().for_each(|m| *m /= n);
        let mut var = vec![0f64; features];
        for row in x.chunks_exact(features) {
            for ((s, &v), m) in var.iter_mut().zip(row).zip(&mean) {
                *s += (f64::from(v) - m).powi(2);
            }
        }
        let scale = var
            .into_iter()
            .map(|s| match (s / n).sqrt() {
                sd if sd > f64::EPSILON => sd,
                _ => 1.0,
            })
            .collect();
        Self { mean, scale }
    }

    /// Checks a scaler read from a file against the `features` it must standardise.
    pub fn check(&self, features: usize) -> Result<(), String> {
        if self.mean.len() != features || self.scale.len() != features {
            return Err(format!(
                "mean and scale have {} and {} values for {features} features",
                self.mean.len(),
                self.scale.len()
            ));
        }
        if self.mean.iter().chain(&self.scale).any(|v| !v.is_finite()) || self.scale.contains(&0.0)
        {
            return Err("mean and scale must be finite, and scale non-zero".into());
        }
        Ok(())
    }

    pub fn transform_f32(&self, x: &[f32]) -> Vec<f32> {
        let f = self.mean.len();
        x.iter()
            .enumerate()
            .map(|(i, &v)| ((f64::from(v) - self.mean[i % f]) / self.scale[i % f]) as f32)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(v: &serde_json::Value) -> Vec<Vec<f64>> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    }

    #[test]
    fn matches_sklearn_minmax_fixture() {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/fixtures/minmax.json"
        );
        let fx: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        let train = rows(&fx["train"]);
        let s = MinMaxScaler::fit(train.iter().map(Vec::as_slice), 3, (-1.0, 1.0));
        for (data, key) in [
            (&train, "train_scaled"),
            (&rows(&fx["test"]), "test_scaled"),
        ] {
            let want = rows(&fx[key]);
            for (r, w) in data.iter().zip(&want) {
                for f in 0..3 {
                    let got = s.transform_value(f, r[f]);
                    assert!((got - w[f]).abs() <= 1e-9, "{key}: {got} vs {}", w[f]);
                }
            }
        }
        // Test data may leave [-1, 1]: the fixture's test set does.
        assert!(
            rows(&fx["test_scaled"])
                .iter()
                .flatten()
                .any(|v| v.abs() > 1.0)
        );
    }

    #[test]
    fn constant_feature_maps_to_lower_bound_and_merge_equals_fit() {
        let data = [vec![2.0, 1.0], vec![2.0, 3.0], vec![2.0, -1.0]];
        let s = MinMaxScaler::fit(data.iter().map(Vec::as_slice), 2, (-1.0, 1.0));
        assert_eq!(s.transform_value(0, 2.0), -1.0);
        assert_eq!(s.transform_value(1, 3.0), 1.0);
        let mut a = MinMaxScaler::fit(data[..1].iter().map(Vec::as_slice), 2, (-1.0, 1.0));
        let b = MinMaxScaler::fit(data[1..].iter().map(Vec::as_slice), 2, (-1.0, 1.0));
        a.merge(&b);
        a.finish();
        assert_eq!(a, s);
    }

    #[test]
    fn standard_scaler_matches_scikit_learn() {
        // StandardScaler().fit([[1, 2], [3, 2], [5, 2]]): mean_ [3, 2], scale_ [1.63299316, 1].
        let s = StandardScaler::fit_f32(&[1.0, 2.0, 3.0, 2.0, 5.0, 2.0], 2);
        assert_eq!(s.mean, [3.0, 2.0]);
        assert!((s.scale[0] - 1.632_993_161_855_452).abs() < 1e-12);
        assert_eq!(s.scale[1], 1.0);
        let t = s.transform_f32(&[5.0, 2.0]);
        assert!((t[0] - 1.224_744_9).abs() < 1e-6 && t[1] == 0.0);
    }
}

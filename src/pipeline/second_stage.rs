//! The multi-stage vision's second stage (paper §"Multi Stage Detection"): eval-vision's
//! [`SceneClassifier`] on a frame's scene features, fitted once at start-up on eval-vision's
//! training features, or loaded as eval-vision --multi-stage saved it, and then asked for
//! every frame the robot takes.

use std::path::{Path, PathBuf};

use crate::formats::features::{FeatureTable, FeaturesError};
use crate::vision::classify::{ClassifierKind, ClassifyError, SceneClassifier};
use crate::vision::features::FEATURE_NAMES;

/// Why the second stage could not be fitted or loaded; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum SecondStageError {
    #[error(transparent)]
    Features(#[from] FeaturesError),
    #[error("cannot train the second stage on {}: {source}", file.display())]
    Fit {
        file: PathBuf,
        source: ClassifyError,
    },
    #[error("cannot load the second stage: {0}")]
    Load(ClassifyError),
    #[error(
        "{}: the {kind} classifier was fitted on {found} features; the scene features are \
         {expected} ({names})",
        file.display(),
        kind = kind.as_str(),
        expected = FEATURE_NAMES.len(),
        names = FEATURE_NAMES.join(",")
    )]
    FeatureCount {
        file: PathBuf,
        kind: ClassifierKind,
        found: usize,
    },
}

/// Fits `kind` with `seed` on a features CSV (eval-vision's `features_TRAIN.csv`); returns the
/// classifier and the number of training rows.
pub fn fit_on_features(
    file: &Path,
    kind: ClassifierKind,
    seed: u64,
) -> Result<(SceneClassifier, usize), SecondStageError> {
    let table = FeatureTable::read(file)?;
    let classifier =
        SceneClassifier::fit(kind, &table.rows, &table.labels, seed).map_err(|source| {
            SecondStageError::Fit {
                file: file.to_path_buf(),
                source,
            }
        })?;
    Ok((classifier, table.len()))
}

/// Loads a `classifier_KIND.json` eval-vision --multi-stage saved, checking that it classifies
/// the scene features [`crate::vision::features::extract_features`] gives.
pub fn load_saved(file: &Path) -> Result<SceneClassifier, SecondStageError> {
    let classifier = SceneClassifier::load(file).map_err(SecondStageError::Load)?;
    if classifier.features() != FEATURE_NAMES.len() {
        return Err(SecondStageError::FeatureCount {
            file: file.to_path_buf(),
            kind: classifier.kind(),
            found: classifier.features(),
        });
    }
    Ok(classifier)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two noisy clusters of scene-feature rows (fallen rows have larger odd features).
    fn table(rows: usize) -> FeatureTable {
        let mut state = 7u64;
        let mut noise = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut t = FeatureTable::default();
        for i in 0..rows {
            let label = i % 2;
            t.images.push(format!("{i}.png"));
            t.labels.push(label);
            t.rows.push(
                (0..FEATURE_NAMES.len())
                    .map(|j| noise() + if j % 2 == 1 { label as f64 * 0.8 } else { 0.0 })
                    .collect(),
            );
        }
        t
    }

    #[test]
    fn a_saved_classifier_judges_as_one_fitted_on_the_features() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("features_train.csv");
        std::fs::write(&csv, table(30).to_csv()).unwrap();
        let probe = table(50).rows.split_off(30);
        for kind in ClassifierKind::ALL {
            let (fitted, rows) = fit_on_features(&csv, kind, 42).unwrap();
            assert_eq!((rows, fitted.kind()), (30, kind));
            let saved = dir
                .path()
                .join(format!("classifier_{}.json", kind.as_str()));
            fitted.save(&saved).unwrap();
            let loaded = load_saved(&saved).unwrap();
            for row in &probe {
                assert_eq!(loaded.score(row), fitted.score(row), "{kind:?}");
                assert_eq!(loaded.is_fallen(row), fitted.is_fallen(row));
            }
        }
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let mut one = table(10);
        one.labels.iter_mut().for_each(|l| *l = 1);
        let csv = dir.path().join("one.csv");
        std::fs::write(&csv, one.to_csv()).unwrap();
        let e = fit_on_features(&csv, ClassifierKind::RandomForest, 1).unwrap_err();
        assert!(matches!(e, SecondStageError::Fit { .. }), "{e}");
        assert!(e.to_string().contains("one.csv") && e.to_string().contains("both"));

        let narrow: Vec<Vec<f64>> = table(10).rows.iter().map(|r| r[..3].to_vec()).collect();
        let labels = table(10).labels;
        let c =
            SceneClassifier::fit(ClassifierKind::LogisticRegression, &narrow, &labels, 1).unwrap();
        let saved = dir.path().join("classifier_LogisticRegression.json");
        c.save(&saved).unwrap();
        let e = load_saved(&saved).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!(
                "{}: the LogisticRegression classifier was fitted on 3",
                saved.display()
            )),
            "{e}"
        );
        let e = load_saved(&dir.path().join("missing.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.json"), "{e}");
        let missing = fit_on_features(&dir.path().join("none.csv"), ClassifierKind::Svm, 1);
        assert!(missing.unwrap_err().to_string().contains("none.csv"));
    }
}

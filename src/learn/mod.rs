//! Learners shared by more than one domain: the CART tree and its ensembles are used by the
//! localizer (multi-output regression, paper Section "Localization results") and by the
//! multi-stage vision classifiers (random forest and gradient boosting on scene features,
//! paper §"Multi Stage Detection"), as scikit-learn's forests and boosting share `_tree`.

pub mod tree;

pub use tree::{Boosted, Forest, SortedFeatures, Tree, TreeParams};
pub mod exact;

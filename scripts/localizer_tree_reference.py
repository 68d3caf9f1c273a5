#!/usr/bin/env python3
"""Reference numbers for falltool's CART trees (src/localize/tree.rs) from scikit-learn.

Writes src/localize/testdata/sklearn_tree.json: a small random data set (3 features, 2
outputs), test points, and the predictions of scikit-learn's DecisionTreeRegressor
(squared error, best splitter) for several settings, including one fitted with bootstrap
sample weights (how RandomForestRegressor grows each tree) and single-output
GradientBoostingRegressor predictions.

Where two features separate a node's samples identically, scikit-learn keeps the one it
visits first in a random feature order, so predictions between training points can differ;
predictions at the training points cannot.

usage: python3 scripts/localizer_tree_reference.py   (scikit-learn 1.9)
"""
import json
import pathlib

import numpy as np
import sklearn
from sklearn.ensemble import GradientBoostingRegressor
from sklearn.tree import DecisionTreeRegressor

rng = np.random.default_rng(2021)
n, p = 120, 3
x = rng.uniform(-1, 1, size=(n, p)).round(3)
y = np.column_stack([np.sin(3 * x[:, 0]) + x[:, 1] ** 2, x[:, 0] * x[:, 2] - x[:, 1]])
y += rng.normal(0, 0.05, size=y.shape)
tx = rng.uniform(-1, 1, size=(50, p)).round(3)
counts = np.bincount(rng.integers(0, n, n), minlength=n)

cases = []
for name, kw, weights in [
    ("full", {}, None),
    ("depth4_leaf3", {"max_depth": 4, "min_samples_leaf": 3}, None),
    ("split10", {"min_samples_split": 10}, None),
    ("bootstrap_weights", {}, counts),
]:
    t = DecisionTreeRegressor(random_state=0, **kw).fit(x, y, sample_weight=weights)
    cases.append({
        "name": name,
        "max_depth": kw.get("max_depth"),
        "min_samples_leaf": kw.get("min_samples_leaf", 1),
        "min_samples_split": kw.get("min_samples_split", 2),
        "weights": None if weights is None else weights.tolist(),
        "node_count": int(t.tree_.node_count),
        "predict": t.predict(tx).tolist(),
        "predict_train": t.predict(x).tolist(),
    })
gb = GradientBoostingRegressor(random_state=0, n_estimators=50).fit(x, y[:, 0])
out = {
    "sklearn": sklearn.__version__,
    "p": p,
    "x": x.ravel().tolist(),
    "y": y.ravel().tolist(),
    "test_x": tx.ravel().tolist(),
    "trees": cases,
    "gradient_boosting": {"n_estimators": 50, "learning_rate": 0.1, "max_depth": 3,
                          "predict": gb.predict(tx).tolist(),
                          "predict_train": gb.predict(x).tolist()},
}
path = pathlib.Path(__file__).resolve().parent.parent / "src/localize/testdata/sklearn_tree.json"
path.write_text(json.dumps(out, indent=None) + "\n")
print(f"wrote {path}")

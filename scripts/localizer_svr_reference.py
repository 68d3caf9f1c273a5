#!/usr/bin/env python3
"""Reference numbers for falltool's ε-SVR solver (src/localize/svr.rs) from scikit-learn.

Writes src/localize/testdata/sklearn_svr.json: a small random data set (3 features in
[-1, 1], a target in metres), test points, and scikit-learn's SVR (RBF, C=1, epsilon=0.1,
gamma="scale", tol=1e-3: libsvm) gamma, number of support vectors, intercept and predictions.

usage: python3 scripts/localizer_svr_reference.py   (scikit-learn 1.9)
"""
import json
import pathlib

import numpy as np
import sklearn
from sklearn.svm import SVR

rng = np.random.default_rng(6)
n, p = 300, 3
x = rng.uniform(-1, 1, size=(n, p))
y = 4 + 2.5 * np.sin(2 * x[:, 0]) + 1.5 * x[:, 1] * x[:, 2] + rng.normal(0, 0.3, n)
tx = rng.uniform(-1, 1, size=(60, p))
m = SVR(kernel="rbf", C=1.0, epsilon=0.1, gamma="scale", tol=1e-3).fit(x, y)
out = {
    "sklearn": sklearn.__version__,
    "p": p,
    "x": x.ravel().tolist(),
    "y": y.tolist(),
    "test_x": tx.ravel().tolist(),
    "gamma": float(m._gamma),
    "n_support": int(m.support_.size),
    "intercept": float(m.intercept_[0]),
    "predict": m.predict(tx).tolist(),
}
path = pathlib.Path(__file__).resolve().parent.parent / "src/localize/testdata/sklearn_svr.json"
path.write_text(json.dumps(out) + "\n")
print(f"wrote {path}: {out['n_support']} support vectors, b = {out['intercept']:.6f}")

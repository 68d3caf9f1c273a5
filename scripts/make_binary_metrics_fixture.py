"""Writes cli-tests/fixtures/binary_metrics.json: scikit-learn's binary precision, recall and F1
with each class positive, and the weighted and macro averages, for fl::metrics' tests.

    python -m venv /var/tmp/venv-fixtures && /var/tmp/venv-fixtures/bin/pip install scikit-learn
    /var/tmp/venv-fixtures/bin/python scripts/make_binary_metrics_fixture.py
"""

import json
import pathlib

import numpy as np
import sklearn
from sklearn.metrics import accuracy_score, precision_recall_fscore_support


def case(y_true, y_pred):
    out = {"y_true": [int(v) for v in y_true], "y_pred": [int(v) for v in y_pred]}
    out["accuracy"] = accuracy_score(y_true, y_pred)
    for name, kw in [
        ("pos_label_0", {"average": "binary", "pos_label": 0}),
        ("pos_label_1", {"average": "binary", "pos_label": 1}),
        ("weighted", {"average": "weighted"}),
        ("macro", {"average": "macro"}),
    ]:
        p, r, f, _ = precision_recall_fscore_support(y_true, y_pred, zero_division=0, **kw)
        out[name] = {"precision": float(p), "recall": float(r), "f1": float(f)}
    return out


rng = np.random.RandomState(7)
# ~96 % ADL like SisFall's windows, a classifier that misses some falls and raises some alarms.
y_true = (rng.rand(400) < 0.04).astype(int)
flip = rng.rand(400)
y_pred = np.where(y_true == 1, (flip > 0.2).astype(int), (flip < 0.01).astype(int))
cases = [
    case(y_true, y_pred),
    # No fall predicted at all: fall-positive precision is 0 by zero_division.
    case([0, 0, 0, 1, 1, 0], [0, 0, 0, 0, 0, 0]),
    case([1, 1, 0, 0, 1, 0, 1], [1, 0, 0, 1, 1, 0, 1]),
]
doc = {"scikit_learn": sklearn.__version__, "cases": cases}
path = pathlib.Path(__file__).resolve().parent.parent / "cli-tests/fixtures/binary_metrics.json"
path.write_text(json.dumps(doc) + "\n")
print(f"wrote {path}")

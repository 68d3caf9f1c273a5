#!/usr/bin/env python3
"""Checks that falltool's windows.parquet equals the pandas/NumPy reference's (same subject
split via --splits-from) and that pandas+pyarrow read falltool's file unchanged.

Usage: compare.py FALLTOOL_OUT PYTHON_OUT
"""

import sys

import numpy as np
import pandas as pd

ours = pd.read_parquet(f"{sys.argv[1]}/windows.parquet")  # pyarrow engine
ref = pd.read_parquet(f"{sys.argv[2]}/windows.parquet")
print("falltool columns:", dict(ours.dtypes.astype(str)))
key = ["subject", "activity", "trial", "start_row"]
assert len(ours) == len(ref), (len(ours), len(ref))
a = ours.sort_values(key).reset_index(drop=True)
b = ref.sort_values(key).reset_index(drop=True)
for c in key + ["label", "split", "age_group"]:
    assert (a[c].astype(str) == b[c].astype(str)).all(), c
wa = np.stack(a["window"].to_numpy())
wb = np.stack(b["window"].to_numpy())
assert wa.shape == wb.shape and wa.shape[1] == 240, wa.shape
diff = np.abs(wa.astype(np.float64) - wb.astype(np.float64)).max()
print(f"{len(a)} windows identical in metadata; max |value difference| = {diff:.3g}")
assert diff <= 1e-5, diff

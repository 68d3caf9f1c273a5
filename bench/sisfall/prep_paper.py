#!/usr/bin/env python3
"""The `falltool sisfall-prep --preset paper` processing in pandas/NumPy, for the benchmark.

Reads every SisFall trial with pandas, converts ADXL345 + ITG3200 counts to g and deg/s,
resamples to 20 Hz by linear interpolation on a 50 ms grid (np.interp), smooths with
pandas ewm(span=5, adjust=False), cuts windows of 40 rows every 10, keeps the authors'
momentum windows of fall trials, splits subjects 30 % L / 85:15 D_train:D_test, fits
MinMaxScaler(-1, 1) semantics on L + D_train and writes windows.parquet (pyarrow, fixed-size
list column), scaler.json and trials.csv.

--splits-from MANIFEST takes the subject split from a falltool manifest.json, so that the two
outputs can be compared value by value (bench/sisfall/compare.py).

Usage: prep_paper.py SISFALL_ROOT OUT_DIR [--splits-from manifest.json] [--seed 42]
"""

import argparse
import json
import os
import re
import sys

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

NAME = re.compile(r"^([DF]\d\d)_(S[AE]\d\d)_(R\d\d)\.txt$")
WINDOW, STEP, RATE, THRESH = 40, 10, 20.0, 0.7


def read_trial(path):
    df = pd.read_csv(path, header=None, comment=";", skipinitialspace=True,
                     skip_blank_lines=True)
    df = df.dropna(how="all")
    if df.shape[1] != 9:
        raise ValueError(f"{path}: {df.shape[1]} columns")
    raw = df.to_numpy(dtype=np.float64)
    acc = raw[:, 0:3] * (2 * 16) / 2**13
    gyro = raw[:, 3:6] * (2 * 2000) / 2**16
    return np.hstack([acc, gyro])


def preprocess(x):
    n = len(x)
    t = np.arange(n) / 200.0
    # grid points k/20 s within the recording
    k = np.arange(int(np.floor((n - 1) * RATE / 200.0)) + 1)
    tn = k * 200.0 / RATE / 200.0
    xr = np.column_stack([np.interp(tn, t, x[:, c]) for c in range(6)])
    return pd.DataFrame(xr).ewm(span=5, adjust=False).mean().to_numpy()


def windows_of(xe):
    n = len(xe)
    if n < WINDOW:
        return np.empty((0, WINDOW, 6))
    v = np.lib.stride_tricks.sliding_window_view(xe, WINDOW, axis=0)  # (n-W+1, 6, W)
    return np.ascontiguousarray(v[::STEP].transpose(0, 2, 1))


def momentum_keep(w):
    if len(w) == 0:
        return np.array([], dtype=int)
    mg = np.abs(w[:, :, 3:6]).sum(axis=1).mean(axis=1)
    ma = np.abs(w[:, :, 0:3]).sum(axis=1).mean(axis=1)
    tg = mg.min() + THRESH * (mg.max() - mg.min())
    ta = ma.min() + THRESH * (ma.max() - ma.min())
    keep = np.where((mg > tg) & (ma > ta))[0]
    if len(keep) == 0:
        keep = np.where(mg > tg)[0]
    return keep


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("out")
    ap.add_argument("--splits-from")
    ap.add_argument("--seed", type=int, default=42)
    a = ap.parse_args()

    files = []
    for subj in sorted(os.listdir(a.root)):
        d = os.path.join(a.root, subj)
        if subj.startswith(".") or not os.path.isdir(d):
            continue
        for f in sorted(os.listdir(d)):
            m = NAME.match(f)
            if m:  # the folder names the subject (SA15/ holds D17_SE15_R0n.txt)
                files.append((os.path.join(d, f), m.group(1), subj, m.group(3)))

    subjects = sorted({f[2] for f in files})
    if a.splits_from:
        man = json.load(open(a.splits_from))
        split_of = {s: v["split"] for s, v in man["details"]["per_subject"].items()}
    else:
        rng = np.random.default_rng(a.seed)
        order = rng.permutation(len(subjects))
        n_l = round(0.3 * len(subjects))
        n_t = round(0.15 * (len(subjects) - n_l))
        split_of = {}
        for rank, i in enumerate(order):
            split_of[subjects[i]] = ("labeled" if rank < n_l else
                                     "d_test" if rank < n_l + n_t else "d_train")

    meta, wins, trials = [], [], []
    for path, act, subj, trial in files:
        x = read_trial(path)
        xe = preprocess(x)
        w = windows_of(xe)
        keep = momentum_keep(w) if act.startswith("F") else np.arange(len(w))
        label = 1 if act.startswith("F") else 0
        split = split_of[subj]
        for k in keep:
            meta.append((subj, "young" if subj[1] == "A" else "elderly", act, trial,
                         int(k * STEP), label, split))
        wins.append(w[keep])
        trials.append((subj, act, trial, split, len(x), len(xe), len(w), len(keep)))

    W = np.concatenate(wins)
    train = np.array([m[6] in ("labeled", "d_train") for m in meta])
    flat_train = W[train].reshape(-1, 6)
    dmin, dmax = flat_train.min(axis=0), flat_train.max(axis=0)
    rng_ = dmax - dmin
    rng_[rng_ == 0] = 1.0
    scale = 2.0 / rng_
    mn = -1.0 - dmin * scale
    Ws = (W * scale + mn).astype(np.float32)

    os.makedirs(a.out, exist_ok=True)
    cols = list(zip(*meta))
    values = pa.array(Ws.reshape(-1), type=pa.float32())
    table = pa.table({
        "subject": pa.array(cols[0]), "age_group": pa.array(cols[1]),
        "activity": pa.array(cols[2]), "trial": pa.array(cols[3]),
        "start_row": pa.array(cols[4], type=pa.uint32()),
        "label": pa.array(cols[5], type=pa.uint8()), "split": pa.array(cols[6]),
        "window": pa.FixedSizeListArray.from_arrays(values, WINDOW * 6),
    })
    pq.write_table(table, os.path.join(a.out, "windows.parquet"))
    json.dump({"data_min": dmin.tolist(), "data_max": dmax.tolist(),
               "scale": scale.tolist(), "min": mn.tolist()},
              open(os.path.join(a.out, "scaler.json"), "w"), indent=1)
    pd.DataFrame(trials, columns=["subject", "activity", "trial", "split", "raw_rows",
                                  "resampled_rows", "n_windows", "kept_windows"]
                 ).to_csv(os.path.join(a.out, "trials.csv"), index=False)
    print(f"{len(files)} trials, {len(meta)} windows", file=sys.stderr)


if __name__ == "__main__":
    main()

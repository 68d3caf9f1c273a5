#!/usr/bin/env python3
"""Replays the authors' SisFall loading with the pandas they pinned, to count what it yields.

Issue 26, finding 1: the authors' cleaning step (GitHub alireza9978/federated_fall_detection,
paper-era commit d08e05b, `src/fl-fall/fl_fall/dataset.py`, `clean_sis_fall`) builds a time
column in milliseconds from a 5 ms `date_range`, casts it to `int16`, writes the cleaned CSV,
and `read_datasets` reads it back, indexes by `to_datetime(unit="ms")`, upsamples to 1 ms with
linear interpolation (dropping duplicate stamps, keep first, if that raises) and takes the
50 ms grid; `load_data(window_size=40, window_step=10, two_class=True)` then applies
`ewm(span=5, adjust=False)` and cuts windows of 40 rows every 10.

This script does those steps itself (it is not their code) with pandas 2.0.3 and numpy 1.26, in
a venv outside the repository:

    python3 -m venv /var/tmp/venv-pandas203
    /var/tmp/venv-pandas203/bin/pip install pandas==2.0.3 numpy==1.26.4
    /var/tmp/venv-pandas203/bin/python bench/sisfall/authors_int16.py SISFALL_ROOT OUT.json \
        [--trials-csv TRIALS.csv] [--windows-json WINDOWS.json]

It prints and writes, per activity and in total, the windows of each trial with the `int16`
cast (what their code did) and with a cast that does not overflow (`int32`), and the windows of
D and L under the authors' user split. `--trials-csv` writes the per-trial counts (the fixture
falltool's `--preset authors-exact` is tested against); `--windows-json` the first and last
window (physical units, after the EWM) of a few long trials, for a value-by-value check.
"""

import argparse
import io
import json
import os
import re
import sys

import numpy as np
import pandas as pd

NAME = re.compile(r"^([DF]\d\d)_(S[AE]\d\d)_(R\d\d)\.txt$")
WINDOW, STEP = 40, 10
# The authors' L users (README, "The authors' protocol"): train_test_split(users, 0.4, 42),
# outputs swapped.
L_USERS = {"SA05", "SA07", "SA09", "SA10", "SA13", "SA14", "SA16", "SA17", "SA18", "SA20",
           "SE02", "SE04", "SE05", "SE08", "SE11", "SE14"}
# Trials whose windows are written out by --windows-json: long walking/jogging trials (wrapped)
# and a short fall (unwrapped).
VALUE_TRIALS = ["SA01/D01_SA01_R01.txt", "SE06/D03_SE06_R01.txt", "SA01/F01_SA01_R01.txt"]


def cleaned_csv(path, time_dtype):
    """The cleaning step: counts to physical units, a millisecond time column cast to
    `time_dtype`, written as the cleaned CSV (returned as text)."""
    df = pd.read_csv(path, header=None)
    df.columns = ["ax", "ay", "az", "gx", "gy", "gz", "bx", "by", "bz"]
    df["bz"] = df["bz"].apply(lambda v: int(str(v)[:-1]))  # the trailing ';'
    df[["ax", "ay", "az"]] = df[["ax", "ay", "az"]] * ((2 * 16) / (2 ** 13))
    df[["gx", "gy", "gz"]] = df[["gx", "gy", "gz"]] * ((2 * 2000) / (2 ** 16))
    stamps = pd.date_range(start="2017-01-01", periods=df.shape[0], freq="5ms")
    df["t"] = (stamps - stamps.min()).total_seconds() * 1000
    df = df.astype({"t": time_dtype})
    out = df[["t", "ax", "ay", "az", "gx", "gy", "gz"]]
    return out.to_csv(index=False)


def resampled(csv_text):
    """The reading step: a 1 ms upsample by linear interpolation, then the 50 ms grid."""
    df = pd.read_csv(io.StringIO(csv_text))
    df["t"] = pd.to_datetime(df["t"], unit="ms")
    df = df.set_index("t")
    try:
        fine = df.resample("ms").interpolate("linear")
    except ValueError:
        df = df[~df.index.duplicated(keep="first")]
        fine = df.resample("ms").interpolate("linear")
    return fine.resample("50ms").interpolate("linear")


def windows_of(df):
    smooth = df.dropna().ewm(span=5, adjust=False).mean()
    if smooth.shape[0] <= WINDOW:
        return np.zeros((0, WINDOW, 6))
    values = smooth.to_numpy()
    count = (values.shape[0] - WINDOW) // STEP + 1
    return np.stack([values[i * STEP:i * STEP + WINDOW] for i in range(count)])


def momentum_kept(windows):
    """The two-class momentum rule of `load_data`: both channel groups' momentum above
    min + 0.7 (max - min)."""
    if len(windows) == 0:
        return 0
    momentum = np.abs(windows).sum(axis=1)
    a = momentum[:, 3:].mean(axis=1)
    b = momentum[:, :3].mean(axis=1)
    keep = (a > a.min() + 7 * (a.max() - a.min()) / 10) & (b > b.min() + 7 * (b.max() - b.min()) / 10)
    return int(keep.sum())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("out")
    ap.add_argument("--trials-csv")
    ap.add_argument("--windows-json")
    args = ap.parse_args()
    rows = []
    values = {}
    for folder in sorted(os.listdir(args.root)):
        if not os.path.isdir(os.path.join(args.root, folder)):
            continue
        for name in sorted(os.listdir(os.path.join(args.root, folder))):
            m = NAME.match(name)
            if not m:
                continue
            path = os.path.join(args.root, folder, name)
            row = {"subject": folder, "activity": m.group(1), "trial": m.group(3)}
            for dtype in ("int16", "int32"):
                frame = resampled(cleaned_csv(path, dtype))
                w = windows_of(frame)
                row[f"rows_{dtype}"] = int(frame.shape[0])
                row[f"windows_{dtype}"] = int(len(w))
                row[f"kept_{dtype}"] = momentum_kept(w) if name.startswith("F") else int(len(w))
                key = f"{folder}/{name}"
                if dtype == "int16" and key in VALUE_TRIALS and len(w):
                    values[key] = {"rows": int(frame.shape[0]), "windows": int(len(w)),
                                   "first": w[0].tolist(), "last": w[-1].tolist()}
            rows.append(row)
            if len(rows) % 500 == 0:
                print(f"{len(rows)} trials", file=sys.stderr)
    table = pd.DataFrame(rows)
    summary = {
        "pandas": pd.__version__,
        "numpy": np.__version__,
        "trials": len(table),
        "wrapped_trials": int((table["windows_int16"] != table["windows_int32"]).sum()),
    }
    for dtype in ("int16", "int32"):
        users = table["subject"]
        summary[dtype] = {
            "windows": int(table[f"windows_{dtype}"].sum()),
            "kept_windows": int(table[f"kept_{dtype}"].sum()),
            "d_kept_windows": int(table.loc[~users.isin(L_USERS), f"kept_{dtype}"].sum()),
            "l_kept_windows": int(table.loc[users.isin(L_USERS), f"kept_{dtype}"].sum()),
        }
    by_activity = table.groupby("activity").agg(
        trials=("trial", "size"), windows_int16=("windows_int16", "sum"),
        windows_int32=("windows_int32", "sum"))
    summary["wrapped_by_activity"] = {
        a: {k: int(v) for k, v in r.items()}
        for a, r in by_activity.iterrows() if r["windows_int16"] != r["windows_int32"]
    }
    text = json.dumps(summary, indent=1, sort_keys=True)
    print(text)
    with open(args.out, "w") as f:
        f.write(text + "\n")
    if args.trials_csv:
        table.to_csv(args.trials_csv, index=False)
    if args.windows_json:
        with open(args.windows_json, "w") as f:
            json.dump(values, f)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""scikit-learn reference for `falltool train-localizer` (parity and speed).

Reads the fingerprint and the exact split falltool used (OUT/split.csv), applies the same
preprocessing (missing -> -100 dBm, optional new features, MinMaxScaler(-1, 1) fitted on the
training part) and trains the same six models with scikit-learn defaults on the same split,
printing MDE and fit+predict wall time per model and protocol as JSON lines.

usage: sklearn_parity.py FINGERPRINT.csv SPLIT.csv [--x x] [--y y] [--rssi-prefix rssi_]
       [--features raw|with-new-features] [--protocol holdout|leave-one-session-out]
       [--models all|svr,random-forest,...] [--n-jobs N]
"""
import argparse
import json
import time

import numpy as np
import pandas as pd
from sklearn.ensemble import GradientBoostingRegressor, RandomForestRegressor
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from sklearn.multioutput import MultiOutputRegressor
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import MinMaxScaler
from sklearn.svm import SVR
from sklearn.tree import DecisionTreeRegressor


def features(rssi: np.ndarray, new: bool, missing: float = -100.0) -> np.ndarray:
    filled = np.where(np.isnan(rssi), missing, rssi)
    if not new:
        return filled
    heard = ~np.isnan(rssi)
    count = heard.sum(axis=1)
    with np.errstate(invalid="ignore"):
        mean = np.where(count > 0, np.nanmean(np.where(heard, rssi, np.nan), axis=1), missing)
        std = np.where(count > 0, np.nanstd(np.where(heard, rssi, np.nan), axis=1), 0.0)
    return np.column_stack([filled, mean, std, count])


def models(seed: int, n_jobs: int):
    return {
        "svr": lambda: MultiOutputRegressor(SVR(kernel="rbf", C=1.0, epsilon=0.1, gamma="scale")),
        "random-forest": lambda: RandomForestRegressor(n_estimators=100, random_state=seed, n_jobs=n_jobs),
        "decision-tree": lambda: DecisionTreeRegressor(random_state=seed),
        "mlp": lambda: MLPRegressor(hidden_layer_sizes=(100,), random_state=seed, max_iter=200),
        "gradient-boosting": lambda: MultiOutputRegressor(GradientBoostingRegressor(random_state=seed)),
        "gaussian-process": lambda: GaussianProcessRegressor(
            kernel=ConstantKernel(1.0) * RBF(1.0) + WhiteKernel(1.0), normalize_y=True, random_state=seed
        ),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fingerprint")
    ap.add_argument("split")
    ap.add_argument("--x", default="x")
    ap.add_argument("--y", default="y")
    ap.add_argument("--rssi-prefix", default="rssi_")
    ap.add_argument("--features", default="with-new-features")
    ap.add_argument("--protocol", default="holdout")
    ap.add_argument("--models", default="all")
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--n-jobs", type=int, default=1, help="threads of the random forest")
    a = ap.parse_args()
    df = pd.read_csv(a.fingerprint)
    split = pd.read_csv(a.split, keep_default_na=False)
    rssi_cols = [c for c in df.columns if c.startswith(a.rssi_prefix)]
    x = features(df[rssi_cols].to_numpy(float), a.features == "with-new-features")
    y = df[[a.x, a.y]].to_numpy(float)
    if a.protocol == "holdout":
        test = split["holdout"].to_numpy() == "test"
        folds = [(~test, test)]
    else:
        sess = split["session"].astype(str).to_numpy()
        folds = [(sess != s, sess == s) for s in sorted(set(sess))]
    chosen = models(a.seed, a.n_jobs)
    names = list(chosen) if a.models == "all" else a.models.split(",")
    for name in names:
        errs = []
        t0 = time.perf_counter()
        for tr, te in folds:
            scaler = MinMaxScaler((-1, 1)).fit(x[tr])
            m = chosen[name]().fit(scaler.transform(x[tr]), y[tr])
            p = m.predict(scaler.transform(x[te]))
            errs.append(np.sqrt(((p - y[te]) ** 2).sum(axis=1)))
        secs = time.perf_counter() - t0
        e = np.concatenate(errs)
        print(json.dumps({"model": name, "features": a.features, "protocol": a.protocol,
                          "mde": float(e.mean()), "fit_predict_seconds": secs, "folds": len(folds),
                          "n_jobs": a.n_jobs if name == "random-forest" else 1}), flush=True)


if __name__ == "__main__":
    main()

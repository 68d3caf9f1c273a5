"""Write a synthetic sisfall-prep folder (the contract format) for the fl-sim benchmark.

Usage: make_data.py OUT_DIR [D_TRAIN_ADL_WINDOWS]
Smooth random-phase sinusoids in [0, 1]; only the shapes and counts matter for throughput.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

WINDOW, CH = 40, 6


def main():
    out = Path(sys.argv[1])
    n_train = int(sys.argv[2]) if len(sys.argv) > 2 else 8192
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    # 8 D_train clients share the ADL windows; L and D_test are small (not timed).
    plan = [(f"SA{k:02d}", "young", "d_train", n_train // 8, 0) for k in range(1, 9)]
    plan += [("SE01", "elderly", "labeled", 256, 0), ("SE01", "elderly", "labeled", 256, 1)]
    plan += [("SE02", "elderly", "d_test", 128, 0), ("SE02", "elderly", "d_test", 64, 1)]
    cols = {k: [] for k in ["subject", "age_group", "activity", "description", "trial", "start_row", "label", "split"]}
    windows = []
    trials = ["subject,age_group,activity,trial,split,raw_rows,resampled_rows,duration_s,n_windows,kept_windows"]
    for subject, age, split, n, label in plan:
        act = "F01" if label else "D01"
        t = np.arange(WINDOW)[None, :, None]
        phase = rng.uniform(0, 6.3, size=(n, 1, CH))
        freq = rng.uniform(0.05, 0.4, size=(n, 1, CH))
        w = 0.5 + 0.3 * np.sin(freq * t + phase)
        if label:
            w[:, 18:22, :] += 0.2
        windows.append(np.clip(w, 0, 1).astype(np.float32).reshape(n, -1))
        for i in range(n):
            cols["subject"].append(subject)
            cols["age_group"].append(age)
            cols["activity"].append(act)
            cols["description"].append("synthetic")
            cols["trial"].append("R01")
            cols["start_row"].append(10 * i)
            cols["label"].append(label)
            cols["split"].append(split)
        rows = 10 * n + 30
        trials.append(f"{subject},{age},{act},R01,{split},{rows * 10},{rows},{rows / 20},{n},{n}")
    flat = np.concatenate(windows).reshape(-1)
    table = pa.table(
        {
            **{k: pa.array(v, pa.string()) for k, v in cols.items() if k not in ("start_row", "label")},
            "start_row": pa.array(cols["start_row"], pa.uint32()),
            "label": pa.array(cols["label"], pa.uint8()),
            "window": pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.float32()), WINDOW * CH),
        }
    )
    pq.write_table(table, out / "windows.parquet")
    (out / "trials.csv").write_text("\n".join(trials) + "\n")
    (out / "scaler.json").write_text(json.dumps({"data_min": [0] * 6, "data_max": [1] * 6, "feature_range": [0, 1]}))
    (out / "manifest.json").write_text(json.dumps({"parameters": {"window": WINDOW, "step": 10, "rate_hz": 20}}))


if __name__ == "__main__":
    main()

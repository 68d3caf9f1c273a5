#!/usr/bin/env python3
"""Reference block means for `falltool heatmap` on the calib2021 fingerprint table over the
committed calib2021 map, computed with pandas (groupby mean of dBm per 8x8-pixel block).

World -> pixel with nav2 map_server semantics (yaw 0): col = floor((x - ox) / res),
row = H - 1 - floor((y - oy) / res); block = (col // B, row // B), blocks aligned with the
image's top-left pixel.

Usage: python3 scripts/heatmap_reference.py > cli-tests/fixtures/heatmap/calib2021_blocks.json
"""

import json
import math
import os
import sys

import numpy as np
import pandas as pd
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, ".."))
TABLE = os.path.join(REPO, "..", "shared", "data", "rssi", "calib2021", "calibration",
                     "calibration_df.csv")
MAP = os.path.join(REPO, "sample-data", "calib2021-map", "map.yaml")
BLOCK = 8


def pgm_size(path):
    with open(path, "rb") as f:
        tokens = []
        for line in f:
            if line.startswith(b"#"):
                continue
            tokens += line.split()
            if len(tokens) >= 4:
                break
    return int(tokens[1]), int(tokens[2])


def main():
    with open(MAP) as f:
        meta = yaml.safe_load(f)
    w, h = pgm_size(os.path.join(os.path.dirname(MAP), meta["image"]))
    res = float(meta["resolution"])
    ox, oy, _ = (float(v) for v in meta["origin"])
    df = pd.read_csv(TABLE)
    col = np.floor((df["x"] - ox) / res).astype(int)
    row = h - 1 - np.floor((df["y"] - oy) / res).astype(int)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    anchors = {}
    for a in [c for c in df.columns if c.startswith("rssi_")]:
        ok = df[a].notna()
        sel = ok & inside
        g = pd.DataFrame({"bc": col[sel] // BLOCK, "br": row[sel] // BLOCK, "v": df[a][sel]})
        agg = g.groupby(["br", "bc"])["v"].agg(["count", "mean"]).reset_index()
        top = agg.sort_values(["count", "br", "bc"], ascending=[False, True, True]).head(15)
        anchors[a] = {
            "samples_used": int(sel.sum()),
            "samples_missing": int((~ok).sum()),
            "samples_outside": int((ok & ~inside).sum()),
            "blocks": int(len(agg)),
            "min_block_dbm": float(agg["mean"].min()),
            "max_block_dbm": float(agg["mean"].max()),
            "largest_blocks": [
                {"block_col": int(r.bc), "block_row": int(r.br), "samples": int(r["count"]),
                 "mean_dbm": float(r["mean"])}
                for _, r in top.iterrows()
            ],
        }
    json.dump({"generated_by": "scripts/heatmap_reference.py", "block": BLOCK,
               "map": {"width": w, "height": h, "resolution": res, "origin": [ox, oy]},
               "positions_outside_map": int((~inside).sum()), "anchors": anchors},
              sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()

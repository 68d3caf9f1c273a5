#!/usr/bin/env python3
"""Build a nav2 map (PGM + YAML) for the calib2021 flat by registering the authors' wall
layout (layout.csv, metres, the frame of anchors.csv and calibration_df.csv) against the
occupied cells of the SLAM grid (derived/gridmap_500x500.pgm, resolution not stated).

The grid's orientation relative to the layout is unknown, so all 8 (4 quarter turns, with
and without a mirror) are tried. For each, resolution r and origin (ox, oy) are fitted by
minimising the mean distance (truncated at 0.30 m) from points sampled along the layout's walls
to the nearest occupied cell (nav2 trinary: grey < 89): a coarse search over r = 0.036..0.050
and whole-pixel shifts, then Nelder-Mead on points every 1 cm. The best orientation is written
out so that the map frame is the layout frame with yaw = 0 (nav2's costmaps ignore the yaw).
A fit with a free residual rotation is reported too, to show whether one is needed.

Usage: python3 scripts/calib2021_register_map.py ../shared/data/rssi/calib2021 sample-data/calib2021-map
Writes OUT/map.pgm, OUT/map.yaml and OUT/registration.json (the fit and its quality).
"""

import json
import os
import sys

import numpy as np
from scipy import ndimage, optimize

TRUNC = 0.30


def read_pgm(path):
    data = open(path, "rb").read()
    # Header: P5, width, height, maxval (no comments in this file), one whitespace byte.
    parts = data.split(maxsplit=4)
    assert parts[0] == b"P5", path
    w, h, maxval = int(parts[1]), int(parts[2]), int(parts[3])
    assert maxval == 255
    raster = data[len(data) - w * h:]
    return np.frombuffer(raster, dtype=np.uint8).reshape(h, w)


def wall_points(layout, step=0.01):
    pts = []
    for (x0, y0), (x1, y1) in zip(layout[:-1], layout[1:]):
        n = max(1, int(np.ceil(np.hypot(x1 - x0, y1 - y0) / step)))
        t = np.linspace(0.0, 1.0, n, endpoint=False)
        pts.append(np.stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)], axis=1))
    pts.append(layout[-1:])
    return np.concatenate(pts)


ORIENTATIONS = [(k, flip) for flip in (False, True) for k in range(4)]


def orient(img, k, flip):
    """The image turned k quarter turns clockwise, after a left-right mirror if flip."""
    a = img[:, ::-1] if flip else img
    return np.rot90(a, k=-k).copy()


def main():
    src, out = sys.argv[1], sys.argv[2]
    raw = read_pgm(os.path.join(src, "derived", "gridmap_500x500.pgm"))
    layout = np.loadtxt(os.path.join(src, "layout.csv"), delimiter=",", skiprows=1)
    walls = wall_points(layout)
    coarse_walls = wall_points(layout, step=0.05)

    # 1. Coarse search over the 8 orientations, resolutions 0.036..0.050 and whole-pixel
    #    shifts that keep the layout inside the known part of the grid.
    best = None
    for k, flip in ORIENTATIONS:
        img = orient(raw, k, flip)
        h, w = img.shape
        dist = ndimage.distance_transform_edt(~(img < 89))
        known = np.argwhere(img != 127)
        (r_lo, c_lo), (r_hi, c_hi) = known.min(axis=0), known.max(axis=0)
        for res in np.arange(0.036, 0.0505, 0.001):
            pc = coarse_walls[:, 0] / res
            pr = h - coarse_walls[:, 1] / res
            txs = np.arange(c_lo - 30 - pc.min(), c_hi + 30 - pc.max() + 1).astype(int)
            tys = np.arange(r_lo - 30 - pr.min(), r_hi + 30 - pr.max() + 1).astype(int)
            if len(txs) == 0 or len(tys) == 0:
                continue
            for tx in txs:
                cols = np.clip(np.floor(pc + tx).astype(int), 0, w - 1)
                rows = np.clip(np.floor(pr[None, :] + tys[:, None]).astype(int), 0, h - 1)
                costs = np.minimum(dist[rows, cols[None, :]] * res, TRUNC).mean(axis=1)
                i = int(np.argmin(costs))
                if best is None or costs[i] < best[0]:
                    # col = x/res + tx  ->  ox = -tx*res;  row = h - y/res + ty  ->  oy = ty*res
                    best = (float(costs[i]), k, flip, res, -tx * res, tys[i] * res)
    _, k, flip, res_c, ox_c, oy_c = best
    img = orient(raw, k, flip)
    h, w = img.shape
    dist_cells = ndimage.distance_transform_edt(~(img < 89))

    def to_pixel(params, pts):
        res, ox, oy, theta = params
        c, s = np.cos(theta), np.sin(theta)
        dx, dy = pts[:, 0] - ox, pts[:, 1] - oy
        u, v = c * dx + s * dy, -s * dx + c * dy
        return u / res, h - v / res  # fractional column and image row (0 = top edge)

    def distances(params, pts):
        col, row = to_pixel(params, pts)
        return ndimage.map_coordinates(dist_cells, [row - 0.5, col - 0.5], order=1,
                                       cval=1e3) * params[0]

    def cost(params):
        if params[0] <= 0:
            return 1e9
        return float(np.mean(np.minimum(distances(params, walls), TRUNC)))

    # 2. Refine resolution and origin (yaw 0), then see what a free rotation would add.
    opts = {"xatol": 1e-7, "fatol": 1e-8, "maxiter": 4000}
    fit0 = optimize.minimize(lambda q: cost((q[0], q[1], q[2], 0.0)),
                             (res_c, ox_c, oy_c), method="Nelder-Mead", options=opts)
    res0, ox0, oy0 = fit0.x
    fit = optimize.minimize(cost, (res0, ox0, oy0, 0.0), method="Nelder-Mead", options=opts)
    res, ox, oy, theta = fit.x

    d = distances((res0, ox0, oy0, 0.0), walls)
    quality = {
        "wall_points": int(len(walls)),
        "mean_distance_m_truncated": float(np.mean(np.minimum(d, TRUNC))),
        "median_distance_m": float(np.median(d)),
        "p90_distance_m": float(np.percentile(d, 90)),
        "within_1_cell": float(np.mean(d <= res0)),
        "within_2_cells": float(np.mean(d <= 2 * res0)),
    }
    # How many calibration positions fall on free / unknown / occupied cells.
    import csv
    with open(os.path.join(src, "calibration", "calibration_df.csv")) as f:
        rows = list(csv.DictReader(f))
    pos = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    pc = np.floor((pos[:, 0] - ox0) / res0).astype(int)
    pr = h - 1 - np.floor((pos[:, 1] - oy0) / res0).astype(int)
    vals = img[pr, pc]
    on_cells = {
        "free": int(np.sum(vals > 205)),
        "occupied": int(np.sum(vals < 89)),
        "unknown_or_between": int(np.sum((vals >= 89) & (vals <= 205))),
    }

    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "map.pgm"), "wb") as f:
        f.write(f"P5\n# calib2021 SLAM grid (Kolakowski 2021, CC BY 4.0), mirrored {flip}, "
                f"{k} quarter turns clockwise, by falltool scripts/calib2021_register_map.py\n"
                .encode())
        f.write(f"{w} {h}\n255\n".encode())
        f.write(img.tobytes())
    with open(os.path.join(out, "map.yaml"), "w") as f:
        f.write("# calib2021 flat (Kolakowski 2021, CC BY 4.0): SLAM grid registered against\n"
                "# layout.csv by scripts/calib2021_register_map.py (see registration.json).\n")
        f.write("image: map.pgm\nmode: trinary\n")
        f.write(f"resolution: {res0:.6f}\n")
        f.write(f"origin: [{ox0:.4f}, {oy0:.4f}, 0.0]\n")
        f.write("negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    report = {
        "generated_by": "scripts/calib2021_register_map.py",
        "source": "derived/gridmap_500x500.pgm",
        "orientation": {"quarter_turns_clockwise": int(k), "mirrored_left_right": bool(flip)},
        "coarse": {"cost": best[0], "resolution": float(res_c)},
        "fit_yaw_zero": {"resolution": res0, "origin_x": ox0, "origin_y": oy0,
                         "cost": float(fit0.fun)},
        "fit_with_rotation": {"resolution": res, "origin_x": ox, "origin_y": oy,
                              "theta_deg": float(np.degrees(theta)), "cost": float(fit.fun)},
        "quality_yaw_zero": quality,
        "calibration_positions_on": on_cells,
    }
    with open(os.path.join(out, "registration.json"), "w") as f:
        json.dump(report, f, indent=1)
        f.write("\n")
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()

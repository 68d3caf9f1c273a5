#!/usr/bin/env python3
"""Build a nav2 map (PGM + YAML) for the calib2021 flat by registering the authors' wall
layout (layout.csv, metres, the frame of anchors.csv and calibration_df.csv) against the
occupied cells of the SLAM grid (derived/gridmap_500x500.pgm, resolution not stated).

The grid's walls run along x -> up, y -> left (a quarter turn from the layout), so the image
is first turned a quarter turn clockwise (then x -> right, y -> up, as nav2 expects with
yaw = 0). Then resolution r, origin (ox, oy) and a residual rotation theta are fitted by
minimising the mean distance (truncated at 0.30 m) from points sampled every 1 cm along the
layout's walls to the nearest occupied cell (nav2 trinary: grey < 89), coarse grid search
then Nelder-Mead. A non-zero theta cannot be put in the map without resampling (nav2's
costmaps ignore the origin's yaw), so it is reported and, if small, left out.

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


def main():
    src, out = sys.argv[1], sys.argv[2]
    img = read_pgm(os.path.join(src, "derived", "gridmap_500x500.pgm"))
    img = np.rot90(img, k=-1).copy()  # quarter turn clockwise
    h, w = img.shape
    occupied = img < 89
    # Distance (in cells) from every cell to the nearest occupied cell.
    dist_cells = ndimage.distance_transform_edt(~occupied)
    layout = np.loadtxt(os.path.join(src, "layout.csv"), delimiter=",", skiprows=1)
    walls = wall_points(layout)

    def to_pixel(params, pts):
        res, ox, oy, theta = params
        c, s = np.cos(theta), np.sin(theta)
        dx, dy = pts[:, 0] - ox, pts[:, 1] - oy
        u, v = c * dx + s * dy, -s * dx + c * dy
        col = u / res
        row = h - v / res  # fractional image row (row 0 at the top edge)
        return col, row

    def cost(params):
        res = params[0]
        if res <= 0:
            return 1e9
        col, row = to_pixel(params, walls)
        d = ndimage.map_coordinates(dist_cells, [row - 0.5, col - 0.5], order=1, cval=1e3)
        return float(np.mean(np.minimum(d * res, TRUNC)))

    # Coarse search: resolution 0.030..0.055, origin so that the layout lands in the known area.
    known = np.argwhere(img != 127)
    r_lo, c_lo = known.min(axis=0)
    r_hi, c_hi = known.max(axis=0)
    best = None
    for res in np.arange(0.030, 0.0555, 0.0025):
        for ox in np.arange(-(c_hi + 20) * res, -(c_lo - 60) * res, 0.1):
            for oy in np.arange(-(h - r_lo + 20) * res, -(h - r_hi - 60) * res, 0.1):
                p = (res, ox, oy, 0.0)
                c = cost(p)
                if best is None or c < best[0]:
                    best = (c, p)
    fit = optimize.minimize(cost, best[1], method="Nelder-Mead",
                            options={"xatol": 1e-6, "fatol": 1e-7, "maxiter": 4000})
    res, ox, oy, theta = fit.x
    fit0 = optimize.minimize(lambda q: cost((q[0], q[1], q[2], 0.0)), fit.x[:3],
                             method="Nelder-Mead",
                             options={"xatol": 1e-6, "fatol": 1e-7, "maxiter": 4000})
    res0, ox0, oy0 = fit0.x

    col, row = to_pixel((res0, ox0, oy0, 0.0), walls)
    d = ndimage.map_coordinates(dist_cells, [row - 0.5, col - 0.5], order=1, cval=1e3) * res0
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
        f.write(b"P5\n# calib2021 SLAM grid (Kolakowski 2021, CC BY 4.0), turned a quarter "
                b"turn clockwise by falltool scripts/calib2021_register_map.py\n")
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
        "source": "derived/gridmap_500x500.pgm turned a quarter turn clockwise",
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

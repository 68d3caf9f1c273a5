#!/usr/bin/env python3
"""Reference numbers for falltool's `map` module: nav2 map_server's map_io rules,
reimplemented with numpy + Pillow + PyYAML, run on the real maps in ../shared/data/maps.

nav2's rules (nav2_map_server/src/map_io.cpp, loadMapYaml + loadMapFromFile):
  image relative to the YAML's folder unless it starts with '/'; channels = R, G, B as 16-bit
  quanta (+ alpha in trinary mode when the image has alpha); shade = mean / 65535;
  occ = shade if negate else 1 - shade;
  trinary: 100 if occupied_thresh < occ, 0 if occ < free_thresh, else -1;
  scale: -1 unless alpha is opaque, then as trinary but in-between values
         rint((occ - free) / (occ_th - free) * 100);
  raw: v = round(shade * 255) (half away from zero), v if 0 <= v <= 100 else -1;
  data[width * (height - y - 1) + x] = value (grid row 0 = bottom image row).
World -> pixel: (u, v) = R(-yaw) (x - ox, y - oy); col = floor(u / res),
row = H - 1 - floor(v / res).

Also records nav2's own expected grid for test/testmap (test_constants.cpp,
g_valid_image_content), which nav2's unit tests compare loadMapFromFile against.

Usage: python3 scripts/nav2_map_io_reference.py > src/map/testdata/nav2_reference.json
"""

import hashlib
import json
import os
import sys

import numpy as np
import yaml
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
MAPS = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "maps"))

YAMLS = [
    "nav2/nav2_bringup/maps/depot.yaml",
    "nav2/nav2_bringup/maps/tb3_sandbox.yaml",
    "nav2/nav2_bringup/maps/warehouse.yaml",
    "nav2/nav2_costmap_2d/test/map/TenByTen.yaml",
    "nav2/nav2_map_server/test/testmap.yaml",
    "nav2/nav2_system_tests/maps/map_circular.yaml",
    "turtlebot3/turtlebot3_navigation2/map/map.yaml",
    "turtlebot3/maps/map_office.yaml",
    "turtlebot3/maps/map_office_raw.yaml",
]

# Other modes and negate on real images (no YAML ships them).
VARIANTS = [
    ("nav2/nav2_bringup/maps/tb3_sandbox.pgm", "scale", False),
    ("nav2/nav2_bringup/maps/tb3_sandbox.pgm", "raw", False),
    ("nav2/nav2_bringup/maps/warehouse.pgm", "trinary", True),
    ("nav2/nav2_bringup/maps/warehouse.pgm", "scale", True),
    ("turtlebot3/maps/map_office.pgm", "scale", False),
    ("nav2/nav2_map_server/test/testmap.png", "scale", False),
    ("nav2/nav2_map_server/test/testmap.png", "raw", False),
    ("nav2/nav2_map_server/test/testmap.pgm", "trinary", False),
]

NAV2_TESTMAP = [
    0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    100, 100, 100, 100, 0, 0, 100, 100, 100, 0,
    100, 100, 100, 100, 0, 0, 100, 100, 100, 0,
    100, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    100, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 100, 100, 0, 0,
    100, 0, 0, 0, 0, 0, 0, 0, 0, 0,
]


def quanta(path):
    """RGBA 16-bit quanta (float64) and whether the image has alpha."""
    im = Image.open(path)
    has_alpha = im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info
    if im.mode in ("I;16", "I;16B", "I"):
        g = np.asarray(im, dtype=np.float64)
        rgba = np.stack([g, g, g, np.full_like(g, 65535.0)], axis=-1)
    else:
        a = np.asarray(im.convert("RGBA"), dtype=np.float64) * 257.0
        rgba = a
    return rgba, has_alpha


def occupancy(rgba, has_alpha, mode, negate, free_t, occ_t):
    r, g, b, a = (rgba[..., i] for i in range(4))
    if mode == "trinary" and has_alpha:
        shade = (r + g + b + a) / 4.0 / 65535.0
    else:
        shade = (r + g + b) / 3.0 / 65535.0
    occ = shade if negate else 1.0 - shade
    out = np.full(shade.shape, -1, dtype=np.int16)
    if mode == "trinary":
        out[occ < free_t] = 0
        out[occ_t < occ] = 100
    elif mode == "scale":
        mid = np.rint((occ - free_t) / (occ_t - free_t) * 100.0)
        out = mid.astype(np.int16)
        out[occ < free_t] = 0
        out[occ_t < occ] = 100
        out[a != 65535.0] = -1
    elif mode == "raw":
        v = np.floor(shade * 255.0 + 0.5)
        out = np.where((v >= 0) & (v <= 100), v, -1).astype(np.int16)
    # Grid row 0 is the bottom image row.
    return out[::-1, :].astype(np.int8)


def summary(grid):
    flat = grid.reshape(-1)
    return {
        "width": int(grid.shape[1]),
        "height": int(grid.shape[0]),
        "free": int(np.sum(flat == 0)),
        "occupied": int(np.sum(flat == 100)),
        "unknown": int(np.sum(flat == -1)),
        "intermediate": int(np.sum((flat > 0) & (flat < 100))),
        "sha256": hashlib.sha256(flat.tobytes()).hexdigest(),
    }


def probes(grid, res, origin, rng, n=24):
    h, w = grid.shape
    ox, oy, yaw = origin
    out = []
    for _ in range(n):
        u = rng.uniform(-0.1, 1.1) * w * res
        v = rng.uniform(-0.1, 1.1) * h * res
        c, s = np.cos(yaw), np.sin(yaw)
        x, y = ox + c * u - s * v, oy + s * u + c * v
        # Back into the grid frame exactly as the Rust code will see the point.
        dx, dy = x - ox, y - oy
        if yaw != 0.0:
            uu, vv = c * dx + s * dy, -s * dx + c * dy
        else:
            uu, vv = dx, dy
        col = int(np.floor(uu / res))
        cell_row = int(np.floor(vv / res))
        row = h - 1 - cell_row
        inside = 0 <= col < w and 0 <= row < h
        value = int(grid[cell_row, col]) if inside else None
        out.append({"x": x, "y": y, "col": col, "row": row, "inside": inside, "value": value})
    return out


def resolve(yaml_path, image):
    if image.startswith("/"):
        if os.path.exists(image):
            return image
        # falltool's documented fallback: the same file name beside the YAML.
        return os.path.join(os.path.dirname(yaml_path), os.path.basename(image))
    return os.path.join(os.path.dirname(yaml_path), image)


def main():
    rng = np.random.default_rng(20260101)
    maps = []
    for rel in YAMLS:
        path = os.path.join(MAPS, rel)
        with open(path) as f:
            doc = yaml.safe_load(f)
        mode = str(doc.get("mode", "trinary")).lower()
        negate = bool(int(doc["negate"]))
        img = resolve(path, doc["image"])
        rgba, has_alpha = quanta(img)
        grid = occupancy(rgba, has_alpha, mode, negate,
                         float(doc["free_thresh"]), float(doc["occupied_thresh"]))
        origin = [float(v) for v in doc["origin"]]
        entry = {"yaml": rel, "mode": mode, "negate": negate}
        entry.update(summary(grid))
        entry["probes"] = probes(grid, float(doc["resolution"]), origin, rng)
        maps.append(entry)
    variants = []
    for rel, mode, negate in VARIANTS:
        rgba, has_alpha = quanta(os.path.join(MAPS, rel))
        grid = occupancy(rgba, has_alpha, mode, negate, 0.196, 0.65)
        entry = {"image": rel, "mode": mode, "negate": negate,
                 "free_thresh": 0.196, "occupied_thresh": 0.65}
        entry.update(summary(grid))
        variants.append(entry)
    json.dump({
        "generated_by": "scripts/nav2_map_io_reference.py",
        "maps": maps,
        "variants": variants,
        "nav2_testmap_expected": {
            "source": "navigation2 nav2_map_server/test/test_constants.cpp g_valid_image_content "
                      "(row-major, lower-left pixel first), for testmap.png and testmap.pgm, "
                      "trinary, negate 0, free 0.196, occupied 0.65",
            "data": NAV2_TESTMAP,
        },
    }, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()

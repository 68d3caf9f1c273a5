#!/usr/bin/env python3
"""Writes the pipeline-run sample scenarios (sample-data/pipeline/scenarios/) from real pieces.

- IMU: SisFall trials (Sucerquia et al. 2017), referenced as `shared:` paths and read by
  pipeline-run at run time: SisFall has no license, so no sample of it is copied here. The only
  number taken from it is each fall's impact time (the sample of largest ADXL345 acceleration
  magnitude), written as truth.fall_time_s.
- RSSI: rows of calib2021's held-out robot test path (tests/test_robot_df.csv, Kolakowski 2021,
  CC BY 4.0), around the person's position, which is their mean (x, y). The wearable's reports
  are those rows repeated every 0.5 s over the scenario, as if the person had been there all
  along (pipeline-run reads only the reports after a trigger).
- Map: sample-data/calib2021-map (the same flat's SLAM grid, registered to the table's frame).
- Camera: frames/empty-room.png (drawn by this script) while the robot approaches; on arrival
  the two E-FPDS-style images of ../shared (`shared:` paths, no license stated): fp1.png (a
  fallen person) and fp2.png (a person lying on a bench, not fallen).

Usage: scripts/make-pipeline-scenarios.py [--shared ../shared] [--out sample-data/pipeline]
       [--probe TRIAL ...]   (one fall-less scenario per SisFall trial, to see what triggers)
Needs numpy, pandas and Pillow.
"""
import argparse
import json
import os
import shutil

import numpy as np
import pandas as pd
from PIL import Image, ImageDraw

SUBSET = "data/sisfall/subset"
ROBOT_TEST = "data/rssi/calib2021/tests/test_robot_df.csv"
STATION = [2.39, 1.22]  # where the robot waits: a free cell by the flat's south wall
SPEED = 0.3  # m/s, a TurtleBot-class robot indoors
CONTACT = {"name": "Alex Doe", "phone": "+1-555-0100", "relation": "daughter"}


def sisfall_duration_and_impact(path):
    rows = []
    with open(path) as f:
        for line in f:
            line = line.strip().rstrip(";")
            if line:
                rows.append([int(v) for v in line.split(",")[:3]])
    acc = np.array(rows, dtype=float) * (32.0 / 8192.0)  # ADXL345: g
    mag = np.linalg.norm(acc, axis=1)
    return len(rows) / 200.0, int(np.argmax(mag)) / 200.0


def empty_room(path):
    w, h = 640, 480
    img = Image.new("RGB", (w, h))
    d = ImageDraw.Draw(img)
    for y in range(h):
        if y < 300:
            c = int(225 - y * 0.12)
            d.line([(0, y), (w, y)], fill=(c, c - 6, c - 18))
        else:
            c = int(150 + (y - 300) * 0.25)
            d.line([(0, y), (w, y)], fill=(c, int(c * 0.78), int(c * 0.55)))
    for k in range(-8, 9):
        d.line([(320 + k * 20, 300), (320 + k * 120, 480)], fill=(120, 90, 60))
    d.rectangle([70, 110, 190, 300], fill=(170, 140, 110), outline=(90, 70, 50), width=3)
    d.ellipse([165, 200, 175, 210], fill=(80, 80, 80))
    d.rectangle([430, 60, 560, 160], outline=(250, 250, 250), width=6, fill=(150, 190, 230))
    d.line([(495, 60), (495, 160)], fill=(250, 250, 250), width=4)
    img.save(path)


def rssi_csv(test, rows, duration):
    part = test.iloc[rows]
    cols = [c for c in test.columns if c.startswith("rssi_")]
    lines = ["t_s," + ",".join(cols)]
    n = int(duration / 0.5) + 1
    for k in range(n):
        r = part.iloc[k % len(part)]
        cells = ["" if pd.isna(r[c]) else f"{r[c]:.4f}" for c in cols]
        lines.append(f"{k * 0.5:.1f}," + ",".join(cells))
    return "\n".join(lines) + "\n", [round(float(part.x.mean()), 4), round(float(part.y.mean()), 4)]


def write(out, name, spec, rssi_text):
    d = os.path.join(out, "scenarios", name)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "scenario.json"), "w") as f:
        json.dump(spec, f, indent=2)
        f.write("\n")
    with open(os.path.join(d, "rssi.csv"), "w") as f:
        f.write(rssi_text)


def scenario(shared, test, out, name, description, segments, fall_segment, rows, arrival,
             start=STATION, obstacles=None):
    offset, fall_time = 0.0, None
    for i, (trial, a, b) in enumerate(segments):
        total, impact = sisfall_duration_and_impact(os.path.join(shared, SUBSET, trial))
        b = total if b is None else min(b, total)
        if i == fall_segment:
            fall_time = round(offset + impact - a, 3)
        offset += b - a
    text, position = rssi_csv(test, rows, offset)
    spec = {
        "format": "falltool-scenario/1",
        "description": description,
        "map": "../../../calib2021-map/map.yaml",
        "imu": {
            "packet_s": 0.5,
            "rate_hz": 200.0,
            "segments": [
                {k: v for k, v in (("sisfall", f"shared:{SUBSET}/{t}"), ("from_s", a), ("to_s", b)) if v is not None}
                for t, a, b in segments
            ],
        },
        "rssi": "rssi.csv",
        "robot": {"start": start, "speed_m_s": SPEED, "timeout_s": 120.0},
        "obstacles": obstacles or [],
        "camera": {
            "viewpoints": {
                "approach": ["../../frames/empty-room.png"] * 2,
                "arrival": arrival,
            }
        },
        "emergency_contact": CONTACT,
        "truth": {"fall": fall_time is not None, "position": position},
    }
    if fall_time is not None:
        spec["truth"]["fall_time_s"] = fall_time
    write(out, name, spec, text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default="../shared")
    ap.add_argument("--out", default="sample-data/pipeline")
    ap.add_argument("--probe", nargs="*")
    a = ap.parse_args()
    test = pd.read_csv(os.path.join(a.shared, ROBOT_TEST))
    os.makedirs(os.path.join(a.out, "frames"), exist_ok=True)
    empty_room(os.path.join(a.out, "frames", "empty-room.png"))
    fallen = ["shared:data/images/fp1.png"] * 3
    standing = ["shared:data/images/fp2.png"] * 3
    if a.probe:
        shutil.rmtree(os.path.join(a.out, "scenarios"), ignore_errors=True)
        for trial in a.probe:
            name = os.path.basename(trial).replace(".txt", "")
            scenario(a.shared, test, a.out, name, "probe", [(trial, 0.0, None)], None,
                     list(range(466, 473)), ["../../frames/empty-room.png"])
        return
    # The person falls in the living room after walking about; the robot confirms it.
    scenario(a.shared, test, a.out, "fall-living-room",
             "SE06 walks (D01, 30 s), then falls forward while walking, caused by a slip (F01); "
             "calib2021 RSSI by the living-room sofa; the robot sees a fallen person.",
             [("SE06/D01_SE06_R01.txt", 0.0, 30.0), ("SE06/F01_SE06_R01.txt", 0.0, None)], 1,
             list(range(466, 473)), fallen)
    # Sitting down fires the detector; the robot finds the person not fallen.
    scenario(a.shared, test, a.out, "sit-down-false-alarm",
             "SE06 walks (D01, 20 s), then sits in a low chair, waits and gets up (D09): the "
             "detector fires, the robot finds the person not fallen, and the trigger is saved "
             "as a labelled false positive.",
             [("SE06/D01_SE06_R01.txt", 30.0, 50.0), ("SE06/D09_SE06_R01.txt", 0.0, None)], None,
             list(range(391, 396)), standing)
    # A fall in the north-west corner room, whose door (across the west corridor) is shut.
    scenario(a.shared, test, a.out, "fall-unreachable-corner",
             "SE06 walks (D01, 20 s), then falls backward while trying to sit (F08) in the "
             "north-west corner room, whose door across the west corridor is shut (an obstacle "
             "the map does not show): navigation fails, and the trigger is dropped under strict "
             "and escalated as an unconfirmed alert under escalate.",
             [("SE06/D01_SE06_R01.txt", 50.0, 70.0), ("SE06/F08_SE06_R01.txt", 0.0, None)], 1,
             [92, 93, 94, 96, 97], fallen, obstacles=[[-0.3, 4.6, 0.6, 4.6]])
    # An hour's worth of nothing would be long; a minute of ordinary activity.
    scenario(a.shared, test, a.out, "adl-no-fall",
             "SE06 walks (D01, 40 s), then walks up and down stairs slowly (D03): no fall, and "
             "nothing should fire.",
             [("SE06/D01_SE06_R01.txt", 60.0, 100.0), ("SE06/D03_SE06_R01.txt", 0.0, None)], None,
             list(range(540, 546)), standing)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Turn one session of Kolakowski's BLE RSS calibration dataset (calib2021, CC BY 4.0) into a
rosbag2 bag that looks like the paper's survey recording, in MCAP and sqlite3 storage.

    pip install rosbags==0.10.11 mcap==1.3.1 lz4
    python3 scripts/make_ble_bag.py ../shared/data/rssi/calib2021 sample-data/ble-bag

Streams (all from the dataset, except the odom/drift split, which is ours):
  /odom      nav_msgs/msg/Odometry, one per row of calibration/calibX_df.csv (the robot's LiDAR
             SLAM pose, about 3 Hz), expressed in the odom frame: odom->base_link =
             D(t)^-1 * (map->base_link), where D(t) is a synthetic, slowly growing drift.
  /tf        tf2_msgs/msg/TFMessage: map->odom = D(t) at 1 Hz (what a SLAM node publishes),
             and odom->base_link with every odometry message.
  /ble_scan  ble_survey_msgs/msg/BleScan (a custom type, its definition stored in the bag):
             one message per timestamp of calibration/calibX_ble.txt, one reading per anchor
             line, rssi = mean of that line's packet RSS values (dBm).
Header stamps are the dataset's times; log times add a fixed receive latency per topic.
D(t) = translation (0.01 t, -0.005 t) m, yaw 0.002 t rad, t in seconds since the first row, so
(map->odom) * (odom->base_link) reproduces the dataset's pose exactly at the 1 Hz drift times.
"""

import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

SESSION = "calib4"
SECONDS = 60.0  # time slice of the session, keeps the committed bags small
LATENCY_NS = {"/odom": 5_000_000, "/tf": 8_000_000, "/ble_scan": 25_000_000}

BLE_SCAN = """std_msgs/Header header
BleReading[] readings
"""
BLE_READING = """# One anchor heard in one scan.
string anchor_id
float32 rssi
uint8 packets
"""


def drift(t):
    return 0.01 * t, -0.005 * t, 0.002 * t


def compose(a, b):
    ax, ay, ath = a
    bx, by, bth = b
    c, s = math.cos(ath), math.sin(ath)
    return ax + c * bx - s * by, ay + s * bx + c * by, ath + bth


def inverse(a):
    x, y, th = a
    c, s = math.cos(th), math.sin(th)
    return -(c * x + s * y), -(-s * x + c * y), -th


def parse_ble(path, t_lo, t_hi):
    scans = {}
    for line in open(path):
        f = line.rstrip("\n").split("\t")
        if len(f) < 8:
            continue
        ts_ns = int(f[0]) * 1_000_000
        if not (t_lo <= ts_ns <= t_hi):
            continue
        n = int(f[5])
        rss = []
        for k in range(n):
            g = f[7 + 8 * k: 15 + 8 * k]
            if len(g) == 8:
                v = int(g[3])
                if -120 <= v <= -10:
                    rss.append(v)
        if rss:
            scans.setdefault(ts_ns, []).append((f[1], float(np.mean(rss)), len(rss)))
    return dict(sorted(scans.items()))


def recompress_lz4(path):
    """rosbags writes uncompressed chunks; rewrite them lz4-compressed (the nav2 bag is zstd),
    so that the two real MCAP inputs cover both codecs."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer as McapWriter

    tmp = path.with_suffix(".tmp")
    with open(path, "rb") as f, open(tmp, "wb") as g:
        reader = make_reader(f)
        header = reader.get_header()
        w = McapWriter(g, compression=CompressionType.LZ4, chunk_size=64 * 1024)
        w.start(profile=header.profile, library=header.library)
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata)
            w.add_message(channels[channel.id], message.log_time, message.data,
                          message.publish_time, message.sequence)
        w.finish()
    tmp.replace(path)


def main():
    src = Path(sys.argv[1])
    out = Path(sys.argv[2])
    df = pd.read_csv(src / "calibration" / f"{SESSION}_df.csv", index_col=0)
    df["ts_ns"] = df["ts"].round().astype("int64")
    t0 = int(df["ts_ns"].iloc[0])
    df = df[df["ts_ns"] <= t0 + int(SECONDS * 1e9)].reset_index(drop=True)
    t_end = int(df["ts_ns"].iloc[-1])
    scans = parse_ble(src / "calibration" / f"{SESSION}_ble.txt", t0, t_end)

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    types.update(get_types_from_msg(BLE_SCAN, "ble_survey_msgs/msg/BleScan"))
    types.update(get_types_from_msg(BLE_READING, "ble_survey_msgs/msg/BleReading"))
    store.register(types)
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Odometry = T["nav_msgs/msg/Odometry"]
    PoseWC, Pose = T["geometry_msgs/msg/PoseWithCovariance"], T["geometry_msgs/msg/Pose"]
    TwistWC, Twist = T["geometry_msgs/msg/TwistWithCovariance"], T["geometry_msgs/msg/Twist"]
    Point, Quat, Vec3 = (T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"],
                         T["geometry_msgs/msg/Vector3"])
    TFMessage, TfStamped = T["tf2_msgs/msg/TFMessage"], T["geometry_msgs/msg/TransformStamped"]
    Transform = T["geometry_msgs/msg/Transform"]
    BleScan, BleReading = T["ble_survey_msgs/msg/BleScan"], T["ble_survey_msgs/msg/BleReading"]

    def stamp(ns):
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def quat(th):
        return Quat(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))

    def tf(ns, parent, child, p):
        return TfStamped(header=Header(stamp=stamp(ns), frame_id=parent), child_frame_id=child,
                         transform=Transform(translation=Vec3(x=p[0], y=p[1], z=0.0),
                                             rotation=quat(p[2])))

    events = []  # (log_ns, topic, message)
    for row in df.itertuples():
        ns = int(row.ts_ns)
        t = (ns - t0) / 1e9
        odom_pose = compose(inverse(drift(t)), (row.x, row.y, row.heading))
        msg = Odometry(
            header=Header(stamp=stamp(ns), frame_id="odom"), child_frame_id="base_link",
            pose=PoseWC(pose=Pose(position=Point(x=odom_pose[0], y=odom_pose[1], z=0.0),
                                  orientation=quat(odom_pose[2])),
                        covariance=np.zeros(36)),
            twist=TwistWC(twist=Twist(linear=Vec3(x=0.0, y=0.0, z=0.0),
                                      angular=Vec3(x=0.0, y=0.0, z=0.0)),
                          covariance=np.zeros(36)))
        events.append((ns + LATENCY_NS["/odom"], "/odom", msg))
        events.append((ns + LATENCY_NS["/tf"], "/tf",
                       TFMessage(transforms=[tf(ns, "odom", "base_link", odom_pose)])))
    k = 0
    while t0 + k * 1_000_000_000 <= t_end:
        ns = t0 + k * 1_000_000_000
        events.append((ns + LATENCY_NS["/tf"] + 1, "/tf",
                       TFMessage(transforms=[tf(ns, "map", "odom", drift(k))])))
        k += 1
    for ns, readings in scans.items():
        msg = BleScan(header=Header(stamp=stamp(ns), frame_id="base_link"),
                      readings=[BleReading(anchor_id=a, rssi=np.float32(r), packets=n)
                                for a, r, n in readings])
        events.append((ns + LATENCY_NS["/ble_scan"], "/ble_scan", msg))
    events.sort(key=lambda e: (e[0], e[1]))

    types_of = {"/odom": "nav_msgs/msg/Odometry", "/tf": "tf2_msgs/msg/TFMessage",
                "/ble_scan": "ble_survey_msgs/msg/BleScan"}
    out.mkdir(parents=True, exist_ok=True)
    for name, plugin in [(f"{SESSION}_mcap", StoragePlugin.MCAP),
                         (f"{SESSION}_sqlite3", StoragePlugin.SQLITE3)]:
        path = out / name
        if path.exists():
            shutil.rmtree(path)
        with Writer(path, version=9, storage_plugin=plugin) as w:
            conns = {t: w.add_connection(t, ty, typestore=store) for t, ty in types_of.items()}
            for log_ns, topic, msg in events:
                w.write(conns[topic], log_ns, store.serialize_cdr(msg, types_of[topic]))
    recompress_lz4(out / f"{SESSION}_mcap" / f"{SESSION}_mcap.mcap")
    print(f"{len(df)} poses, {k} drift transforms, {len(scans)} BLE scans, "
          f"{sum(len(v) for v in scans.values())} readings, {SECONDS} s of {SESSION}")


if __name__ == "__main__":
    main()

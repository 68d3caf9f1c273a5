#!/usr/bin/env python3
"""Python references for bench/bag/run.sh.

  reference.py decode-sqlite3 BAGDIR REPEAT   rosbags AnyReader + deserialize_cdr
  reference.py decode-mcap FILE REPEAT        mcap reader + rosbags deserialize_cdr (types from
                                              the file's ros2msg schemas; rosbags itself needs
                                              a rosbag2 folder, the nav2 MCAP is a lone file)
  reference.py write N mcap|sqlite3 OUT      rosbags Writer: N sensor_msgs/Imu messages, the
                                              same values as the harness, serialize_cdr + write
  reference.py dtw N WINDOW|full distance|path   dtaidistance (C library) on the same seeded series
"""
import json
import sys
import time
from pathlib import Path


def series(n, seed):
    s = seed
    out = []
    mask = (1 << 64) - 1
    import math
    for i in range(n):
        s = (s * 6364136223846793005 + 1442695040888963407) & mask
        noise = (s >> 11) / float(1 << 53) - 0.5
        out.append(math.sin(i * 0.01) + noise)
    return out


def main():
    what = sys.argv[1]
    if what == "decode-sqlite3":
        from rosbags.highlevel import AnyReader
        repeat = int(sys.argv[3])
        start = time.perf_counter()
        n = 0
        for _ in range(repeat):
            with AnyReader([Path(sys.argv[2])]) as r:
                for conn, _, raw in r.messages():
                    r.deserialize(raw, conn.msgtype)
                    n += 1
        s = time.perf_counter() - start
        print(json.dumps({"tool": "rosbags", "bag": sys.argv[2], "messages": n, "seconds": round(s, 4),
                          "messages_per_s": round(n / s)}))
    elif what == "decode-mcap":
        from mcap.reader import make_reader
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
        repeat = int(sys.argv[3])
        start = time.perf_counter()
        n = 0
        for _ in range(repeat):
            store = get_typestore(Stores.EMPTY)
            with open(sys.argv[2], "rb") as f:
                reader = make_reader(f)
                registered = set()
                for schema, channel, message in reader.iter_messages():
                    if schema.name not in registered:
                        store.register(get_types_from_msg(schema.data.decode(), schema.name))
                        registered.add(schema.name)
                    store.deserialize_cdr(message.data, schema.name)
                    n += 1
        s = time.perf_counter() - start
        print(json.dumps({"tool": "mcap+rosbags", "bag": sys.argv[2], "messages": n, "seconds": round(s, 4),
                          "messages_per_s": round(n / s)}))
    elif what == "write":
        import numpy as np
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
        store = get_typestore(Stores.ROS2_HUMBLE)
        Imu, Header, Time = (store.types[t] for t in (
            "sensor_msgs/msg/Imu", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
        Quaternion, Vector3 = store.types["geometry_msgs/msg/Quaternion"], store.types["geometry_msgs/msg/Vector3"]
        n, storage, out = int(sys.argv[2]), sys.argv[3], Path(sys.argv[4])
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        start = time.perf_counter()
        with Writer(out, version=8, storage_plugin=plugin) as writer:
            conn = writer.add_connection("/imu", Imu.__msgtype__, typestore=store)
            zeros = np.zeros(9)
            for i in range(n):
                t_ns = 1_700_000_000_000_000_000 + i * 5_000_000
                k = (i % 100) * 0.01
                msg = Imu(
                    header=Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="imu_link"),
                    orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=zeros,
                    angular_velocity=Vector3(x=k, y=-k, z=9.81 + k),
                    angular_velocity_covariance=zeros,
                    linear_acceleration=Vector3(x=-k, y=k, z=9.81 - k),
                    linear_acceleration_covariance=zeros,
                )
                writer.write(conn, t_ns, store.serialize_cdr(msg, Imu.__msgtype__))
        s = time.perf_counter() - start
        print(json.dumps({"tool": "rosbags", "write": storage, "messages": n, "seconds": round(s, 4),
                          "messages_per_s": round(n / s)}))
    elif what == "dtw":
        import numpy as np
        from dtaidistance import dtw
        n = int(sys.argv[2])
        window = None if sys.argv[3] == "full" else int(sys.argv[3])
        a, b = np.array(series(n, 1)), np.array(series(n, 2))
        start = time.perf_counter()
        if sys.argv[4] == "path":
            path, d = dtw.warping_path_fast(a, b, window=window, include_distance=True)
        else:
            d = dtw.distance_fast(a, b, window=window)
        print(json.dumps({"tool": "dtaidistance", "n": n, "window": sys.argv[3], "mode": sys.argv[4],
                          "seconds": round(time.perf_counter() - start, 4), "distance": d}))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Writes cli-tests/fixtures/cdr_rosbags.json: one message of every type falltool has a built-in
definition for, serialized to CDR by Python `rosbags` (its ROS 2 Humble type store), with
deterministic field values, and each type's RIHS01 type description hash as rosbags computes
it. falltool's tests decode each message with the built-in definitions and encode it back,
byte for byte (src/bag/cdr.rs), and compare the hashes (src/bag/msgdef.rs).

    /var/tmp/venv-bench/bin/python scripts/make_cdr_fixture.py   (rosbags 0.10.11, .ci/setup's venv)
"""
import json
import sys
from itertools import count
from pathlib import Path

import numpy as np
from importlib.metadata import version
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Nodetype

TYPES = [
    "builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration", "std_msgs/msg/Header",
    "std_msgs/msg/String", "std_msgs/msg/Bool", "std_msgs/msg/Byte", "std_msgs/msg/Char",
    "std_msgs/msg/Int8", "std_msgs/msg/UInt8", "std_msgs/msg/Int16", "std_msgs/msg/UInt16",
    "std_msgs/msg/Int32", "std_msgs/msg/UInt32", "std_msgs/msg/Int64", "std_msgs/msg/UInt64",
    "std_msgs/msg/Float32", "std_msgs/msg/Float64", "std_msgs/msg/Empty", "std_msgs/msg/ColorRGBA",
    "geometry_msgs/msg/Point", "geometry_msgs/msg/Vector3", "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Pose", "geometry_msgs/msg/PoseWithCovariance",
    "geometry_msgs/msg/PoseWithCovarianceStamped", "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistWithCovariance",
    "geometry_msgs/msg/Transform", "geometry_msgs/msg/TransformStamped", "tf2_msgs/msg/TFMessage",
    "nav_msgs/msg/Odometry", "nav_msgs/msg/MapMetaData", "nav_msgs/msg/OccupancyGrid",
    "nav_msgs/msg/Path", "sensor_msgs/msg/Imu", "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/RegionOfInterest",
    "sensor_msgs/msg/CameraInfo", "visualization_msgs/msg/UVCoordinate",
    "visualization_msgs/msg/MeshFile", "visualization_msgs/msg/Marker",
    "visualization_msgs/msg/MarkerArray", "rcl_interfaces/msg/Log",
    "vision_msgs/msg/Point2D", "vision_msgs/msg/Pose2D", "vision_msgs/msg/BoundingBox2D",
    "vision_msgs/msg/ObjectHypothesis", "vision_msgs/msg/ObjectHypothesisWithPose",
    "vision_msgs/msg/Detection2D", "vision_msgs/msg/Detection2DArray",
    "foxglove_msgs/msg/Point2", "foxglove_msgs/msg/Color", "foxglove_msgs/msg/CircleAnnotation",
    "foxglove_msgs/msg/PointsAnnotation", "foxglove_msgs/msg/TextAnnotation",
    "foxglove_msgs/msg/ImageAnnotations",
]
# vision_msgs is not in rosbags' Humble store: its 4.x definitions (ROS 2 Humble to Jazzy),
# registered from their .msg text.
VISION_MSGS = {
    "vision_msgs/msg/Point2D": "float64 x\nfloat64 y\n",
    "vision_msgs/msg/Pose2D": "vision_msgs/Point2D position\nfloat64 theta\n",
    "vision_msgs/msg/BoundingBox2D": "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose":
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n",
    "vision_msgs/msg/Detection2D": "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
                                   "vision_msgs/BoundingBox2D bbox\nstring id\n",
    "vision_msgs/msg/Detection2DArray": "std_msgs/Header header\nvision_msgs/Detection2D[] detections\n",
}
# foxglove_msgs is in neither rosbags' store nor Debian: the definitions of Foxglove's ROS 2
# package (foxglove/schemas, ros_foxglove_msgs; the same field set in its 2.x and 3.x releases).
FOXGLOVE_MSGS = {
    "foxglove_msgs/msg/Point2": "float64 x\nfloat64 y\n",
    "foxglove_msgs/msg/Color": "float64 r\nfloat64 g\nfloat64 b\nfloat64 a\n",
    "foxglove_msgs/msg/CircleAnnotation":
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nfloat64 diameter\n"
        "float64 thickness\nfoxglove_msgs/Color fill_color\nfoxglove_msgs/Color outline_color\n",
    "foxglove_msgs/msg/PointsAnnotation":
        "uint8 UNKNOWN=0\nuint8 POINTS=1\nuint8 LINE_LOOP=2\nuint8 LINE_STRIP=3\nuint8 LINE_LIST=4\n"
        "builtin_interfaces/Time timestamp\nuint8 type\nfoxglove_msgs/Point2[] points\n"
        "foxglove_msgs/Color outline_color\nfoxglove_msgs/Color[] outline_colors\n"
        "foxglove_msgs/Color fill_color\nfloat64 thickness\n",
    "foxglove_msgs/msg/TextAnnotation":
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nstring text\n"
        "float64 font_size\nfoxglove_msgs/Color text_color\nfoxglove_msgs/Color background_color\n",
    "foxglove_msgs/msg/ImageAnnotations":
        "foxglove_msgs/CircleAnnotation[] circles\nfoxglove_msgs/PointsAnnotation[] points\n"
        "foxglove_msgs/TextAnnotation[] texts\n",
}
INTS = {"int8": (-128, 127), "int16": (-32768, 32767), "int32": (-2**31, 2**31 - 1),
        "int64": (-2**63, 2**63 - 1), "uint8": (0, 255), "byte": (0, 255), "char": (0, 255),
        "uint16": (0, 65535), "uint32": (0, 2**32 - 1), "uint64": (0, 2**64 - 1)}
NUMPY = {"int8": np.int8, "int16": np.int16, "int32": np.int32, "int64": np.int64,
         "uint8": np.uint8, "byte": np.uint8, "char": np.uint8, "uint16": np.uint16,
         "uint32": np.uint32, "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
         "bool": np.bool_}


def main():
    store = get_typestore(Stores.ROS2_HUMBLE)
    vision = {}
    for name, text in {**VISION_MSGS, **FOXGLOVE_MSGS}.items():
        vision.update(get_types_from_msg(text, name))
    store.register(vision)
    tick = count(1)

    def base(name):
        k = next(tick)
        if name == "bool":
            return k % 2 == 0
        if name == "string":
            return f"s{k}" * (k % 3)  # empty every third time
        if name in ("float32", "float64"):
            return float(np.float32(k * 0.37 - 11.0)) if name == "float32" else k * 0.37 - 11.0
        lo, hi = INTS[name]
        # Both ends of the range now and then, otherwise values spread over it.
        if k % 5 == 0:
            return hi if k % 2 else lo
        return lo + (7919 * k * k) % (hi - lo + 1)

    def value(node, length=None):
        kind, detail = node
        if kind == Nodetype.BASE:
            name = detail[0]
            return base(name)
        if kind == Nodetype.NAME:
            return message(detail)
        if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            inner, size = detail
            n = size if kind == Nodetype.ARRAY else (next(tick) % 3) + 1
            items = [value(inner) for _ in range(n)]
            if inner[0] == Nodetype.BASE and inner[1][0] != "string":
                return np.array(items, dtype=NUMPY[inner[1][0]])
            return items
        raise ValueError(node)

    def message(name):
        _, fields = store.fielddefs[name]
        cls = store.types[name]
        # rosidl's placeholder member of an empty message is 0 on the wire, as rclcpp writes it.
        return cls(**{fname: 0 if fname == "structure_needs_at_least_one_member" else value(node)
                      for fname, node in fields})

    out = {
        "note": f"made by scripts/make_cdr_fixture.py with rosbags {version('rosbags')} (ROS 2 Humble type store)",
        "cdr": {name: store.serialize_cdr(message(name), name).hex() for name in TYPES},
        "rihs01": {name: store.hash_rihs01(name) for name in TYPES},
    }
    path = Path(__file__).resolve().parent.parent / "cli-tests/fixtures/cdr_rosbags.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{len(TYPES)} types -> {path}", file=sys.stderr)


if __name__ == "__main__":
    main()

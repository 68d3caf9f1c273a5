#!/usr/bin/env python3
"""Reads every message of a rosbag2 folder with independent readers and prints what they saw
(JSON on stdout), for falltool's writer tests (src/bag/writer.rs):

- Python `rosbags` (AnyReader: types from the bag's own definitions, every message
  deserialized), for MCAP and sqlite3 bags;
- for MCAP, the `mcap` package's seeking reader with CRC validation, its summary and
  statistics, and `mcap-ros2-support`'s decoder on every message.

    /var/tmp/venv-bench/bin/python scripts/read_bag_independently.py BAG_FOLDER
"""
import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def scalar(msg):
    """A value to compare: the first field that is a number or a string, depth first."""
    for name in getattr(msg, "__dataclass_fields__", {}):
        v = getattr(msg, name)
        if isinstance(v, (int, float, str)) and not isinstance(v, bool):
            return v
        inner = scalar(v)
        if inner is not None:
            return inner
    return None


def main():
    bag = Path(sys.argv[1])
    out = {"rosbags": {}, "rosbags_first": {}}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out["rosbags"][conn.topic] = out["rosbags"].get(conn.topic, 0) + 1
            out["rosbags_first"].setdefault(conn.topic, scalar(msg))
    files = sorted(bag.glob("*.mcap"))
    if files:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        counts = {}
        with open(files[0], "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
            summary = reader.get_summary()
            header = reader.get_header()
            for _, channel, _, _ in reader.iter_decoded_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
        out["mcap"] = counts
        out["mcap_profile"] = header.profile
        out["mcap_summary_message_count"] = summary.statistics.message_count
        out["mcap_chunks"] = len(summary.chunk_indexes)
        out["mcap_schema_encodings"] = sorted({s.encoding for s in summary.schemas.values()})
    print(json.dumps(out, sort_keys=True))


if __name__ == "__main__":
    main()

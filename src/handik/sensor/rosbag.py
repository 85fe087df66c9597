"""How many frames a RealSense recording holds, from the index of its bag file (ROS 1 or ROS 2),
without pyrealsense2 and without decoding a frame."""

from __future__ import annotations

import re
import sqlite3
import struct
from collections import Counter
from pathlib import Path

_DEPTH_TOPIC = re.compile(r"^/device_\d+/sensor_(\d+)/Depth_(\d+)/image/data")


def count_depth_frames(path: str | Path, sensor_index: int = 0, stream_index: int = 0) -> int | None:
    """Depth frames in a RealSense recording, from its index (no frame is decoded).

    Topics are ``/device_0/sensor_S/Depth_K/image/data`` (``.../compressedDepth`` in ROS 2
    files). Returns None when the file has no usable index (a ROS 1 bag whose recording was cut
    short) or the depth topic is not found.
    """
    path = Path(path)
    with open(path, "rb") as f:
        magic = f.read(16)
    if magic.startswith(b"#ROSBAG V2.0\n"):
        counts = _rosbag1_topic_counts(path)
    elif magic.startswith(b"SQLite format 3\x00"):
        counts = _rosbag2_topic_counts(path)
    else:
        return None
    if counts is None:
        return None
    depth = {}
    for topic, n in counts.items():
        match = _DEPTH_TOPIC.match(topic)
        if match:
            key = (int(match[1]), int(match[2]))
            depth[key] = depth.get(key, 0) + n
    if (sensor_index, stream_index) in depth:
        return depth[sensor_index, stream_index]
    return next(iter(depth.values())) if len(depth) == 1 else None


def _rosbag2_topic_counts(path: Path) -> dict[str, int] | None:
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
            rows = db.execute(
                "SELECT topics.name, COUNT(*) FROM messages JOIN topics ON messages.topic_id = topics.id "
                "GROUP BY topics.name"
            ).fetchall()
    except sqlite3.Error:
        return None
    return dict(rows)


def _rosbag1_topic_counts(path: Path) -> dict[str, int] | None:
    """Messages per topic of a ROS 1 bag (format 2.0) from its connection and chunk-info records."""

    def record(f):
        """``(header fields, data)`` of the next record, None at the end of the file."""
        size = f.read(4)
        if len(size) < 4:
            return None
        raw = f.read(struct.unpack("<I", size)[0])
        fields, at = {}, 0
        while at < len(raw):
            (n,) = struct.unpack_from("<I", raw, at)
            name, _, value = raw[at + 4 : at + 4 + n].partition(b"=")
            fields[name] = value
            at += 4 + n
        (data_size,) = struct.unpack("<I", f.read(4))
        return fields, f.read(data_size)

    try:
        with open(path, "rb") as f:
            f.readline()
            header, _ = record(f)
            if header.get(b"op") != b"\x03":
                return None
            (index_pos,) = struct.unpack("<Q", header[b"index_pos"])
            if index_pos == 0:  # the index is written when the recording is closed
                return None
            f.seek(index_pos)
            topics, counts = {}, Counter()
            while (rec := record(f)) is not None:
                fields, data = rec
                if fields.get(b"op") == b"\x07":  # connection: conn id -> topic
                    topics[struct.unpack("<I", fields[b"conn"])[0]] = fields[b"topic"].decode()
                elif fields.get(b"op") == b"\x06":  # chunk info: (conn id, message count) pairs
                    for conn, n in struct.iter_unpack("<II", data):
                        counts[conn] += n
    except (OSError, struct.error, KeyError, UnicodeDecodeError, TypeError):
        return None
    return {topics[c]: n for c, n in counts.items() if c in topics}

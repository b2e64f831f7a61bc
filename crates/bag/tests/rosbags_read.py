#!/usr/bin/env python3
"""Reads an MCAP bag with the third-party `rosbags` reader (PyPI), deserialises every message
and prints, as one JSON object, per topic: the type, the count and a summary of the first
message (image encoding and size, joint names, camera-info model, tf child frames, string
length). Usage: rosbags_read.py BAG.mcap
"""

import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def main():
    out = {}
    with AnyReader([Path(sys.argv[1])]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            entry = out.setdefault(conn.topic, {"type": conn.msgtype, "count": 0})
            entry["count"] += 1
            if entry["count"] > 1:
                continue
            if conn.msgtype == "sensor_msgs/msg/Image":
                entry["first"] = [msg.encoding, int(msg.width), int(msg.height), len(msg.data)]
            elif conn.msgtype == "sensor_msgs/msg/JointState":
                entry["first"] = list(msg.name)
            elif conn.msgtype == "sensor_msgs/msg/CameraInfo":
                entry["first"] = [msg.distortion_model, float(msg.k[0])]
            elif conn.msgtype == "tf2_msgs/msg/TFMessage":
                entry["first"] = [t.child_frame_id for t in msg.transforms]
            elif conn.msgtype == "std_msgs/msg/String":
                entry["first"] = json.loads(msg.data)
    print(json.dumps(out))


if __name__ == "__main__":
    main()

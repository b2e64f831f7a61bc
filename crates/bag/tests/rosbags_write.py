#!/usr/bin/env python3
"""Writes a ROS 2 bag (MCAP) with the third-party `rosbags` writer (PyPI) from a sequence of
evade frame directories (`evade sim dataset` writes them: frame_000000/, frame_000001/, ...):
what a RealSense camera and a UR arm recorded by `ros2 bag record` would hold.

- /camera/color/image_raw            sensor_msgs/msg/Image, bgr8
- /camera/aligned_depth_to_color/image_raw  sensor_msgs/msg/Image, 16UC1 (mm), stamped 1 ms
                                     after the colour image (pairing within a tolerance)
- /camera/color/camera_info          sensor_msgs/msg/CameraInfo, plumb_bob
- /tf_static                         tf2_msgs/msg/TFMessage: base_link -> base (UR's pi about z),
                                     camera_link -> camera_color_optical_frame
- /tf                                base_link -> camera_link at each frame's stamp (the
                                     simulated camera is jittered from frame to frame), so the
                                     camera pose chains optical -> camera_link -> base_link -> base
- /joint_states                      sensor_msgs/msg/JointState, the UR names shuffled, plus a
                                     gripper joint, at each frame's stamp and half a period later

Usage: rosbags_write.py FRAMES_DIR OUT_BAG_DIR [--rate HZ]
Exit 0 on success; prints the path of the .mcap file written.
"""

import argparse
import json
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

UR = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
      "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
EPOCH_NS = 1_700_000_000 * 10**9


def read_png(path):
    """Minimal PNG reader (no interlace): 8-bit RGB or 16-bit grey, as evade writes them."""
    data = path.read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, ihdr = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = ihdr
    if interlace:
        raise ValueError(f"{path}: interlaced PNG")
    channels = {0: 1, 2: 3}[colour]
    bpp = channels * depth // 8
    raw = zlib.decompress(b"".join(idat))
    stride = width * bpp
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(height):
        f = raw[y * (stride + 1)]
        row = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int32)
        if f == 0:
            cur = row
        elif f == 2:
            cur = (row + prev) & 0xFF
        else:
            cur = row.copy()
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                c = prev[x - bpp] if x >= bpp else 0
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (cur[x] + p) & 0xFF
        out[y] = cur
        prev = cur
    if depth == 16:
        return out.view(">u2").reshape(height, width).astype(np.uint16)
    return out.reshape(height, width, channels)


def quat_from_matrix(m):
    """[x, y, z, w] of a rotation matrix."""
    t = m[0, 0] + m[1, 1] + m[2, 2]
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        return [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    q[3] = (m[k, j] - m[j, k]) / s
    return q


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("frames", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--rate", type=float, default=30.0)
    args = ap.parse_args()
    dirs = sorted(d for d in args.frames.iterdir() if d.is_dir() and d.name.startswith("frame_"))
    if not dirs:
        sys.exit(f"{args.frames}: no frame_* directories")

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]

    def header(ns, frame_id):
        return Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame_id)

    def transform(ns, parent, child, m):
        q = quat_from_matrix(m[:3, :3])
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(ns, parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=m[0, 3], y=m[1, 3], z=m[2, 3]),
                rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )

    optical = "camera_color_optical_frame"
    with Writer(args.out, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = {
            "color": w.add_connection("/camera/color/image_raw", "sensor_msgs/msg/Image", typestore=ts),
            "depth": w.add_connection("/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image", typestore=ts),
            "info": w.add_connection("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo", typestore=ts),
            "tf_static": w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts),
            "tf": w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts),
            "joints": w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts),
        }

        def put(key, ns, msg, msgtype):
            w.write(conn[key], ns, ts.serialize_cdr(msg, msgtype))

        base_link_from_base = rot_z(np.pi)
        # camera_link: x forward, y left, z up; the optical frame: x right, y down, z forward.
        link_from_optical = np.eye(4)
        link_from_optical[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
        link_from_optical[:3, 3] = [0.0, 0.015, 0.0]
        put("tf_static", EPOCH_NS, T["tf2_msgs/msg/TFMessage"](transforms=[
            transform(EPOCH_NS, "base_link", "base", base_link_from_base),
            transform(EPOCH_NS, "camera_link", optical, link_from_optical),
        ]), "tf2_msgs/msg/TFMessage")

        period_ns = int(round(1e9 / args.rate))
        order = [3, 0, 5, 1, 4, 2]
        for k, d in enumerate(dirs):
            cam = json.loads((d / "camera.json").read_text())
            truth = json.loads((d / "truth.json").read_text())
            ns = EPOCH_NS + k * period_ns
            # The simulated camera moves between frames: its mount on /tf at each frame.
            base_from_optical = np.array(cam["camera_to_base"], dtype=float)
            base_link_from_link = base_link_from_base @ base_from_optical @ np.linalg.inv(link_from_optical)
            put("tf", ns, T["tf2_msgs/msg/TFMessage"](transforms=[
                transform(ns, "base_link", "camera_link", base_link_from_link),
            ]), "tf2_msgs/msg/TFMessage")
            q = truth["joints"]
            for t in (ns, ns + period_ns // 2):
                put("joints", t, T["sensor_msgs/msg/JointState"](
                    header=header(t, ""),
                    name=[UR[i] for i in order] + ["gripper_finger_joint"],
                    position=np.array([q[i] for i in order] + [0.01], dtype=np.float64),
                    velocity=np.zeros(7), effort=np.zeros(7)), "sensor_msgs/msg/JointState")
            rgb = read_png(d / "color.png")
            h, wd = rgb.shape[:2]
            bgr = np.ascontiguousarray(rgb[:, :, ::-1]).reshape(-1)
            put("color", ns, T["sensor_msgs/msg/Image"](
                header=header(ns, optical), height=h, width=wd, encoding="bgr8",
                is_bigendian=0, step=3 * wd, data=bgr), "sensor_msgs/msg/Image")
            dist = cam.get("distortion")
            dvals = [dist["k1"], dist["k2"], dist["p1"], dist["p2"], dist["k3"]] if dist else [0.0] * 5
            fx, fy, cx, cy = cam["fx"], cam["fy"], cam["cx"], cam["cy"]
            put("info", ns, T["sensor_msgs/msg/CameraInfo"](
                header=header(ns, optical), height=h, width=wd, distortion_model="plumb_bob",
                d=np.array(dvals, dtype=np.float64),
                k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1], dtype=np.float64),
                r=np.eye(3).reshape(-1),
                p=np.array([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0], dtype=np.float64),
                binning_x=0, binning_y=0,
                roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
            ), "sensor_msgs/msg/CameraInfo")
            if abs(cam["depth_scale"] - 0.001) > 1e-12:
                sys.exit(f"{d}: depth_scale {cam['depth_scale']} is not millimetres")
            depth = read_png(d / "depth.png").astype("<u2")
            dns = ns + 1_000_000
            put("depth", dns, T["sensor_msgs/msg/Image"](
                header=header(dns, optical), height=h, width=wd, encoding="16UC1",
                is_bigendian=0, step=2 * wd, data=np.frombuffer(depth.tobytes(), dtype=np.uint8)),
                "sensor_msgs/msg/Image")
    bags = sorted(args.out.glob("*.mcap"))
    print(bags[0])


if __name__ == "__main__":
    main()

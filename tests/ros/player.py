#!/usr/bin/python3
"""A stand-in for the robot and cameras of docs/ROS.md, played from a recorded clayform episode.

It publishes every camera of the dataset's manifest (colour, depth registered to colour,
camera_info) and the fingers' tf, and answers the grip protocol: on a grip (PoseStamped with
header.seq = N, after its width) it replays the recorded grip's finger poses on /tf, switches the
cameras to the frame after that grip and replies `done N`; on `open` it replies `opened`. Every
command it receives is appended to --log as one JSON line, so a test can check what arrived.

    ROS_MASTER_URI=http://127.0.0.1:11411 /usr/bin/python3 player.py --data DIR --episode 0 \
        --log commands.jsonl [--no-ack] [--silent CAMERA] [--fail]

Only Debian's python3-rospy and the ROS message packages are needed (PNGs are decoded here with
zlib, so no numpy or PIL).
"""

import argparse
import json
import re
import struct
import threading
import time
import zlib

import rospy
from geometry_msgs.msg import PoseStamped, TransformStamped
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Float64, String
from tf2_msgs.msg import TFMessage


def read_png(path):
    """(width, height, channels, bit depth, raw rows) of a non-interlaced PNG."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat = 8, b""
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert interlace == 0, path
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    bpp = channels * depth // 8
    stride = w * bpp
    raw = zlib.decompress(idat)
    out = bytearray(h * stride)
    prev = bytearray(stride)
    for r in range(h):
        base = r * (stride + 1)
        ftype = raw[base]
        line = bytearray(raw[base + 1 : base + 1 + stride])
        if ftype == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 255
        elif ftype == 2:
            for i in range(stride):
                line[i] = (line[i] + prev[i]) & 255
        elif ftype == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif ftype == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 255
        out[r * stride : (r + 1) * stride] = line
        prev = line
    return w, h, channels, depth, bytes(out)


def ros_name(name):
    return re.sub(r"[^A-Za-z0-9]", "_", name)


class Player:
    def __init__(self, args):
        self.args = args
        with open(f"{args.data}/manifest.json") as f:
            self.manifest = json.load(f)
        ep = f"{args.data}/ep_{args.episode:04d}"
        self.ep = ep
        with open(f"{ep}/episode.json") as f:
            self.episode = json.load(f)
        self.frame = 0
        self.fingers = None
        self.width = None
        self.done = set()
        self.lock = threading.Lock()
        self.cache = {}
        self.log = open(args.log, "a", buffering=1)
        self.cams = []
        for i, c in enumerate(self.manifest["cameras"]):
            ns = ros_name(c["name"])
            c = dict(c, file=f"cam{i}")
            if c["name"] == args.silent:
                continue
            self.cams.append(
                (
                    c,
                    rospy.Publisher(f"/{ns}/color/image_raw", Image, queue_size=2),
                    rospy.Publisher(f"/{ns}/aligned_depth_to_color/image_raw", Image, queue_size=2),
                    rospy.Publisher(f"/{ns}/color/camera_info", CameraInfo, queue_size=2),
                )
            )
        self.tf = rospy.Publisher("/tf", TFMessage, queue_size=100)
        self.reply = rospy.Publisher("/clayform/grip_done", String, queue_size=10, latch=True)
        rospy.Subscriber("/clayform/grip_width", Float64, self.on_width)
        rospy.Subscriber("/clayform/grip", PoseStamped, self.on_grip)
        rospy.Subscriber("/clayform/gripper", String, self.on_command)

    def note(self, **entry):
        self.log.write(json.dumps(entry) + "\n")

    def images(self, frame, cam):
        key = (frame, cam["name"])
        if key not in self.cache:
            d = f"{self.ep}/frames/{frame:06d}"
            w, h, ch, depth, rgb = read_png(f"{d}/{cam['file']}.rgb.png")
            assert ch == 3 and depth == 8
            dw, dh, dch, ddepth, dep = read_png(f"{d}/{cam['file']}.depth.png")
            assert dch == 1 and ddepth == 16
            # PNG stores 16-bit samples big-endian; the message says which it is.
            self.cache[key] = (w, h, rgb, dep)
        return self.cache[key]

    def publish_frame(self):
        with self.lock:
            frame, fingers = self.frame, self.fingers
        stamp = rospy.Time.now()
        for cam, color_pub, depth_pub, info_pub in self.cams:
            w, h, rgb, dep = self.images(frame, cam)
            optical = f"{ros_name(cam['name'])}_color_optical_frame"
            img = Image(height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w, data=rgb)
            img.header.stamp, img.header.frame_id = stamp, optical
            dimg = Image(height=h, width=w, encoding="16UC1", is_bigendian=1, step=2 * w, data=dep)
            dimg.header.stamp, dimg.header.frame_id = stamp, optical
            k = [v for row in cam["intrinsics"] for v in row]
            info = CameraInfo(
                height=h,
                width=w,
                distortion_model="plumb_bob",
                D=[0.0] * 5,
                K=k,
                R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                P=[k[0], 0.0, k[2], 0.0, 0.0, k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0],
            )
            info.header.stamp, info.header.frame_id = stamp, optical
            color_pub.publish(img)
            depth_pub.publish(dimg)
            info_pub.publish(info)
        if fingers is not None:
            self.publish_fingers(*fingers)

    def publish_fingers(self, left, right):
        msg = TFMessage()
        for name, c in (("left_finger", left), ("right_finger", right)):
            t = TransformStamped()
            t.header.stamp = rospy.Time.now()
            t.header.frame_id = "world"
            t.child_frame_id = name
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = c
            t.transform.rotation.w = 1.0
            msg.transforms.append(t)
        self.tf.publish(msg)

    def on_width(self, msg):
        self.note(type="width", data=msg.data)
        with self.lock:
            self.width = msg.data

    def on_grip(self, msg):
        seq = msg.header.seq
        p, q = msg.pose.position, msg.pose.orientation
        # The width is sent before the pose; wait for it a little if its connection is slower.
        for _ in range(200):
            with self.lock:
                width = self.width
            if width is not None:
                break
            time.sleep(0.01)
        self.note(
            type="grip",
            seq=seq,
            frame_id=msg.header.frame_id,
            position=[p.x, p.y, p.z],
            orientation=[q.x, q.y, q.z, q.w],
            width=width,
        )
        if self.args.no_ack or seq in self.done:
            return
        self.done.add(seq)
        if self.args.fail:
            self.reply.publish(String(data=f"failed {seq}: the arm is in a protective stop"))
            return
        grips = self.episode["grips"]
        g = grips[min(seq - 1, len(grips) - 1)]
        first, last = g["frames"]
        frames = self.episode["frames"]
        for f in range(first, last + 1):
            rec = frames[f]
            if rec["left"] is not None and rec["right"] is not None:
                self.publish_fingers(rec["left"], rec["right"])
                with self.lock:
                    self.fingers = (rec["left"], rec["right"])
            time.sleep(0.01)
        with self.lock:
            self.frame = last
            self.width = None
        self.reply.publish(String(data=f"done {seq}"))

    def on_command(self, msg):
        self.note(type="command", data=msg.data)
        if msg.data == "open":
            self.reply.publish(String(data="opened"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--episode", type=int, default=0)
    ap.add_argument("--log", required=True)
    ap.add_argument("--no-ack", action="store_true", help="never acknowledge a grip")
    ap.add_argument("--fail", action="store_true", help="report every grip as failed")
    ap.add_argument("--silent", default=None, help="a camera that never publishes")
    ap.add_argument("--rate", type=float, default=5.0)
    args = ap.parse_args()
    rospy.init_node("clayform_player", disable_signals=False)
    player = Player(args)
    player.note(type="ready")
    rate = rospy.Rate(args.rate)
    while not rospy.is_shutdown():
        player.publish_frame()
        rate.sleep()


if __name__ == "__main__":
    main()

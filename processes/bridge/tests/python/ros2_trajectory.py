"""The ROS 2 side of tests/ros2.rs, written from ROS 2's and rmw_zenoh's conventions with
tools we did not write: eclipse-zenoh (the subscriber, and zenoh's ext deserializer for
rmw_zenoh's attachment) and rosbags (the RIHS01 type hash of the key, and the CDR
deserializer of trajectory_msgs/msg/JointTrajectory).

    python3 ros2_trajectory.py --listen tcp/127.0.0.1:PORT --domain 0 --topic /a/b --count N

Listens like a ROS host's zenoh router, subscribes on rmw_zenoh's key of the topic, prints
`ready KEY`, then one JSON line per message received, and exits after N.
"""

import argparse
import json
import sys
from importlib.metadata import version

PINS = {"eclipse-zenoh": "1.10.2", "rosbags": "0.11.9"}
for name, want in PINS.items():
    have = version(name)
    if have != want:
        sys.exit(f"{name} {have} is installed, the check is pinned to {want} (bash tools/setup.sh)")

import zenoh  # noqa: E402
from zenoh.ext import Int64, UInt8, z_deserialize  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TYPE = "trajectory_msgs/msg/JointTrajectory"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--topic", required=True)
    p.add_argument("--count", type=int, required=True)
    a = p.parse_args()
    store = get_typestore(Stores.ROS2_JAZZY)
    pkg, kind, name = TYPE.split("/")
    # rmw_zenoh: <domain>/<topic without its leading slash>/<pkg>::<kind>::dds_::<Name>_/<RIHS01 hash>
    key = f"{a.domain}/{a.topic.lstrip('/')}/{pkg}::{kind}::dds_::{name}_/{store.hash_rihs01(TYPE)}"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([a.listen]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    sub = session.declare_subscriber(key)
    print("ready", key, flush=True)
    for _ in range(a.count):
        sample = sub.recv()
        msg = store.deserialize_cdr(bytes(sample.payload.to_bytes()), TYPE)
        seq, stamp_ns, gid = z_deserialize(tuple[Int64, Int64, list[UInt8]], sample.attachment)
        print(json.dumps({
            "key": str(sample.key_expr),
            "joint_names": list(msg.joint_names),
            "positions": [[float(x) for x in pt.positions] for pt in msg.points],
            "times_sec": [pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9 for pt in msg.points],
            "stamp": [msg.header.stamp.sec, msg.header.stamp.nanosec],
            "sequence_number": seq,
            "source_timestamp_ns": stamp_ns,
            "gid_len": len(gid),
        }), flush=True)
    session.close()


if __name__ == "__main__":
    main()

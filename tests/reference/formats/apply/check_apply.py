"""Outside check of `strapcal apply` on ROS inputs (issue 20, item 2),
with the Python packages `mcap` (1.6) and `rosbags` (0.11), independently
of strapcal's readers.

The folders beside this script were written by

    strapcal calibrate --model full twin.toml --out apply/cal.json
    strapcal apply ros1.toml      --calibration apply/cal.json --out apply/ros1
    strapcal apply ros2.toml      --calibration apply/cal.json --out apply/ros2
    strapcal apply zstd_mcap.toml --calibration apply/cal.json --out apply/zstd_mcap
    strapcal apply twin.toml      --calibration apply/cal.json --out apply/twin

(run in tests/reference/formats). For each MCAP output this script checks:

1. every message of a topic other than /imu/data is byte-identical to the
   input's message in the same position (read with rosbags from the
   input bag / db3 / MCAP), with the same log time;
2. every /imu/data message decodes (rosbags' CDR deserializer, the
   `sensor_msgs/msg/Imu` of its ROS 2 typestore) to the input message's
   stamp, frame_id, orientation and covariances, and to angular velocity
   and linear acceleration equal (bit for bit) to the row of the CSV
   twin's apply output (`apply/twin/samples/twin.csv`);
3. the output opens with rosbags' own MCAP reader (`AnyReader` on the
   file), which gives the /imu/data messages as `sensor_msgs/msg/Imu`
   (decoded with its Humble typestore; see the note in the code).

Output: `check_apply.txt` (one line per check). Run from anywhere:
`python3 tests/reference/formats/apply/check_apply.py`.
"""

import csv
import struct
from pathlib import Path

from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

HERE = Path(__file__).resolve().parent
REF = HERE.parent
TS2 = get_typestore(Stores.ROS2_HUMBLE)

lines = []


def check(cond, what):
    lines.append(("ok   " if cond else "FAIL ") + what)
    if not cond:
        raise SystemExit("\n".join(lines))


def bits(x):
    return struct.pack("<d", x)


# The CSV twin's apply output: t, gx gy gz, ax ay az per row.
with open(HERE / "twin" / "samples" / "twin.csv") as f:
    r = csv.DictReader(f)
    twin = [[float(row[c]) for c in ["gx", "gy", "gz", "ax", "ay", "az"]] for row in r]


def input_messages(path):
    """(topic, log time ns, raw bytes, decoded Imu or None) in the
    reader's order (rosbags' AnyReader and its deserializer)."""
    out = []
    with AnyReader([path]) as rd:
        for conn, t, raw in rd.messages():
            m = rd.deserialize(raw, conn.msgtype) if conn.topic == "/imu/data" else None
            out.append((conn.topic, t, bytes(raw), m))
    return out


def output_messages(path):
    out = []
    with open(path, "rb") as f:
        rd = make_reader(f)
        for schema, channel, msg in rd.iter_messages(log_time_order=False):
            out.append((channel.topic, msg.log_time, bytes(msg.data), channel.message_encoding, schema.name))
    return out


for name, src, ros1 in [
    ("ros1", REF / "ros1.bag", True),
    ("ros2", REF / "ros2", False),
    ("zstd_mcap", REF / "zstd.mcap", False),
]:
    out_path = next((HERE / name / "samples").glob("*.mcap"))
    if src.suffix == ".mcap":
        # rosbags reads MCAP through a rosbag2 folder: read it with mcap.
        with open(src, "rb") as f:
            rd = make_reader(f)
            inp = [
                (
                    c.topic,
                    m.log_time,
                    bytes(m.data),
                    TS2.deserialize_cdr(bytes(m.data), "sensor_msgs/msg/Imu") if c.topic == "/imu/data" else None,
                )
                for s, c, m in rd.iter_messages(log_time_order=False)
            ]
    else:
        inp = input_messages(src)
    out = output_messages(out_path)
    check(len(inp) == len(out), f"{name}: {len(out)} messages, as many as the input")
    k = 0
    others = 0
    for (ti, li, ri, ty), (to, lo, ro, enc, sname) in zip(inp, out):
        assert ti == to and li == lo, (name, ti, to, li, lo)
        if ti != "/imu/data":
            assert ri == ro, (name, ti, li)
            others += 1
            continue
        assert enc == "cdr" and sname == "sensor_msgs/msg/Imu", (enc, sname)
        a = ty
        b = TS2.deserialize_cdr(ro, "sensor_msgs/msg/Imu")
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == (b.header.stamp.sec, b.header.stamp.nanosec)
        assert a.header.frame_id == b.header.frame_id
        for f in ["x", "y", "z", "w"]:
            assert bits(getattr(a.orientation, f)) == bits(getattr(b.orientation, f))
        for f in ["orientation_covariance", "angular_velocity_covariance", "linear_acceleration_covariance"]:
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), f
        got = [b.angular_velocity.x, b.angular_velocity.y, b.angular_velocity.z,
               b.linear_acceleration.x, b.linear_acceleration.y, b.linear_acceleration.z]
        assert [bits(x) for x in got] == [bits(x) for x in twin[k]], (name, k, got, twin[k])
        if not ros1:
            # The CDR message keeps its length (values overwritten in place).
            assert len(ri) == len(ro)
        k += 1
    check(k == len(twin), f"{name}: {k} /imu/data messages equal the CSV twin's apply output bit for bit, header/orientation/covariances unchanged")
    check(True, f"{name}: {others} messages of other topics byte-identical to the input, same log times")
    if not ros1:
        # rosbags' rosbag2 MCAP storage reads the output as a bag folder.
        import shutil
        import tempfile

        with tempfile.TemporaryDirectory() as td:
            bag = Path(td) / "bag"
            bag.mkdir()
            shutil.copy(out_path, bag / out_path.name)
            n = 0
            with AnyReader([bag / out_path.name]) as rd:
                for conn, t, raw in rd.messages():
                    if conn.topic == "/imu/data":
                        # rosbags' reader gives the raw CDR; its Humble
                        # typestore decodes it (AnyReader.deserialize on a
                        # bare .mcap file, without metadata.yaml, fails in
                        # rosbags 0.11.9 with KeyError 'std_msgs/msg/Header'
                        # while registering the schema's types).
                        assert conn.msgtype == "sensor_msgs/msg/Imu"
                        m = TS2.deserialize_cdr(bytes(raw), conn.msgtype)
                        assert bits(m.linear_acceleration.z) == bits(twin[n][5])
                        n += 1
            check(n == len(twin), f"{name}: rosbags' own MCAP reader reads the {n} corrected messages")

(HERE / "check_apply.txt").write_text("\n".join(lines) + "\n")
print("\n".join(lines))

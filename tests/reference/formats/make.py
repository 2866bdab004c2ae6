"""Reference recordings of issue 20 (ROS 1/ROS 2/MCAP, binary records,
preambles, split triads with different delimiters), written independently
of strapcal with the Python packages `rosbags` (0.11) and `mcap` (1.6).

Input: `sim/`, a simulated six-position session written by

    strapcal simulate --imu tactical-fog --procedure six-position \
        --latitude-deg 50 --dwell-s 5 --rate-hz 10 --out sim

(50 samples per position at 10 Hz, rates in rad/s and m/s²). The six step
files are joined into one continuous recording of 300 samples with time
stamps k × 0.1 s (integer nanoseconds k × 10^8), then written as:

* `twin.csv` — the text twin (rad/s, m/s², `repr` of each float: exact);
* `ros1.bag` (uncompressed), `ros1_lz4.bag` (lz4 chunks), `ros1_bz2.bag`;
* `ros2/` — a rosbag2 folder, sqlite3 storage (`ros2.db3`, CDR);
* `zstd.mcap`, `lz4.mcap` — MCAP with zstd / lz4 chunks (CDR messages
  serialized by rosbags, containers written by `mcap`);
* `increments.bin` — seven little-endian f64 per record: time, angle
  increments (rad), velocity increments (m/s), with `increments.csv` its
  text twin;
* `counts_be.bin` — big-endian i16 counts with offset 1000 (gyro 1e-5
  rad/s per count, accel 2e-3 m/s² per count), `counts.csv` its text twin;
* `preamble.csv` — the twin with a four-line `key,value` preamble;
* `split_gyro.txt` (whitespace) and `split_accel.csv` (`;`) — the triads in
  two files with their own time stamps.

Every manifest (`*.toml`) reads the same samples with explicit rows.
Run: `python3 tests/reference/formats/make.py` (rewrites the outputs).
"""

import csv
import shutil
import struct
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer as McapWriter
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_typestore

HERE = Path(__file__).resolve().parent
STEPS = ["+x", "-x", "+y", "-y", "+z", "-z"]
DT_NS = 100_000_000

rows = []
for k in range(1, 7):
    with open(HERE / "sim" / f"step-{k:02d}.csv") as f:
        r = csv.DictReader(f)
        for row in r:
            rows.append([float(row[c]) for c in ["gx", "gy", "gz", "ax", "ay", "az"]])
n = len(rows)
stamps_ns = [i * DT_NS for i in range(n)]


def t_text(ns):
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def t_float(ns):
    return float(t_text(ns))


def manifest(extra_samples, gyro="", accel="", steps=True):
    lines = [
        "format_version = 1",
        'imu = "tactical-fog #0"',
        "[site]",
        'name = "simulated"',
        'latitude = "50"',
        "[procedure]",
        'name = "six-position"',
        "[gyro]",
        gyro,
        "[accel]",
        accel,
        "[samples]",
        'layout = "continuous"',
        extra_samples,
    ]
    if steps:
        for i, s in enumerate(STEPS):
            lines += ["[[step]]", f'label = "{s}"', f"rows = [{50 * i}, {50 * (i + 1)}]"]
    return "\n".join(l for l in lines if l) + "\n"


RATE_COLS = (
    'unit = "rad/s"\ncolumns = ["gx", "gy", "gz"]',
    'unit = "m/s2"\ncolumns = ["ax", "ay", "az"]',
)


def write(name, text):
    (HERE / name).write_text(text)


# The text twin.
with open(HERE / "twin.csv", "w") as f:
    f.write("t,gx,gy,gz,ax,ay,az\n")
    for ns, v in zip(stamps_ns, rows):
        f.write(t_text(ns) + "," + ",".join(repr(x) for x in v) + "\n")
write("twin.toml", manifest('file = "twin.csv"\ntime_column = "t"\nrate_hz = 10.0', *RATE_COLS))

# ROS messages.
ts2 = get_typestore(Stores.ROS2_HUMBLE)
ts1 = get_typestore(Stores.ROS1_NOETIC)
Imu2 = ts2.types["sensor_msgs/msg/Imu"]
Header2 = ts2.types["std_msgs/msg/Header"]
Time2 = ts2.types["builtin_interfaces/msg/Time"]
Quat2 = ts2.types["geometry_msgs/msg/Quaternion"]
Vec2 = ts2.types["geometry_msgs/msg/Vector3"]


def imu2(ns, v, ts):
    Imu = ts.types["sensor_msgs/msg/Imu"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Quat = ts.types["geometry_msgs/msg/Quaternion"]
    Vec = ts.types["geometry_msgs/msg/Vector3"]
    hdr_kw = dict(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="imu_link")
    if "seq" in Header.__dataclass_fields__:
        hdr_kw["seq"] = 0
    return Imu(
        header=Header(**hdr_kw),
        orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.array([-1.0] + [0.0] * 8),
        angular_velocity=Vec(x=v[0], y=v[1], z=v[2]),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=Vec(x=v[3], y=v[4], z=v[5]),
        linear_acceleration_covariance=np.zeros(9),
    )


ROS_MANIFEST = 'format = "{fmt}"\nfile = "{file}"\ntopic = "/imu/data"'

# ROS 1 bags: receive time = header stamp + 1 ms (so the two differ).
for name, comp in [("ros1.bag", None), ("ros1_lz4.bag", "LZ4"), ("ros1_bz2.bag", "BZ2")]:
    p = HERE / name
    p.unlink(missing_ok=True)
    w = Bag1Writer(p)
    if comp:
        w.set_compression(getattr(Bag1Writer.CompressionFormat, comp))
    w.open()
    conn = w.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=ts1)
    other = w.add_connection("/status", "std_msgs/msg/String", typestore=ts1)
    for i, (ns, v) in enumerate(zip(stamps_ns, rows)):
        w.write(conn, ns + 1_000_000, ts1.serialize_ros1(imu2(ns, v, ts1), "sensor_msgs/msg/Imu"))
        if i % 50 == 0:
            s = ts1.types["std_msgs/msg/String"](data=f"position {i // 50}")
            w.write(other, ns + 2_000_000, ts1.serialize_ros1(s, "std_msgs/msg/String"))
    w.close()
    write(name.replace(".bag", ".toml"), manifest(ROS_MANIFEST.format(fmt="ros1", file=name)))

# ROS 2 sqlite3.
d = HERE / "ros2"
if d.exists():
    shutil.rmtree(d)
w = Bag2Writer(d, version=8)
w.open()
conn = w.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=ts2)
for ns, v in zip(stamps_ns, rows):
    w.write(conn, ns + 1_000_000, ts2.serialize_cdr(imu2(ns, v, ts2), "sensor_msgs/msg/Imu"))
w.close()
write("ros2.toml", manifest(ROS_MANIFEST.format(fmt="ros2", file="ros2")))

# MCAP, zstd and lz4 chunks; the schema is the ROS 2 message definition.
IMU_DEF = "\n".join(
    [
        "std_msgs/Header header",
        "geometry_msgs/Quaternion orientation",
        "float64[9] orientation_covariance",
        "geometry_msgs/Vector3 angular_velocity",
        "float64[9] angular_velocity_covariance",
        "geometry_msgs/Vector3 linear_acceleration",
        "float64[9] linear_acceleration_covariance",
    ]
)
for name, comp in [("zstd.mcap", CompressionType.ZSTD), ("lz4.mcap", CompressionType.LZ4)]:
    with open(HERE / name, "wb") as f:
        w = McapWriter(f, chunk_size=8192, compression=comp)
        w.start(profile="ros2", library="make.py")
        sid = w.register_schema(name="sensor_msgs/msg/Imu", encoding="ros2msg", data=IMU_DEF.encode())
        cid = w.register_channel(topic="/imu/data", message_encoding="cdr", schema_id=sid)
        for i, (ns, v) in enumerate(zip(stamps_ns, rows)):
            data = bytes(ts2.serialize_cdr(imu2(ns, v, ts2), "sensor_msgs/msg/Imu"))
            w.add_message(channel_id=cid, log_time=ns + 1_000_000, data=data, publish_time=ns, sequence=i)
        w.finish()
    write(name.replace(".mcap", "_mcap.toml"), manifest(ROS_MANIFEST.format(fmt="mcap", file=name)))

# Binary increments: t, dtheta (rad), dv (m/s) per 0.1 s, and the text twin.
dt = 0.1
with open(HERE / "increments.bin", "wb") as fb, open(HERE / "increments.csv", "w") as ft:
    ft.write("t,dtx,dty,dtz,dvx,dvy,dvz\n")
    for ns, v in zip(stamps_ns, rows):
        rec = [t_float(ns)] + [x * dt for x in v]
        fb.write(struct.pack("<7d", *rec))
        ft.write(",".join(repr(x) for x in rec) + "\n")
INC = (
    'output = "increment"\nunit = "rad"\ncolumns = [{0}, {1}, {2}]',
    'output = "increment"\nunit = "m/s"\ncolumns = [{3}, {4}, {5}]',
)
write(
    "increments_bin.toml",
    manifest(
        'format = "binary"\nfile = "increments.bin"\nrecord = ["f64", "f64", "f64", "f64", "f64", "f64", "f64"]\nbyte_order = "little"\ntime_column = 0\nrate_hz = 10.0',
        INC[0].format(1, 2, 3, 4, 5, 6),
        INC[1].format(1, 2, 3, 4, 5, 6),
    ),
)
write(
    "increments_csv.toml",
    manifest(
        'file = "increments.csv"\ntime_column = "t"\nrate_hz = 10.0',
        INC[0].format('"dtx"', '"dty"', '"dtz"', 0, 0, 0),
        INC[1].format(0, 0, 0, '"dvx"', '"dvy"', '"dvz"'),
    ),
)

# Big-endian i16 counts with offset, a 16-byte file header, no time column.
GS, AS, OFF = 1e-5, 2e-3, 1000
with open(HERE / "counts_be.bin", "wb") as fb, open(HERE / "counts.csv", "w") as ft:
    fb.write(b"COUNTS-LOG v1\x00\x00\x00")
    ft.write("gx,gy,gz,ax,ay,az\n")
    for v in rows:
        c = [round(x / GS) + OFF for x in v[:3]] + [round(x / AS) + OFF for x in v[3:]]
        assert all(-32768 <= x <= 32767 for x in c)
        fb.write(struct.pack(">6h", *c))
        ft.write(",".join(str(x) for x in c) + "\n")
CNT = (
    f'unit = "rad/s"\ncounts_scale = {GS}\ncounts_offset = {OFF}.0\ncolumns = [{{0}}, {{1}}, {{2}}]',
    f'unit = "m/s2"\ncounts_scale = {AS}\ncounts_offset = {OFF}.0\ncolumns = [{{3}}, {{4}}, {{5}}]',
)
write(
    "counts_bin.toml",
    manifest(
        'format = "binary"\nfile = "counts_be.bin"\nrecord = ["i16", "i16", "i16", "i16", "i16", "i16"]\nbyte_order = "big"\nskip_bytes = 16\nrate_hz = 10.0',
        CNT[0].format(0, 1, 2, 3, 4, 5),
        CNT[1].format(0, 1, 2, 3, 4, 5),
    ),
)
write(
    "counts_csv.toml",
    manifest(
        'file = "counts.csv"\nrate_hz = 10.0',
        CNT[0].format('"gx"', '"gy"', '"gz"', 0, 0, 0),
        CNT[1].format(0, 0, 0, '"ax"', '"ay"', '"az"'),
    ),
)

# A four-line key,value preamble before the header (an Arduino logger's).
twin = (HERE / "twin.csv").read_text()
(HERE / "preamble.csv").write_text("Fs,10\nLogging Type,0\nDevice,MPU-6050\nStart,0\n" + twin)
write("preamble.toml", manifest('file = "preamble.csv"\ntime_column = "t"\nrate_hz = 10.0\nskip_lines = 4', *RATE_COLS))
write("preamble_noskip.toml", manifest('file = "preamble.csv"\ntime_column = "t"\nrate_hz = 10.0', *RATE_COLS))

# Split triads, different delimiters, time stamps, no rate_hz.
with open(HERE / "split_gyro.txt", "w") as fg, open(HERE / "split_accel.csv", "w") as fa:
    fg.write("t  gx  gy  gz\n")
    fa.write("t;ax;ay;az\n")
    for ns, v in zip(stamps_ns, rows):
        fg.write(t_text(ns) + "  " + "  ".join(repr(x) for x in v[:3]) + "\n")
        fa.write(t_text(ns) + ";" + ";".join(repr(x) for x in v[3:]) + "\n")
write(
    "split.toml",
    manifest(
        'time_column = "t"',
        'unit = "rad/s"\ncolumns = ["gx", "gy", "gz"]\nfile = "split_gyro.txt"\ndelimiter = "whitespace"',
        'unit = "m/s2"\ncolumns = ["ax", "ay", "az"]\nfile = "split_accel.csv"\ndelimiter = ";"',
    ),
)
# The twin without rate_hz: the rate comes from the time stamps.
write("twin_norate.toml", manifest('file = "twin.csv"\ntime_column = "t"', *RATE_COLS))
print(f"wrote {n} samples")

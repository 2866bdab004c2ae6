#!/usr/bin/env python3
"""Write the initial seed corpora, fuzz/corpus/<target>/seed-*, from the
repository's shipped files and small snippets of ../shared/external (when
present). Run from the repository root: python3 fuzz/seed-corpus.py

The fuzzers then grow the corpora; `cargo +nightly fuzz cmin <target>`
minimises them. The option bytes in front of some seeds are those of the
targets in fuzz/checks.rs."""

import glob
import gzip
import hashlib
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXT = os.path.join(os.path.dirname(ROOT), "shared", "external")
os.chdir(ROOT)


def put(target, data):
    d = os.path.join("fuzz", "corpus", target)
    os.makedirs(d, exist_ok=True)
    name = "seed-" + hashlib.sha1(data).hexdigest()[:16]
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def read(path):
    with open(path, "rb") as f:
        return f.read()


def head(path, n=2048):
    """The first n bytes (decompressed), cut at a line end."""
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rb") as f:
        data = f.read(n)
    cut = data.rfind(b"\n")
    return data[: cut + 1] if cut > 0 else data


def external(*parts):
    p = os.path.join(EXT, *parts)
    return p if os.path.exists(p) else None


# number: the unit tests' forms, words, and cells of the shipped logs.
numbers = [
    "1e3", "-2.5E-3", "0.1", ".5", "5.", "5.e3", "12345678901234567890.5",
    "inf", "-nan", "+Infinity", "0.0183216", "15289.885", "-9.812345",
    "12345678", "1234.5678", "123456789.5", "+7", "-.25", "1.5e2", "1e22",
    "1e23", "9007199254740993", "1e-400", "1e400", "-0", "0e999999999999",
    "abc", "-", "+", ".", "-.", "e5", "1e", "1e+", "1.2.3", " 1", "1 ",
    "infin", "nan1", "0x10", "1_000", "", "5.672320069e-5", "9.786660000e0",
    "-2.424068406e-7", "499560.0002320", "-0.0000053959", "10.332114257812501",
    "2.2250738585072011e-308", "4.9406564584124654e-324", "1.7976931348623157e308",
    "0.000000000000000000000000000001", "123456789012345678901234567890e-10",
]
for s in numbers:
    put("number", s.encode())

# manifest: every shipped and test manifest.
for p in sorted(
    glob.glob("data/**/dataset.toml", recursive=True)
    + glob.glob("tests/corpus/*/dataset.toml")
    + glob.glob("tests/reference/dataset-small/*.toml")
    + ["docs/report-example/ferraris-input/dataset.toml"]
):
    if "procedure" not in os.path.basename(p):
        put("manifest", read(p))

# procedure: the shipped and test procedures.
for p in sorted(
    glob.glob("procedures/*.toml")
    + glob.glob("tests/procedures/*.toml")
    + ["tests/corpus/procedure.toml", "tests/reference/dataset-small/procedure.toml",
       "docs/report-example/ferraris-input/ferraris.toml"]
):
    put("procedure", read(p))

# imu: presets and instances.
for p in sorted(
    glob.glob("data/imu/*.toml")
    + glob.glob("data/sim/*/*.toml")
    + glob.glob("data/sim/*/*/imu-instance.toml")
):
    put("imu", read(p))

# calibration: the shipped calibration files, and a foreign JSON.
for p in sorted(
    glob.glob("data/calibrations/*.json") + glob.glob("docs/report-example/*/calibration.json")
):
    put("calibration", read(p))
if external("imucal_ferraris", "upstream_snapshot_example_cal.json"):
    put("calibration", read(external("imucal_ferraris", "upstream_snapshot_example_cal.json")))

# averages_csv: option byte (units, gzip) + the paper's averages and small
# variants with units, standard errors and published values.
paper = read("data/paper/experiments.csv")
put("averages_csv", b"\x00" + paper)
put("averages_csv", b"\x10" + paper)
put(
    "averages_csv",
    b"\x05label,omega_x,omega_y,omega_z,f_x,f_y,f_z\n+y 000,1.5,15.0,-2,0.01,9.81,0.02\n",
)
put(
    "averages_csv",
    b"\x00label,reference_latitude,table_heading_deg,omega_x_rad_s,omega_y_rad_s,omega_z_rad_s,"
    b"f_x_g,f_y_g,f_z_g,omega_x_sem_rad_s,omega_y_sem_rad_s,omega_z_sem_rad_s,"
    b"f_x_sem_g,f_y_sem_g,f_z_sem_g,note\n"
    b"a,50:27:00,30,1e-5,2e-5,-3e-5,0.001,1.0,-0.002,1e-8,1e-8,1e-8,1e-6,1e-6,1e-6,\"x, y\"\n"
    b"b,50.45N,60,1e-5,2e-5,-3e-5,0.001,1.0,-0.002,,,,,,,\n",
)

# sample_csv: two option bytes + heads of the shipped and external logs.
logs = sorted(glob.glob("data/sim/*/*/steps/step-01.csv.gz")) + sorted(
    glob.glob("tests/reference/dataset-small/*.csv")
) + sorted(glob.glob("tests/corpus/*/a.csv"))
for name in [
    ("whu_imu_course", "staticdata.txt"),
    ("whu_imu_course", "six_position_acc_increments.csv.gz"),
    ("smac_imudata_adis16405", "adis_16405_imu1.csv.gz"),
    ("imucal_ferraris", "example_ferraris_session.csv"),
    ("allantools_stable32", "ocxo", "ocxo_frequency.txt"),
    ("allantools_stable32", "phasedat", "PHASE.DAT"),
]:
    p = external(*name)
    if p:
        logs.append(p)
for i, p in enumerate(logs):
    h = head(p, 1536)
    put("sample_csv", bytes([i % 8, i * 37 % 256]) + h)
    if i % 3 == 0:
        put("sample_csv", bytes([0x80 | (i % 8), i * 11 % 256]) + h)
put("sample_csv", b"\x01\x00\xef\xbb\xbf# c\r\nt,\"a\", b ;\r\n0,1.5,\"2\"\r\n\r\n1, -3e2 ,4\n2,5,6")
put("sample_csv", b"\x05\x00  1  2\t3\n 4 5 6 \n")

# gzip: mode + where + small payloads.
for i, p in enumerate(logs[:8]):
    h = head(p, 512)
    for mode in range(6):
        put("gzip", bytes([mode, (i * 53 + mode * 17) % 256]) + h)
put("gzip", b"\x00\x00\x1f\x8b\x08\x00garbage garbage garbage")

# allan_log: two option bytes + heads of logs with >= 3 samples.
for i, p in enumerate(logs):
    h = head(p, 4096)
    put("allan_log", bytes([i * 29 % 256, 1 + 4 * i]) + h)
put("allan_log", b"\x00\x01" + b"".join(b"%d\n" % ((k * 7919) % 13) for k in range(64)))

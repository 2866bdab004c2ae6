"""Writes the bad-input corpus: one folder per case, each a dataset whose
load must fail with one Error::Input (see tests/it/dataset_corpus.rs).
Run from this folder: python3 make.py. Deterministic."""
import os, shutil

HEADER = "t,gx,gy,gz,ax,ay,az"


def rows(n, t0, az):
    out = []
    for i in range(n):
        e = ((i * 37) % 11 - 5) * 1e-4
        out.append("%.2f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f" % (t0 + 0.01 * i, 0.001 + e, -0.002 - e, 0.003, 0.001 + e, -0.001, az + e))
    return out


A = rows(20, 0.0, 1.0)
B = rows(20, 0.2, -1.0)

MANIFEST = """format_version = 1
imu = "corpus"

[site]
name = "lab"

[procedure]
path = "../procedure.toml"

[gyro]
output = "rate"
unit = "{gyro_unit}"
columns = ["gx", "gy", "gz"]

[accel]
output = "rate"
unit = "g"
columns = ["ax", "ay", "az"]{accel_extra}

[samples]
rate_hz = {rate}
time_column = "t"
layout = "per-step"{samples_extra}
{steps}"""

STEPS = """
[[step]]
label = "a"
file = "a.csv"

[[step]]
label = "b"
file = "b.csv"
"""


def case(name, a=None, b=None, header=HEADER, gyro_unit="deg/s", rate="100.0",
         samples_extra="", accel_extra="", steps=STEPS, manifest=None, extra=None):
    d = os.path.join(os.path.dirname(os.path.abspath(__file__)), name)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    m = manifest or MANIFEST.format(gyro_unit=gyro_unit, rate=rate, samples_extra=samples_extra,
                                    accel_extra=accel_extra, steps=steps)
    open(os.path.join(d, "dataset.toml"), "w").write(m)
    for fname, body in (("a.csv", a if a is not None else A), ("b.csv", b if b is not None else B)):
        hb = header if fname == "a.csv" else HEADER
        open(os.path.join(d, fname), "w").write(hb + "\n" + "".join(r + "\n" for r in body))
    for fname, data in (extra or {}).items():
        open(os.path.join(d, fname), "wb").write(data)


def edit(base, i, col, value):
    r = list(base)
    cells = r[i].split(",")
    cells[col] = value
    r[i] = ",".join(cells)
    return r


# Row i of a CSV body is on line i + 2 (line 1 is the header).
case("malformed-row", a=edit(A, 3, 2, "abc"))                 # a.csv:5:3 gy
case("ragged-row", a=A[:4] + [",".join(A[4].split(",")[:5])] + A[5:])  # a.csv:6:6
case("missing-column", header="t,gx,gy,gyro_z,ax,ay,az")       # a.csv:1 gz
case("duplicated-column", header="t,gx,gy,gz,ax,ax,az")        # a.csv:1:6 ax
case("non-monotonic-time", b=edit(B, 6, 0, "0.21"))            # b.csv:8:1 t
case("time-jump", b=B[:8] + [r.replace("0.", "1.", 1) for r in B[8:]])  # b.csv:10:1 t
case("nan-value", a=edit(A, 2, 4, "NaN"))                      # a.csv:4:5 ax
case("inf-value", a=edit(A, 9, 6, "inf"))                      # a.csv:11:7 az
case("saturated", a=edit(A, 12, 6, "2.00000"), accel_extra="\nsaturation = 2.0")  # a.csv:14:7 az
case("empty-step", b=[])                                       # b.csv:2
case("unknown-key", samples_extra='\ncolour = "red"')          # dataset.toml:24 colour
case("wrong-type", rate='"fast"')                              # dataset.toml:22 rate_hz
case("unknown-unit", gyro_unit="furlong/s")                    # dataset.toml:13 gyro.unit
LOG_MANIFEST = MANIFEST.format(gyro_unit="deg/s", rate="100.0", accel_extra="",
                               samples_extra='\nfile = "log.csv"\nsegmentation = "explicit"',
                               steps='\n[[step]]\nlabel = "a"\nrows = [0, 20]\n\n[[step]]\nlabel = "b"\nrows = [20, 60]\n'
                               ).replace('layout = "per-step"', 'layout = "continuous"')
case("short-log", manifest=LOG_MANIFEST,
     extra={"log.csv": (HEADER + "\n" + "".join(r + "\n" for r in A + B)).encode()})
case("corrupt-gzip", manifest=LOG_MANIFEST.replace('"log.csv"', '"log.csv.gz"'),
     extra={"log.csv.gz": b"\x1f\x8b\x08\x00this is not deflate data at all"})
case("unknown-step", steps=STEPS + '\n[[step]]\nlabel = "c"\nfile = "a.csv"\n')
case("missing-step", steps='\n[[step]]\nlabel = "a"\nfile = "a.csv"\n')
print("ok")

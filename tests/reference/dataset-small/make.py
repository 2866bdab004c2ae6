"""Generates the small reference dataset used by tests/it/dataset.rs and the
expected per-step statistics, computed independently with numpy.

Run from this folder: python3 make.py  (writes *.csv, log.csv.gz,
expected.json; deterministic: fixed seed, fixed number formatting)."""
import gzip, json
import numpy as np

rng = np.random.default_rng(20261213)
RATE = 100.0
DT = 1.0 / RATE
G = 9.80665  # the unit g
steps = [
    # label, n, gyro mean deg/s, accel mean g
    ("up", 600, [0.002, -0.001, 0.004], [0.001, -0.002, 1.0]),
    ("down", 500, [0.002, -0.001, -0.004], [0.0015, 0.002, -1.0]),
    ("spin", 300, [0.0, 0.0, 30.0], [0.001, -0.002, 1.0]),  # 3 s at 30 deg/s = 90 deg
    ("rate", 400, [0.0, 0.0, 10.0], [0.001, -0.002, 1.0]),
]
expected = {}
t = 0.0
log_rows = []
for label, n, w, a in steps:
    gyro = np.array(w) + 0.01 * rng.standard_normal((n, 3))
    acc = np.array(a) + 0.0005 * rng.standard_normal((n, 3))
    # Round as written, so the expected values use exactly the file's numbers.
    gyro = np.round(gyro, 6)
    acc = np.round(acc, 7)
    ts = np.round(t + DT * np.arange(n), 4)
    t = ts[-1] + DT
    rows = []
    for i in range(n):
        rows.append("%.4f,%.7f,%.7f,%.7f,%.6f,%.6f,%.6f" % (ts[i], *acc[i], *gyro[i]))
    with open(f"{label}.csv", "w") as f:
        f.write("t,ax,ay,az,gx,gy,gz\n" + "\n".join(rows) + "\n")
    log_rows += rows
    w_rad = np.radians(gyro)
    f_si = acc * G
    e = {
        "count": n,
        "mean_omega_rad_s": w_rad.mean(0).tolist(),
        "mean_f_m_s2": f_si.mean(0).tolist(),
        "std_omega_rad_s": w_rad.std(0, ddof=1).tolist(),
        "std_f_m_s2": f_si.std(0, ddof=1).tolist(),
        "sem_f_m_s2": (f_si.std(0, ddof=1) / np.sqrt(n)).tolist(),
        "duration_s": n * DT,
        "integrated_angle_rad": (w_rad.sum(0) * DT).tolist(),
        "t0": float(ts[0]),
        "t1": float(ts[-1]),
    }
    expected[label] = e
with gzip.GzipFile("log.csv.gz", "wb", mtime=0) as f:
    f.write(("t,ax,ay,az,gx,gy,gz\n" + "\n".join(log_rows) + "\n").encode())
with open("expected.json", "w") as f:
    json.dump(expected, f, indent=1)
print("ok")

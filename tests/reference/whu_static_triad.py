"""Independent TRIAD alignment of WHU's `staticdata.txt` (the real-data issue,
item 9): the heading of the forward axis, roll, pitch and the latitude of the
navigation-grade IMU parked near Calgary, from the whole 70 s record.

Written independently of the Rust code (numpy only). The file (not in this
repository: ../shared/external/whu_imu_course, no licence) holds
whitespace-separated `t Gx Gy Gz Ax Ay Az`: angle increments (rad) and
velocity increments (m/s) per sample, body frame forward-right-down (FRD).

Method: mean rate w = sum(dtheta)/T and mean specific force f = sum(dv)/T
with T = the sum of the sample intervals (N samples, N-1 intervals after the
first: T = N * mean interval); up u = f/|f| in body axes (the specific force
at rest points up); north n = the component of w perpendicular to u,
normalised; east e = n x u. The forward (body x) axis in ENU components is
(e_x, n_x, u_x): heading = atan2(e_x, n_x) clockwise from north; NED Z-Y-X
angles: pitch = asin(u_x) (nose up positive), roll = atan2(-u_y, -u_z)
(right wing down positive). Latitude = asin(w.u / |w|) (the angle between
the Earth rate and the vertical; the normalized estimator).

Run:
    python3 tests/reference/whu_static_triad.py > tests/reference/whu_static_triad.txt
"""
import os
import numpy as np

path = os.path.join(os.path.dirname(__file__), "../../../shared/external/whu_imu_course/staticdata.txt")
d = np.loadtxt(path)
t = d[:, 0]
n = len(t)
dt = np.diff(t).mean()
T = n * dt
w = d[:, 1:4].sum(axis=0) / T
f = d[:, 4:7].sum(axis=0) / T
u = f / np.linalg.norm(f)
h = w - u * (w @ u)
nn = h / np.linalg.norm(h)
e = np.cross(nn, u)
heading = np.degrees(np.arctan2(e[0], nn[0])) % 360.0
pitch = np.degrees(np.arcsin(u[0]))
roll = np.degrees(np.arctan2(-u[1], -u[2]))
lat = np.degrees(np.arcsin(np.clip(w @ u / np.linalg.norm(w), -1, 1)))
print(f"samples {n}")
print(f"interval_s {dt:.9f}")
print(f"omega_norm_deg_h {np.linalg.norm(w) * 180 / np.pi * 3600:.4f}")
print(f"f_norm_m_s2 {np.linalg.norm(f):.6f}")
print(f"heading_deg {heading:.4f}")
print(f"pitch_deg {pitch:.4f}")
print(f"roll_deg {roll:.4f}")
print(f"latitude_normalized_deg {lat:.4f}")

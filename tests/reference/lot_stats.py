#!/usr/bin/env python3
"""Independent lot statistics from `strapcal records list --json`.

Reads tests/reference/lot_records.json (the records list of the lot of
20 simulated units in tests/records_lot.rs) and writes
tests/reference/lot_stats.json: per determined parameter of each unit's
last calibration the mean, sample SD (n - 1, numpy ddof=1), Cp and Cpk
against the symmetric limits of the test's specification
(Montgomery 2013, §8.3), and the yield under simple acceptance.
Run: python3 tests/reference/lot_stats.py
"""
import json
import math
import pathlib

import numpy as np

HERE = pathlib.Path(__file__).parent
DEG_H = math.pi / 180.0 / 3600.0
G0 = 9.80665
# The specification of tests/records_lot.rs, SI.
LIMITS = {
    ("gyro", "bias"): 30.0 * DEG_H,
    ("gyro", "scale"): 3000e-6,
    ("accel", "bias"): 30e-3 * G0,
    ("accel", "scale"): 3000e-6,
}


def limit(name):
    t, k = name.split(".")[:2]
    return LIMITS.get((t, k))


def main():
    recs = json.loads((HERE / "lot_records.json").read_text())["records"]
    recs = [r for r in recs if r["command"] == "calibrate" and r["lot"] == "L20"]
    last = {}
    for r in sorted(recs, key=lambda r: (r["taken_at_unix_s"] or r["recorded_at_unix_s"], r["id"])):
        last[r["serial"]] = r
    units = [last[s] for s in sorted(last)]
    values = {}
    passed = 0
    for u in units:
        ok = True
        for p in u["parameters"]:
            lim = limit(p["name"])
            if lim is not None and (not p["observable"] or abs(p["value"]) > lim):
                ok = False
            if p["observable"]:
                values.setdefault(p["name"], []).append(p["value"])
        passed += ok
    out = {}
    for name, v in values.items():
        x = np.array(v, dtype=float)
        mean = float(np.mean(x))
        sd = float(np.std(x, ddof=1))
        lim = limit(name)
        cp = cpk = None
        if lim is not None and sd > 0:
            cp = 2 * lim / (6 * sd)
            cpk = min(lim - mean, mean + lim) / (3 * sd)
        out[name] = {"n": len(v), "mean": mean, "sd": sd, "cp": cp, "cpk": cpk}
    doc = {
        "source": "tests/reference/lot_stats.py from lot_records.json",
        "units": len(units),
        "passed": passed,
        "yield_fraction": passed / len(units),
        "parameters": out,
    }
    (HERE / "lot_stats.json").write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()

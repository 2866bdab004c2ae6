"""strapcal and its peers side by side, as whole processes, alternated.

Two jobs (issue 22):

* **ingest**: read the bench CSV of `benches/ingest.rs` (7 numeric
  columns, ~210 MB; generate it first with `cargo bench --bench ingest`),
  then mean and standard deviation of every column: `strapcal inspect`
  against polars `read_csv`, pyarrow `csv.read_csv` and pandas `read_csv`
  (C engine).
* **allan**: the overlapping Allan deviation at octave τ of the six
  channels of the ADIS16405 log (`../shared/external`): `strapcal allan
  --json` against pandas `read_csv` + allantools `oadev(taus="octave")`
  per channel.

Every tool runs as its own process (Python's start-up and imports
included, as a user would pay them), the tools of a job in turn, ROUNDS
rounds, so a change of machine load hits all of them alike. Wall time is
the median over the rounds; peak memory is the child's `ru_maxrss`
(`os.wait4`), the median too. The table (Markdown) goes to stdout and,
with --out FILE, to FILE.

Also measured the same way: the machine's parse limit, a single-thread
loop of strapcal's number parser over the bench bytes already in memory
(`cargo bench --bench ingest -- parse_only`, criterion; not run here).

Usage: python3 benches/peers.py [--rounds 5] [--bin target/release/strapcal]
       [--csv-dir target/bench-data] [--adis PATH] [--out FILE] [--only ingest|allan]
"""
import argparse
import os
import platform
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

PY_INGEST = {
    "polars": (
        "import polars as pl\n"
        "df = pl.read_csv({path!r})\n"
        "m = df.mean(); s = df.std()\n"
    ),
    "pyarrow": (
        "import pyarrow.csv as pc, pyarrow.compute as pa\n"
        "t = pc.read_csv({path!r})\n"
        "r = [(pa.mean(c), pa.stddev(c, ddof=1)) for c in t.columns]\n"
    ),
    "pandas": (
        "import pandas as pd\n"
        "df = pd.read_csv({path!r}, engine='c')\n"
        "m = df.mean(); s = df.std()\n"
    ),
}

PY_ALLAN = (
    "import pandas as pd, numpy as np, allantools\n"
    "df = pd.read_csv({path!r}, engine='c')\n"
    "scale = [np.pi / 180] * 3 + [9.80665] * 3\n"
    "for c, k in zip(df.columns, scale):\n"
    "    allantools.oadev(df[c].to_numpy() * k, rate=100.0, data_type='freq', taus='octave')\n"
)


def run(cmd):
    """Run `cmd` (list), return (wall s, peak RSS MB); raise on failure."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode(errors="replace")
    p.stderr.close()
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed ({p.returncode}): {err.strip()[:400]}")
    return wall, usage.ru_maxrss / 1024.0


def versions():
    """Versions of the Python peers, read in a child process: this process
    stays small, because a forked child's peak memory starts from its
    parent's (Linux keeps the high-water mark across exec)."""
    code = (
        "import importlib\n"
        "for m in ('polars', 'pyarrow', 'pandas', 'numpy', 'allantools'):\n"
        "    try:\n"
        "        print(m, getattr(importlib.import_module(m), '__version__', '?'))\n"
        "    except ImportError:\n"
        "        print(m, '-')\n"
    )
    out = {}
    for line in subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.split("\n"):
        if line.strip():
            k, x = line.split(" ", 1)
            out[k] = None if x == "-" else x
    return out


def machine():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = "?"
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal"):
                mem = f"{int(line.split()[1]) / 1024 / 1024:.0f} GB"
    except OSError:
        pass
    return f"{os.cpu_count()} logical CPU, {cpu}, {mem} RAM, {platform.system()} {platform.release()}"


def job(name, tools, rounds):
    """Alternate the tools for `rounds` rounds; return rows of the table."""
    walls = {t: [] for t, _ in tools}
    rss = {t: [] for t, _ in tools}
    loads = []
    for r in range(rounds):
        loads.append(os.getloadavg()[0])
        # A/B alternation: the order of the tools rotates every round.
        order = tools[r % len(tools):] + tools[: r % len(tools)]
        for t, cmd in order:
            w, m = run(cmd)
            walls[t].append(w)
            rss[t].append(m)
            print(f"  {name} round {r + 1}: {t} {w:.3f} s {m:.0f} MB", file=sys.stderr, flush=True)
    base = statistics.median(walls[tools[0][0]])
    rows = []
    for t, _ in tools:
        med = statistics.median(walls[t])
        rows.append(
            (
                t,
                med,
                min(walls[t]),
                max(walls[t]),
                statistics.median(rss[t]),
                base / med,
            )
        )
    return rows, loads


def table(title, rows, ratio_name):
    out = [f"**{title}**", "", f"| tool | wall (median) | range | peak memory | {ratio_name} |", "|---|---|---|---|---|"]
    for i, (t, med, lo, hi, m, ratio) in enumerate(rows):
        r = "—" if i == 0 else f"{ratio:.2f}"
        out.append(f"| {t} | {med:.3f} s | {lo:.3f}–{hi:.3f} s | {m:.0f} MB | {r} |")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--bin", default=os.path.join(ROOT, "target/release/strapcal"))
    ap.add_argument("--csv-dir", default=os.path.join(ROOT, "target/bench-data"))
    ap.add_argument(
        "--adis",
        default=os.path.join(ROOT, "../shared/external/smac_imudata_adis16405/adis_16405_imu1.csv.gz"),
    )
    ap.add_argument("--out")
    ap.add_argument("--only", choices=["ingest", "allan"])
    a = ap.parse_args()
    py = sys.executable
    v = versions()
    parts = [
        f"Machine: {machine()}. Date: {time.strftime('%Y-%m-%d %H:%M %Z')}. "
        f"Python {platform.python_version()}, "
        + ", ".join(f"{k} {x}" for k, x in v.items() if x)
        + f". Rounds: {a.rounds}, tools alternated, whole processes."
    ]
    if a.only in (None, "ingest"):
        csv = os.path.join(a.csv_dir, "imu-7col.csv")
        size = os.path.getsize(csv)
        tools = [("strapcal inspect", [a.bin, "--quiet", "inspect", a.csv_dir])]
        for t, code in PY_INGEST.items():
            if v.get(t):
                tools.append((f"{t} {v[t]}", [py, "-c", code.format(path=csv)]))
        rows, loads = job("ingest", tools, a.rounds)
        parts.append(
            table(
                f"Ingest: read + mean + std of {size / 1e6:.0f} MB, 7 columns "
                f"(strapcal {size / rows[0][1] / 1e9:.2f} GB/s; load average {min(loads):.1f}–{max(loads):.1f})",
                rows,
                "strapcal's wall / tool's",
            )
        )
    if a.only in (None, "allan") and os.path.exists(a.adis) and v.get("allantools"):
        tools = [
            (
                "strapcal allan",
                [a.bin, "allan", a.adis, "--gyro-unit", "deg/s", "--accel-unit", "g",
                 "--rate-hz", "100", "--json", "--quiet"],
            ),
            (
                f"pandas {v['pandas']} + allantools {v['allantools']}",
                [py, "-c", PY_ALLAN.format(path=a.adis)],
            ),
        ]
        rows, loads = job("allan", tools, a.rounds)
        parts.append(
            table(
                "Allan: ADIS16405 log (10⁶ rows × 6 channels, gzip), octave τ, "
                f"six channels (load average {min(loads):.1f}–{max(loads):.1f})",
                rows,
                "strapcal's wall / tool's",
            )
        )
    text = "\n\n".join(parts) + "\n"
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()

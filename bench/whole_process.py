"""The whole process of ``python -m core reconstruct`` per preset: wall time, CPU and peak memory.

    OMP_NUM_THREADS=1 .venv/bin/python bench/whole_process.py [--runs 3]
        [--presets fast,balanced,quality] [--image PHOTO] [--roots DIR,DIR]

Each run is a fresh interpreter (imports, model and weights loading, the reconstruction and
every output file written: what a user waits for), on the 1280x1024 LFPW photo by default,
fully automatic (no points given).  The presets (and, with ``--roots``, two checkouts: A/B,
e.g. a worktree of the old commit and this one) alternate run by run, so a change in the
machine's load falls on all of them alike.  Measured by the operating system for each child
(``os.wait4``'s resource usage): wall seconds, user + system CPU seconds and peak resident
memory (MB); printed as the median over the runs with the least and most wall time, and the
load average (``os.getloadavg``) before and after.  Needs OMP_NUM_THREADS set (1 by default
here) so that the numbers do not depend on how many cores numpy's BLAS finds.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PHOTO = ROOT.parent / "shared" / "data" / "smoke" / "eos_lfpw" / "image_0010.png"


def run_once(root, image, preset, out):
    """(wall s, user + system CPU s, peak RSS MB) of one ``python -m core reconstruct``."""
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    start = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "core", "reconstruct", str(image), "--out",
                              str(out), "--preset", preset], cwd=root, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    stderr = child.stderr.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise SystemExit(f"{root}: reconstruct --preset {preset} failed:\n{stderr.decode()}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--presets", default="fast,balanced,quality")
    ap.add_argument("--image", default=str(PHOTO))
    ap.add_argument("--roots", default=str(ROOT),
                    help="checkouts to run, comma-separated (A/B: alternated run by run)")
    args = ap.parse_args()
    presets = args.presets.split(",")
    roots = args.roots.split(",")
    rows = {(r, p): [] for r in roots for p in presets}
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', '1 (set here)')}")
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            for p in presets:
                for r in roots:
                    rows[r, p].append(run_once(r, args.image, p, Path(tmp) / f"{k}"))
    print(f"load average after:  {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"{Path(args.image).name}, {args.runs} runs each (median; wall min-max)")
    name = max(len(r) for r in roots) if len(roots) > 1 else 0
    print(f"{'checkout':{name}s} {'preset':9s} {'wall s':>7s} {'min-max':>11s} "
          f"{'CPU s':>6s} {'peak MB':>8s}")
    for (r, p), values in rows.items():
        wall, cpu, rss = (statistics.median(v) for v in zip(*values))
        lo, hi = min(v[0] for v in values), max(v[0] for v in values)
        label = r if len(roots) > 1 else ""
        print(f"{label:{name}s} {p:9s} {wall:7.2f} {lo:5.2f}-{hi:5.2f} {cpu:6.2f} {rss:8.0f}")


if __name__ == "__main__":
    main()

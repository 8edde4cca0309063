"""`collect` wall time: --jobs 1 vs --jobs 2, and how it grows with the number of trajectories.

Runs the paper study's collection (its DLON, 15 s trajectories at 240 Hz) for a few sizes into
temporary folders, each size at --jobs 1 and 2, and reports wall time, seconds per trajectory,
the jobs-2 speed-up (a ratio within the same run), a linear fit t = a + b n, and the projected
time of the paper study's full size. `--full` also times the full paper study at both job
counts (about 10 minutes here).

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_collect.py [--sizes 8 16 32] [--full]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dlonid.collect import CollectJob, collect  # noqa: E402
from dlonid.config import load_study  # noqa: E402
from dlonid.dataset import TrajectoryStore  # noqa: E402


def _time_collect(n: int, jobs: int) -> float:
    study = load_study("paper", {"collect.n_trajectories": n, "collect.jobs": jobs})
    c = study.config
    job = CollectJob(study.dlon, c.sim, c.collect, c.seed)
    with tempfile.TemporaryDirectory() as tmp:
        store = TrajectoryStore(Path(tmp) / "p", job.key()).open()
        t0 = time.perf_counter()
        collect(study, store, jobs=jobs)
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 16, 32])
    ap.add_argument("--full", action="store_true", help="also time the full paper study")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    full_n = load_study("paper").config.collect.n_trajectories
    sizes = list(args.sizes) + ([full_n] if args.full else [])
    rows = []
    for n in sizes:
        t1 = _time_collect(n, 1)
        t2 = _time_collect(n, 2)
        rows.append({"n": n, "jobs1_s": t1, "jobs2_s": t2, "speedup": t1 / t2})
    ns = np.array([r["n"] for r in rows], float)
    fits = {}
    for key in ("jobs1_s", "jobs2_s"):
        b, a = np.polyfit(ns, [r[key] for r in rows], 1)
        fits[key] = {"a_s": a, "b_s_per_traj": b, "projected_full_s": a + b * full_n}
    print(f"{'n':>5} {'jobs=1 s':>9} {'jobs=2 s':>9} {'s/traj j1':>9} {'s/traj j2':>9} "
          f"{'speed-up':>8}")
    for r in rows:
        print(f"{r['n']:>5} {r['jobs1_s']:>9.1f} {r['jobs2_s']:>9.1f} "
              f"{r['jobs1_s'] / r['n']:>9.2f} {r['jobs2_s'] / r['n']:>9.2f} {r['speedup']:>8.2f}")
    for key, f in fits.items():
        print(f"fit {key[:5]}: t = {f['a_s']:.1f} s + {f['b_s_per_traj']:.2f} s x n; "
              f"projected for the paper study (n = {full_n}): {f['projected_full_s']:.0f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "fits": fits}, indent=2))


if __name__ == "__main__":
    main()

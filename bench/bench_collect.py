"""`collect` wall time: --jobs 1 vs --jobs 2, and how it grows with the number of trajectories.

Each run also reports its CPU time (this process and its finished worker processes, from
``resource.getrusage``), which other processes on a shared machine do not inflate.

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
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dlonid.collect import CollectJob, collect  # noqa: E402
from dlonid.config import load_study  # noqa: E402
from dlonid.dataset import TrajectoryStore  # noqa: E402


def _cpu() -> float:
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def _time_collect(n: int, jobs: int) -> tuple[float, float]:
    """(wall s, CPU s) of collecting the paper study's first ``n`` trajectories."""
    study = load_study("paper", {"collect.n_trajectories": n, "collect.jobs": jobs})
    c = study.config
    job = CollectJob(study.dlon, c.sim, c.collect, c.seed)
    with tempfile.TemporaryDirectory() as tmp:
        store = TrajectoryStore(Path(tmp) / "p", job.key()).open()
        t0, c0 = time.perf_counter(), _cpu()
        collect(study, store, jobs=jobs)
        return time.perf_counter() - t0, _cpu() - c0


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
        t1, c1 = _time_collect(n, 1)
        t2, c2 = _time_collect(n, 2)
        rows.append({"n": n, "jobs1_s": t1, "jobs2_s": t2, "speedup": t1 / t2,
                     "jobs1_cpu_s": c1, "jobs2_cpu_s": c2})
    ns = np.array([r["n"] for r in rows], float)
    fits = {}
    for key in ("jobs1_s", "jobs2_s", "jobs1_cpu_s"):
        b, a = np.polyfit(ns, [r[key] for r in rows], 1)
        fits[key] = {"a_s": a, "b_s_per_traj": b, "projected_full_s": a + b * full_n}
    print(f"{'n':>5} {'jobs=1 s':>9} {'jobs=2 s':>9} {'s/traj j1':>9} {'s/traj j2':>9} "
          f"{'speed-up':>8} {'CPU j1 s':>9} {'CPU j2 s':>9}")
    for r in rows:
        print(f"{r['n']:>5} {r['jobs1_s']:>9.1f} {r['jobs2_s']:>9.1f} "
              f"{r['jobs1_s'] / r['n']:>9.2f} {r['jobs2_s'] / r['n']:>9.2f} {r['speedup']:>8.2f} "
              f"{r['jobs1_cpu_s']:>9.1f} {r['jobs2_cpu_s']:>9.1f}")
    for key, f in fits.items():
        print(f"fit {key}: t = {f['a_s']:.2f} s + {f['b_s_per_traj']:.3f} s x n; "
              f"projected for the paper study (n = {full_n}): {f['projected_full_s']:.0f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "fits": fits}, indent=2))


if __name__ == "__main__":
    main()

"""`dlonid import` of 1 h of 100 Hz data for 5 terminals (issue #16's target: < 10 s).

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_import.py [--minutes 60]
The log is synthetic (smooth poses, 1 mm / 2 mrad noise, ±20 % timestamp jitter, 1 % dropped
frames, 60 trajectories of one minute each, terminal 0 held, terminal 4 static) and written as
CSV and as Parquet; each is imported with the smoke study (F_c = 30 Hz, 4 s trajectories) by
:func:`dlonid.logs.run_import`, the whole command's work (reading, checking, resampling,
filtering, writing the dataset). Prints the median of ``--repeat`` runs per format; the baseline
is the time pandas alone takes to read the file (the floor of any import).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

RATE_HZ, N_T = 100.0, 5


def synthetic_log(minutes: float, seed: int = 0) -> pd.DataFrame:
    """``minutes`` of data at RATE_HZ in one-minute trajectories (see the module docstring)."""
    rng = np.random.default_rng(seed)
    frames = []
    n = int(60 * RATE_HZ)
    for k in range(max(1, round(minutes))):
        t = (np.arange(n) + rng.uniform(-0.2, 0.2, n)) / RATE_HZ
        cols: dict[str, object] = {"trajectory": k, "t": t}
        for i in range(N_T):
            f = rng.uniform(0.05, 0.3, 3)
            for j, c in enumerate(("x", "y", "theta")):
                v = 0.2 * np.sin(2 * np.pi * f[j] * t + rng.uniform(0, 6)) * (i != 4)
                cols[f"{c}{i}"] = v + rng.normal(0, 2e-3 if c == "theta" else 1e-3, n)
        cols.update(vx=0.02, vy=-0.01, wz=0.05, held=0, static="4")
        frames.append(pd.DataFrame(cols)[rng.random(n) >= 0.01])
    return pd.concat(frames, ignore_index=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from dlonid.config import load_study
    from dlonid.logs import LogFormat, run_import

    study = load_study("smoke")
    df = synthetic_log(args.minutes)
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".parquet", ".csv"):
            log = Path(tmp) / f"log{suffix}"
            df.to_parquet(log, index=False) if suffix == ".parquet" else df.to_csv(log, index=False)
            read, full = [], []
            for r in range(args.repeat):
                t0 = time.perf_counter()
                pd.read_parquet(log) if suffix == ".parquet" else pd.read_csv(log, low_memory=False)
                read.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                res = run_import(log, study, Path(tmp) / f"w{r}", LogFormat())
                full.append(time.perf_counter() - t0)
            c = res.counts
            print(f"{suffix[1:]:8s} {len(df)} rows ({log.stat().st_size / 2**20:.0f} MiB): "
                  f"import {np.median(full):.2f} s (runs {', '.join(f'{x:.2f}' for x in full)}), "
                  f"pandas read alone {np.median(read):.2f} s; {res.dataset.n_trajectories} "
                  f"trajectories x {res.dataset.n_steps}, {c.gaps_bridged} gaps bridged, "
                  f"{c.samples_dropped} samples dropped")


if __name__ == "__main__":
    main()

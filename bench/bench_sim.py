"""Simulation throughput: dlonid's full step vs a bare stepSimulation loop, same multibody.

For 3, 10 and 20 links per branch of the paper DLON, and for each joint-friction model
(``sim.joint_friction``: torque, and motors -- the model before 2026-12-15, bit-identical to
it): the median CPU time of this process (``time.process_time``; ``--wall`` for wall time, which
other processes on a shared machine inflate) per 240 Hz step of
(a) bare ``stepSimulation()`` on the built multibody (no springs, no hold update, no reading),
(b) dlonid's full step: spring torques, hold-pivot update, divergence check, plus an
observation of the terminal poses at F_c = 30 Hz (every 8th step) -- what run-install does,
(c) the collect loop: the full step plus terminal poses and joint angles read at every step.
Reports the real-time factor of (b), the ratios (b)/(a), (c)/(a), and torque's (b) and (c)
over motors' (the speed-up against the previous model, measured in the same run).

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_sim.py [--repeats 7] [--seconds 2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dlonid.config import SimConfig, load_study  # noqa: E402
from dlonid.sim.model import build_model  # noqa: E402
from dlonid.sim.simulator import DlonSim  # noqa: E402


def _dlon_with_links(base, links: int, friction: bool = True):
    d = base.model_dump()
    for b in d["branches"]:
        b["links"] = links
        if not friction:
            b["joint_friction"] = 0.0
    return type(base).model_validate(d)


def _time(fn, n_steps: int, repeats: int, clock) -> float:
    out = []
    for _ in range(repeats):
        t0 = clock()
        fn(n_steps)
        out.append((clock() - t0) / n_steps)
    return statistics.median(out)


def _measure(model, sim_cfg: SimConfig, n: int, repeats: int, clock) -> dict:
    u = np.array([0.03, -0.02, 0.2])
    with DlonSim(model, sim_cfg) as sim:
        sim.reset(hold=0)
        p = sim._p  # the same multibody, stepped bare

        def bare(k: int) -> None:
            for _ in range(k):
                p.stepSimulation()

        def full(k: int) -> None:
            for _ in range(k // 8):
                sim.step(u, 8)
                sim.observe()

        def collect_loop(k: int) -> None:
            for _ in range(k):
                sim.step(u)
                sim.observe()
                sim.joint_angles()

        results = {}
        for name, fn in (("bare", bare), ("full", full), ("collect", collect_loop)):
            sim.reset(hold=0)
            results[name] = _time(fn, n, repeats, clock)
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per repeat")
    ap.add_argument("--json", type=Path, help="also write the results here")
    ap.add_argument("--wall", action="store_true", help="wall time instead of CPU time")
    ap.add_argument("--no-friction", action="store_true",
                    help="zero the joint friction (its velocity motors are PyBullet solver work "
                    "that grows when the joints move, which the bare loop at rest does not pay)")
    args = ap.parse_args()
    study = load_study("paper")
    n = int(args.seconds * study.config.sim.rate_hz)
    clock = time.perf_counter if args.wall else time.process_time
    rows = []
    for links in (3, 10, 20):
        res = {}
        for mode in ("motors", "torque"):
            sim_cfg = study.config.sim.model_copy(update={"joint_friction": mode})
            model = build_model(_dlon_with_links(study.dlon, links, not args.no_friction),
                                1 / sim_cfg.rate_hz)
            res[mode] = _measure(model, sim_cfg, n, args.repeats, clock)
        for mode in ("motors", "torque"):
            r = res[mode]
            rows.append({"links_per_branch": links, "joints": model.n_joints, "friction": mode,
                         "bare_us": 1e6 * r["bare"], "full_us": 1e6 * r["full"],
                         "collect_us": 1e6 * r["collect"],
                         "full_over_bare": r["full"] / r["bare"],
                         "collect_over_bare": r["collect"] / r["bare"],
                         "full_over_motors_full": r["full"] / res["motors"]["full"],
                         "collect_over_motors_collect": r["collect"] / res["motors"]["collect"],
                         "realtime_factor": (1 / sim_cfg.rate_hz) / r["full"]})
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
          f"{args.repeats} repeats x {args.seconds:g} s simulated, medians of "
          f"{'wall' if args.wall else 'CPU'} time, joint friction "
          f"{'off' if args.no_friction else 'on'}")
    print(f"{'links/branch':>12} {'joints':>6} {'friction':>8} {'bare us':>8} {'full us':>8} "
          f"{'collect us':>10} {'full/bare':>9} {'coll/bare':>9} {'full/mot':>8} "
          f"{'coll/mot':>8} {'RTF full':>8}")
    for r in rows:
        print(f"{r['links_per_branch']:>12} {r['joints']:>6} {r['friction']:>8} "
              f"{r['bare_us']:>8.1f} {r['full_us']:>8.1f} {r['collect_us']:>10.1f} "
              f"{r['full_over_bare']:>9.2f} {r['collect_over_bare']:>9.2f} "
              f"{r['full_over_motors_full']:>8.2f} {r['collect_over_motors_collect']:>8.2f} "
              f"{r['realtime_factor']:>8.1f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()

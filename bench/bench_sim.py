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

With --breakdown: on the study's own DLON (its link counts, terminal drag and friction model),
the bare and full step and, in the same run, the per-step parts of the full step that are not
the engine's: the joint-state read, the torque write, the terminal drag (a link-velocity read
and the forces), the torque arithmetic, the divergence check, and observe() (every 8th step).
Their sum over the bare step is the floor of full/bare for a loop that reads and writes the
joints from Python every step.

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_sim.py [--repeats 7] [--seconds 2]
    [--breakdown]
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


def breakdown(study, n: int, repeats: int, clock) -> dict[str, float]:
    """CPU (or wall) seconds per 240 Hz step on the study's DLON: ``bare``, ``full`` and the
    full step's parts outside the engine (each timed alone, ``n`` calls, median of
    ``repeats``), after 1 s of driven motion; ``floor`` = 1 + (parts) / bare."""
    sim_cfg = study.config.sim
    model = build_model(study.dlon, 1 / sim_cfg.rate_hz)
    u = np.array([0.03, -0.02, 0.1])
    with DlonSim(model, sim_cfg) as sim:
        sim.reset(hold=0)
        pb, cid, body, joints = sim._pb, sim._p._client, sim._body, sim._joints
        drag = model.terminal_drag
        vmax, zeros = sim_cfg.max_joint_speed, [0.0] * len(joints)

        def bare(k: int) -> None:
            for _ in range(k):
                pb.stepSimulation(physicsClientId=cid)

        def full(k: int) -> None:
            for _ in range(k // 8):
                sim.step(u, 8)
                sim.observe()

        def read(k: int) -> None:
            for _ in range(k):
                pb.getJointStates(body, joints, physicsClientId=cid)

        def write(k: int) -> None:
            for _ in range(k):
                pb.setJointMotorControlArray(body, joints, pb.TORQUE_CONTROL, forces=zeros,
                                             physicsClientId=cid)

        def terminal_drag(k: int) -> None:
            if any(drag):
                for _ in range(k):  # its link-velocity read and the forces
                    sim._apply_terminal_drag(*drag)

        def torques(k: int) -> None:
            params, states = sim._params, sim._states
            for _ in range(k):
                [-kk * (q - q0) - c * qd - f * (1.0 if qd * iv > 1.0 else
                                               -1.0 if qd * iv < -1.0 else qd * iv)
                 for (kk, c, q0, f, iv), (q, qd, _f, _t) in zip(params, states, strict=True)]

        def check(k: int) -> None:
            states = sim._states
            for _ in range(k):
                all(-vmax < st[1] < vmax for st in states)

        def observe(k: int) -> None:
            for _ in range(k // 8):
                sim.observe()

        res = {}
        parts = (("bare", bare), ("full", full), ("joint_read", read), ("torque_write", write),
                 ("terminal_drag", terminal_drag), ("torque_arithmetic", torques),
                 ("divergence_check", check), ("observe_every_8th", observe))
        for name, fn in parts:
            sim.reset(hold=0)
            sim.step(u, int(sim_cfg.rate_hz))
            res[name] = _time(fn, n, repeats, clock)
    res["parts"] = sum(v for k, v in res.items() if k not in ("bare", "full"))
    res["floor"] = 1 + res["parts"] / res["bare"]
    res["full_over_bare"] = res["full"] / res["bare"]
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per repeat")
    ap.add_argument("--json", type=Path, help="also write the results here")
    ap.add_argument("--wall", action="store_true", help="wall time instead of CPU time")
    ap.add_argument("--no-friction", action="store_true",
                    help="zero the joint friction (its velocity motors are PyBullet solver work "
                    "that grows when the joints move, which the bare loop at rest does not pay)")
    ap.add_argument("--breakdown", action="store_true",
                    help="only the full step's parts on the study's own DLON (the floor)")
    args = ap.parse_args()
    study = load_study("paper")
    n = int(args.seconds * study.config.sim.rate_hz)
    clock = time.perf_counter if args.wall else time.process_time
    if args.breakdown:
        res = breakdown(study, n, args.repeats, clock)
        print(f"study paper, DLON {study.dlon.name}: {'wall' if args.wall else 'CPU'} us per "
              f"step (median of {args.repeats} x {n} steps); ratio to the bare step")
        for k, v in res.items():
            if k not in ("floor", "full_over_bare"):
                print(f"{k:>18} {1e6 * v:8.1f} {v / res['bare']:6.2f}")
        print(f"full / bare {res['full_over_bare']:.2f}; floor (1 + parts / bare) "
              f"{res['floor']:.2f}")
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({k: float(v) for k, v in res.items()}, indent=2))
        return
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

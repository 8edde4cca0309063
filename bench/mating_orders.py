"""Mating orders of generated cases (dlonid/generate/orders.py), and the settle approximation
against PyBullet (docs/notes/2026-12-24-deadlock.md).

    python bench/mating_orders.py CASES_DIR [c000 c001 ...]            # every case if none
    python bench/mating_orders.py CASES_DIR c003 --pybullet [--seconds 10]

Prints, per case: terminals, joints, a mating order of all terminals that keeps every free
terminal at c < -5 mm in the cable settled after each mate (or None), and the CPU seconds of
the search; then the counts per terminal number. With ``--pybullet``, for every set of mated
terminals: the least-energy settled shape against a PyBullet settle from the goal shape with
those terminals mated (no obstacles or receptacles, ``--seconds`` of simulation), the largest
free-terminal distance between the two and both verdicts (clear: c < -5 mm).
"""

from __future__ import annotations

import argparse
import itertools
import time
from collections import Counter
from pathlib import Path

import numpy as np

from dlonid.config import DlonConfig, ProblemConfig, load_dlon, load_model
from dlonid.config.study import load_study
from dlonid.generate import orders
from dlonid.generate.problem import START_MARGIN_M
from dlonid.sim.model import sim_model
from dlonid.sim.scene import problem_scene
from dlonid.sim.simulator import DlonSim


def _case(cases: Path, name: str):
    problem = load_model(cases / f"{name}.problem.yaml", ProblemConfig)
    dlon: DlonConfig = load_dlon(str(cases / f"{name}.dlon.yaml"))[0]
    scene = problem_scene(problem)
    n = dlon.n_terminals
    goals = np.array([next(r.goal for r in scene.receptacles if r.terminal == t)
                      for t in range(n)])
    circles = [(r.circle.x, r.circle.y, r.circle.r) for r in scene.receptacles]
    circles += [(o.x, o.y, o.r) for o in scene.obstacles]
    return dlon, goals, circles, problem.r_t + problem.r_eps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", type=Path)
    ap.add_argument("names", nargs="*")
    ap.add_argument("--pybullet", action="store_true")
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    names = args.names or sorted(p.name.split(".")[0]
                                 for p in args.cases.glob("c*.problem.yaml"))
    study = load_study("paper").config  # the install's gripper / mating force, as in a run
    sim_cfg = study.sim.model_copy(update={"hold_max_force": study.install.hold_max_force})
    total, without = Counter(), Counter()
    for name in names:
        dlon, goals, circles, need = _case(args.cases, name)
        model = sim_model(dlon, sim_cfg)
        gp, gq = orders.goal_shape(model, goals)
        t0 = time.process_time()
        order = orders.mating_order(model, gp, gq, goals, circles, need, START_MARGIN_M)
        print(f"{name} terminals {model.n_terminals} joints {model.n_joints} order {order} "
              f"{time.process_time() - t0:.2f} CPU-s", flush=True)
        total[model.n_terminals] += 1
        without[model.n_terminals] += order is None
        if args.pybullet:
            _versus_pybullet(model, sim_cfg, gp, gq, goals, circles, need, args.seconds)
    for n in sorted(total):
        print(f"{n} terminals: {without[n]} of {total[n]} without an order")
    print(f"all: {sum(without.values())} of {sum(total.values())} without an order")


def _versus_pybullet(model, sim_cfg, gp, gq, goals, circles, need, seconds) -> None:
    n = model.n_terminals
    for size in range(1, n):
        for pins in itertools.combinations(range(n), size):
            free = [t for t in range(n) if t not in pins]
            ya = orders.pinned_rest(model, gp, gq, goals, pins)
            with DlonSim(model, sim_cfg) as sim:
                sim.reset(base_pose=gp, q=gq)
                for t in pins:
                    sim.mate(t, goals[t])
                sim.step(None, int(seconds * sim_cfg.rate_hz))
                yb = sim.terminal_poses()
            gap = float(np.hypot(*(ya[free, :2] - yb[free, :2]).T).max())
            ca = float(orders.ring_clearance(ya[free], circles, need).max())
            cb = float(orders.ring_clearance(yb[free], circles, need).max())
            print(f"   mated {pins}: free terminals {gap * 1e3:.1f} mm apart; worst free c "
                  f"{ca * 1e3:+.1f} (energy) {cb * 1e3:+.1f} (PyBullet) mm; clear "
                  f"{ca < -START_MARGIN_M} / {cb < -START_MARGIN_M}", flush=True)


if __name__ == "__main__":
    main()

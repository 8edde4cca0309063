"""How the real-time TM-MPC's solve time grows with the horizon, terminals and obstacles.

For each problem (its DLON, its receptacles and obstacles: the clearance rows) and each horizon
N, the first terminal manipulation of Install-DLON runs closed loop with the simulator and the
RTI backend (the study's install settings otherwise, composite model) for --steps control
steps. Reported per (problem, N): active terminals, clearance circles, decision variables and
inequality rows of the NLP, the build time, and the median / p95 solve time -- also as a ratio
to the first row (smallest problem, shortest horizon) of the same run.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_mpc_scaling.py \
        [--problems easy obstacles tree4_turn] [--horizons 10 20 40] [--steps 150]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _tm_setup import tm_setup  # noqa: E402  (bench/ is on sys.path when run as a script)

from dlonid.config import load_study  # noqa: E402
from dlonid.control.install import make_model  # noqa: E402
from dlonid.control.mpc import TmMpc  # noqa: E402
from dlonid.control.select import select  # noqa: E402
from dlonid.sim.simulator import DlonSim  # noqa: E402


def first_tm(study, problem_name: str, N: int, steps: int) -> dict:
    """Solve times of the RTI over the first TM of a problem at horizon N."""
    cfg = study.config.install
    mcfg = cfg.mpc.model_copy(update={"N": N, "backend": "rti"})
    s = tm_setup(study, problem_name)
    problem, model, scene, geom, goals = s.problem, s.model, s.scene, s.geom, s.goals
    sim_cfg, dt, n_sub, n_t = s.sim_cfg, s.dt, s.n_sub, s.model.n_terminals
    with DlonSim(model, sim_cfg, scene) as sim:
        y = sim.reset(base_pose=np.array(problem.initial_pose))
        t_h = select(geom, y, [], sorted(goals))
        dyn = make_model("composite", n_t, t_h, cfg, round(cfg.n_e_s * cfg.control_rate_hz))
        mpc = TmMpc(geom, dyn, dt, mcfg, **s.mpc_kwargs())
        sim.grasp(t_h)
        t0 = time.perf_counter()
        pb = mpc.problem()
        build_s = time.perf_counter() - t0
        mpc.start(goals[t_h])
        times, y_prev, u_prev = [], y, np.zeros(3)
        for k in range(steps):
            if k:
                dyn.update(((y - y_prev) / dt).ravel(), u_prev, y_prev.ravel())
            st = mpc.control(y)
            times.append(st.solve_s * 1e3)
            sim.step(st.u, n_sub)
            y_prev, u_prev, y = y, st.u, sim.observe()
    n_w = (N + 1) * pb.nx + N * 3 + N * pb.n_active
    return {"problem": problem_name, "N": N, "n_t": n_t, "active": pb.n_active,
            "circles": geom.n_circles, "n_w": n_w, "n_ineq": N * pb.n_ineq,
            "build_s": build_s, "median_ms": float(np.median(times)),
            "p95_ms": float(np.percentile(times, 95)), "failures": mpc.failures_}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--problems", nargs="+", default=["easy", "obstacles", "tree4_turn"])
    ap.add_argument("--horizons", nargs="+", type=int, default=[10, 20, 40])
    ap.add_argument("--steps", type=int, default=150)
    args = ap.parse_args()
    study = load_study(args.study)
    print(f"{'problem':<12}{'N':>4}{'n_t':>5}{'circles':>8}{'vars':>7}{'ineq':>7}"
          f"{'build s':>9}{'median ms':>11}{'p95 ms':>9}{'x first':>9}{'fail':>6}")
    base = None
    for name in args.problems:
        for N in args.horizons:
            r = first_tm(study, name, N, args.steps)
            base = base or r["median_ms"]
            print(f"{r['problem']:<12}{r['N']:>4}{r['n_t']:>5}{r['circles']:>8}{r['n_w']:>7}"
                  f"{r['n_ineq']:>7}{r['build_s']:>9.2f}{r['median_ms']:>11.2f}"
                  f"{r['p95_ms']:>9.2f}{r['median_ms'] / base:>9.2f}{r['failures']:>6}",
                  flush=True)


if __name__ == "__main__":
    main()

"""TM-MPC solve time: real-time iteration vs converged fatrop vs IPOPT on the same closed loop.

One terminal manipulation of a problem of the paper study (default: the first TM of
`obstacles`, where free terminals meet the narrowing) runs in closed loop with the simulator and
the RTI backend (sqpmethod + piqp, one Gauss-Newton iteration per step). At every step the
converged backend (fatrop) and the IPOPT formulation of the same NLP (a do-mpc-style baseline)
solve the same problem in shadow: same measurement, same model parameters, same previous input,
each warm-started from its own previous solution. Reported: median and p95 wall time per solve,
ratios against IPOPT, and how far the RTI's inputs are from the converged ones.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_mpc.py [--problem obstacles]
        [--steps 300] [--horizon N] [--qpsol piqp]

Target (issue 6): RTI median <= 5 ms and p95 <= 15 ms per step at the paper study's horizon.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--problem", default="obstacles")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--horizon", type=int, help="override install.mpc.N")
    ap.add_argument("--qpsol", help="override install.mpc.qpsol")
    args = ap.parse_args()

    study = load_study(args.study)
    cfg = study.config.install
    upd = {k: v for k, v in (("N", args.horizon), ("qpsol", args.qpsol)) if v is not None}
    mcfg = cfg.mpc.model_copy(update=upd)
    s = tm_setup(study, args.problem)
    problem, model, scene, geom, goals = s.problem, s.model, s.scene, s.geom, s.goals
    sim_cfg, dt, n_sub, n_t = s.sim_cfg, s.dt, s.n_sub, s.model.n_terminals
    sim = DlonSim(model, sim_cfg, scene)
    y = sim.reset(base_pose=np.array(problem.initial_pose))
    t_h = select(geom, y, [], sorted(goals))
    dyn = make_model("composite", n_t, t_h, cfg, round(cfg.n_e_s * cfg.control_rate_hz))
    ctrl = {b: TmMpc(geom, dyn, dt, mcfg, backend=b, **s.mpc_kwargs())
            for b in ("rti", "fatrop", "ipopt")}  # one model, read by every backend
    sim.grasp(t_h)
    t0 = time.perf_counter()
    for c in ctrl.values():
        c.start(goals[t_h])  # builds the problem outside the timed loop
    build_s = time.perf_counter() - t0
    times = {b: [] for b in ctrl}
    du, y_prev, u_prev = [], y, np.zeros(3)
    for k in range(args.steps):
        if k:
            dyn.update(((y - y_prev) / dt).ravel(), u_prev, y_prev.ravel())
        steps = {b: c.control(y) for b, c in ctrl.items()}
        u = steps["rti"].u
        for b, s in steps.items():
            times[b].append(s.solve_s * 1e3)
            ctrl[b].u_prev = u  # the shadows see the input actually applied
        if steps["fatrop"].ok:
            du.append(np.abs(u - steps["fatrop"].u) / (np.array(mcfg.u_high) - mcfg.u_low))
        sim.step(u, n_sub)
        y_prev, u_prev, y = y, u, sim.observe()
    sim.close()

    base = np.median(times["ipopt"])
    print(f"TM-MPC solve time, problem {args.problem} (first TM, terminal {t_h}), N = {mcfg.N},"
          f" {args.steps} closed-loop steps, qpsol {mcfg.qpsol} (build {build_s:.1f} s)")
    print(f"{'backend':<34}{'median ms':>10}{'p95 ms':>9}{'max ms':>9}{'x IPOPT':>9}"
          f"{'failures':>9}")
    names = {"rti": "RTI (sqpmethod + GN, 1 iteration)", "fatrop": "fatrop (converged)",
             "ipopt": "IPOPT (same NLP, warm x0)"}
    for b, ts in times.items():
        ts = np.array(ts)
        print(f"{names[b]:<34}{np.median(ts):>10.2f}{np.percentile(ts, 95):>9.2f}"
              f"{ts.max():>9.1f}{np.median(ts) / base:>9.3f}{ctrl[b].failures_:>9d}")
    du = np.array(du)
    print(f"RTI vs fatrop input, fraction of the box U: median {np.median(du):.2e}, "
          f"p95 {np.percentile(du, 95):.2e}, max {du.max():.2e}")
    rt = np.array(times["rti"])
    print(f"target RTI median <= 5 ms: {'met' if np.median(rt) <= 5 else 'MISSED'}; "
          f"p95 <= 15 ms: {'met' if np.percentile(rt, 95) <= 15 else 'MISSED'}")


if __name__ == "__main__":
    main()

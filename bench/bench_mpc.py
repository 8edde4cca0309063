"""TM-MPC solve time: every backend on the same closed loop, per problem of the study.

For each problem (default: the study's install.problems, i.e. easy, rotated, obstacles, wall
of the paper study), the first terminal manipulation runs in closed loop with the simulator,
driven by the inputs of one backend (--drive, default rti: sqpmethod + piqp, one Gauss-Newton
iteration per step). At every step each other backend solves the same problem in shadow: same
measurement, same model parameters, same previous input, each warm-started from its own
previous solution. Backends (default): every backend of the registry
(dlonid.control.backends, BACKEND_MODULES order: rti, rti_hpipm (the same Gauss-Newton step
with HPIPM's Riccati interior point), fatrop (converged), ipopt (the same NLP, a do-mpc-style
baseline), and any backend registered later), plus NAME+s2 for each real-time one (the same
with mpc.circle_slots 2: clearance rows only for the 2 circles nearest each terminal's path,
the full problem when another would bind; --slots sets K, 0 drops these rows).

Reported per (problem, backend): median / p95 / max wall time per solve and the median / p95
thread CPU time (less inflated than wall time when other processes share the core), ratios
to IPOPT and to rti in the same run, failures, and how far the inputs are from the converged
backend's (max |u - u_ref| over the steps against fatrop at --ref-tol, absolute and as a
fraction of the box U). Results go to --out/mpc.json and mpc.csv (docs/formats.md#bench),
for the bench page (`make bench`).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_mpc.py [--problems obstacles]
        [--steps 300] [--horizon N] [--backends rti rti_hpipm rti_hpipm+s2 fatrop ipopt]
        [--slots 2] [--out DIR]

Targets (issue 15): median <= 2 ms and p95 <= 5 ms per step on every paper problem, inputs
within 1e-4 of the converged backend's.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _tm_setup import tm_setup  # noqa: E402  (bench/ is on sys.path when run as a script)

from dlonid.config import load_study  # noqa: E402
from dlonid.control.backends import backends as registered  # noqa: E402
from dlonid.control.install import make_model  # noqa: E402
from dlonid.control.mpc import TmMpc  # noqa: E402
from dlonid.control.select import select  # noqa: E402
from dlonid.report.bench import ratio, write_result  # noqa: E402
from dlonid.sim.simulator import DlonSim  # noqa: E402

MEDIAN_MS, P95_MS, DU_MAX = 2.0, 5.0, 1e-4  # the issue's targets
BASELINES = ("rti", "fatrop", "ipopt")  # the backends the new ones are compared with


def default_backends(slots: int) -> list[str]:
    """Every registered backend (registry order), then ``NAME+sK`` (K = ``slots``) for each
    real-time one; no ``+sK`` rows when ``slots`` is 0."""
    found = registered()
    extra = [f"{n}+s{slots}" for n, b in found.items() if b.real_time] if slots > 0 else []
    return [*found, *extra]


def check_backends(specs: list[str]) -> str | None:
    """The message naming the registered backends for the first spec whose name is not one of
    them or whose ``+sK`` suffix is not a non-negative integer; None when all are valid."""
    found = registered()
    for spec in specs:
        name, plus, k = spec.partition("+s")
        if name not in found or (plus and not k.isdigit()):
            return (f"unknown backend {spec!r}; registered: {', '.join(found)} "
                    "(NAME+sK: with mpc.circle_slots K)")
    return None


def _cfg(mcfg, spec: str):
    """``backend`` or ``backend+sK``: the study's MPC settings with circle_slots K (0 without
    the suffix: the baseline rows keep one clearance row per circle whatever the study says)."""
    _, _, k = spec.partition("+s")
    return mcfg.model_copy(update={"circle_slots": int(k or 0)})


def first_tm(study, name: str, mcfg, backends: list[str], drive: str, ref_tol: float,
             steps: int) -> dict[str, dict]:
    """Closed loop over the first TM of problem ``name``: per backend its wall and CPU times
    (ms), failures and the input distance to the converged reference (fatrop at tolerance
    ``ref_tol``, solved in shadow too but not timed) and to the driving backend."""
    cfg = study.config.install
    s = tm_setup(study, name)
    sim = DlonSim(s.model, s.sim_cfg, s.scene)
    y = sim.reset(base_pose=np.array(s.problem.initial_pose))
    t_h = select(s.geom, y, [], sorted(s.goals))
    dyn = make_model("composite", s.model.n_terminals, t_h, cfg,
                     round(cfg.n_e_s * cfg.control_rate_hz))
    ctrl = {b: TmMpc(s.geom, dyn, s.dt, _cfg(mcfg, b), backend=b.split("+")[0],
                     **s.mpc_kwargs()) for b in backends}  # one model, read by every backend
    ref = TmMpc(s.geom, dyn, s.dt, _cfg(mcfg, "fatrop").model_copy(update={"tol": ref_tol}),
                backend="fatrop", **s.mpc_kwargs())
    ctrl_ref = {**ctrl, "ref": ref}
    sim.grasp(t_h)
    t0 = time.perf_counter()
    for c in ctrl_ref.values():
        c.start(s.goals[t_h])  # builds the problems outside the timed loop
    build_s = time.perf_counter() - t0
    wall = {b: [] for b in ctrl}
    cpu = {b: [] for b in ctrl}
    du = {b: [] for b in ctrl}
    du_drive = {b: [] for b in ctrl}
    y_prev, u_prev = y, np.zeros(3)
    for k in range(steps):
        if k:
            dyn.update(((y - y_prev) / s.dt).ravel(), u_prev, y_prev.ravel())
        st = {b: c.control(y) for b, c in ctrl_ref.items()}
        u = st[drive].u
        for b, m in st.items():
            ctrl_ref[b].u_prev = u  # the shadows see the input actually applied
            if b == "ref":
                continue
            wall[b].append(m.solve_s * 1e3)
            cpu[b].append(m.solve_cpu_s * 1e3)
            if m.ok and st["ref"].ok:
                du[b].append(np.abs(m.u - st["ref"].u))
            if m.ok and st[drive].ok:
                du_drive[b].append(np.abs(m.u - st[drive].u).max())
        sim.step(u, s.n_sub)
        y_prev, u_prev, y = y, u, sim.observe()
    sim.close()
    box = np.array(mcfg.u_high) - mcfg.u_low
    out = {}
    for b in ctrl:
        d = np.array(du[b]).reshape(-1, 3)
        out[b] = {"problem": name, "backend": b, "terminal": t_h, "steps": steps,
                  "build_s": build_s, "median_ms": float(np.median(wall[b])),
                  "p95_ms": float(np.percentile(wall[b], 95)), "max_ms": float(max(wall[b])),
                  "cpu_median_ms": float(np.median(cpu[b])),
                  "cpu_p95_ms": float(np.percentile(cpu[b], 95)),
                  "failures": ctrl[b].failures_,
                  "full_solves": sum(p.full_solves_ for p in ctrl[b]._problems.values()),
                  "du_ref_max": float(d.max()) if d.size else None,
                  "du_ref_box_max": float((d / box).max()) if d.size else None,
                  "du_ref_p95": float(np.percentile(d.max(axis=1), 95)) if d.size else None,
                  f"du_{drive}_max": float(max(du_drive[b])) if du_drive[b] else None}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--problems", nargs="+", help="default: the study's install.problems")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--horizon", type=int, help="override install.mpc.N")
    ap.add_argument("--qpsol", help="override install.mpc.qpsol (rti's QP solver)")
    ap.add_argument("--backends", nargs="+",
                    help="backend names; NAME+sK: with mpc.circle_slots K (default: every "
                    "registered backend, then NAME+sSLOTS for the real-time ones)")
    ap.add_argument("--slots", type=int, default=2,
                    help="K of the default NAME+sK rows (0: none)")
    ap.add_argument("--drive", default="rti", help="the backend whose inputs are applied")
    ap.add_argument("--ref-tol", type=float, default=1e-10,
                    help="tolerance of the converged reference (fatrop), tighter than the "
                    "study's so that its own error does not count as the RTI's")
    ap.add_argument("--out", default="bench/results", help="results folder")
    args = ap.parse_args()

    bad = check_backends([args.drive, *(args.backends or [])])
    if bad or args.slots < 0:
        ap.error(bad or "--slots must be >= 0")  # exit 2
    study = load_study(args.study)
    upd = {k: v for k, v in (("N", args.horizon), ("qpsol", args.qpsol)) if v is not None}
    mcfg = study.config.install.mpc.model_copy(update=upd)
    backends = list(dict.fromkeys([args.drive, *(args.backends or default_backends(args.slots))]))
    problems = args.problems or list(study.config.install.problems)
    rows, ratios = [], []
    print(f"TM-MPC solve time, first TM, N = {mcfg.N}, {args.steps} closed-loop steps driven "
          f"by {args.drive}; times in ms (wall; cpu = thread CPU time)")
    print(f"{'problem':<11}{'backend':<14}{'median':>8}{'p95':>8}{'max':>8}{'cpu med':>8}"
          f"{'cpu p95':>8}{'x IPOPT':>8}{'x rti':>7}{'fail':>5}{'du ref':>10}{'p95':>10}"
          f"{'du drive':>10}")
    for name in problems:
        res = first_tm(study, name, mcfg, backends, args.drive, args.ref_tol, args.steps)
        for b, r in res.items():
            for base in ("ipopt", "rti"):
                if base in res:
                    r[f"x_{base}"] = r["median_ms"] / res[base]["median_ms"]
                    r[f"cpu_x_{base}"] = r["cpu_median_ms"] / res[base]["cpu_median_ms"]
            rows.append(r)
            print(f"{name:<11}{b:<14}{r['median_ms']:>8.2f}{r['p95_ms']:>8.2f}"
                  f"{r['max_ms']:>8.1f}{r['cpu_median_ms']:>8.2f}{r['cpu_p95_ms']:>8.2f}"
                  f"{r.get('x_ipopt', float('nan')):>8.3f}{r.get('x_rti', float('nan')):>7.2f}"
                  f"{r['failures']:>5d}{r['du_ref_max'] or 0:>10.1e}"
                  f"{r['du_ref_p95'] or 0:>10.1e}{r[f'du_{args.drive}_max'] or 0:>10.1e}",
                  flush=True)
            if b not in BASELINES and "rti" in res:
                ratios.append(ratio(f"{name}: {b} / rti, median wall", r["x_rti"], 1.0))
                ratios.append(ratio(f"{name}: {b} / rti, median CPU", r["cpu_x_rti"], 1.0))
            if b not in ("fatrop", "ipopt"):
                ratios.append(ratio(f"{name}: {b} |u - u_converged| p95 / 1e-4",
                                    (r["du_ref_p95"] or 0) / DU_MAX, 1.0,
                                    "RTI's own error: one iteration per step"))
                ratios.append(ratio(f"{name}: {b} median CPU ms / {MEDIAN_MS} ms",
                                    r["cpu_median_ms"] / MEDIAN_MS, 1.0,
                                    "absolute: this machine"))
                ratios.append(ratio(f"{name}: {b} p95 CPU ms / {P95_MS} ms",
                                    r["cpu_p95_ms"] / P95_MS, 1.0, "absolute: this machine"))
    path = write_result(args.out, "mpc", "TM-MPC solve time per backend (first TM, closed "
                        "loop)", "bench/bench_mpc.py " + " ".join(sys.argv[1:]), rows, ratios,
                        [f"N = {mcfg.N}; driven by {args.drive}; du_ref: |u - u| against fatrop "
                         f"at tol {args.ref_tol:g} (max over the 3 inputs; p95 over steps)"])
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

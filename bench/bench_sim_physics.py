"""Physics of the two joint-friction models on the same seeds: dataset statistics side by side.

Collects the study's first --n trajectories (its seeds, its DLON) with
``sim.joint_friction`` = motors (PyBullet velocity motors, the model before 2026-12-15) and =
torque (a saturated viscous torque with the springs), runs the stiff-DLO check with each, and
prints the statistics of :mod:`dlonid.sim.fidelity` (rigid-body R², joint excursion, stiff-DLO
worst deviation), their differences against ``fidelity.TOLERANCES``, and the CPU time of each
collection.

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_sim_physics.py [--study paper]
     [--n 60] [--jobs 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dlonid.collect import CollectJob, run_trajectories  # noqa: E402
from dlonid.config import load_study  # noqa: E402
from dlonid.sim.fidelity import SimStats, compare, dataset_stats  # noqa: E402
from dlonid.sim.model import sim_model  # noqa: E402
from dlonid.stiffness import check_stiff_dlo  # noqa: E402

MODES = ("motors", "torque")


def measure(study_name: str, mode: str, n: int, jobs: int) -> tuple[SimStats, float]:
    """(statistics, wall time of the collection, s) of the first ``n`` trajectories."""
    study = load_study(study_name, {"sim.joint_friction": mode, "collect.n_trajectories": n})
    c = study.config
    job = CollectJob(study.dlon, c.sim, c.collect, c.seed)
    results: dict[int, dict[str, np.ndarray]] = {}
    t0 = time.perf_counter()
    run_trajectories(job, list(range(n)), jobs, results.__setitem__)
    wall = time.perf_counter() - t0
    order = [results[i] for i in range(n)]
    model = sim_model(study.dlon, c.sim)
    stats = dataset_stats(np.stack([r["y"] for r in order]), np.stack([r["ydot"] for r in order]),
                          np.stack([r["u"] for r in order]),
                          np.stack([r["x"][:, 3:] for r in order]), model.rest_q,
                          c.collect.held_terminal)
    st = check_stiff_dlo(study.dlon, c.sim, held=c.collect.held_terminal)
    st30 = check_stiff_dlo(study.dlon, c.sim, held=c.collect.held_terminal, settle_s=30.0)
    print(f"{mode}: stiff-DLO at 10 s passed {st.passed}, worst {st.worst_m * 1e3:.2f} mm; "
          f"at 30 s passed {st30.passed}, worst {st30.worst_m * 1e3:.3f} mm, settle times "
          f"{np.round(st30.settle_times_s, 1).tolist()} s", flush=True)
    return SimStats(**{**stats.as_dict(), "stdlo_passed": st.passed,
                       "stdlo_worst_m": st.worst_m}), wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--n", type=int, default=60, help="trajectories (the study's first n)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    out = {m: measure(args.study, m, args.n, args.jobs) for m in MODES}
    cmp = compare(out["motors"][0], out["torque"][0])
    print(f"study {args.study}, {args.n} trajectories, jobs {args.jobs}")
    print(f"{'statistic':>20} {'motors':>12} {'torque':>12} {'rel diff':>10} {'tol':>8} ok")
    for key, r in cmp.items():
        rel, tol = ("-", "-") if r["tol"] is None else (f"{r['rel_diff']:.3g}", f"{r['tol']:g}")
        print(f"{key:>20} {r['a']!s:>12.8} {r['b']!s:>12.8} {rel:>10} {tol:>8} "
              f"{'yes' if r['ok'] else 'NO'}")
    for m in MODES:
        print(f"{m}: collect wall {out[m][1]:.1f} s, stiff-DLO passed {out[m][0].stdlo_passed}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(
            {"study": args.study, "n": args.n, "jobs": args.jobs, "compare": cmp,
             **{m: {"stats": out[m][0].as_dict(), "collect_wall_s": out[m][1]} for m in MODES}},
            indent=2))


if __name__ == "__main__":
    main()

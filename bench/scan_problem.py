"""How sensitive an installation problem is to where its obstacles are: a design scan.

Every obstacle of the problem (``--move``: or every receptacle, with its goal, or both) is
shifted by each ``--shift`` (dx, dy, m) and Install-DLON runs
with each model of the study (the study's install settings, no noise). One line per (shift,
model): finished, TMs, give-ups, max c(y) between TMs and over all steps. This is how the
`wall` problem's height was chosen (see dlonid/configs/problems/wall.yaml).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/scan_problem.py --problem wall \
        --shift 0 0.03 --shift 0 0.02 --shift 0 0.01 --shift 0 0 [--models rigid composite]
        [--set install.mpc.clearance_margin=0.005]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import yaml

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dlonid.config import ProblemConfig, load_study  # noqa: E402
from dlonid.control.install import install_dlon  # noqa: E402
from dlonid.control.run import load_problem  # noqa: E402


def shifted(problem: ProblemConfig, dx: float, dy: float, move: str) -> ProblemConfig:
    """``problem`` with its obstacles, receptacles (and so their goals) or both moved by
    (dx, dy), m."""
    update: dict = {}
    if move in ("obstacles", "all"):
        update["obstacles"] = [o.model_copy(update={"x": o.x + dx, "y": o.y + dy})
                               for o in problem.obstacles]
    if move in ("receptacles", "all"):
        update["receptacles"] = [r.model_copy(update={"pose": (r.pose[0] + dx, r.pose[1] + dy,
                                                                r.pose[2])})
                                 for r in problem.receptacles]
    return problem.model_copy(update=update)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--problem", default="wall")
    ap.add_argument("--shift", nargs=2, type=float, action="append", metavar=("DX", "DY"),
                    help="obstacle shift, m (repeatable) [default: 0 0]")
    ap.add_argument("--models", nargs="+", default=None)
    ap.add_argument("--move", choices=("obstacles", "receptacles", "all"), default="obstacles",
                    help="which circles a shift moves (receptacles carry their goals) "
                    "[default: obstacles]")
    ap.add_argument("--json", help="also write the rows to this JSON file")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a study setting, as dlonid's --set (repeatable)")
    args = ap.parse_args()
    sets = {}
    for item in args.sets:
        key, _, text = item.partition("=")
        sets[key] = yaml.safe_load(text)
    study = load_study(args.study, sets)
    inst = study.config.install
    problem, dlon, _ = load_problem(args.problem, base=study.path.parent)
    rows = []
    print(f"{'dx':>6} {'dy':>6} {'model':>10} {'done':>5} {'TMs':>4} {'give-ups':>8} "
          f"{'max c between':>14} {'max c all':>10} {'sim s':>6} {'wall s':>6}")
    for dx, dy in args.shift or [(0.0, 0.0)]:
        moved = shifted(problem, dx, dy, args.move)
        for model in args.models or inst.models:
            t0 = time.perf_counter()
            run = install_dlon(moved, dlon, study.config.sim, inst, model, study.config.seed)
            m = run.metrics()
            give_ups = sum(e.kind == "give_up" for e in run.events)
            row = {"dx": dx, "dy": dy, "model": model, "give_ups": give_ups,
                   "wall_s": round(time.perf_counter() - t0, 1), **m}
            rows.append(row)
            print(f"{dx:6.3f} {dy:6.3f} {model:>10} {str(m['finished']):>5} {m['n_tms']:4d} "
                  f"{give_ups:8d} {m['max_c_between']:14.4f} {m['max_c_all']:10.4f} "
                  f"{m['time_s']:6.1f} {row['wall_s']:6.1f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()

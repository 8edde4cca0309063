"""Install-DLON under realistic sensing: problems x models x estimator x sensing condition x
seeds, one run-install run each (docs/notes/2026-12-15-sensing.md).

The script behind docs/notes/2026-12-15-sensing.md, kept to reproduce it (it can also vary
the release); the grid with resume, tables and plots is `dlonid robustness`
(docs/robustness.md).

    .venv/bin/python bench/sensing_sweep.py --out rows.csv --problem obstacles --model composite \
        --condition noisy --estimator raw --estimator rigid_prior --seed 0 --seed 1 -j 2
"""

from __future__ import annotations

import argparse
import csv
import itertools
from pathlib import Path

from dlonid.config import InstallConfig, load_study
from dlonid.control.install import install_dlon
from dlonid.control.run import load_problem
from dlonid.executor import open_executor

#: sensing conditions: install-section updates (the issue's target is "hostile")
CONDITIONS: dict[str, dict] = {
    "clean": {},
    "noisy": {"noise": {"pos_std_m": 5e-4, "rot_std_rad": 5e-3}},
    "hostile": {"noise": {"pos_std_m": 5e-4, "rot_std_rad": 5e-3},
                "sensing": {"latency_periods": 1, "dropout_rate": 0.02}},
    "hostile_stale": {"noise": {"pos_std_m": 5e-4, "rot_std_rad": 5e-3},
                      "sensing": {"latency_periods": 1, "dropout_rate": 0.02,
                                  "latency_compensation": "none"}},
}
KEYS = ("finished", "max_c_all", "max_c_between", "n_tms", "time_s", "max_release_drift_m",
        "solver_failures")


def cases(problems, models, estimators, conditions, releases, seeds) -> list[dict]:
    return [dict(problem=p, model=m, estimator=e, condition=c, release=r, seed=s)
            for p, m, e, c, r, s in itertools.product(problems, models, estimators, conditions,
                                                      releases, seeds)]


def run_case(case: dict, study_name: str = "paper") -> dict:
    study = load_study(study_name)
    cfg = study.config
    inst = InstallConfig.model_validate({
        **cfg.install.model_dump(), **CONDITIONS[case["condition"]],
        "estimator": case["estimator"], "release": case["release"]})
    problem, dlon, _ = load_problem(case["problem"], base=study.path.parent)
    run = install_dlon(problem, dlon, cfg.sim, inst, case["model"], seed=case["seed"])
    m = run.metrics()
    return {**case, **{k: m[k] for k in KEYS}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--problem", action="append")
    ap.add_argument("--model", action="append")
    ap.add_argument("--estimator", action="append")
    ap.add_argument("--condition", action="append", choices=sorted(CONDITIONS))
    ap.add_argument("--release", action="append", choices=["immediate", "settled", "predicted"])
    ap.add_argument("--seed", action="append", type=int)
    ap.add_argument("-j", "--jobs", type=int, default=1)
    a = ap.parse_args()
    todo = cases(a.problem or ["easy", "rotated", "obstacles", "wall"],
                 a.model or ["rigid", "composite", "composite_guarded"], a.estimator or ["raw"],
                 a.condition or ["clean"], a.release or ["immediate"], a.seed or [0])
    done = set()
    if a.out.exists():  # resumable: a case already in the CSV is kept
        with a.out.open() as f:
            done = {tuple(r[k] for k in ("problem", "model", "estimator", "condition", "release",
                                         "seed")) for r in csv.DictReader(f)}
    todo = [c for c in todo if tuple(str(c[k]) for k in ("problem", "model", "estimator",
                                                         "condition", "release", "seed"))
            not in done]
    fields = [*todo[0].keys(), *KEYS] if todo else []
    with open_executor("local", a.jobs) as ex:
        futures = [ex.submit(run_case, c) for c in todo]
        for fut in futures:
            row = fut.result()
            new = not a.out.exists()
            with a.out.open("a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=fields)
                if new:
                    w.writeheader()
                w.writerow(row)
            print(", ".join(f"{k}={row[k]}" for k in row), flush=True)


if __name__ == "__main__":
    main()

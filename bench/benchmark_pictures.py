"""One picture per outcome class of a benchmark (docs/benchmark.md): the first run of each
class in runs.csv drawn from above as the report draws a run (the scene, the DLON at the start
faded and at the end, the terminals' paths).

    .venv/bin/python bench/benchmark_pictures.py data/benchmark/random50

writes ``<workdir>/pictures/<outcome>.png`` and prints which run each shows.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import pandas as pd

from dlonid.control.run import load_problem
from dlonid.report.figures import InstallPanel, install_figure, png_bytes
from dlonid.sim.model import sim_model
from dlonid.sim.scene import problem_scene


def picture(workdir: Path, case: str, model: str, outcome: str) -> bytes:
    """The PNG of run ``case.model``."""
    problem, dlon, _ = load_problem(str((workdir / "cases" / f"{case}.problem.yaml")
                                        .resolve()))
    with h5py.File(workdir / "runs" / f"{case}.{model}.h5", "r") as f:
        y, held = f["y"][()], f["held"][()]
        base, q = f["base_pose"][()], f["q"][()]
    panel = InstallPanel(title=f"{case} {model}: {outcome}", y=y, held=held,
                         start_base=base[0], start_q=q[0], end_base=base[-1], end_q=q[-1])
    fig = install_figure(problem_scene(problem), sim_model(dlon), [panel],
                         r_clear=problem.r_t + problem.r_eps)
    return png_bytes(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("workdir", type=Path)
    args = ap.parse_args()
    runs = pd.read_csv(args.workdir / "runs.csv")
    out = args.workdir / "pictures"
    out.mkdir(exist_ok=True)
    for outcome, rows in runs.groupby("outcome", sort=True):
        r = rows.iloc[0]
        path = out / f"{str(outcome).replace(' ', '_')}.png"
        path.write_bytes(picture(args.workdir, str(r["case"]), str(r["model"]), str(outcome)))
        print(f"{outcome}: {r['case']}.{r['model']} ({len(rows)} run(s)) -> {path}")
    print("counts:\n" + runs.groupby(["model", "outcome"]).size().to_string())


if __name__ == "__main__":
    main()

"""Table III of a run-install work directory, and where each model's run parts from rigid's.

Reads ``WORKDIR/install/metrics.json`` and the run files. Two runs are the same when
``probes/compare.py``'s ``h5_max_diffs`` finds their recorded poses ``y`` equal. Otherwise the
table gives the first control sample at which the two runs' terminal positions are more than
1 mm apart, and the rigid run's TM at that sample. A markdown table on stdout, values in mm.

    .venv/bin/python bench/compare_install.py WORKDIR [--reference rigid]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from probes.compare import h5_max_diffs  # noqa: E402

PROBLEMS = ("easy", "rotated", "obstacles", "wall")  # the paper's order, then any others


def parting(a: Path, b: Path, tol: float = 0.001) -> str:
    """Where run file ``b`` parts from run file ``a``: "identical", or the first sample at
    which a terminal position differs by more than ``tol`` m (time at 30 Hz, a's TM)."""
    if "y" not in h5_max_diffs(a, b):
        return "identical"
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        ya, yb, tm, t = fa["y"][()], fb["y"][()], fa["tm"][()], fa["t"][()]
    n = min(len(ya), len(yb))
    dev = np.abs(ya[:n, :, :2] - yb[:n, :, :2]).max(axis=(1, 2))
    if not (dev > tol).any():
        return f"within {dev.max() * 1000:.2g} mm at every sample"
    k = int(np.argmax(dev > tol))
    return f"{t[k]:.1f} s, TM {int(tm[k])}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("workdir", type=Path)
    ap.add_argument("--reference", default="rigid", help="the model the others are compared with")
    args = ap.parse_args()
    out = args.workdir / "install"
    m = json.loads((out / "metrics.json").read_text())
    runs = {k: v for k, v in m.items()  # problem -> model -> metrics (not provenance etc.)
            if isinstance(v, dict) and v and all(isinstance(e, dict) and "finished" in e
                                                 for e in v.values())}
    probs = [p for p in PROBLEMS if p in runs] + sorted(set(runs) - set(PROBLEMS))

    def mm(v: float | None) -> str:
        return "—" if v is None else f"{1000 * v:+.1f}"

    print("| problem | model | finished | TMs | give-ups | solver failures | max c between | "
          f"final c | max c all steps | runs part from {args.reference} |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    differ = []
    for p in probs:
        for model, e in runs[p].items():
            ref = out / f"{p}.{args.reference}.h5"
            where = ("—" if model == args.reference or not ref.is_file()
                     else parting(ref, out / f"{p}.{model}.h5"))
            if model == "composite" and where not in ("—", "identical"):
                differ.append(p)
            print(f"| {p} | {model} | {'yes' if e['finished'] else 'no'} | {e['n_tms']} | "
                  f"{e['n_give_ups']} | {e['solver_failures']} | {mm(e['max_c_between'])} | "
                  f"{mm(e['final_c'])} | {mm(e['max_c_all'])} | {where} |")
    print(f"\n{args.reference} and composite runs differ in {len(differ)} of {len(probs)} "
          f"problems: {', '.join(differ) or 'none'}")


if __name__ == "__main__":
    main()

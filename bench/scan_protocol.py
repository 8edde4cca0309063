"""Which collection protocol makes the rigid-body term identifiable from SINDy's coefficients.

For each candidate protocol (collect.initial_pose_spread, collect.u_segment_s) on a study's
DLON: collect a reduced dataset (seeded; cached under --cache so a re-run only refits), fit
SINDy at the paper's (lambda, T) (one trial, no tuning) and print, per free-terminal output,
the C read off the coefficients (``pattern``, the headline) beside the projection estimate,
with the R^2 of f_rb and the one-step errors (test split).

Run: nice -n 5 .venv/bin/python bench/scan_protocol.py [--study paper] [--n 60] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dlonid.collect import CollectJob, collect  # noqa: E402
from dlonid.config import DlonConfig, load_study  # noqa: E402
from dlonid.dataset import TrajectoryStore, read_dataset, write_dataset  # noqa: E402
from dlonid.sindy.fit import fit_sindy  # noqa: E402

#: name -> (initial_pose_spread [m, m, rad], u_segment_s)
CANDIDATES: dict[str, tuple[tuple[float, float, float], float]] = {
    "paper": ((0.0, 0.0, 0.0), 0.0),
    "heading": ((0.0, 0.0, 3.14159), 0.0),
    "pose": ((0.1, 0.1, 3.14159), 0.0),
    "segments2": ((0.0, 0.0, 0.0), 2.0),
    "segments1": ((0.0, 0.0, 0.0), 1.0),
    "pose+segments2": ((0.1, 0.1, 3.14159), 2.0),
    "position": ((0.1, 0.1, 0.0), 0.0),
    "pose-small": ((0.1, 0.1, 0.5), 0.0),
    "segments5": ((0.0, 0.0, 0.0), 5.0),
}


def variant(base: DlonConfig, ei: float, drag: float) -> DlonConfig:
    """``base`` with every branch's bending stiffness scaled so the stiffest is ``ei`` (N m^2;
    the ratios kept) and drag ``drag`` (as bench/scan_stiffness.py)."""
    d = base.model_dump()
    ref = max(b["bending_stiffness"] for b in d["branches"])
    for b in d["branches"]:
        b["bending_stiffness"] = ei * b["bending_stiffness"] / ref
    d["drag"] = {"linear": drag, "angular": drag}
    d["name"] = f"{base.name}_variant"
    return DlonConfig.model_validate(d)


def run(study_name: str, name: str, n: int, seed: int, cache: Path,
        n_trials: int, stiff: tuple[float, float] | None = None) -> dict:
    spread, seg = CANDIDATES[name]
    study = load_study(study_name, sets={
        "collect.n_trajectories": n, "seed": seed, "collect.initial_pose_spread": list(spread),
        "collect.u_segment_s": seg, "sindy.n_trials": n_trials})
    tag = ""
    if stiff is not None:
        study = study.model_copy(update={"dlon": variant(study.dlon, *stiff)})
        tag = f"-ei{stiff[0]:g}-drag{stiff[1]:g}"
    cfg = study.config
    folder = cache / f"{study_name}{tag}-{name}-n{n}-s{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "dataset.h5"
    t0 = time.process_time()
    if path.exists():
        ds = read_dataset(path)
    else:
        job = CollectJob(study.dlon, cfg.sim, cfg.collect, cfg.seed)
        store = TrajectoryStore(folder / ".partial", job.key()).open()
        ds = collect(study, store, jobs=1, attrs={"config_sha256": "scan"})
        write_dataset(path, ds)
    t_collect = time.process_time() - t0
    res = fit_sindy(ds, cfg.sindy, cfg.seed)
    m = res.metrics
    rb = m["rigid_body"]
    free = [3 * t + c for t in rb["free_terminals"] for c in range(3)]
    coef = np.array(rb["C_estimates"]["pattern"], dtype=float)
    cen = np.array(rb["C_estimates"]["centred"], dtype=float)
    proj = np.array(rb["C_estimates"]["projection"], dtype=float)
    return {"candidate": name, "spread": spread, "u_segment_s": seg,
            "lambda": m["lambda"], "T": m["threshold"], "n_terms": m["n_terms"],
            "C_coef": coef[free].round(3).tolist(), "C_proj": proj[free].round(3).tolist(),
            "max_abs_diff": float(np.nanmax(np.abs(coef[free] - proj[free]))),
            "C_centred": cen[free].round(3).tolist(),
            "C_per_terminal": np.array(rb["C_estimates"]["per_terminal"], dtype=float)[free]
            .round(3).tolist(),
            "max_abs_diff_centred": float(np.nanmax(np.abs(cen[free] - proj[free]))),
            "C_per_terminal_held": np.array(rb["C_estimates"]["per_terminal"], dtype=float)[
                3 * rb["held_terminal"]: 3 * rb["held_terminal"] + 3].round(3).tolist(),
            "C_centred_held": cen[3 * rb["held_terminal"]: 3 * rb["held_terminal"] + 3]
            .round(3).tolist(),
            "C_coef_held": coef[3 * rb["held_terminal"]: 3 * rb["held_terminal"] + 3]
            .round(3).tolist(),
            "r2_trans": round(rb["r2_trans"], 4), "r2_rot": round(rb["r2_rot"], 4),
            "one_step_m": m["one_step"]["trans_err_m"],
            "one_step_rad": m["one_step"]["rot_err_rad"],
            "cpu_collect_s": round(t_collect, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--n", type=int, default=60, help="trajectories per candidate")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trials", type=int, default=1,
                    help="fit-sindy trials (1: the paper's lambda, T only)")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/dlonid-scan-protocol"))
    ap.add_argument("--only", nargs="*", default=list(CANDIDATES))
    ap.add_argument("--stiff", nargs=2, type=float, metavar=("EI", "DRAG"),
                    help="a variant of the study's DLON: stiffest branch EI (N m^2), drag")
    args = ap.parse_args()
    for name in args.only:
        print(json.dumps(run(args.study, name, args.n, args.seed, args.cache, args.trials,
                             tuple(args.stiff) if args.stiff else None)), flush=True)


if __name__ == "__main__":
    main()

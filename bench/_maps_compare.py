"""Part 5 of bench/bench_maps.py: a study's fit-maps against the baseline variant, same run.

Both fits run one after the other in this process (jobs 1, inline), each in its own temporary
folder, on the same dataset and seed; CPU seconds of this process are the comparison (on a
loaded machine wall time measures the load). The ratios are new / baseline, lower is better.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import optuna

from dlonid.config import MapsConfig, load_study
from dlonid.dataset import Dataset
from dlonid.maps.fit import fit_maps
from dlonid.maps.tune import storage
from dlonid.report.bench import ratio, write_result

#: The paper study's maps section before issue #15 (a771f95): AdamW, plateau schedule, median
#: pruner, 20 trials per network. The same as `--set maps.schedule=plateau --set
#: maps.pruner=median ...` of these values on today's paper study.
BASELINE: dict[str, Any] = {
    "n_trials": 20, "timeout_s": None, "max_epochs": 150, "patience": 20, "lr_patience": 8,
    "n_startup_trials": 8, "pruner_startup_trials": 4, "pruner_warmup_epochs": 10,
    "schedule": "plateau", "pruner": "median", "pruner_reduction": 3,
    "search": {"n_layers": [1, 4], "width": [16, 128], "activations": ["tanh", "silu"],
               "lr": [1e-3, 2e-2], "weight_decay": [1e-8, 1e-3],
               "batch_sizes": [256, 512, 1024]},
    "solver": "adamw", "train_stride": 1, "jobs": 1,
}
#: Table I errors (test split): metrics.json key, error key.
ERRORS = (("h", "trans_err_m"), ("h", "rot_err_rad"), ("H", "rot_err_rad"),
          ("hH", "trans_err_m"), ("hH", "rot_err_rad"))


def _trial_cpu(maps_dir: Path, study_name: str) -> list[float]:
    """CPU seconds of a study's finished trials, in trial order (user attr ``cpu_s``)."""
    st = storage(f"sqlite:///{(maps_dir / 'optuna.db').resolve()}")
    trials = optuna.load_study(study_name=study_name, storage=st).get_trials(deepcopy=False)
    return [float(t.user_attrs["cpu_s"]) for t in trials if "cpu_s" in t.user_attrs]


def linear_fit(cost: np.ndarray) -> dict[str, float]:
    """Least-squares line through cumulative cost against the trial count 1..n, and its R^2."""
    n = np.arange(1, len(cost) + 1, dtype=float)
    c = np.cumsum(cost)
    if len(c) < 2:
        return {"a": float("nan"), "b_per_trial": float("nan"), "r2": float("nan")}
    b, a = np.polyfit(n, c, 1)
    r2 = 1 - ((c - (a + b * n)) ** 2).sum() / max(((c - c.mean()) ** 2).sum(), 1e-300)
    return {"a": float(a), "b_per_trial": float(b), "r2": float(r2)}


def run_variant(ds: Dataset, name: str, cfg: MapsConfig) -> dict[str, Any]:
    """One whole fit in a temporary folder: CPU and wall seconds, errors, trials, cost line."""
    with tempfile.TemporaryDirectory() as tmp:
        c0, w0 = time.process_time(), time.perf_counter()
        res = fit_maps(ds, cfg, seed=0, maps_dir=Path(tmp))
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        trial_cpu = {role: _trial_cpu(Path(tmp), r.study_name) for role, r in res.tuning.items()}
    m = res.metrics
    row: dict[str, Any] = {"variant": name, "cpu_s": round(cpu, 1), "wall_s": round(wall, 1),
                           "n_trials": m["n_trials"]}
    for key, err in ERRORS:
        row[f"{key}_{err}"] = m[key][err]
    for role in ("h", "H"):
        row[f"{role}_complete"] = m[role]["n_complete"]
        row[f"{role}_pruned"] = m[role]["n_pruned"]
        row[f"{role}_best"] = f"{m[role]['hyperparameters']}"
        row[f"{role}_val_loss"] = m[role]["best_val_loss"]
        fit = linear_fit(np.asarray(trial_cpu[role]))
        row[f"{role}_cpu_per_trial"] = round(fit["b_per_trial"], 2)
        row[f"{role}_cost_r2"] = round(fit["r2"], 3)
    print(f"   {name}: {cpu:.0f} s CPU, {wall:.0f} s wall, {m['n_trials']} trials; "
          + ", ".join(f"{k}.{e} {m[k][e]:.3g}" for k, e in ERRORS), flush=True)
    return row


def candidate_config(base: dict[str, Any], overrides: dict[str, Any]) -> MapsConfig:
    """``base`` (a maps section as a dict) with ``overrides`` (dotted keys below ``maps``, e.g.
    ``{"train_stride": 20, "search.width": [32, 96]}``), validated (unknown keys rejected)."""
    d = json.loads(json.dumps(base))
    for key, value in overrides.items():
        node = d
        *parents, leaf = key.split(".")
        for k in parents:
            node = node.setdefault(k, {})
        node[leaf] = value
    return MapsConfig.model_validate(d)


def compare(ds: Dataset, study: str, results: Path, command: str,
            max_trials: int | None = None, against: str = "issue15",
            overrides: dict[str, Any] | None = None) -> Path:
    """Baseline then ``study``'s maps section; writes ``results/maps.json``; returns its path.
    ``max_trials`` caps both variants' trials per network (a check of the script only).

    ``against``: ``issue15`` (:data:`BASELINE`, CPU target 0.4) or ``study`` (the study's own
    settings, CPU target 1: is a cheaper setting as good?). ``overrides`` (dotted keys of the
    maps section) change the candidate, the second variant."""
    cfg = load_study(study).config.maps
    cap = {} if max_trials is None else {"n_trials": min(max_trials, cfg.n_trials)}
    current = {**cfg.model_dump(), "timeout_s": None, "jobs": 1}
    if against == "study":
        base, target, base_name = MapsConfig.model_validate({**current, **cap}), 1.0, study
    else:
        base = MapsConfig.model_validate({**BASELINE, **({} if max_trials is None else
                                                         {"n_trials": max_trials})})
        target, base_name = 0.4, "baseline"
    new = candidate_config({**current, **cap}, overrides or {})
    new_name = (f"{study} + " + " ".join(f"{k}={v}" for k, v in overrides.items())
                if overrides else study)
    print(f"\n5. {new_name} against {base_name} (same run, seed 0)")
    rows = [run_variant(ds, base_name, base), run_variant(ds, new_name, new)]
    b, n = rows
    ratios = [ratio(f"fit-maps CPU, {new_name} / {base_name}", n["cpu_s"] / b["cpu_s"], target,
                    "whole fit, both networks, jobs 1")]
    ratios += [ratio(f"Table I {k} {e}, {new_name} / {base_name}",
                     n[f"{k}_{e}"] / b[f"{k}_{e}"], 1.0, "test split, same seed")
               for k, e in ERRORS]
    notes = ([f"CHECK RUN, not the measurement: at most {max_trials} trials per network"]
             if max_trials is not None else [])
    notes += [f"cost against trials (least squares through the cumulative trial CPU seconds): "
             f"{r['variant']}: ĥ {r['h_cpu_per_trial']} s/trial (R^2 {r['h_cost_r2']}), "
             f"Ĥ {r['H_cpu_per_trial']} s/trial (R^2 {r['H_cost_r2']})" for r in rows]
    for r in ratios:
        print(f"   {r['name']}: {r['value']:.3f} (target <= {r['target']})")
    for line in notes:
        print(f"   {line}")
    return write_result(results, "maps", f"fit-maps: {new_name} against {base_name}",
                        command, rows, ratios, notes)

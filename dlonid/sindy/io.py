"""Files of the ``fit-sindy`` stage (all in ``WORKDIR/sindy/``, each written atomically).

* ``metrics.json``: docs/formats.md#sindy keys as nested objects (``one_step.trans_err_m`` is
  ``{"one_step": {"trans_err_m": …}}``), non-finite numbers as null, plus provenance.
* ``model.json``: the fitted model (Ξ, exponent rows, names, Δt, λ, T): :func:`load_model`.
* ``coefficients.csv``: Ξ, one row per feature (``feature`` column, then one per output).
* ``residual_coefficients.csv``: Ξ_res = Ξ − P diag(C), the same layout.
* ``rigid_body.csv``: per output and rigid-body feature, the coefficient beside its ideal value
  and C·ideal; then the three C estimates per output.
* ``equations.txt``: the model as equations, with the chosen λ and T.
* ``rollout.csv``: the open-loop rollout of one test trajectory: ``t``, the inputs, the recorded
  outputs and the predictions (``<name>_pred``; empty after divergence).
* ``trials.csv``: every complete Optuna trial (λ, T, objective, terms, validation errors).
* ``optuna.db``: the Optuna study (SQLite), written while tuning.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from dlonid.atomic import json_safe, write_json, write_text
from dlonid.paths import check_final_paths
from dlonid.sindy.fit import SindyResult
from dlonid.sindy.rigid import ESTIMATES


def _csv(rows: list[list[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for row in rows:
        w.writerow(["" if v is None else (repr(float(v)) if isinstance(v, float | np.floating)
                                          else v) for v in row])
    return buf.getvalue()


def _fmt(v: float) -> str | float:
    return "" if not math.isfinite(v) else repr(float(v))


def equations_text(result: SindyResult, precision: int = 4) -> str:
    """The model as ``(name)' = c feature + …`` lines, headed by how it was fitted."""
    model = result.model
    names = model.feature_names
    info = model.info
    lines = [f"# SINDy output dynamics: degree {info.get('degree')}, optimizer "
             f"{info.get('optimizer')}, lambda = {info.get('lambda'):.6g}, "
             f"T = {info.get('threshold'):.6g}, {model.n_terms} non-zero terms",
             f"# held terminal {model.held_terminal}; units: m, rad, s; d/dt on the left"]
    for i, out in enumerate(model.output_names):
        terms = [f"{c:+.{precision}g} {n}" for c, n in zip(model.Xi[:, i], names, strict=True)
                 if c != 0]
        lines.append(f"({out})' = " + (" ".join(terms) if terms else "0"))
    return "\n".join(lines) + "\n"


#: The files fit-sindy writes into ``WORKDIR/sindy`` (metrics.json last).
SINDY_FILES = ("model.json", "coefficients.csv", "residual_coefficients.csv", "rigid_body.csv",
               "equations.txt", "rollout.csv", "trials.csv", "metrics.json")


def write_artifacts(result: SindyResult, out: Path, extra_metrics: dict[str, Any]) -> None:
    """Write every artifact of the stage into ``out`` (``WORKDIR/sindy``); metrics.json last,
    so its presence means the others are complete. Each path is checked first, so a refusal
    (InputError) changes none of them."""
    out = Path(out)
    check_final_paths(out / name for name in SINDY_FILES)
    model, rigid = result.model, result.rigid
    names = model.feature_names
    outs = list(model.output_names)
    model.save(out / "model.json")

    def matrix(M: np.ndarray) -> str:
        rows: list[list[Any]] = [["feature", *outs]]
        rows += [[n, *[float(v) for v in M[j]]] for j, n in enumerate(names)]
        return _csv(rows)

    write_text(out / "coefficients.csv", matrix(model.Xi))
    write_text(out / "residual_coefficients.csv", matrix(rigid.Xi_res))

    rows: list[list[Any]] = [["output", "feature", "coefficient", "ideal", "C_times_ideal"]]
    for i, o in enumerate(outs):
        for j in np.flatnonzero(rigid.P[:, i]):
            rows.append([o, names[j], float(model.Xi[j, i]), float(rigid.P[j, i]),
                         float(rigid.C[i] * rigid.P[j, i])])
    rows.append([])
    rows.append(["output", *[f"C_{k}" for k in ESTIMATES], "r2_f_rb"])
    for i, o in enumerate(outs):
        rows.append([o, *[_fmt(rigid.C_estimates[k][i]) for k in ESTIMATES],
                     _fmt(rigid.r2[i])])
    write_text(out / "rigid_body.csv", _csv(rows))
    write_text(out / "equations.txt", equations_text(result))

    ins = list(model.input_names)
    rows = [["t", *ins, *outs, *[f"{o}_pred" for o in outs]]]
    for k in range(result.rollout_t.size):
        rows.append([float(result.rollout_t[k]), *[float(v) for v in result.rollout_u[k]],
                     *[float(v) for v in result.rollout_y[k]],
                     *[_fmt(v) for v in result.rollout_pred[k]]])
    write_text(out / "rollout.csv", _csv(rows))

    keys = ["number", "lam", "T", "value", "n_terms", "trans_err_m", "rot_err_rad"]
    rows = [keys] + [[t.get(k) for k in keys] for t in sorted(result.trials,
                                                              key=lambda t: t["number"])]
    write_text(out / "trials.csv", _csv(rows))

    metrics = json_safe({**result.metrics, **extra_metrics})
    write_json(out / "metrics.json", metrics)


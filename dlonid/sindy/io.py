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

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dlonid.atomic import (
    frame_csv,
    json_safe,
    records_frame,
    write_csv,
    write_json,
    write_text,
)
from dlonid.paths import check_final_paths
from dlonid.sindy.fit import SindyResult
from dlonid.sindy.rigid import ESTIMATES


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


def rigid_body_csv(result: SindyResult) -> str:
    """rigid_body.csv: two tables one after the other, a blank line between them: per output
    and rigid-body feature the coefficient beside its ideal value and C·ideal, then per output
    the C estimates and the R² of f_rb."""
    model, rigid = result.model, result.rigid
    names, outs = model.feature_names, list(model.output_names)
    terms = [{"output": o, "feature": names[j], "coefficient": float(model.Xi[j, i]),
              "ideal": float(rigid.P[j, i]), "C_times_ideal": float(rigid.C[i] * rigid.P[j, i])}
             for i, o in enumerate(outs) for j in np.flatnonzero(rigid.P[:, i])]
    gains = [{"output": o, **{f"C_{k}": float(rigid.C_estimates[k][i]) for k in ESTIMATES},
              "r2_f_rb": float(rigid.r2[i])} for i, o in enumerate(outs)]
    term_cols = ["output", "feature", "coefficient", "ideal", "C_times_ideal"]
    return (frame_csv(records_frame(terms) if terms else pd.DataFrame(columns=term_cols))
            + "\n" + frame_csv(records_frame(gains)))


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

    def matrix(M: np.ndarray) -> pd.DataFrame:
        return pd.concat([pd.DataFrame({"feature": names}, dtype=object),
                          pd.DataFrame(np.asarray(M, dtype=float), columns=outs)], axis=1)

    write_csv(out / "coefficients.csv", matrix(model.Xi))
    write_csv(out / "residual_coefficients.csv", matrix(rigid.Xi_res))
    write_text(out / "rigid_body.csv", rigid_body_csv(result))
    write_text(out / "equations.txt", equations_text(result))

    cols = ["t", *model.input_names, *outs, *[f"{o}_pred" for o in outs]]
    data = np.column_stack([result.rollout_t, result.rollout_u, result.rollout_y,
                            result.rollout_pred]).astype(float)
    write_csv(out / "rollout.csv", pd.DataFrame(data, columns=cols))

    keys = ["number", "lam", "T", "value", "n_terms", "trans_err_m", "rot_err_rad"]
    trials = sorted(result.trials, key=lambda t: t["number"])
    write_csv(out / "trials.csv", records_frame([{k: t.get(k) for k in keys} for t in trials])
              if trials else pd.DataFrame(columns=keys))

    metrics = json_safe({**result.metrics, **extra_metrics})
    write_json(out / "metrics.json", metrics)


"""The fitted SINDy model ẏ = Θ(y, u) Ξ: evaluation, ZOH discretisation, rollout, save and load.

:class:`SindyModel` is self-contained (coefficients, exponent rows, names, Δt) so the model
library can wrap it through :meth:`SindyModel.predict_ydot` without pysindy and without refitting
(:func:`load_model` reads what :meth:`SindyModel.save` wrote).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dlonid.atomic import write_json
from dlonid.errors import DataError, MissingArtifactError
from dlonid.sindy.library import feature_names, theta

MODEL_SCHEMA = "dlonid.sindy.model"
MODEL_VERSION = "1.0"


@dataclass(frozen=True)
class SindyModel:
    """Continuous-time polynomial output dynamics f_s(y, u) = Θ(y, u) Ξ (paper §III-C).

    Attributes
    ----------
    Xi : (n_features, 3 n_t) coefficient matrix Ξ (row: feature, column: output).
    powers : (n_features, 3 n_t + 3) exponent rows of the features in z = [y, u].
    output_names, input_names : names of y's and u's columns.
    held_terminal : the held terminal h of the data the model was fitted on.
    dt : sample period Δt of the ZOH discretisation y_{k+1} = y_k + Δt f_s(y_k, u_k), s.
    info : how it was fitted (optimizer, λ, T, degree); JSON-compatible.
    """

    Xi: np.ndarray
    powers: np.ndarray
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    held_terminal: int
    dt: float
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p, m = np.shape(self.Xi)
        if np.shape(self.powers) != (p, m + len(self.input_names)):
            raise ValueError(f"powers has shape {np.shape(self.powers)}, expected "
                             f"({p}, {m + len(self.input_names)})")
        if len(self.output_names) != m:
            raise ValueError(f"{len(self.output_names)} output names for {m} outputs")

    @property
    def n_terminals(self) -> int:
        return len(self.output_names) // 3

    @property
    def feature_names(self) -> list[str]:
        return feature_names(self.powers, [*self.output_names, *self.input_names])

    @property
    def n_terms(self) -> int:
        """Number of non-zero coefficients of Ξ."""
        return int(np.count_nonzero(self.Xi))

    def features(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Θ(y, u), shape (..., n_features), for y (..., 3 n_t) and u (..., 3)."""
        y, u = _stack(np.asarray(y, dtype=float), np.asarray(u, dtype=float))
        return theta(np.concatenate([y, u], axis=-1), self.powers)

    def predict_ydot(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """ẏ = f_s(y, u): y (..., 3 n_t) in m and rad, u (..., 3) in m/s and rad/s.

        Returns
        -------
        (..., 3 n_t) rates, m/s and rad/s.
        """
        return self.features(y, u) @ self.Xi

    def step(self, y: np.ndarray, u: np.ndarray, dt: float | None = None) -> np.ndarray:
        """One ZOH step y_{k+1} = y_k + Δt f_s(y_k, u_k) (``dt`` defaults to the model's)."""
        return np.asarray(y, dtype=float) + (self.dt if dt is None else dt) * \
            self.predict_ydot(y, u)

    def rollout(self, y0: np.ndarray, u: np.ndarray, dt: float | None = None) -> np.ndarray:
        """Open-loop prediction from y0 (3 n_t,) under the inputs u (K, 3): (K, 3 n_t), row k
        the prediction of y_k (row 0 is y0). Once the polynomial model diverges (non-finite
        values) the remaining rows are NaN."""
        u = np.asarray(u, dtype=float)
        out = np.full((u.shape[0], np.size(y0)), np.nan)
        out[0] = y0
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(u.shape[0] - 1):
                nxt = self.step(out[k], u[k], dt)
                if not np.all(np.isfinite(nxt)):
                    break
                out[k + 1] = nxt
        return out

    # ------------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": MODEL_SCHEMA, "schema_version": MODEL_VERSION,
            "output_names": list(self.output_names), "input_names": list(self.input_names),
            "feature_names": self.feature_names, "held_terminal": self.held_terminal,
            "dt": self.dt, "powers": np.asarray(self.powers).tolist(),
            "Xi": [[float(v) for v in row] for row in np.asarray(self.Xi)],
            "info": self.info,
        }

    def save(self, path: Path) -> None:
        """Write the model as JSON (atomic: a temporary file renamed), keys in
        :meth:`to_dict`'s order."""
        write_json(path, self.to_dict(), indent=1, sort_keys=False)


def _stack(y: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    shape = np.broadcast_shapes(y.shape[:-1], u.shape[:-1])
    return (np.broadcast_to(y, (*shape, y.shape[-1])), np.broadcast_to(u, (*shape, u.shape[-1])))


def model_from_dict(d: dict[str, Any], where: str = "model", *,
                    made_by: str = "dlonid fit-sindy") -> SindyModel:
    """Rebuild a :class:`SindyModel` from :meth:`SindyModel.to_dict`'s output (``made_by``: the
    command named in messages)."""
    if d.get("schema") != MODEL_SCHEMA:
        raise DataError(f"{where}: not a {MODEL_SCHEMA} file (schema: {d.get('schema')!r})")
    version = str(d.get("schema_version"))
    if version.split(".")[0] != MODEL_VERSION.split(".")[0]:
        raise DataError(f"{where}: model schema version {version}, this dlonid reads "
                        f"{MODEL_VERSION.split('.')[0]}.x; re-fit it with `{made_by}`")
    try:
        return SindyModel(Xi=np.asarray(d["Xi"], dtype=float),
                          powers=np.asarray(d["powers"], dtype=np.int64),
                          output_names=tuple(d["output_names"]),
                          input_names=tuple(d["input_names"]),
                          held_terminal=int(d["held_terminal"]), dt=float(d["dt"]),
                          info=dict(d.get("info", {})))
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{where}: malformed SINDy model ({exc}); re-fit it with "
                        f"`{made_by}`") from exc


def load_model(path: Path, *, made_by: str = "dlonid fit-sindy") -> SindyModel:
    """Load a model saved by ``dlonid fit-sindy``: ``WORKDIR/sindy/model.json``, or the
    ``WORKDIR/sindy`` folder itself (``made_by``: the command named in messages)."""
    path = Path(path)
    if path.is_dir():
        path = path / "model.json"
    if not path.is_file():
        raise MissingArtifactError(f"{path}: SINDy model not found; make it with "
                                   f"`{made_by}`")
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not a readable model file ({exc}); re-fit it with "
                        f"`{made_by}`") from exc
    if not isinstance(d, dict):
        raise DataError(f"{path}: not a SINDy model (a JSON object); re-fit it with "
                        f"`{made_by}`")
    return model_from_dict(d, str(path), made_by=made_by)

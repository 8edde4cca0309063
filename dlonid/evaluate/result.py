"""What eval-composite computes on: the prediction windows of a split, one model's errors on
them, and the whole evaluation (Table II, the gamma sweep, the figures' rows); see
:mod:`dlonid.evaluate.composite` for the protocol."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dlonid.config import CompositeConfig


@dataclass(frozen=True)
class Windows:
    """Prediction windows of one split (W windows, N_e fit samples, H steps, d = 3 n_t).

    Attributes
    ----------
    traj : (W,) trajectory indices in the dataset.
    k0 : first predicted-from sample (= N_e).
    fit_y, fit_ydot, fit_u : (W, N_e, d), (W, N_e, d), (W, N_e, 3) samples 0 .. N_e - 1.
    Y : (W, H + 1, d) recorded y_{k0} .. y_{k0+H}.
    U : (W, H, 3) recorded u_{k0} .. u_{k0+H-1}.
    static : (W, n_t) bool, the static (mated, fixed) terminals of each window's trajectory,
        or None (none).
    """

    split: str
    traj: np.ndarray
    k0: int
    fit_y: np.ndarray
    fit_ydot: np.ndarray
    fit_u: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    static: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.traj.size)

    def row_mask(self) -> np.ndarray:
        """(W, d, 1): 0 on the rows of each window's static terminals, 1 elsewhere; multiplying
        an input matrix by it zeroes the static (mated) rows, as the models do for ``mated``."""
        d = self.Y.shape[-1]
        if self.static is None:
            return np.ones((self.n, d, 1))
        return np.repeat(~np.asarray(self.static, bool), 3, axis=1).astype(float)[..., None]


@dataclass(frozen=True)
class ModelErrors:
    """One model's errors on a set of windows; trans/rot are (W, H + 1, n_free)."""

    name: str
    trans: np.ndarray
    rot: np.ndarray
    reduce: str = "max"
    info: dict[str, Any] = field(default_factory=dict)

    def per_step(self) -> tuple[np.ndarray, np.ndarray]:
        """Free terminals combined per step: (W, H + 1) each."""
        red = np.max if self.reduce == "max" else np.mean
        return red(self.trans, axis=-1), red(self.rot, axis=-1)

    def per_window(self) -> tuple[np.ndarray, np.ndarray]:
        """Maximum over the horizon: (W,) translational m, rotational rad; inf where the
        prediction diverged (non-finite values, e.g. a polynomial model blowing up)."""
        tr, ro = self.per_step()
        bad = ~(np.isfinite(tr).all(axis=1) & np.isfinite(ro).all(axis=1))
        tr = np.where(bad, np.inf, np.where(np.isfinite(tr), tr, 0).max(axis=1))
        ro = np.where(bad, np.inf, np.where(np.isfinite(ro), ro, 0).max(axis=1))
        return tr, ro

    def summary(self) -> dict[str, Any]:
        """Mean and std over windows of the max errors. Diverged windows are left out of the
        statistics and counted in ``n_diverged`` (present only when there are any)."""
        tr, ro = self.per_window()
        ok = np.isfinite(tr) & np.isfinite(ro)
        out: dict[str, Any] = {}
        if not ok.all():
            out["n_diverged"] = int((~ok).sum())
        tr, ro = tr[ok], ro[ok]
        nan = float("nan")
        out.update(trans_mean_m=float(tr.mean()) if tr.size else nan,
                   trans_std_m=float(tr.std()) if tr.size else nan,
                   rot_mean_rad=float(ro.mean()) if ro.size else nan,
                   rot_std_rad=float(ro.std()) if ro.size else nan)
        return {**out, **self.info}


@dataclass(frozen=True)
class CompositeEvaluation:
    """Result of :func:`evaluate_composite`.

    Attributes
    ----------
    models : name -> errors on the test windows (rigid, least_squares, composite, the
        composite with the other alpha schedule, composite_residual, sindy when given, and
        persistence, the free terminals at rest).
    gamma, gamma_residual : the chosen gammas (convex and residual forms).
    sweep : rows of the gamma sweep (both splits, both forms, plus rigid/LS references).
    windows : the test windows.
    """

    models: dict[str, ModelErrors]
    gamma: float
    gamma_residual: float
    N_e: int
    H: int
    dt: float
    cfg: CompositeConfig
    sweep: list[dict[str, Any]]
    windows: Windows
    free: list[int]
    notes: list[str] = field(default_factory=list)

    def metrics(self) -> dict[str, Any]:
        """docs/formats.md#composite keys (``rigid``, ``least_squares``, ``composite``,
        ``sindy``, ``persistence`` with trans/rot mean/std; ``gamma``, ``n_e``,
        ``horizon_steps``, ``n_windows``) and more."""
        m: dict[str, Any] = {name: e.summary() for name, e in self.models.items()}
        c = self.cfg
        m.update(gamma=self.gamma, gamma_residual=self.gamma_residual, gamma_rule=c.gamma_rule,
                 alpha=self.gamma ** self.N_e, n_e=self.N_e, horizon_steps=self.H,
                 horizon_s=self.H * self.dt, n_windows=self.windows.n, split="test",
                 alpha_schedule=c.alpha_schedule, terminal_reduce=c.terminal_reduce,
                 free_terminals=self.free, ls={"rcond": c.ls_rcond, "lam": c.ls_lam,
                                               "solution": "ridge" if c.ls_lam > 0
                                               else "minimum-norm"},
                 composite_beats_both=self.composite_beats_both(), notes=self.notes)
        return m

    def composite_beats_both(self) -> bool:
        s = {k: self.models[k].summary() for k in ("rigid", "least_squares", "composite")}
        return all(s["composite"][q] < min(s["rigid"][q], s["least_squares"][q])
                   for q in ("trans_mean_m", "rot_mean_rad"))

    def window_rows(self) -> list[dict[str, Any]]:
        """One row per (model, test window): max errors, per-terminal maxima, the input."""
        rows = []
        for name, e in self.models.items():
            tr, ro = e.per_window()
            tr_t, ro_t = e.trans.max(axis=1), e.rot.max(axis=1)
            for i, traj in enumerate(self.windows.traj):
                u = self.windows.U[i, 0]
                row: dict[str, Any] = {"model": name, "trajectory": int(traj),
                                       "k0": self.windows.k0, "trans_max_m": tr[i],
                                       "rot_max_rad": ro[i]}
                for j, t in enumerate(self.free):
                    row[f"trans_max_m_t{t}"] = tr_t[i, j]
                    row[f"rot_max_rad_t{t}"] = ro_t[i, j]
                row.update(vx=u[0], vy=u[1], wz=u[2])
                rows.append(row)
        return rows

    def time_rows(self) -> list[dict[str, Any]]:
        """Error against prediction time: mean/std over test windows per model and step."""
        rows = []
        for name, e in self.models.items():
            tr, ro = e.per_step()
            ok = np.isfinite(tr).all(axis=1) & np.isfinite(ro).all(axis=1)  # as in summary()
            tr, ro = tr[ok], ro[ok]
            for k in range(tr.shape[1]):
                rows.append({"model": name, "step": k, "t_s": k * self.dt,
                             "trans_mean_m": tr[:, k].mean(), "trans_std_m": tr[:, k].std(),
                             "rot_mean_rad": ro[:, k].mean(), "rot_std_rad": ro[:, k].std(),
                             "n_windows": int(ok.sum())})
        return rows


__all__ = ["CompositeEvaluation", "ModelErrors", "Windows"]

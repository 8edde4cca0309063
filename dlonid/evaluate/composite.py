"""`eval-composite`: open-loop prediction of the output-dynamics models (paper SIV-B, Table II).

Protocol (docs/methods.md#eval-composite). For each trajectory of a split, the window starts at
sample k0 = N_e: the
least-squares part is fitted on samples 0 .. N_e - 1 (the last N_e samples before k0, fed one by
one to the same online model the MPC uses, so alpha = gamma^N_e at k0), and every model predicts
y_{k0+1} .. y_{k0+H} open loop from the recorded y_{k0} with the recorded u (zero-order-hold
Euler, H = horizon_s * F_c); the persistence baseline predicts the free terminals at rest at
y_{k0} (docs/methods.md#persistence). Errors per free terminal and step: translational = Euclidean
position error, m; rotational = |wrap(theta_hat - theta)|, rad. Per step the free terminals are
combined by ``terminal_reduce`` (max: the worst terminal, default; or mean); a window's error is
the maximum over the horizon; the table gives mean and std (numpy's, ddof = 0) over windows.

alpha over the window: ``alpha_schedule = "fixed"`` (default) keeps alpha = gamma^N_e for the
whole prediction, as the MPC holds alpha over its horizon (alpha is discounted once per control
step, when a new sample arrives; an open-loop prediction receives none). ``"decay"`` continues
alpha_{k+1} = gamma alpha_k along the horizon; the other schedule is always reported as well.

gamma is never chosen on the test split: ``gamma_rule = "validation"`` runs the sweep on the
validation split and takes the grid value minimising score = trans/trans_rigid + rot/rot_rigid
(the composite's mean max errors relative to the rigid body's on the same windows: both terms
dimensionless, equal weight); ``"fixed"`` uses ``gamma`` from the config.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from dlonid.config import CompositeConfig
from dlonid.dataset import Dataset
from dlonid.errors import DataError
from dlonid.evaluate.result import CompositeEvaluation, ModelErrors, Windows
from dlonid.models import (
    B_rb,
    LeastSquaresModel,
    PersistenceModel,
    PredictYdotModel,
    RigidBodyModel,
    composite_B,
    free_terminals,
)
from dlonid.se2 import wrap_angle

YdotFn = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


def window_sizes(cfg: CompositeConfig, sample_rate_hz: float) -> tuple[int, int]:
    """(N_e, H) in samples from the config's seconds."""
    N_e = max(1, round(cfg.n_e_s * sample_rate_hz))
    H = max(1, round(cfg.horizon_s * sample_rate_hz))
    return N_e, H


def make_windows(ds: Dataset, split: str, N_e: int, H: int) -> Windows:
    """The windows of one split: fit on samples [0, N_e), predict (N_e, N_e + H].

    Raises
    ------
    DataError : trajectories too short for N_e + H + 1 samples, or an empty split.
    """
    need = N_e + H + 1
    if ds.n_steps < need:
        raise DataError(
            f"trajectories have {ds.n_steps} samples but eval-composite needs N_e + H + 1 = "
            f"{N_e} + {H} + 1 = {need} ({ds.n_steps / ds.sample_rate_hz:.2f} s at "
            f"{ds.sample_rate_hz:g} Hz); lower composite.horizon_s or composite.n_e_s, or "
            "collect longer trajectories")
    idx = ds.indices(split)
    if idx.size == 0:
        raise DataError(f"the dataset's {split} split is empty; eval-composite needs windows "
                        "there (for the validation rule, set composite.gamma_rule: fixed)")
    return Windows(split=split, traj=idx, k0=N_e, fit_y=ds.y[idx, :N_e],
                   fit_ydot=ds.ydot[idx, :N_e], fit_u=ds.u[idx, :N_e],
                   Y=ds.y[idx, N_e:N_e + H + 1], U=ds.u[idx, N_e:N_e + H],
                   static=None if ds.static is None else ds.static[idx])


def scored_terminals(ds: Dataset) -> list[int]:
    """The terminals whose errors Table II reports: neither held nor static in every
    trajectory. A terminal static in only some trajectories is scored in all windows; where
    it is static every model predicts it at rest (its rows are zero), so its error there is
    its measured drift, the same for every model."""
    always = () if ds.static is None else np.flatnonzero(ds.static.all(axis=0))
    return free_terminals(ds.n_terminals, ds.held_terminal, always)


def fit_ls(win: Windows, n_terminals: int, held: int, cfg: CompositeConfig, *,
           residual: bool = False) -> np.ndarray:
    """B_ls of every window, (W, d, 3), through the online model (sample by sample).

    ``residual`` fits ydot - B_rb(y) u instead of ydot (the residual composite). A window's
    static terminals are the model's ``mated`` ones (zero rows)."""
    out = []
    mask = win.row_mask()
    for i in range(win.n):
        ydot = win.fit_ydot[i]
        mated = () if win.static is None else np.flatnonzero(win.static[i])
        if residual:
            ydot = ydot - np.einsum("kij,kj->ki", B_rb(win.fit_y[i], held, mated), win.fit_u[i])
        ls = LeastSquaresModel(n_terminals, held, mated, N_e=win.fit_u.shape[1],
                               rcond=cfg.ls_rcond, lam=cfg.ls_lam, known_rows=not residual)
        for yd, u, y in zip(ydot, win.fit_u[i], win.fit_y[i], strict=True):
            ls.update(yd, u, y)
        B = ls.B_ls_ * mask[i]
        if residual:  # the held rows of the residual are zero by physics (rho_dot_h = u)
            B[3 * held:3 * held + 3] = 0.0
        out.append(B)
    return np.stack(out)


def rollout(ydot_fn: YdotFn, y0: np.ndarray, U: np.ndarray, dt: float) -> np.ndarray:
    """Open-loop Euler prediction y_{k+1} = y_k + dt f_k(y_k, u_k).

    Parameters
    ----------
    ydot_fn : f(k, y (W, d), u (W, 3)) -> (W, d).
    y0 : (W, d) start outputs.
    U : (W, H, 3) inputs.
    dt : step, s.

    Returns
    -------
    (W, H + 1, d) predictions, the first being y0.
    """
    y = np.asarray(y0, float)
    out = [y]
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging model is reported as such
        for k in range(U.shape[1]):
            y = y + dt * ydot_fn(k, y, U[:, k])
            out.append(y)
    return np.stack(out, axis=1)


def composite_fn(B_ls: np.ndarray, held: int, alpha: np.ndarray | float,
                 form: str = "convex", mask: np.ndarray | float = 1.0) -> YdotFn:
    """f_k(y, u) = B_hat_k(y) u with alpha given per step (array (H,)) or fixed (scalar);
    ``mask`` (W, d, 1) zeroes the static terminals' rows of B_rb (:meth:`Windows.row_mask`)."""
    alphas = np.asarray(alpha, float)

    def f(k: int, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        a = alphas if alphas.ndim == 0 else alphas[k]
        B = composite_B(B_rb(y, held) * mask, B_ls, a, form)  # type: ignore[arg-type]
        return np.einsum("wij,wj->wi", B, u)

    return f


def pose_errors(P: np.ndarray, Y: np.ndarray, free: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Per free terminal and step: translational (m) and wrapped rotational (rad) errors,
    each (W, H + 1, n_free)."""
    with np.errstate(invalid="ignore", over="ignore"):  # diverged predictions stay non-finite
        trans = np.stack([np.hypot(P[..., 3 * t] - Y[..., 3 * t],
                                   P[..., 3 * t + 1] - Y[..., 3 * t + 1]) for t in free], axis=-1)
        rot = np.stack([np.abs(wrap_angle(P[..., 3 * t + 2] - Y[..., 3 * t + 2])) for t in free],
                       axis=-1)
    return trans, rot


def _errors(name: str, P: np.ndarray, win: Windows, free: list[int], reduce: str,
            **info: Any) -> ModelErrors:
    trans, rot = pose_errors(P, win.Y, free)
    return ModelErrors(name, trans, rot, reduce, info)


def _alpha(gamma: float, N_e: int, H: int, schedule: str) -> np.ndarray | float:
    if schedule == "fixed":
        return gamma ** N_e
    return gamma ** (N_e + np.arange(H))


def _score(err: ModelErrors, rigid: ModelErrors) -> float:
    s, r = err.summary(), rigid.summary()
    return (s["trans_mean_m"] / max(r["trans_mean_m"], 1e-12)
            + s["rot_mean_rad"] / max(r["rot_mean_rad"], 1e-12))


def _predict_all(win: Windows, ds: Dataset, cfg: CompositeConfig, gammas: list[float],
                 N_e: int, H: int, sindy: PredictYdotModel | None
                 ) -> tuple[dict[str, ModelErrors], dict[tuple[str, float], ModelErrors]]:
    """Errors of the fixed models and of the composite at every gamma in ``gammas``."""
    nt, held, dt, red = ds.n_terminals, ds.held_terminal, ds.dt, cfg.terminal_reduce
    free = scored_terminals(ds)
    y0 = win.Y[:, 0]
    B_ls = fit_ls(win, nt, held, cfg)
    B_res = fit_ls(win, nt, held, cfg, residual=True)
    rigid = RigidBodyModel(nt, held)
    m = win.row_mask()[..., 0]  # (W, d): the static terminals' rows are zero in every model
    fixed = {
        "rigid": _errors("rigid", rollout(lambda k, y, u: rigid.predict_ydot(y, u) * m, y0,
                                          win.U, dt), win, free, red),
        "least_squares": _errors("least_squares", rollout(
            lambda k, y, u: np.einsum("wij,wj->wi", B_ls, u), y0, win.U, dt), win, free, red),
    }
    if sindy is not None:
        P = rollout(lambda k, y, u: sindy.predict_ydot(y, u) * m, y0, win.U, dt)
        fixed["sindy"] = _errors("sindy", P, win, free, red)
    still = PersistenceModel(nt, held)  # the free terminals stay at y_{k0}: doing nothing
    fixed["persistence"] = _errors("persistence", rollout(
        lambda k, y, u: still.predict_ydot(y, u), y0, win.U, dt), win, free, red)
    swept = {}
    for g in gammas:
        for form, B in (("convex", B_ls), ("residual", B_res)):
            a = _alpha(g, N_e, H, cfg.alpha_schedule)
            P = rollout(composite_fn(B, held, a, form, win.row_mask()), y0, win.U, dt)
            swept[form, g] = _errors(f"{form}@{g}", P, win, free, red, gamma=g,
                                     alpha=g ** N_e)
    return fixed, swept


def _add_sweep(sweep: list[dict[str, Any]], split: str, fixed: dict[str, ModelErrors],
               swept: dict[tuple[str, float], ModelErrors]) -> dict[str, dict[float, float]]:
    """Append the sweep's rows of one split to ``sweep`` (the rigid and least-squares
    references, then the composite at every gamma of both forms); the composites' scores by
    form and gamma."""
    scores: dict[str, dict[float, float]] = {"convex": {}, "residual": {}}
    for name in ("rigid", "least_squares"):
        sweep.append({"split": split, "model": name, "gamma": "", "alpha": "",
                      **fixed[name].summary(), "score": _score(fixed[name], fixed["rigid"])})
    for (form, g), e in swept.items():
        s = _score(e, fixed["rigid"])
        scores[form][g] = s
        row = {"split": split, "model": "composite" if form == "convex"
               else "composite_residual", **e.summary(), "score": s}
        sweep.append(row)
    return scores


def evaluate_composite(ds: Dataset, cfg: CompositeConfig, sindy: Any | None = None,
                       progress: Callable[[int, int], None] | None = None
                       ) -> CompositeEvaluation:
    """Table II on the test split of ``ds``, the gamma sweep and the figure data.

    Parameters
    ----------
    ds : any schema-v1 dataset (any number of terminals >= 2, any held terminal).
    cfg : the study's ``composite`` section.
    sindy : optional fitted model with ``predict_ydot(y (n, 3 n_t), u (n, 3))``.
    progress : optional ``update(done, total)``.

    Raises
    ------
    DataError : trajectories too short for the window, an empty split, or fewer than 2
        terminals.
    """
    nt, held = ds.n_terminals, ds.held_terminal
    free = scored_terminals(ds)
    if not free:
        raise DataError("the dataset has no free terminal (every terminal is held or static): "
                        "nothing to predict")
    N_e, H = window_sizes(cfg, ds.sample_rate_hz)
    grid = sorted(set(cfg.gamma_grid) | ({cfg.gamma} if cfg.gamma_rule == "fixed" else set()))
    adapter = None if sindy is None else PredictYdotModel(sindy, nt, held)
    done, total = 0, 2 if cfg.gamma_rule == "validation" else 1
    notes: list[str] = []
    sweep: list[dict[str, Any]] = []

    if cfg.gamma_rule == "validation":
        vwin = make_windows(ds, "validation", N_e, H)
        vfixed, vswept = _predict_all(vwin, ds, cfg, grid, N_e, H, None)
        vscores = _add_sweep(sweep, "validation", vfixed, vswept)
        # ties (within 1e-12) go to the larger gamma: closer to the rigid body, the safe prior
        gamma = min(grid, key=lambda g: (round(vscores["convex"][g], 12), -g))
        gamma_res = min(grid, key=lambda g: (round(vscores["residual"][g], 12), -g))
        notes.append(f"gamma chosen on {vwin.n} validation windows from the grid {grid}")
        done += 1
        if progress:
            progress(done, total)
    else:
        gamma = gamma_res = cfg.gamma
        notes.append("gamma fixed by the config")

    twin = make_windows(ds, "test", N_e, H)
    tfixed, tswept = _predict_all(twin, ds, cfg, grid, N_e, H, adapter)
    _add_sweep(sweep, "test", tfixed, tswept)
    for row in sweep:
        row["chosen"] = row.get("gamma") == (gamma if row["model"] == "composite"
                                             else gamma_res if row["model"] ==
                                             "composite_residual" else None)
    models = dict(tfixed)
    sindy_err = models.pop("sindy", None)
    persistence = models.pop("persistence")  # listed last: the rows above it were there first
    models["composite"] = _renamed(tswept["convex", gamma], "composite")
    other = "decay" if cfg.alpha_schedule == "fixed" else "fixed"
    P = rollout(composite_fn(fit_ls(twin, nt, held, cfg), held, _alpha(gamma, N_e, H, other),
                             mask=twin.row_mask()), twin.Y[:, 0], twin.U, ds.dt)
    models[f"composite_{other}"] = _errors(f"composite_{other}", P, twin, free,
                                           cfg.terminal_reduce, gamma=gamma,
                                           alpha_schedule=other)
    models["composite_residual"] = _renamed(tswept["residual", gamma_res], "composite_residual")
    if sindy_err is not None:
        models["sindy"] = sindy_err
    models["persistence"] = persistence
    if progress:
        progress(total, total)
    return CompositeEvaluation(models=models, gamma=gamma, gamma_residual=gamma_res, N_e=N_e,
                               H=H, dt=ds.dt, cfg=cfg, sweep=sweep, windows=twin, free=free,
                               notes=notes)


def _renamed(e: ModelErrors, name: str) -> ModelErrors:
    return ModelErrors(name, e.trans, e.rot, e.reduce, e.info)

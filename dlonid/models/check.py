"""The model checker: does a model satisfy the :class:`~dlonid.models.base.OutputModel`
interface the install loop and the TM-MPC rely on? (Like Gymnasium's environment checker:
every registered model must pass it; tests/test_registry.py runs it on all of them.)

:func:`check_model` feeds a model random outputs, inputs and samples and checks

- shapes: B(y) is (3 n_t, 3), batched (..., 3 n_t, 3) equal to the unbatched values;
- the physics every model keeps: the held terminal's block is the identity, a mated terminal's
  rows are zero;
- predict_ydot = B(y) u and step = y + dt * predict_ydot;
- ``update(ydot, u, y)`` and ``reset(held, mated)`` return the model, and after a reset the model
  is the one a fresh build gives for those roles (no online data survive);
- ``param_vector()`` has ``n_params`` finite entries, and ``B_casadi(y, p)`` (a function of the
  symbols y and p only) equals B(y) at random y, with p symbolic and with p = None.

A failure raises :class:`ModelCheckError` naming the check.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dlonid.models.base import OutputModel, known_mask


class ModelCheckError(ValueError):
    """A model that does not satisfy the interface."""


def _close(a: np.ndarray, b: np.ndarray, what: str, atol: float = 1e-10) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=atol):
        err = np.max(np.abs(a - b)) if a.shape == b.shape else f"shapes {a.shape}, {b.shape}"
        raise ModelCheckError(f"{what}: mismatch ({err})")


def _feed(model: OutputModel, rng: np.random.Generator, n: int) -> None:
    d = 3 * model.n_terminals
    for _ in range(n):
        y, u = rng.normal(0, 0.3, d), rng.uniform(-0.05, 0.05, 3)
        ydot = model.predict_ydot(y, u) + rng.normal(0, 0.01, d)
        if model.update(ydot, u, y) is not model:
            raise ModelCheckError("update(ydot, u, y) must return the model")


def _check_numpy(model: OutputModel, rng: np.random.Generator) -> None:
    nt, d = model.n_terminals, 3 * model.n_terminals
    Y, U = rng.normal(0, 0.3, (4, d)), rng.uniform(-0.05, 0.05, (4, 3))
    B = model.B(Y)
    if B.shape != (4, d, 3):
        raise ModelCheckError(f"B of y (4, {d}) has shape {B.shape}, expected (4, {d}, 3)")
    for i in range(4):
        _close(model.B(Y[i]), B[i], "B(y) batched vs one y")
    held = slice(3 * model.held, 3 * model.held + 3)
    _close(B[:, held], np.broadcast_to(np.eye(3), (4, 3, 3)), "held terminal's block of B")
    mated = known_mask(nt, model.held, model.mated) & ~known_mask(nt, model.held)
    _close(B[:, mated], np.zeros_like(B[:, mated]), "mated terminals' rows of B")
    yd = model.predict_ydot(Y, U)
    _close(yd, np.einsum("wij,wj->wi", B, U), "predict_ydot vs B(y) u")
    _close(model.step(Y, U, 0.1), Y + 0.1 * yd, "step vs y + dt ydot")


def _check_casadi(model: OutputModel, rng: np.random.Generator) -> None:
    import casadi as ca

    d = 3 * model.n_terminals
    p = np.asarray(model.param_vector(), float)
    if p.shape != (model.n_params,) or not np.all(np.isfinite(p)):
        raise ModelCheckError(f"param_vector() has shape {p.shape} (n_params = "
                              f"{model.n_params}) or non-finite entries")
    ys, ps = ca.SX.sym("y", d), ca.SX.sym("p", model.n_params)
    try:
        f = ca.Function("B", [ys, ps], [model.B_casadi(ys, ps)])
        f0 = ca.Function("B0", [ys], [model.B_casadi(ys)])
    except RuntimeError as exc:  # a free symbol: B depends on more than (y, p)
        raise ModelCheckError(f"B_casadi(y, p) is not a function of y and p: {exc}") from exc
    for _ in range(5):
        y = rng.normal(0, 0.3, d)
        _close(np.array(f(y, p)), model.B(y), "B_casadi(y, param_vector()) vs B(y)")
        _close(np.array(f0(y)), model.B(y), "B_casadi(y) (current p) vs B(y)")


def check_model(build: Callable[[], OutputModel], seed: int = 0) -> None:
    """Check the models ``build()`` returns (fresh ones; each of at least 3 terminals).

    Raises
    ------
    ModelCheckError : the first check that fails.
    """
    rng = np.random.default_rng(seed)
    model = build()
    if model.n_terminals < 3:
        raise ModelCheckError("check_model needs a model of at least 3 terminals")
    for roles in ((model.held, ()), ((model.held + 1) % model.n_terminals, (model.held,))):
        if model.reset(*roles) is not model:
            raise ModelCheckError("reset(held, mated) must return the model")
        _check_numpy(model, rng)
        _check_casadi(model, rng)
        _feed(model, rng, 12)  # online data (a no-op for a model that does not learn)
        _check_numpy(model, rng)
        _check_casadi(model, rng)
        model.reset(*roles)
        fresh = build().reset(*roles)
        y = rng.normal(0, 0.3, 3 * model.n_terminals)
        _close(model.B(y), fresh.B(y), "B after reset vs a fresh model (online data kept)")
        _close(model.param_vector(), fresh.param_vector(), "param_vector after reset")

"""Solver backends of the TM-MPC: a small registry from a name (``MpcConfig.backend``) to
the construction of a CasADi solver from a :class:`~dlonid.control.formulation.Formulation`
(docs/architecture.md#mpc-backends).

- ``rti``: ``sqpmethod`` with a Gauss-Newton Hessian (2 J'J of the least-squares residuals,
  given as ``hess_lag``) and ``qpsol`` (piqp by default), one SQP iteration per call: the
  real-time iteration (the caller repeats it ``rti_cold_iters`` times from a cold start).
- ``rti_hpipm``: the same Gauss-Newton step, its QP solved by HPIPM (a Riccati-based
  interior point over the stage structure, as in acados) and without sqpmethod around it
  (:class:`~dlonid.control.casadi_backends.GaussNewtonStep`); the formulation puts the last
  slack into the last state, the stage layout HPIPM accepts. Same QP, so the same plans as
  ``rti`` up to QP tolerances.
- ``fatrop``: the same NLP solved to convergence by fatrop with the stage structure given
  explicitly (N, nx, nu, ng), ``mu_init`` 1e-4; the reference.
- ``ipopt``: the same NLP with IPOPT (exact Hessian): the do-mpc-style baseline of the
  benchmark.

The shipped backends live in :mod:`dlonid.control.casadi_backends`. Adding a backend is one
module and one line: the module defines ``build(form, cfg, qp_options, nlp_options)`` returning
a callable like an nlpsol (``x0, p, lbx, ubx, lbg, ubg`` -> ``x, g``, with ``stats()``) and calls
:func:`register_backend` once; its path goes into :data:`BACKEND_MODULES`. ``MpcConfig.backend``
is validated against :func:`names`, so the config and the CLI's ``--set`` accept it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from dlonid.registry import Registry

if TYPE_CHECKING:  # annotations only: the config validates names here, importing no solver
    from dlonid.config import MpcConfig
    from dlonid.control.formulation import Formulation

#: The modules that register the shipped backends, in listing order.
BACKEND_MODULES: tuple[str, ...] = ("dlonid.control.casadi_backends",)


@dataclass(frozen=True)
class Backend:
    """A solver construction.

    Attributes
    ----------
    name : the ``MpcConfig.backend`` value.
    build : ``build(form, cfg, qp_options, nlp_options)`` -> an nlpsol, or a callable like
        one (:class:`~dlonid.control.casadi_backends.GaussNewtonStep`).
    real_time : one iteration per call (the caller loops; success is judged by the status
        and the closed shooting gaps, as sqpmethod does not report its QP's status), instead
        of a converged solve judged by the solver's ``success``.
    terminal_slack_state : the formulation's stage layout with the last slack in the last
        state (:func:`~dlonid.control.formulation.formulate`), as HPIPM needs.
    """

    name: str
    build: Callable[[Formulation, MpcConfig, dict, dict], Any]
    real_time: bool = False
    terminal_slack_state: bool = False


_REGISTRY: Registry[Backend] = Registry("MPC backend", BACKEND_MODULES)


def register_backend(backend: Backend) -> Backend:
    """Add ``backend`` (its module calls this once, at import); returns it."""
    return _REGISTRY.register(backend)


def backends() -> dict[str, Backend]:
    """Every registered backend by name, in :data:`BACKEND_MODULES` order."""
    return _REGISTRY.loaded()


def names() -> tuple[str, ...]:
    """The registered backend names."""
    return tuple(backends())


def get_backend(name: str) -> Backend:
    """The backend ``name``; ConfigError listing the registered ones otherwise."""
    return _REGISTRY.get(name)


__all__ = ["BACKEND_MODULES", "Backend", "backends", "get_backend", "names",
           "register_backend"]

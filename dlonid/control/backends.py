"""Solver backends of the TM-MPC: a small registry from a name (``MpcConfig.backend``) to
the construction of a CasADi solver from a :class:`~dlonid.control.formulation.Formulation`
(docs/architecture.md#mpc-backends).

- ``rti``: ``sqpmethod`` with a Gauss-Newton Hessian (2 J'J of the least-squares residuals,
  given as ``hess_lag``) and ``qpsol`` (piqp by default), one SQP iteration per call: the
  real-time iteration (the caller repeats it ``rti_cold_iters`` times from a cold start).
- ``fatrop``: the same NLP solved to convergence by fatrop with the stage structure given
  explicitly (N, nx, nu, ng), ``mu_init`` 1e-4; the reference.
- ``ipopt``: the same NLP with IPOPT (exact Hessian): the do-mpc-style baseline of the
  benchmark.

Adding a backend: a function ``build(form, cfg, qp_options, nlp_options) -> casadi.Function``
and one :func:`register_backend` line.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from dlonid.config import MpcConfig
from dlonid.control.formulation import Formulation
from dlonid.errors import ConfigError

_COMMON = {"print_time": False, "error_on_fail": False}


@dataclass(frozen=True)
class Backend:
    """A solver construction.

    Attributes
    ----------
    name : the ``MpcConfig.backend`` value.
    build : ``build(form, cfg, qp_options, nlp_options) -> casadi.Function`` (an nlpsol).
    real_time : one iteration per call (the caller loops; success is judged by the status
        and the closed shooting gaps, as sqpmethod does not report its QP's status), instead
        of a converged solve judged by the solver's ``success``.
    """

    name: str
    build: Callable[[Formulation, MpcConfig, dict, dict], Any]
    real_time: bool = False


BACKENDS: dict[str, Backend] = {}


def register_backend(backend: Backend) -> Backend:
    BACKENDS[backend.name] = backend
    return backend


def get_backend(name: str) -> Backend:
    """The backend ``name``; ConfigError listing the registered ones otherwise."""
    if name not in BACKENDS:
        raise ConfigError(f"unknown MPC backend {name!r}; registered: {', '.join(BACKENDS)}")
    return BACKENDS[name]


def _nlp(form: Formulation) -> dict[str, Any]:
    return {"x": form.w, "p": form.P, "f": form.f, "g": form.g}


def _rti(form: Formulation, cfg: MpcConfig, qp_options: dict, nlp_options: dict) -> Any:
    import casadi as ca

    J = ca.jacobian(form.res, form.w)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", form.g.numel())
    H = 2 * ca.mtimes(J.T, J)  # Gauss-Newton: no constraint curvature
    hess = ca.Function("nlp_hess_l", [form.w, form.P, lam_f, lam_g], [lam_f * H])
    opts = {**_COMMON, "qpsol": cfg.qpsol, "hess_lag": hess, "max_iter": 1,
            "max_iter_ls": 0, "print_header": False, "print_iteration": False,
            "print_status": False, "calc_lam_p": False,
            "qpsol_options": {"error_on_fail": False, **qp_options}, **nlp_options}
    return ca.nlpsol("tm_mpc_rti", "sqpmethod", _nlp(form), opts)


def _fatrop(form: Formulation, cfg: MpcConfig, qp_options: dict, nlp_options: dict) -> Any:
    import casadi as ca

    nlp_options = dict(nlp_options)
    fopts = {"mu_init": cfg.mu_init, "tol": cfg.tol, "max_iter": cfg.max_iter,
             "print_level": 0}
    fopts.update(nlp_options.pop("fatrop", {}))
    opts = {**_COMMON, "structure_detection": "manual", **form.structure, "expand": True,
            "fatrop": fopts, **nlp_options}
    return ca.nlpsol("tm_mpc_fatrop", "fatrop", _nlp(form), opts)


def _ipopt(form: Formulation, cfg: MpcConfig, qp_options: dict, nlp_options: dict) -> Any:
    import casadi as ca

    nlp_options = dict(nlp_options)
    iopts = {"print_level": 0, "tol": cfg.tol, "max_iter": cfg.max_iter, "sb": "yes"}
    iopts.update(nlp_options.pop("ipopt", {}))
    opts = {**_COMMON, "ipopt": iopts, **nlp_options}
    return ca.nlpsol("tm_mpc_ipopt", "ipopt", _nlp(form), opts)


register_backend(Backend("rti", _rti, real_time=True))
register_backend(Backend("fatrop", _fatrop))
register_backend(Backend("ipopt", _ipopt))

"""The shipped TM-MPC backends (registered in :mod:`dlonid.control.backends`): ``rti``,
``rti_hpipm``, ``fatrop`` and ``ipopt``, each the construction of a CasADi solver from a
:class:`~dlonid.control.formulation.Formulation` (what each one is: the registry module's
docstring and docs/architecture.md#mpc-backends)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dlonid.config import MpcConfig
from dlonid.control.backends import Backend, register_backend
from dlonid.control.formulation import Formulation

_COMMON = {"print_time": False, "error_on_fail": False}


def _nlp(form: Formulation) -> dict[str, Any]:
    return {"x": form.w, "p": form.P, "f": form.f, "g": form.g}


def _sqp_rti(form: Formulation, qpsol: str, qp_options: dict, nlp_options: dict,
             name: str) -> Any:
    """sqpmethod, one full Gauss-Newton step per call, with the QP solver ``qpsol``."""
    import casadi as ca

    J = ca.jacobian(form.res, form.w)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", form.g.numel())
    H = 2 * ca.mtimes(J.T, J)  # Gauss-Newton: no constraint curvature
    hess = ca.Function("nlp_hess_l", [form.w, form.P, lam_f, lam_g], [lam_f * H])
    opts = {**_COMMON, "qpsol": qpsol, "hess_lag": hess, "max_iter": 1,
            "max_iter_ls": 0, "print_header": False, "print_iteration": False,
            "print_status": False, "calc_lam_p": False,
            "qpsol_options": {"error_on_fail": False, **qp_options}, **nlp_options}
    return ca.nlpsol(name, "sqpmethod", _nlp(form), opts)


def _rti(form: Formulation, cfg: MpcConfig, qp_options: dict, nlp_options: dict) -> Any:
    return _sqp_rti(form, cfg.qpsol, qp_options, nlp_options, "tm_mpc_rti")


@dataclass
class GaussNewtonStep:
    """One full Gauss-Newton SQP step as three calls: the linearisation at the guess, the
    QP of the step, and the constraints at the new point (for the caller's gap check).

    What sqpmethod with ``max_iter`` 1 computes, without its second evaluation of the
    Jacobian at the new point (it checks convergence there) and with the QP solver's status
    kept. Called like an nlpsol (``x0, p, lbx, ubx, lbg, ubg`` -> ``x, g``), with
    :meth:`stats` (``return_status``, ``success``, ``iter_count`` of this one step,
    ``qp_iter_count``).

    Attributes
    ----------
    lin : ``(w, p) -> (H, grad f, jac g, g)``, H = 2 J'J of the residuals.
    qp : the conic of the step dw: min 1/2 dw'H dw + grad'dw s.t. the linearised rows and
        the bounds shifted by the guess.
    g_fun : ``(w, p) -> g``.
    """

    lin: Any
    qp: Any
    g_fun: Any
    _stats: dict = field(default_factory=dict, repr=False)

    def __call__(self, x0: Any, p: Any, lbx: Any, ubx: Any, lbg: Any, ubg: Any) -> dict:
        import casadi as ca

        w0 = ca.DM(x0)
        H, grad, A, g0 = self.lin(w0, p)
        sol = self.qp(h=H, g=grad, a=A, lba=lbg - g0, uba=ubg - g0, lbx=lbx - w0,
                      ubx=ubx - w0)
        st = self.qp.stats()
        ok = bool(st.get("success"))
        self._stats = {"return_status": "Solve_Succeeded" if ok else
                       f"QP failed ({st.get('return_status', '')})", "success": ok,
                       "iter_count": 1, "qp_iter_count": int(st.get("iter_count", 0) or 0)}
        w = w0 + sol["x"]
        return {"x": w, "g": self.g_fun(w, p)}

    def stats(self) -> dict:
        return dict(self._stats)


def _gauss_newton(form: Formulation) -> tuple[Any, Any]:
    """(w, p) -> (H, grad f, jac g, g) and (w, p) -> g, as SX functions."""
    import casadi as ca

    J = ca.jacobian(form.res, form.w)
    H = 2 * ca.mtimes(J.T, J)  # Gauss-Newton: no constraint curvature
    lin = ca.Function("tm_mpc_lin", [form.w, form.P],
                      [H, ca.gradient(form.f, form.w), ca.jacobian(form.g, form.w), form.g])
    return lin, ca.Function("tm_mpc_g", [form.w, form.P], [form.g])


def _rti_hpipm(form: Formulation, cfg: MpcConfig, qp_options: dict, nlp_options: dict
               ) -> Any:
    import casadi as ca

    lin, g_fun = _gauss_newton(form)
    qp_options = dict(qp_options)
    # HPIPM boxes every variable; CasADi replaces an infinite bound by ``inf``. The step's
    # variables are m, rad and dimensionless slacks, so 1e4 never binds, while 1e8 (the
    # default) was measured to stall the interior point (docs/notes/2026-12-15-mpc-speed.md).
    # A warm step takes 7-9 iterations, a cold start 12-17: speed mode's default cap of 15
    # would fail some cold starts.
    hopts = {"mode": "speed", "iter_max": 50, **qp_options.pop("hpipm", {})}
    qp = ca.conic("tm_mpc_qp", "hpipm", {"h": lin.sparsity_out(0), "a": lin.sparsity_out(2)},
                  {**_COMMON, **form.structure, "inf": 1e4, "hpipm": hopts, **qp_options})
    return GaussNewtonStep(lin, qp, g_fun)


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
register_backend(Backend("rti_hpipm", _rti_hpipm, real_time=True, terminal_slack_state=True))
register_backend(Backend("fatrop", _fatrop))
register_backend(Backend("ipopt", _ipopt))

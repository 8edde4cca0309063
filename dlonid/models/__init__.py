"""Output-dynamics models shared by `eval-composite` and the MPC (paper SIV-B,
docs/methods.md#models).

Every model is an :class:`OutputModel`: ``B(y)`` (3 n_t x 3), ``predict_ydot(y, u)``,
``step(y, u, dt) = y + dt B(y) u``, ``update(ydot, u, y)`` (online data), ``reset()`` (a new
manipulation), ``B_casadi(y, p)`` with ``param_vector()`` (for the TM-MPC), and the roles
``n_terminals``, ``held``, ``mated``. The models run-install, the MPC, the CLI and the report
can name are those of :mod:`dlonid.models.registry`; :func:`dlonid.models.check.check_model`
checks a model against the interface.
"""

from dlonid.models.adapters import PredictYdotModel
from dlonid.models.base import OutputModel, check_roles, free_terminals
from dlonid.models.composite import FORMS, CompositeModel, composite_B
from dlonid.models.least_squares import LeastSquaresModel, fit_B_ls
from dlonid.models.persistence import PersistenceModel
from dlonid.models.rigid import B_rb, B_rb_casadi, RigidBodyModel, rigid_body_terms

__all__ = [
    "FORMS", "B_rb", "B_rb_casadi", "CompositeModel", "LeastSquaresModel", "OutputModel",
    "PersistenceModel", "PredictYdotModel", "RigidBodyModel", "check_roles", "composite_B",
    "fit_B_ls", "free_terminals", "rigid_body_terms",
]

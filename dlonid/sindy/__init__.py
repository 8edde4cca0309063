"""``fit-sindy``: sparse polynomial output dynamics ẏ = Θ(y, u)Ξ and its rigid-body term
(paper §III-C, docs/methods.md#sindy-optimizers).

* :mod:`~dlonid.sindy.library` — the polynomial library and feature lookups by exponents;
* :mod:`~dlonid.sindy.optimizer` — the paper's objective (:class:`STLasso`), STLSQ, and the
  QR-compressed problem used for fast tuning;
* :mod:`~dlonid.sindy.model` — :class:`SindyModel` (``predict_ydot(y, u)``), save/load;
* :mod:`~dlonid.sindy.rigid` — f_rb, the C estimates, R²;
* :mod:`~dlonid.sindy.fit` — the stage function :func:`fit_sindy` (Optuna tuning);
* :mod:`~dlonid.sindy.io` — the stage's files;
* :mod:`~dlonid.sindy.synthetic` — datasets from known dynamics C·f_rb + f_res, for tests.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from dlonid.sindy.model import SindyModel, load_model

if TYPE_CHECKING:
    from dlonid.sindy.optimizer import STLasso

__all__ = ["STLasso", "SindyModel", "load_model"]


def __getattr__(name: str) -> Any:
    # STLasso on first use: the optimizer imports PySINDy (and scikit-learn, ~2 s), which the
    # modules that only read a fitted model or the rigid-body term (report, eval-composite,
    # dlonid.regime) never need
    if name == "STLasso":
        from dlonid.sindy.optimizer import STLasso

        return STLasso
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

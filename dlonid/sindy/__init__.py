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

from dlonid.sindy.model import SindyModel, load_model
from dlonid.sindy.optimizer import STLasso

__all__ = ["STLasso", "SindyModel", "load_model"]

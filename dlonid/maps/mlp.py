"""A torch MLP with standardised inputs and outputs, its trainer, and its file format.

File format (``*.pt``, format ``dlonid.maps.mlp`` version 1): a plain dict readable with
``torch.load(path, weights_only=True)`` and nothing of dlonid::

    format, format_version   "dlonid.maps.mlp", 1
    architecture             {"n_in", "n_out", "hidden": [widths], "activation"}
    normalisation            {"x_mean", "x_std", "y_mean", "y_std"}: float64 tensors
    state_dict               weights of nn.Sequential(Linear, act, ..., Linear): "0.weight", ...
    input_names, output_names
    meta                     JSON-compatible: role, hyper-parameters, training record, ...

and the network computes ``y = y_mean + y_std * net((x - x_mean) / x_std)`` with ``act`` one of
``torch.nn.Tanh``, ``SiLU``, ``ReLU``. :func:`load_map` rebuilds it as a :class:`MapNet`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from dlonid.atomic import atomic_path
from dlonid.errors import DataError, MissingArtifactError
from dlonid.paths import make_dir

FORMAT = "dlonid.maps.mlp"
FORMAT_VERSION = 1
ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "silu": nn.SiLU, "relu": nn.ReLU}


@contextmanager
def torch_runtime(threads: int = 1) -> Iterator[None]:
    """Deterministic torch for the duration: ``threads`` intra-op threads and deterministic
    algorithms; the previous settings are restored afterwards (torch keeps them globally)."""
    prev_threads = torch.get_num_threads()
    prev_det = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.set_num_threads(prev_threads)
        torch.use_deterministic_algorithms(prev_det)


def _std(a: np.ndarray) -> np.ndarray:
    s = a.std(axis=0)
    # A constant column (e.g. a joint that never moves) is passed through unscaled.
    return np.where(s > 1e-12 * np.maximum(1.0, np.abs(a.mean(axis=0))), s, 1.0)


class MapNet(nn.Module):
    """MLP from physical inputs to physical outputs, standardisation built in.

    Parameters
    ----------
    n_in, n_out : input and output widths.
    hidden : widths of the hidden layers.
    activation : ``'tanh'``, ``'silu'`` or ``'relu'``.
    x_mean, x_std : (n_in,) input standardisation; y_mean, y_std : (n_out,) output one.
    input_names, output_names : column names (carried into the saved file).
    """

    # the standardisation buffers (register_buffer in __init__), declared for the type checker
    x_mean: torch.Tensor
    x_std: torch.Tensor
    y_mean: torch.Tensor
    y_std: torch.Tensor

    def __init__(self, n_in: int, n_out: int, hidden: Sequence[int], activation: str,
                 x_mean: np.ndarray, x_std: np.ndarray, y_mean: np.ndarray, y_std: np.ndarray,
                 input_names: Sequence[str] = (), output_names: Sequence[str] = ()) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation {activation!r}: choose one of {sorted(ACTIVATIONS)}")
        self.architecture = {"n_in": int(n_in), "n_out": int(n_out),
                             "hidden": [int(w) for w in hidden], "activation": activation}
        self.input_names = tuple(input_names)
        self.output_names = tuple(output_names)
        layers: list[nn.Module] = []
        width = n_in
        for w in hidden:
            layers += [nn.Linear(width, w), ACTIVATIONS[activation]()]
            width = w
        layers.append(nn.Linear(width, n_out))
        self.net = nn.Sequential(*layers)
        for name, v in (("x_mean", x_mean), ("x_std", x_std), ("y_mean", y_mean),
                        ("y_std", y_std)):
            self.register_buffer(name, torch.as_tensor(np.asarray(v), dtype=torch.float64))

    @property
    def n_params(self) -> int:
        """Trainable weights and biases (the normalisation constants are not counted)."""
        return sum(p.numel() for p in self.net.parameters())

    def standardise_x(self, x: np.ndarray) -> torch.Tensor:
        """(x - x_mean) / x_std in float64, then float32 (the network's precision)."""
        z = (torch.as_tensor(np.asarray(x, dtype=float)) - self.x_mean) / self.x_std
        return z.float()

    def standardise_y(self, y: np.ndarray) -> torch.Tensor:
        return ((torch.as_tensor(np.asarray(y, dtype=float)) - self.y_mean) / self.y_std).float()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., n_in) physical inputs -> (..., n_out) physical outputs (float64)."""
        z = ((x.double() - self.x_mean) / self.x_std).float()
        return self.y_mean + self.y_std * self.net(z).double()

    def predict(self, x: np.ndarray, batch: int = 65536) -> np.ndarray:
        """NumPy in, NumPy out: (n, n_in) -> (n, n_out), float64."""
        x = np.asarray(x, dtype=float)
        lead = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])
        with torch.no_grad():
            out = [self(torch.as_tensor(x[i:i + batch])).numpy() for i in
                   range(0, len(x), batch)] or [np.empty((0, self.architecture["n_out"]))]
        return np.concatenate(out).reshape(*lead, -1)


#: The trainers :class:`MLPRegressor` offers (``solver``).
SOLVERS = ("adamw", "lbfgs")
#: AdamW's learning-rate schedules (``schedule``).
SCHEDULES = ("plateau", "cosine")


def cosine_lr(lr: float, steps_per_epoch: int, epochs: int) -> Callable[[int], float]:
    """Learning rate at mini-batch step ``t`` (0-based): a linear warm-up from ``lr / steps``
    to ``lr`` over the first epoch (large learning rates on a fresh network overshoot), then
    ``lr * (1 + cos(pi * s)) / 2`` with ``s`` in [0, 1) the fraction of the remaining steps
    done, so it reaches ~0 at the last step of epoch ``epochs``."""
    warm = steps_per_epoch if epochs > 1 else 0
    rest = max(steps_per_epoch * epochs - warm, 1)

    def at(t: int) -> float:
        if t < warm:
            return lr * (t + 1) / warm
        return 0.5 * lr * (1.0 + math.cos(math.pi * min(t - warm, rest) / rest))

    return at


class MLPRegressor:
    """Train a :class:`MapNet`, early stopping on validation.

    The loss is the mean squared error of standardised outputs (every output weighs the same
    whatever its unit); the validation loss, evaluated after each epoch, is what Optuna sees.
    Two solvers:

    * ``'adamw'`` (the paper's kind of training): AdamW on shuffled mini-batches of
      ``batch_size``; an epoch is one pass over the training set. ``schedule`` sets the
      learning rate: ``'plateau'`` halves it when validation stalls for ``lr_patience``
      epochs; ``'cosine'`` warms it up linearly over the first epoch, then decays it along a
      half cosine to 0 at ``max_epochs`` (updated every mini-batch): a fixed epoch budget
      whose last epochs take small steps (on the paper study it lost to the plateau schedule
      at a shorter budget: docs/notes/2026-12-15-maps-halving.md).
    * ``'lbfgs'``: full-batch L-BFGS with a strong-Wolfe line search (second-order, no
      learning rate or batch to tune; for these small networks it reaches a far lower loss per
      second than mini-batches); an epoch is ``lbfgs_iters`` L-BFGS iterations. ``lr``,
      ``batch_size`` and ``lr_patience`` are unused; ``weight_decay`` is an L2 penalty
      ``weight_decay * sum(w^2)`` added to the loss.

    Parameters
    ----------
    hidden : hidden-layer widths.
    activation : ``'tanh'``, ``'silu'`` or ``'relu'``.
    solver : ``'adamw'`` or ``'lbfgs'`` (above).
    lr : AdamW (peak) learning rate.
    schedule : ``'plateau'`` or ``'cosine'`` (AdamW's learning-rate schedule, above).
    weight_decay : AdamW decoupled weight decay (L-BFGS: L2 penalty).
    batch_size : mini-batch size (AdamW).
    max_epochs : epoch limit.
    patience : stop after this many epochs without a new best validation loss.
    lr_patience : epochs without improvement before the learning rate is halved (AdamW).
    lbfgs_iters : L-BFGS iterations per epoch.
    lbfgs_history : L-BFGS memory (curvature pairs kept).
    seed : seeds the initial weights (and AdamW's batch order).
    """

    def __init__(self, hidden: Sequence[int] = (64, 64), activation: str = "tanh",
                 solver: str = "adamw", lr: float = 1e-3, schedule: str = "plateau",
                 weight_decay: float = 0.0,
                 batch_size: int = 256, max_epochs: int = 200, patience: int = 20,
                 lr_patience: int = 8, lbfgs_iters: int = 20, lbfgs_history: int = 20,
                 seed: int = 0) -> None:
        self.hidden = tuple(hidden)
        self.activation = activation
        self.solver = solver
        self.lr = lr
        self.schedule = schedule
        self.weight_decay = weight_decay
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.patience = patience
        self.lr_patience = lr_patience
        self.lbfgs_iters = lbfgs_iters
        self.lbfgs_history = lbfgs_history
        self.seed = seed

    def get_params(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self).items()
                if not k.endswith("_")}

    def fit(self, X: np.ndarray, Y: np.ndarray, X_val: np.ndarray, Y_val: np.ndarray,
            input_names: Sequence[str] = (), output_names: Sequence[str] = (),
            report: Callable[[int, float], None] | None = None) -> MLPRegressor:
        """Fit on (X, Y) (n, n_in), (n, n_out); early-stop on (X_val, Y_val).

        ``report(epoch, val_loss)`` is called after every epoch (Optuna's pruning hook; it may
        raise to stop). Sets ``module_`` (the best-validation network), ``history_``
        (validation loss per epoch), ``best_epoch_``, ``best_val_loss_``, ``n_epochs_``.
        """
        if self.solver not in SOLVERS:
            raise ValueError(f"solver {self.solver!r}: choose one of {', '.join(SOLVERS)}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule {self.schedule!r}: choose one of {', '.join(SCHEDULES)}")
        X, Y = np.asarray(X, float), np.asarray(Y, float)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)  # initial weights; the global RNG is restored after
            net = MapNet(X.shape[1], Y.shape[1], self.hidden, self.activation, X.mean(axis=0),
                         _std(X), Y.mean(axis=0), _std(Y), input_names, output_names)
        zx, zy = net.standardise_x(X), net.standardise_y(Y)
        vx, vy = net.standardise_x(X_val), net.standardise_y(Y_val)
        epoch_step, after_epoch = (self._adamw(net, zx, zy) if self.solver == "adamw"
                                   else self._lbfgs(net, zx, zy))
        best, best_state, best_epoch, history = math.inf, None, -1, []
        for epoch in range(self.max_epochs):
            net.train()
            epoch_step()
            net.eval()
            with torch.inference_mode():  # no autograd bookkeeping (same numbers as no_grad)
                val = float(nn.functional.mse_loss(net.net(vx), vy))
            if not math.isfinite(val):
                break  # diverged: keep the best epoch so far
            history.append(val)
            after_epoch(val)
            if val < best:
                best, best_epoch = val, epoch
                best_state = {k: v.detach().clone() for k, v in net.net.state_dict().items()}
            if report is not None:
                report(epoch, val)
            if epoch - best_epoch >= self.patience:
                break
        if best_state is not None:
            net.net.load_state_dict(best_state)
        self.module_ = net
        self.history_ = history
        self.best_epoch_ = best_epoch
        self.best_val_loss_ = best
        self.n_epochs_ = len(history)
        return self

    def _adamw(self, net: MapNet, zx: torch.Tensor, zy: torch.Tensor
               ) -> tuple[Callable[[], None], Callable[[float], None]]:
        """One AdamW epoch over shuffled mini-batches, and the schedule's step after it."""
        gen = torch.Generator().manual_seed(self.seed + 1)
        # fused: one kernel per step instead of a Python loop over tensors, 2x faster at these
        # sizes on one CPU thread (elementwise, so deterministic)
        opt = torch.optim.AdamW(net.net.parameters(), lr=self.lr, weight_decay=self.weight_decay,
                                fused=True)
        n = len(zx)
        per_epoch = -(-n // self.batch_size)
        lr_at = (cosine_lr(self.lr, per_epoch, self.max_epochs) if self.schedule == "cosine"
                 else None)
        plateau = (torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5,
                                                              patience=self.lr_patience)
                   if lr_at is None else None)
        step = 0

        def epoch() -> None:
            nonlocal step
            perm = torch.randperm(n, generator=gen)
            group = opt.param_groups[0]
            for i in range(0, n, self.batch_size):
                if lr_at is not None:
                    group["lr"] = lr_at(step)
                    step += 1
                idx = perm[i:i + self.batch_size]
                opt.zero_grad(set_to_none=True)
                loss = nn.functional.mse_loss(net.net(zx[idx]), zy[idx])
                loss.backward()
                opt.step()

        return epoch, (plateau.step if plateau is not None else lambda val: None)

    def _lbfgs(self, net: MapNet, zx: torch.Tensor, zy: torch.Tensor
               ) -> tuple[Callable[[], None], Callable[[float], None]]:
        """``lbfgs_iters`` full-batch L-BFGS iterations; the memory carries over epochs."""
        params = list(net.net.parameters())
        # tolerances 0: the epoch budget and early stopping decide when training ends, not a
        # gradient threshold that float32 losses of ~1e-6 would trip at once
        opt = torch.optim.LBFGS(params, lr=1.0, max_iter=self.lbfgs_iters,
                                history_size=self.lbfgs_history,
                                line_search_fn="strong_wolfe", tolerance_grad=0.0,
                                tolerance_change=0.0)
        wd = float(self.weight_decay)

        def closure() -> torch.Tensor:
            opt.zero_grad(set_to_none=True)
            loss = nn.functional.mse_loss(net.net(zx), zy)
            if wd > 0:
                loss = loss + wd * torch.stack([(p * p).sum() for p in params]).sum()
            loss.backward()
            return loss

        def epoch() -> None:
            opt.step(closure)

        return epoch, lambda val: None

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.module_.predict(X)


def save_map(path: Path, net: MapNet, meta: dict[str, Any] | None = None) -> None:
    """Write ``net`` in the format of this module's docstring, atomically."""
    path = Path(path)
    make_dir(path.parent)
    obj = {
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "architecture": dict(net.architecture),
        "normalisation": {k: getattr(net, k).detach().clone()
                          for k in ("x_mean", "x_std", "y_mean", "y_std")},
        "state_dict": {k: v.detach().clone() for k, v in net.net.state_dict().items()},
        "input_names": list(net.input_names), "output_names": list(net.output_names),
        "meta": dict(meta or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def load_map(path: Path, *, made_by: str = "dlonid fit-maps") -> MapNet:
    """Load a network saved by :func:`save_map` (its ``meta`` dict becomes ``net.meta``)."""
    path = Path(path)
    if not path.exists():
        raise MissingArtifactError(f"{path}: network not found; make it with `{made_by}`")
    try:
        obj = torch.load(path, weights_only=True)
    except Exception as exc:  # torch raises several types for a truncated/foreign file
        raise DataError(f"{path}: not a readable network file ({exc}); re-create it with "
                        f"`{made_by}`") from exc
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise DataError(f"{path}: not a {FORMAT} file")
    if int(obj.get("format_version", -1)) != FORMAT_VERSION:
        raise DataError(f"{path}: {FORMAT} version {obj.get('format_version')}, but this dlonid "
                        f"reads version {FORMAT_VERSION}; re-create it with `{made_by}`")
    a, z = obj["architecture"], obj["normalisation"]
    net = MapNet(a["n_in"], a["n_out"], a["hidden"], a["activation"],
                 z["x_mean"].numpy(), z["x_std"].numpy(), z["y_mean"].numpy(),
                 z["y_std"].numpy(), obj["input_names"], obj["output_names"])
    net.net.load_state_dict(obj["state_dict"])
    net.meta = obj.get("meta", {})
    net.eval()
    return net

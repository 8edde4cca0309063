"""Optuna tuning of one output-map MLP: seeded TPE, median pruning, SQLite storage, resumable.

Every trial k (k = the number of trials already finished or running when it starts) gets its
own sampler seed and training seed, both derived from (root seed, network, k), and a fresh TPE
sampler seeded with it (:mod:`dlonid.tuning`, shared with fit-sindy). The suggestions
therefore depend only on the seed and on the trials in the storage, not on the process: an
interrupted study, re-run, continues exactly as it would have gone on (a trial cut short is
marked FAIL and redone with the same k), and several worker processes can share one storage.
With one worker per network and a budget set by the trial count, the study is reproducible; a
wall-time budget stops it wherever the clock says.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
import optuna
from optuna.trial import TrialState

from dlonid.config import MapsConfig
from dlonid.maps.mlp import MapNet, MLPRegressor, load_map, save_map, torch_runtime
from dlonid.tuning import FINISHED as _FINISHED
from dlonid.tuning import fail_orphans, storage, trial_index, trial_seeds

log = logging.getLogger("dlonid")


@dataclass(frozen=True)
class TuneTask:
    """Everything one network's study needs; picklable, so a worker process can run it.

    ``X``/``Y`` are the training split, ``X_val``/``Y_val`` the validation split, (n, width).
    """

    role: str
    study_name: str
    storage_url: str
    trial_dir: Path
    X: np.ndarray
    Y: np.ndarray
    X_val: np.ndarray
    Y_val: np.ndarray
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    cfg: MapsConfig
    seed: int


@dataclass
class TuneResult:
    """The outcome of one network's study (all its trials, this session's and earlier ones)."""

    study_name: str
    module: MapNet
    best_number: int
    best_value: float
    best_params: dict[str, Any]
    n_complete: int
    n_pruned: int
    n_failed: int
    trial_seconds: list[float] = field(default_factory=list)

    @property
    def n_trials(self) -> int:
        """Finished trials (complete + pruned): what the trial budget counts."""
        return self.n_complete + self.n_pruned


class HalvingPruner(optuna.pruners.BasePruner):
    """Successive halving over epochs: a trial reaching rung r (after ``min_epochs * eta**r``
    epochs) goes on only if its validation loss there ranks in the best ``1/eta`` of every
    finished trial's loss at that epoch (at least the best one), so most trials stop after
    ``min_epochs`` and only the promising ones get the whole budget (Optuna's
    ``SuccessiveHalvingPruner`` rule). Nothing is pruned until ``n_startup_trials`` trials
    are complete.

    Unlike Optuna's pruner it keeps no rung values in the storage: it compares the trials'
    reported losses, COMPLETE and PRUNED ones only, so a trial an interrupt left FAIL (and that
    is redone with the same seed) does not compete with its own repetition, and a resumed
    study prunes as the uninterrupted one would.
    """

    def __init__(self, min_epochs: int, eta: int = 3, n_startup_trials: int = 0) -> None:
        self.min_epochs = max(int(min_epochs), 1)
        self.eta = int(eta)
        self.n_startup_trials = int(n_startup_trials)

    def rung_step(self, step: int) -> int | None:
        """The rung whose last epoch is ``step`` (0-based), or None if it is none's."""
        r, end = 0, self.min_epochs
        while end - 1 < step:
            r, end = r + 1, end * self.eta
        return r if end - 1 == step else None

    def prune(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> bool:
        step = trial.last_step
        if step is None or self.rung_step(step) is None:
            return False
        value = trial.intermediate_values[step]
        if not np.isfinite(value):
            return True
        others = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,
                                                          TrialState.PRUNED))
        if sum(t.state == TrialState.COMPLETE for t in others) < self.n_startup_trials:
            return False
        competing = sorted([t.intermediate_values[step] for t in others
                            if step in t.intermediate_values] + [value])
        keep = max(len(competing) // self.eta, 1)
        return bool(value > competing[keep - 1])


def _pruner(cfg: MapsConfig) -> optuna.pruners.BasePruner:
    if cfg.pruner == "halving":
        return HalvingPruner(cfg.pruner_warmup_epochs, cfg.pruner_reduction,
                             cfg.pruner_startup_trials)
    return optuna.pruners.MedianPruner(n_startup_trials=cfg.pruner_startup_trials,
                                       n_warmup_steps=cfg.pruner_warmup_epochs)


def prepare_study(task: TuneTask, attrs: dict[str, Any]) -> None:
    """Create the study if new; mark trials left RUNNING by a killed run as FAIL.

    Call once, before any worker starts (a RUNNING trial then can only be a dead one)."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # dlonid logs its own trial lines
    st = storage(task.storage_url)
    study = optuna.create_study(study_name=task.study_name, storage=st, direction="minimize",
                                load_if_exists=True)
    for key, value in attrs.items():
        study.set_user_attr(key, value)
    fail_orphans(study)


def suggest(trial: optuna.Trial, cfg: MapsConfig) -> dict[str, Any]:
    """Draw one trial's hyper-parameters from ``cfg.search`` (Optuna's names; see
    :func:`regressor`): the network, and with ``solver: adamw`` the learning rate, weight
    decay and batch size (L-BFGS has none of them to tune, and a dimension that changes
    nothing would only thin out TPE's model of the others)."""
    s = cfg.search
    trial.suggest_int("n_layers", *s.n_layers)
    trial.suggest_int("width", *s.width, log=True)
    trial.suggest_categorical("activation", list(s.activations))
    if cfg.solver == "adamw":
        trial.suggest_float("lr", *s.lr, log=True)
        trial.suggest_float("weight_decay", *s.weight_decay, log=True)
        trial.suggest_categorical("batch_size", list(s.batch_sizes))
    return dict(trial.params)


def regressor(params: dict[str, Any], cfg: MapsConfig, train_seed: int) -> MLPRegressor:
    """The trainer of a trial from its Optuna params: ``n_layers`` hidden layers of ``width``
    units, and ``activation`` (and ``lr``, ``weight_decay``, ``batch_size``) as they are."""
    p = dict(params)
    hidden = (int(p.pop("width")),) * int(p.pop("n_layers"))
    return MLPRegressor(hidden=hidden, solver=cfg.solver, schedule=cfg.schedule,
                        max_epochs=cfg.max_epochs,
                        patience=cfg.patience, lr_patience=cfg.lr_patience,
                        lbfgs_iters=cfg.lbfgs_iters, lbfgs_history=cfg.lbfgs_history,
                        seed=train_seed, **p)


def trial_path(task: TuneTask, number: int) -> Path:
    return task.trial_dir / task.study_name / f"{number:04d}.pt"


def run_trials(task: TuneTask, deadline: float | None = None,
               progress: Callable[[int, int], None] | None = None, threads: int = 1) -> int:
    """Run trials until ``cfg.n_trials`` are finished (or ``deadline``, a ``time.time()``,
    passes and at least one trial is complete). Returns how many trials this call ran.

    A trial that is running when the deadline passes finishes (at most ``max_epochs``)."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st, cfg, ran = storage(task.storage_url), task.cfg, 0
    with torch_runtime(threads):
        while True:
            trials = st.get_all_trials(
                st.get_study_id_from_name(task.study_name), deepcopy=False)
            n_done, k = trial_index(trials)
            if progress is not None:
                progress(min(n_done, cfg.n_trials), cfg.n_trials)
            if k >= cfg.n_trials:
                break
            n_complete = sum(t.state == TrialState.COMPLETE for t in trials)
            if deadline is not None and time.time() >= deadline and n_complete > 0:
                log.info("%s: wall-time budget reached after %d finished trials",
                         task.study_name, n_done)
                break
            sampler_seed, train_seed = trial_seeds(task.seed, task.role, k)
            sampler = optuna.samplers.TPESampler(seed=sampler_seed, multivariate=True,
                                                 n_startup_trials=cfg.n_startup_trials)
            study = optuna.load_study(study_name=task.study_name, storage=st, sampler=sampler,
                                      pruner=_pruner(cfg))
            trial = study.ask()
            trial.set_user_attr("k", k)
            trial.set_user_attr("train_seed", train_seed)
            reg = regressor(suggest(trial, cfg), cfg, train_seed)
            _train(task, study, trial, reg)
            ran += 1
    return ran


def _train(task: TuneTask, study: optuna.Study, trial: optuna.Trial, reg: MLPRegressor) -> None:
    def report(epoch: int, val: float) -> None:
        trial.report(val, epoch)
        if trial.should_prune():
            raise optuna.TrialPruned()

    t0, c0 = time.monotonic(), time.process_time()
    try:
        reg.fit(task.X, task.Y, task.X_val, task.Y_val, task.input_names, task.output_names,
                report=report)
    except optuna.TrialPruned:
        # CPU seconds (wall time is the load's): what bench/bench_maps.py fits against trials
        trial.set_user_attr("cpu_s", round(time.process_time() - c0, 3))
        study.tell(trial, state=TrialState.PRUNED)
        log.debug("%s: trial %d pruned (%.1f s)", task.study_name, trial.number,
                  time.monotonic() - t0)
        return
    except BaseException:
        study.tell(trial, state=TrialState.FAIL)  # an interrupted trial is redone on resume
        raise
    if not np.isfinite(reg.best_val_loss_):
        study.tell(trial, state=TrialState.FAIL)
        log.warning("%s: trial %d diverged (no finite validation loss)", task.study_name,
                    trial.number)
        return
    trial.set_user_attr("n_params", reg.module_.n_params)
    trial.set_user_attr("best_epoch", reg.best_epoch_)
    trial.set_user_attr("n_epochs", reg.n_epochs_)
    trial.set_user_attr("cpu_s", round(time.process_time() - c0, 3))
    # Saved before `tell`, so every COMPLETE trial has its network on disk.
    save_map(trial_path(task, trial.number), reg.module_,
             meta={"role": task.role, "trial": trial.number, "val_loss": reg.best_val_loss_})
    study.tell(trial, reg.best_val_loss_)
    log.info("%s: trial %d: val loss %.3g, %d params, %d epochs (%.1f s)", task.study_name,
             trial.number, reg.best_val_loss_, reg.module_.n_params, reg.n_epochs_,
             time.monotonic() - t0)


def collect_result(task: TuneTask, threads: int = 1) -> TuneResult:
    """The study's best network (loaded from its trial file, or retrained identically from its
    parameters and seed if the file is gone) and its trial counts."""
    study = optuna.load_study(study_name=task.study_name, storage=storage(task.storage_url))
    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    if not complete:
        from dlonid.errors import RunError

        raise RunError(f"{task.study_name}: no trial completed; raise the trial or wall-time "
                       "budget (maps.n_trials, maps.timeout_s)")
    best = min(complete, key=lambda t: (t.value, t.number))
    path = trial_path(task, best.number)
    if path.exists():
        net = load_map(path)
    else:
        log.info("%s: retraining best trial %d (its network file is missing)", task.study_name,
                 best.number)
        with torch_runtime(threads):
            reg = regressor(best.params, task.cfg, int(best.user_attrs["train_seed"])).fit(
                task.X, task.Y, task.X_val, task.Y_val, task.input_names, task.output_names)
        net = reg.module_
    for other in path.parent.glob("*.pt"):
        if other != path:
            other.unlink()  # only the best trial's network is worth keeping
    seconds = [(t.datetime_complete - t.datetime_start).total_seconds() for t in trials
               if t.state in _FINISHED and t.datetime_complete and t.datetime_start]
    return TuneResult(
        study_name=task.study_name, module=net, best_number=best.number,
        # cast: optuna types value float | None; a COMPLETE single-objective trial has one
        best_value=float(cast(float, best.value)), best_params=dict(best.params),
        n_complete=len(complete), n_pruned=sum(t.state == TrialState.PRUNED for t in trials),
        n_failed=sum(t.state == TrialState.FAIL for t in trials), trial_seconds=seconds)

"""`fit-maps`: learn the output map ĥ and its inverse Ĥ, and score them (paper SIII-B, Table I).

ĥ maps the joint angles q to y_rel (the free terminals in the held terminal's frame, rotations as
sin/cos; see :mod:`dlonid.maps.encoding`); Ĥ maps y_rel back to q. Each is an MLP tuned by its
own Optuna study on the training split (objective: validation loss), scored on the test split.
The held pose is not an input of ĥ: y_rel does not depend on it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dlonid.atomic import write_csv, write_json
from dlonid.config import MapsConfig
from dlonid.config.maps import MAX_MAPS_JOBS
from dlonid.dataset import Dataset
from dlonid.errors import ConfigError, DataError
from dlonid.executor import open_executor
from dlonid.locks import exclusive
from dlonid.maps import encoding
from dlonid.maps.metrics import joint_error_summary, pose_error_summary, pose_errors
from dlonid.maps.mlp import MapNet, save_map
from dlonid.maps.tune import TuneResult, TuneTask, collect_result, prepare_study, run_trials
from dlonid.paths import check_final_paths, make_dir, sqlite_url
from dlonid.se2 import wrap_angle

log = logging.getLogger("dlonid")

#: Bump when a change to the training or tuning code changes what a trial computes: it is part
#: of the study's name, so old trials are then not resumed as if they were comparable.
TRAINING_VERSION = 1
#: The study's settings that change what a trial computes (budgets and jobs do not).
_STUDY_KEYS = ("max_epochs", "patience", "lr_patience", "n_startup_trials",
               "pruner_startup_trials", "pruner_warmup_epochs", "search")
#: Trial settings added later: in the key only when not at their defaults, so a study of a
#: config that does not use them keeps the name (and the stored trials) it had before.
_LATER_KEYS = ("solver", "lbfgs_iters", "lbfgs_history", "train_stride", "schedule", "pruner",
               "pruner_reduction")


@dataclass(frozen=True)
class MapsData:
    """A dataset in the maps' terms; arrays are (n_traj, n_steps, ...).

    q : joint angles, rad. y_rel : encoded free terminals. held_pose : held terminal's world pose.
    """

    q: np.ndarray
    y_rel: np.ndarray
    held_pose: np.ndarray
    y: np.ndarray
    split: np.ndarray
    joint_names: tuple[str, ...]
    y_rel_names: tuple[str, ...]
    held_terminal: int
    free: tuple[int, ...]
    t: np.ndarray

    def rows(self, code: int, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(q, y_rel) of one split (0 train, 1 validation, 2 test) as (n, width) rows; every
        ``stride``-th sample of each trajectory (from its first)."""
        m = self.split == code
        return (self.q[m][:, ::stride].reshape(-1, self.q.shape[-1]),
                self.y_rel[m][:, ::stride].reshape(-1, self.y_rel.shape[-1]))

    def sha256(self) -> str:
        """Hash of what the networks learn from: an Optuna study belongs to one dataset."""
        h = hashlib.sha256()
        for a in (self.q, self.y_rel, self.split):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()


def prepare(ds: Dataset, where: str = "dataset") -> MapsData:
    """Joint angles and y_rel from a dataset; refuse one without the state ``/x``."""
    if ds.x is None or ds.state_names is None:
        raise DataError(f"{where}: has no /x (joint angles); fit-maps learns the map between "
                        "the state and the outputs, so it needs a simulated dataset with the "
                        "state: make one with `dlonid collect`")
    for code, name in enumerate(("train", "validation", "test")):
        if not (ds.split == code).any():
            raise DataError(f"{where}: the {name} split is empty; collect more trajectories")
    q, joint_names = encoding.joint_angles(ds.x, ds.state_names)
    h = ds.held_terminal
    return MapsData(
        q=q, y_rel=encoding.encode(ds.y, h), held_pose=encoding.poses(ds.y)[..., h, :],
        y=ds.y, split=ds.split, joint_names=joint_names,
        y_rel_names=encoding.encoded_names(ds.output_names, h), held_terminal=h,
        free=encoding.free_terminals(ds.n_terminals, h), t=ds.t)


@dataclass
class MapsResult:
    """Fitted ĥ and Ĥ, the Table I metrics (docs/formats.md#maps keys) and the trajectory figure's
    data."""

    h: MapNet
    H: MapNet
    metrics: dict[str, Any]
    trajectory: dict[str, np.ndarray]
    tuning: dict[str, TuneResult]


def study_key(cfg: MapsConfig, seed: int, data_sha256: str) -> str:
    """12 hex digits naming a study: same dataset, seed and trial settings -> same study."""
    later = {k: v for k, v in cfg.model_dump(mode="json", include=set(_LATER_KEYS)).items()
             if v != MapsConfig.model_fields[k].default}
    payload = {"data": data_sha256, "seed": seed, "training_version": TRAINING_VERSION,
               **cfg.model_dump(mode="json", include=set(_STUDY_KEYS)), **later}
    text = json.dumps(payload, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _tasks(data: MapsData, cfg: MapsConfig, seed: int, maps_dir: Path) -> dict[str, TuneTask]:
    q_tr, y_tr = data.rows(0, cfg.train_stride)
    q_va, y_va = data.rows(1)
    key = study_key(cfg, seed, data.sha256())
    url = sqlite_url(maps_dir / "optuna.db")
    task = partial(TuneTask, storage_url=url, trial_dir=maps_dir / "trials", cfg=cfg, seed=seed)
    return {
        "h": task(role="h", study_name=f"h-{key}", X=q_tr, Y=y_tr, X_val=q_va, Y_val=y_va,
                  input_names=data.joint_names, output_names=data.y_rel_names),
        "H": task(role="H", study_name=f"H-{key}", X=y_tr, Y=q_tr, X_val=y_va, Y_val=q_va,
                  input_names=data.y_rel_names, output_names=data.joint_names),
    }


def _worker(task: TuneTask, deadline: float | None) -> int:
    return run_trials(task, deadline)


def tune_both(tasks: dict[str, TuneTask], cfg: MapsConfig, jobs: int = 1,
              progress: Callable[[int, int], None] | None = None, executor: str = "local",
              scheduler: str | None = None) -> dict[str, TuneResult]:
    """Run both studies to their budgets: one after the other (``jobs`` = 1 on the local
    executor; ĥ gets until half the wall-time budget, Ĥ the rest), or on 2 workers of
    ``executor`` (:func:`dlonid.executor.open_executor`; ĥ and Ĥ at the same time, each in
    trial order: the same trials as one worker). ``jobs`` > 2 is refused (ConfigError): a
    third worker would run trials of one study in parallel, which makes the trial order, and
    so the result, depend on timing. Dask workers must see the work directory (the Optuna
    storage and trial files) at the same path; on a one-worker cluster the two studies run
    one after the other, each until the whole deadline."""
    if jobs > MAX_MAPS_JOBS:
        raise ConfigError(f"fit-maps: jobs {jobs}: at most {MAX_MAPS_JOBS} (one worker per "
                          "network); more would run trials of one study at once and make the "
                          "result depend on timing")
    t0 = time.time()
    deadline = None if cfg.timeout_s is None else t0 + cfg.timeout_s
    for role, task in tasks.items():
        prepare_study(task, {"role": role, "n_inputs": task.X.shape[1],
                             "n_outputs": task.Y.shape[1], "input_names": list(task.input_names),
                             "output_names": list(task.output_names)})
    if jobs <= 1 and executor == "local":
        for i, role in enumerate(("h", "H")):
            def update(done: int, total: int, i: int = i) -> None:
                if progress is not None:
                    progress(i * total + done, 2 * total)

            half = None if cfg.timeout_s is None else t0 + cfg.timeout_s * (i + 1) / 2
            run_trials(tasks[role], half, update)
    else:
        roles = ["h", "H"]
        with open_executor(executor, jobs, scheduler) as ex:
            for _ in ex.imap_unordered(_worker, ((tasks[r], deadline) for r in roles),
                                       in_flight=len(roles)):
                pass
    return {role: collect_result(task) for role, task in tasks.items()}


def _baselines(data: MapsData) -> dict[str, Any]:
    """Test errors of the trivial maps (the training mean) and of affine least squares: what
    the MLPs must beat to mean anything, given how little a stiff DLON's joints move."""
    q_tr, y_tr = data.rows(0)
    q_te, y_te = data.rows(2)

    def affine(X: np.ndarray, Y: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        mu, sd = X.mean(axis=0), X.std(axis=0) + 1e-300
        A = np.c_[(X - mu) / sd, np.ones(len(X))]
        W = np.linalg.lstsq(A, Y, rcond=None)[0]
        return lambda Z: np.c_[(Z - mu) / sd, np.ones(len(Z))] @ W

    h_lin, H_lin = affine(q_tr, y_tr), affine(y_tr, q_tr)
    mean_y = np.broadcast_to(y_tr.mean(axis=0), y_te.shape)
    mean_q = np.broadcast_to(q_tr.mean(axis=0), q_te.shape)
    pick = ("trans_err_m", "rot_err_rad")
    return {
        "mean": {"h": {k: pose_error_summary(mean_y, y_te)[k] for k in pick},
                 "H": {"rot_err_rad": joint_error_summary(mean_q, q_te)["rot_err_rad"]}},
        "affine": {"h": {k: pose_error_summary(h_lin(q_te), y_te)[k] for k in pick},
                   "H": {"rot_err_rad": joint_error_summary(H_lin(y_te), q_te)["rot_err_rad"]},
                   "hH": {k: pose_error_summary(h_lin(H_lin(y_te)), y_te)[k] for k in pick}},
    }


def evaluate(h: MapNet, H: MapNet, data: MapsData) -> dict[str, Any]:
    """Table I rows 1-3 on the test split (docs/methods.md#output-maps): ĥ(q) vs y, Ĥ(y) vs q,
    ĥ(Ĥ(y)) vs y."""
    q_te, y_te = data.rows(2)
    h_err = pose_error_summary(h.predict(q_te), y_te)
    H_err = joint_error_summary(H.predict(y_te), q_te)
    hH_err = pose_error_summary(h.predict(H.predict(y_te)), y_te)
    return {"h": {"params": h.n_params, **h_err}, "H": {"params": H.n_params, **H_err},
            "hH": hH_err, "test_samples": int(len(q_te))}


def representative_trajectory(h: MapNet, H: MapNet, data: MapsData) -> dict[str, Any]:
    """The trajectory figure's data: the test trajectory with the median mean reconstruction
    error ‖ĥ(Ĥ(y)) − y‖, its first free terminal, recorded and reconstructed, world frame.

    Reconstructed poses are ĥ(Ĥ(y_rel)) composed with the recorded held pose; their angle is
    aligned with the recorded (unwrapped) one, theta_rec + wrap(theta_hat - theta_rec)."""
    test = np.flatnonzero(data.split == 2)
    y_rel = data.y_rel[test]
    hH = h.predict(H.predict(y_rel))
    trans, _ = pose_errors(hH, y_rel)  # (n_test, n_steps, n_free)
    per_traj = trans.mean(axis=(1, 2))
    j = int(np.argsort(per_traj, kind="stable")[(len(test) - 1) // 2])
    i, t = int(test[j]), data.free[0]
    rec = encoding.poses(data.y[i])[:, t, :]
    out = {"t": data.t, "x": rec[:, 0], "y": rec[:, 1], "theta": rec[:, 2]}
    for tag, y_hat in (("hH", hH[j]), ("h", h.predict(data.q[i]))):
        world = encoding.decode(y_hat, data.held_pose[i])[:, 0, :]
        out[f"x_{tag}"], out[f"y_{tag}"] = world[:, 0], world[:, 1]
        out[f"theta_{tag}"] = rec[:, 2] + wrap_angle(world[:, 2] - rec[:, 2])
    return {"arrays": out, "dataset_index": i, "terminal": t}


def fit_maps(ds: Dataset, cfg: MapsConfig, seed: int, maps_dir: Path, *, jobs: int | None = None,
             progress: Callable[[int, int], None] | None = None,
             where: str = "dataset", executor: str = "local",
             scheduler: str | None = None, lock: bool = True) -> MapsResult:
    """Tune, train and score ĥ and Ĥ on a dataset.

    Parameters
    ----------
    ds : a schema-v1 dataset with the state /x.
    cfg : the study's ``maps`` section (budgets, search space, training settings).
    seed : root seed of every trial's sampler and training seeds.
    maps_dir : the output folder: it holds the Optuna storage ``optuna.db`` (one study per
        network, named by the dataset, seed and trial settings, so a re-run resumes it) and the
        trials' networks.
    jobs : workers, 1 or 2 (default ``cfg.jobs``; more: ConfigError, see :func:`tune_both`).
    executor, scheduler : where the trials run (:func:`tune_both`).
    lock : take ``maps_dir/.lock`` for the fit (False: the caller holds it, as the stage
        does around the fit and the writing of its result).
    """
    t0 = time.monotonic()
    data = prepare(ds, where)
    jobs = cfg.jobs if jobs is None else jobs
    maps_dir = Path(maps_dir)
    make_dir(maps_dir)
    # A second fit-maps on the same folder would mark this one's running trials as failed.
    with exclusive(maps_dir / ".lock", "fit-maps") if lock else nullcontext():
        return _fit_maps(data, cfg, seed, maps_dir, jobs, progress, t0, (executor, scheduler))


def _fit_maps(data: MapsData, cfg: MapsConfig, seed: int, maps_dir: Path, jobs: int,
              progress: Callable[[int, int], None] | None, t0: float,
              where_run: tuple[str, str | None] = ("local", None)) -> MapsResult:
    tasks = _tasks(data, cfg, seed, maps_dir)
    log.info("fit-maps: %d joint angles <-> %d encoded outputs (%d free terminals, held %d); "
             "train %d / validation %d / test %d samples; %d trials per network",
             len(data.joint_names), len(data.y_rel_names), len(data.free), data.held_terminal,
             len(tasks["h"].X), len(tasks["h"].X_val), int((data.split == 2).sum()) *
             data.q.shape[1], cfg.n_trials)
    tuning = tune_both(tasks, cfg, jobs, progress, *where_run)
    h, H = tuning["h"].module, tuning["H"].module
    metrics = evaluate(h, H, data)
    for role, r in tuning.items():
        metrics[role].update(
            n_trials=r.n_trials, n_complete=r.n_complete, n_pruned=r.n_pruned,
            n_failed=r.n_failed, best_trial=r.best_number, best_val_loss=r.best_value,
            hyperparameters=r.best_params, study=r.study_name,
            trial_seconds_median=float(np.median(r.trial_seconds)) if r.trial_seconds else None,
            tuning_seconds=float(np.sum(r.trial_seconds)))
    traj = representative_trajectory(h, H, data)
    metrics.update(
        n_trials=tuning["h"].n_trials + tuning["H"].n_trials,
        baselines=_baselines(data), held_terminal=data.held_terminal,
        free_terminals=list(data.free), y_rel_names=list(data.y_rel_names),
        joint_names=list(data.joint_names), seed=seed, data_sha256=data.sha256(),
        budget={"n_trials_per_network": cfg.n_trials, "timeout_s": cfg.timeout_s,
                "jobs": jobs},
        trajectory={"file": "trajectory.csv", "dataset_index": traj["dataset_index"],
                    "terminal": traj["terminal"]},
        wall_time_s=round(time.monotonic() - t0, 2))
    return MapsResult(h=h, H=H, metrics=metrics, trajectory=traj["arrays"], tuning=tuning)


#: The files fit-maps writes into ``WORKDIR/maps`` (metrics.json last).
MAPS_FILES = ("h.pt", "H.pt", "trajectory.csv", "metrics.json")


def write_maps(result: MapsResult, maps_dir: Path, provenance: dict[str, Any]) -> None:
    """Write ``h.pt``, ``H.pt``, ``trajectory.csv`` and ``metrics.json`` (last, so its presence
    means the rest is there) into ``maps_dir``, each atomically, after checking every path
    (a refusal changes none of them)."""
    maps_dir = Path(maps_dir)
    check_final_paths(maps_dir / name for name in MAPS_FILES)
    make_dir(maps_dir)
    m = result.metrics
    for role, net in (("h", result.h), ("H", result.H)):
        save_map(maps_dir / f"{role}.pt", net, meta={
            "role": role, "maps": ("joint angles -> y_rel" if role == "h"
                                   else "y_rel -> joint angles"),
            "held_terminal": m["held_terminal"], "test": {k: v for k, v in m[role].items()
                                                         if isinstance(v, (int, float))},
            "hyperparameters": m[role]["hyperparameters"], "seed": m["seed"],
            "provenance": json.loads(json.dumps(provenance, default=str))})
    trajectory = pd.DataFrame({c: np.asarray(v, dtype=float)
                               for c, v in result.trajectory.items()})
    write_csv(maps_dir / "trajectory.csv", trajectory, float_format="%.9g")
    write_json(maps_dir / "metrics.json", {**m, "provenance": provenance})


__all__ = ["MapsData", "MapsResult", "evaluate", "fit_maps", "prepare",
           "representative_trajectory", "study_key", "tune_both", "write_maps"]

"""The ``fit-sindy`` stage (paper §III-C, docs/methods.md#sindy-optimizers): tune λ and T, fit,
score, extract f_rb.

``fit_sindy`` is a function of a :class:`~dlonid.dataset.Dataset` and a
:class:`~dlonid.config.SindyConfig`; its only side effect is the Optuna study in the SQLite
storage it is given (so a tuning run can be interrupted and resumed). Files are written by
:mod:`dlonid.sindy.io`.

Choices the paper leaves open, made here:

* Optuna's objective is the validation one-step error of the ZOH model
  y_{k+1} = y_k + Δt f_s(y_k, u_k) as a skill score against persistence (ŷ_{k+1} = y_k):
  ½ (e_trans / e_trans⁰ + e_rot / e_rot⁰). It is dimensionless, so metres and radians need no
  arbitrary exchange rate.
* All outputs are fitted, the held terminal's too (its ẏ ≈ u is what a rollout needs); the
  errors and R² are over the free terminals only.
* Translational one-step error: mean over samples and free terminals of the Euclidean position
  error (m); rotational: mean absolute wrapped angle error (rad). Reported on the test split.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
import warnings
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dlonid import paper
from dlonid.atomic import json_safe
from dlonid.config import SindyConfig
from dlonid.dataset import Dataset
from dlonid.errors import DataError, RunError
from dlonid.locks import exclusive
from dlonid.sindy.library import polynomial_powers, theta
from dlonid.sindy.model import SindyModel
from dlonid.sindy.optimizer import CompressedProblem, make_optimizer
from dlonid.sindy.per_terminal import fit_per_terminal
from dlonid.sindy.rigid import (
    RigidBodyTerm,
    average_r2,
    extract_rigid_body,
    free_terminals,
    r2_per_output,
)
from dlonid.sindy.score import (
    library_inputs,
    one_step_errors,
    rollout,
    split_errors,
)
from dlonid.tuning import fail_orphans, trial_index, trial_seeds
from dlonid.tuning import storage as tuning_storage

log = logging.getLogger("dlonid")

# Paper values (Table I row 4 and §III-C), for the record beside ours.
PAPER = paper.SINDY


# ----------------------------------------------------------------------------- checks and data
def check_dataset(ds: Dataset, where: str = "dataset") -> None:
    """Refuse a dataset the stage cannot use (DataError, exit 2), saying what to do."""
    counts = {name: ds.indices(name).size for name in ("train", "validation", "test")}
    empty = [name for name, c in counts.items() if c == 0]
    if empty:
        raise DataError(
            f"{where}: {ds.n_trajectories} trajectories give an empty {' and '.join(empty)} "
            f"split (train {counts['train']}, validation {counts['validation']}, test "
            f"{counts['test']}); fit-sindy needs at least one trajectory in each: collect more "
            "(collect.n_trajectories, at least 3)")
    if ds.n_steps < 2:
        raise DataError(f"{where}: trajectories have {ds.n_steps} sample(s); one-step errors "
                        "need at least 2: collect longer trajectories")
    va = ds.subset("validation")
    e0 = one_step_errors(va.y, np.zeros_like(va.y), ds.dt, ds.n_terminals, ds.held_terminal)
    if not min(e0) > 0:
        raise DataError(f"{where}: the free terminals of the validation split never move "
                        f"(persistence one-step error {e0[0]:g} m, {e0[1]:g} rad), so "
                        "fit-sindy's skill score is undefined: check /y, or collect again")


def _finite_or_inf(x: float) -> float:
    return x if math.isfinite(x) else math.inf


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True)
class SindyResult:
    """Everything the stage found; :func:`dlonid.sindy.io.write_artifacts` writes it."""

    model: SindyModel
    rigid: RigidBodyTerm
    metrics: dict[str, Any]
    rollout_t: np.ndarray
    rollout_u: np.ndarray
    rollout_y: np.ndarray
    rollout_pred: np.ndarray
    trials: list[dict[str, Any]] = field(default_factory=list)


# ----------------------------------------------------------------------------- fitting
def fit_pysindy(ds: Dataset, degree: int, optimizer: Any) -> tuple[np.ndarray, np.ndarray]:
    """Fit ẏ = Θ(y, u)Ξ with pysindy on all of ``ds``'s trajectories (pass a split's subset).

    Trajectories go in as lists (a concatenated array would be differentiated across seams;
    here ẏ is given, but the lists also keep pysindy's validation per trajectory), with ``t``
    and u as 2-D arrays. Returns (Ξ (n_features, 3 n_t), powers (n_features, 3 n_t + 3)).
    """
    import pysindy as ps

    names = [*ds.output_names, *ds.input_names]
    model = ps.SINDy(optimizer=optimizer, feature_library=ps.PolynomialLibrary(degree=degree))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "eliminated all coefficients"
        model.fit([np.asarray(a) for a in ds.y], t=[np.asarray(ds.t)] * ds.n_trajectories,
                  x_dot=[np.asarray(a) for a in ds.ydot],
                  u=[np.asarray(a) for a in ds.u], feature_names=names)
    powers = np.asarray(model.feature_library.powers_, dtype=np.int64)
    return np.asarray(model.coefficients(), dtype=float).T.copy(), powers


def study_key(ds: Dataset, cfg: SindyConfig, seed: int) -> str:
    """A name for the Optuna study: the data, the sampler's seed and every setting that changes
    a trial (not the budget), so a re-run resumes the same study and a changed one starts
    afresh."""
    h = hashlib.sha256()
    for a in (ds.y, ds.ydot, ds.u, ds.split):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr(ds.dt).encode())
    settings = cfg.model_dump(mode="json", exclude={"n_trials", "rollout_s", "c_estimate",
                                                    "rollout_trajectory"})
    # "sampler": how trials are drawn (v2: a TPE sampler seeded per trial index); trials drawn
    # another way are not resumed as if comparable.
    h.update(json.dumps({**settings, "seed": seed, "sampler": 2}, sort_keys=True).encode())
    return f"fit-sindy-{cfg.optimizer}-d{cfg.degree}-{h.hexdigest()[:16]}"


def _optimizer(cfg: SindyConfig, lam: float, threshold: float) -> Any:
    return make_optimizer(cfg.optimizer, lam, threshold, max_iter=cfg.max_iter,
                          unbias=cfg.unbias, lasso_max_steps=cfg.lasso_max_steps)


def compressed_training_problem(ds: Dataset, degree: int) -> CompressedProblem:
    """The training split's Θ and Ẏ, compressed once (the cache every trial fits on)."""
    tr = ds.subset("train")
    m = 3 * ds.n_terminals
    powers = polynomial_powers(m + 3, degree)
    return CompressedProblem.from_arrays(
        theta(library_inputs(tr), powers).reshape(-1, powers.shape[0]), tr.ydot.reshape(-1, m))


def _objective(ds: Dataset, cfg: SindyConfig, problem: CompressedProblem,
               Theta_val: np.ndarray, e0: tuple[float, float]
               ) -> Callable[[Any], float]:
    """A trial's objective: fit at its (λ, T), the validation one-step skill (dimensionless)."""
    va = ds.subset("validation")

    def objective(trial: Any) -> float:
        lam = trial.suggest_float("lam", *cfg.lam_range, log=True)
        T = trial.suggest_float("T", *cfg.threshold_range, log=True)
        Xi = problem.fit(_optimizer(cfg, lam, T))
        with np.errstate(over="ignore", invalid="ignore"):
            trans, rot = one_step_errors(va.y, Theta_val @ Xi, ds.dt, ds.n_terminals,
                                         ds.held_terminal)
        trial.set_user_attr("n_terms", int(np.count_nonzero(Xi)))
        trial.set_user_attr("trans_err_m", _finite_or_inf(trans))
        trial.set_user_attr("rot_err_rad", _finite_or_inf(rot))
        return _finite_or_inf(0.5 * (trans / e0[0] + rot / e0[1]))

    return objective


def _paper_trial(cfg: SindyConfig) -> bool:
    lo_l, hi_l = cfg.lam_range
    lo_t, hi_t = cfg.threshold_range
    return (cfg.paper_trial and lo_l <= PAPER["lambda"] <= hi_l
            and lo_t <= PAPER["threshold"] <= hi_t)


def _run_trials(study: Any, cfg: SindyConfig, seed: int, objective: Callable[[Any], float],
                progress: Callable[[int, int], None] | None) -> int:
    """Ask and tell trials until ``cfg.n_trials`` are finished; returns how many ran here.

    Trial k (:func:`~dlonid.tuning.trial_index`) is sampled by a TPE sampler seeded from
    (seed, k) (:func:`~dlonid.tuning.trial_seeds`), and trial 0 is the paper's (λ, T) when it
    is in range: the study goes on as if never interrupted. A trial that raises (an interrupt
    too) is told FAIL and redone, with the same k, by the next run."""
    import optuna

    ran = 0
    while True:
        n_done, k = trial_index(study.get_trials(deepcopy=False))
        if progress is not None:
            progress(min(n_done, cfg.n_trials), cfg.n_trials)
        if k >= cfg.n_trials:
            return ran
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study.sampler = optuna.samplers.TPESampler(
                seed=trial_seeds(seed, "sindy", k)[0], multivariate=True)
        if k == 0 and _paper_trial(cfg):
            # The paper's (λ, T) first, so our choice is compared with it in the record.
            study.enqueue_trial({"lam": PAPER["lambda"], "T": PAPER["threshold"]})
        trial = study.ask()
        trial.set_user_attr("k", k)
        try:
            value = objective(trial)
        except BaseException:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            raise
        study.tell(trial, value)
        ran += 1


def tune(ds: Dataset, cfg: SindyConfig, seed: int, storage: str | None,
         progress: Callable[[int, int], None] | None = None,
         problem: CompressedProblem | None = None
         ) -> tuple[dict[str, float], list[dict[str, Any]], dict[str, Any]]:
    """Choose λ and T with Optuna (TPE seeded per trial) on the validation one-step skill.

    Each trial fits the compressed training problem (:class:`CompressedProblem`, built once)
    and predicts the validation rates with a cached Θ_val: a trial costs milliseconds.
    ``storage`` is an Optuna storage URL (SQLite in the stage; None: in memory); trials already
    in it count towards ``cfg.n_trials``, so an interrupted run resumes, to the same trials and
    choice as an uninterrupted one (:func:`_run_trials`). Trials a killed run left RUNNING are
    marked FAIL first: the caller must be the only run on the storage (the stage holds
    ``sindy/.lock``). ``problem`` is the cache, if already made
    (:func:`compressed_training_problem`).

    Returns
    -------
    (best params {"lam", "T"}, all complete trials as dicts, tuning info). A trial's
    ``number`` is its index k, which an interruption does not shift (Optuna's own number
    counts failed trials too).
    """
    import optuna

    va = ds.subset("validation")
    powers = polynomial_powers(3 * ds.n_terminals + 3, cfg.degree)
    t0 = time.perf_counter()
    if problem is None:
        problem = compressed_training_problem(ds, cfg.degree)
    Theta_val = theta(library_inputs(va), powers)
    e0 = one_step_errors(va.y, np.zeros_like(va.y), ds.dt, ds.n_terminals, ds.held_terminal)
    cache_s = time.perf_counter() - t0

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name=study_key(ds, cfg, seed),
                                storage=None if storage is None else tuning_storage(storage),
                                direction="minimize", load_if_exists=True)
    fail_orphans(study)
    n_done, _ = trial_index(study.get_trials(deepcopy=False))
    if n_done:
        log.info("fit-sindy: resuming Optuna study %s: %d trial(s) done, %d to go",
                 study.study_name, n_done, max(0, cfg.n_trials - n_done))
    t1 = time.perf_counter()
    ran = _run_trials(study, cfg, seed, _objective(ds, cfg, problem, Theta_val, e0), progress)
    tune_s = time.perf_counter() - t1
    complete = sorted((t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE),
                      key=lambda t: t.user_attrs.get("k", t.number))
    if not complete:
        raise RunError("fit-sindy: no Optuna trial completed; run with -v to see why")
    trials = [{**t.user_attrs, "number": t.user_attrs.get("k", t.number), "lam": t.params["lam"],
               "T": t.params["T"], "value": t.value} for t in complete]
    best = min(trials, key=lambda t: (t["value"], t["number"]))
    info = {"study_name": study.study_name, "n_trials": len(complete),
            "best_trial": best["number"], "best_value": best["value"], "new_trials": ran,
            "validation_cache_s": round(cache_s, 3),
            "s_per_trial": round(tune_s / ran, 5) if ran else None,
            "persistence_val": {"trans_err_m": e0[0], "rot_err_rad": e0[1]}}
    return {"lam": best["lam"], "T": best["T"]}, trials, info


def fit_sindy(ds: Dataset, cfg: SindyConfig, seed: int, storage: str | None = None,
              progress: Callable[[int, int], None] | None = None,
              where: str = "dataset", lock: Path | None = None) -> SindyResult:
    """The whole stage: tune, refit with pysindy, score on the test split, extract f_rb.

    Parameters
    ----------
    ds : any schema-v1 dataset (any n_t, any held terminal, any n_steps ≥ 2, each split
        non-empty).
    cfg : the study's ``sindy`` section.
    seed : root seed of the per-trial seeds of Optuna's TPE sampler.
    storage : Optuna storage URL (None: in memory, not resumable).
    progress : ``update(done, total)`` over the trials.
    where : the dataset's name in error messages (its path).
    lock : a lock file held while tuning: a second run on the same storage is refused
        (InputError, exit 2) instead of adding trials beyond the budget or marking this run's
        trials failed. The stage passes None: it holds ``sindy/.lock`` itself, around the fit
        and the writing of its result.
    """
    check_dataset(ds, where)
    t0 = time.perf_counter()
    with exclusive(lock, "fit-sindy") if lock is not None else nullcontext():
        problem = compressed_training_problem(ds, cfg.degree)
        compress_s = time.perf_counter() - t0
        best, trials, tuning = tune(ds, cfg, seed, storage, progress, problem)
    lam, T = best["lam"], best["T"]
    t1 = time.perf_counter()
    model = final_fit(ds, cfg, lam, T)
    fit_s = time.perf_counter() - t1
    # the compressed problem's coefficients, compared with pysindy's as a check of the
    # tuning shortcut
    Xi_cached = problem.fit(_optimizer(cfg, lam, T))
    Xi_terminal = fit_per_terminal(ds.subset("train"), model.powers,
                                   lambda: _optimizer(cfg, lam, T))
    rigid = extract_rigid_body(model.Xi, model.powers, ds.n_terminals, ds.held_terminal, ds.y,
                               ds.u, ds.ydot, headline=cfg.c_estimate, Xi_terminal=Xi_terminal)
    roll, arrays = rollout(model, ds, cfg)
    metrics = _metrics(ds, cfg, seed, model, rigid, problem, roll, tuning, Xi_cached,
                       {"compress": round(compress_s, 3), "final_fit": round(fit_s, 3),
                        "total": round(time.perf_counter() - t0, 3)})
    return SindyResult(model=model, rigid=rigid, metrics=metrics, rollout_t=arrays["t"],
                       rollout_u=arrays["u"], rollout_y=arrays["y"],
                       rollout_pred=arrays["pred"], trials=trials)


def final_fit(ds: Dataset, cfg: SindyConfig, lam: float, T: float) -> SindyModel:
    """The reported model: pysindy's own fit at the chosen (λ, T) on the training split.

    Raises
    ------
    RunError : the installed pysindy orders the library's features otherwise than dlonid.
    """
    Xi, powers = fit_pysindy(ds.subset("train"), cfg.degree, _optimizer(cfg, lam, T))
    if not np.array_equal(powers, polynomial_powers(3 * ds.n_terminals + 3, cfg.degree)):
        raise RunError("fit-sindy: pysindy's library order differs from dlonid's; the "
                       "installed pysindy is not the supported 2.1")
    info = {"optimizer": cfg.optimizer, "degree": cfg.degree, "lambda": lam, "threshold": T,
            "unbias": cfg.unbias}
    return SindyModel(Xi=Xi, powers=powers, output_names=tuple(ds.output_names),
                      input_names=tuple(ds.input_names), held_terminal=ds.held_terminal,
                      dt=ds.dt, info=info)


def _at_paper_params(ds: Dataset, cfg: SindyConfig, problem: CompressedProblem,
                     powers: np.ndarray) -> dict[str, Any]:
    """The paper's (λ, T) with our data and optimizer, for the record beside our choice."""
    te = ds.subset("test")
    Xi_paper = problem.fit(_optimizer(cfg, PAPER["lambda"], PAPER["threshold"]))
    with np.errstate(over="ignore", invalid="ignore"):
        e_paper = one_step_errors(te.y, theta(library_inputs(te), powers) @ Xi_paper, ds.dt,
                                  ds.n_terminals, ds.held_terminal)
    return {"lambda": PAPER["lambda"], "threshold": PAPER["threshold"],
            "n_terms": int(np.count_nonzero(Xi_paper)),
            "one_step": {"trans_err_m": e_paper[0], "rot_err_rad": e_paper[1],
                         "split": "test"}}


def _metrics(ds: Dataset, cfg: SindyConfig, seed: int, model: SindyModel,
             rigid: RigidBodyTerm, problem: CompressedProblem, roll: dict[str, Any],
             tuning: dict[str, Any], Xi_cached: np.ndarray, time_s: dict[str, float]
             ) -> dict[str, Any]:
    """fit-sindy's metrics.json (docs/formats.md#sindy keys), without the provenance."""
    Xi, powers = model.Xi, model.powers
    errors = split_errors(model, ds)
    r2_model = r2_per_output(ds.ydot, model.predict_ydot(ds.y, ds.u))
    r2_model_trans, r2_model_rot = average_r2(r2_model, ds.n_terminals, ds.held_terminal)
    c_est = {name: np.asarray(v, dtype=float).tolist() for name, v in rigid.C_estimates.items()}
    # strict JSON in memory too (NaN/inf as None): callers read the dict as the file has it
    return json_safe({
        "degree": cfg.degree, "optimizer": cfg.optimizer, "lambda": model.info["lambda"],
        "threshold": model.info["threshold"], "n_terms": model.n_terms,
        "n_features": int(powers.shape[0]), "n_outputs": 3 * ds.n_terminals,
        "unbias": cfg.unbias,
        "lambda_units": ("L1 weight against the sum of squared residuals over the training "
                         "samples (paper eq.)" if cfg.optimizer == "stlasso" else
                         "pysindy STLSQ alpha: ridge weight on the squared coefficients "
                         "against the sum of squared residuals over the training samples"),
        "one_step": {**errors["test"], "split": "test"},
        "one_step_by_split": errors,
        "at_paper_params": _at_paper_params(ds, cfg, problem, powers),
        "rigid_body": {
            "C": np.asarray(rigid.C, dtype=float).tolist(), "C_estimates": c_est,
            "C_headline": cfg.c_estimate,
            "r2_trans": rigid.r2_trans, "r2_rot": rigid.r2_rot,
            "r2_per_output": np.asarray(rigid.r2, dtype=float).tolist(),
            "r2_scaled_trans": rigid.r2_scaled_trans, "r2_scaled_rot": rigid.r2_scaled_rot,
            "n_res_terms": rigid.n_res_terms, "held_terminal": ds.held_terminal,
            "free_terminals": free_terminals(ds.n_terminals, ds.held_terminal),
            "bilinear_features_in_library": cfg.degree >= 2,
        },
        "model_r2": {"trans": r2_model_trans, "rot": r2_model_rot,
                     "per_output": np.asarray(r2_model, dtype=float).tolist()},
        "rollout": roll,
        "tuning": {**tuning, "objective": "0.5*(trans/trans_persistence + rot/rot_persistence)"
                   " on the validation split", "lam_range": list(cfg.lam_range),
                   "threshold_range": list(cfg.threshold_range), "seed": seed},
        "cache_check": {"max_abs_diff": float(np.max(np.abs(Xi - Xi_cached))),
                        "same_support": bool(np.array_equal(Xi != 0, Xi_cached != 0))},
        "n_trajectories": {s: int(ds.indices(s).size) for s in ("train", "validation", "test")},
        "n_steps": ds.n_steps, "dt": ds.dt,
        "time_s": time_s,
        "paper": PAPER,
    })

"""`dlonid calibrate` (issue #11): search a DLON's material for target behaviour statistics.

Each trial draws material parameters (:class:`dlonid.config.CalibrateSearch`), builds the
candidate DLON, checks the stiff-DLO property (:func:`dlonid.stiffness.check_stiff_dlo`) and,
if it holds, runs a short collection on the real collect code path
(:func:`dlonid.collect.run_trajectories`, the same seed for every trial, so candidates see the
same inputs and trims) and scores it:

    D = ((R²_trans − T_trans) / tol_trans)² + ((R²_rot − T_rot) / tol_rot)²
        [+ ((excursion − T_exc) / tol_exc)²],

with R² computed exactly as fit-sindy reports it (f_rb against ẏ over the whole dataset,
averaged over the free terminals: :mod:`dlonid.sindy.rigid`). A candidate that is not a stiff
DLON or diverges is infeasible: it completes with the value ``PENALTY + log10(1 + worst
settle deviation / tol)`` (so TPE learns to avoid it) and its reason as a trial attribute;
it is never the best.

Trials are Optuna TPE, each with its own sampler seed derived from (seed, k), stored in
``<workdir>/calibrate/optuna.db``: a re-run with more trials continues the same study, and its
first trials are unchanged (as :mod:`dlonid.maps.tune`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import TrialState
from pydantic import ValidationError

from dlonid.collect import CollectJob, assemble, run_trajectories
from dlonid.config import (
    CalibrateConfig,
    CollectConfig,
    DlonConfig,
    SimConfig,
    config_sha256,
)
from dlonid.config.loading import format_validation
from dlonid.errors import DivergenceError, InputError, RunError
from dlonid.locks import exclusive
from dlonid.paths import check_sqlite, make_dir, sqlite_url
from dlonid.sindy.rigid import average_r2, r2_per_output, rigid_body_rates
from dlonid.stiffness import check_stiff_dlo
from dlonid.tuning import fail_orphans, storage, trial_seeds

log = logging.getLogger("dlonid")

#: Value of an infeasible trial (not a stiff DLON, or diverged); feasible values are far below.
PENALTY = 1.0e4


@dataclass(frozen=True)
class CalibrateProblem:
    """Everything a trial needs: the base DLON, the physics, the protocol and the settings."""

    base: DlonConfig
    sim: SimConfig
    collect: CollectConfig
    cfg: CalibrateConfig

    @property
    def held(self) -> int:
        return self.collect.held_terminal

    def key(self) -> str:
        """Hash of everything a trial's value depends on (not ``n_trials`` nor ``jobs``)."""
        c = self.collect.model_dump(mode="json")
        c.pop("jobs")
        cfg = self.cfg.model_dump(mode="json", exclude={"n_trials", "name", "evaluate_base"})
        cfg["protocol"].pop("jobs")
        for lever in _LEVERS:  # unset new levers keep the keys (and the studies) of before
            if cfg["search"].get(lever) is None:
                cfg["search"].pop(lever, None)
        if cfg["stdlo"].get("tol_rad") is None:
            cfg["stdlo"].pop("tol_rad", None)
        return config_sha256({"base": self.base.model_dump(mode="json"), "collect": c,
                              "sim": self.sim.model_dump(mode="json"), "cfg": cfg})


def protocol_collect(study_collect: CollectConfig, cfg: CalibrateConfig) -> CollectConfig:
    """The study's collect settings with the calibration protocol's changes (validated)."""
    p = cfg.protocol
    d = study_collect.model_dump()
    d.update(n_trajectories=p.n_trajectories, jobs=p.jobs)
    if p.duration_s is not None:
        d["duration_s"] = p.duration_s
    if p.trim_s is not None:
        d["trim_s"] = p.trim_s
    try:
        return CollectConfig.model_validate(d)
    except ValidationError as exc:
        raise InputError(format_validation(
            Path("calibrate protocol (the study's collect with protocol.*)"), exc)) from exc


def check_targets(problem: CalibrateProblem) -> None:
    """Refuse targets no candidate can reach (beyond the [0, 1] range the config checks)."""
    t, s = problem.cfg.targets, problem.cfg.search
    if t.joint_excursion_rad is not None:
        limit = (s.joint_limit_deg[1] if s.joint_limit_deg is not None else
                 max(b.joint_limit_deg for b in problem.base.branches))
        reach = 2.0 * math.radians(limit)
        if t.joint_excursion_rad - t.tol_excursion_rad > reach:
            raise InputError(f"joint_excursion_rad = {t.joint_excursion_rad:g} rad cannot be "
                             f"reached: a joint's peak-to-peak is at most twice its limit, "
                             f"{reach:.3f} rad with joint limits up to {limit:g} deg")
    if t.r2_trans >= 1.0 and t.r2_rot < 1.0 - t.tol_rot:
        raise InputError("r2_trans = 1 with r2_rot below 1: translation exactly rigid means "
                         "every free terminal keeps its place relative to the held one, which "
                         "a bending DLON with non-rigid rotation does not; lower r2_trans")


#: Search ranges added for the soft lead and the dragging terminal (2026-12-15).
_LEVERS = ("tip_links", "tip_stiffness_scale", "terminal_drag_linear", "terminal_drag_angular",
           "terminal_mass", "swivel_stiffness")


def _sig(x: float, digits: int = 4) -> float:
    """``x`` rounded to ``digits`` significant digits (the written DLON is the evaluated one)."""
    return float(f"{x:.{digits - 1}e}")


def suggest(trial: optuna.Trial, problem: CalibrateProblem) -> dict[str, float]:
    """Draw one trial's parameters (log-uniform within each non-null range)."""
    s, params = problem.cfg.search, {}
    for name in ("stiffness_scale", "damping_scale", "drag_linear", "drag_angular",
                 "friction_scale", "joint_limit_deg", *_LEVERS[1:]):
        rng = getattr(s, name)
        if rng is not None:
            params[name] = trial.suggest_float(name, *rng, log=True)
    if s.tip_links is not None:
        params["tip_links"] = trial.suggest_int("tip_links", *s.tip_links)
    if s.stiffness_ratio is not None:
        for b in problem.base.branches[1:]:
            name = f"stiffness_ratio.{b.name}"
            params[name] = trial.suggest_float(name, *s.stiffness_ratio, log=True)
    return {k: v if k == "tip_links" else _sig(v) for k, v in params.items()}


def candidate(base: DlonConfig, params: dict[str, float], name: str | None = None
              ) -> DlonConfig:
    """The base DLON with ``params`` applied (names as :func:`suggest` gives them).

    EI_i = base EI_i × stiffness_scale × stiffness_ratio.<branch i> (1 for the first branch);
    damping and joint friction are scaled; ``joint_limit_deg`` is set on every branch;
    ``drag_linear`` is set and the angular drag follows it (base ratio) unless
    ``drag_angular`` is given."""
    d = base.model_dump()
    scale = params.get("stiffness_scale", 1.0)
    for b in d["branches"]:
        b["bending_stiffness"] = _sig(b["bending_stiffness"] * scale *
                                      params.get(f"stiffness_ratio.{b['name']}", 1.0))
        b["damping"] = _sig(b["damping"] * params.get("damping_scale", 1.0))
        b["joint_friction"] = _sig(b["joint_friction"] * params.get("friction_scale", 1.0))
        if "joint_limit_deg" in params:
            b["joint_limit_deg"] = params["joint_limit_deg"]
    _apply_levers(d, params)
    if "drag_linear" in params:
        lin0, ang0 = d["drag"]["linear"], d["drag"]["angular"]
        d["drag"]["linear"] = params["drag_linear"]
        d["drag"]["angular"] = params.get(
            "drag_angular", _sig(ang0 * params["drag_linear"] / lin0) if lin0 > 0 else ang0)
    elif "drag_angular" in params:
        d["drag"]["angular"] = params["drag_angular"]
    d["name"] = name or f"{base.name}_cal"
    d["description"] = f"{base.name} calibrated by `dlonid calibrate`: {base.description}"
    return DlonConfig.model_validate(d)


def _apply_levers(d: dict[str, Any], params: dict[str, float]) -> None:
    """Apply the soft-lead and terminal parameters to the DLON dump ``d`` (in place).

    ``tip_links`` / ``tip_stiffness_scale`` set the tip of every branch but the first (a
    branch without one gets 1 link, scale 1 for what is not given). The first branch ends in
    the terminal the paper's protocol holds, as for ``stiffness_ratio``: a soft lead there
    would hang the whole network from the gripper on a weak spring (measured: the stiff-DLO
    relaxation slows from ~4 s to ~13 s and R²_trans drops to 0.56). ``swivel_stiffness``
    gives the terminals of the same branches a swivel (Branch.swivel) of that stiffness.
    ``terminal_drag_*`` and ``terminal_mass`` set the terminal's."""
    if "tip_links" in params or "tip_stiffness_scale" in params:
        for b in d["branches"][1:]:
            tip = dict(b.get("tip") or {"links": 1, "bending_stiffness_scale": 1.0})
            if "tip_links" in params:
                tip["links"] = min(int(params["tip_links"]), b["links"])
            if "tip_stiffness_scale" in params:
                tip["bending_stiffness_scale"] = params["tip_stiffness_scale"]
            b["tip"] = tip
    if "swivel_stiffness" in params:
        for b in d["branches"][1:]:
            b["swivel"] = {**(b.get("swivel") or {}), "stiffness": params["swivel_stiffness"]}
    term = d["terminal"]
    if "terminal_mass" in params:
        term["mass"] = params["terminal_mass"]
    if "terminal_drag_linear" in params or "terminal_drag_angular" in params:
        drag = dict(term.get("drag") or {"linear": 0.0, "angular": 0.0})
        for key in ("linear", "angular"):
            if f"terminal_drag_{key}" in params:
                drag[key] = params[f"terminal_drag_{key}"]
        term["drag"] = drag


def behaviour(dlon: DlonConfig, problem: CalibrateProblem) -> dict[str, Any]:
    """Collect the protocol on ``dlon`` and measure what the targets are about.

    Returns
    -------
    dict: ``r2_trans``, ``r2_rot`` (fit-sindy's rigid-body R², whole dataset, free terminals),
    ``r2_per_output`` (3 n_t,), ``joint_excursion_rad`` (median over trajectories and joints of
    each joint's peak-to-peak angle, rad) and ``seconds``. Raises DivergenceError.
    """
    t0 = time.monotonic()
    job = CollectJob(dlon=dlon, sim=problem.sim, collect=problem.collect, seed=problem.cfg.seed)
    results: dict[int, dict[str, np.ndarray]] = {}
    run_trajectories(job, list(range(problem.collect.n_trajectories)), problem.collect.jobs,
                     lambda i, r: results.__setitem__(i, r))
    ds = assemble(job, results, {})
    r2 = r2_per_output(ds.ydot, rigid_body_rates(ds.y, ds.u, ds.held_terminal))
    trans, rot = average_r2(r2, ds.n_terminals, ds.held_terminal)
    if ds.x is None:  # assemble keeps every trajectory's states; a dataset without is a bug
        raise RunError("calibrate: the collected dataset has no states x")
    q = ds.x[..., 3:]
    return {"r2_trans": trans, "r2_rot": rot, "r2_per_output": r2.tolist(),
            "joint_excursion_rad": float(np.median(np.ptp(q, axis=1))),
            "seconds": round(time.monotonic() - t0, 2)}


def distance(measured: dict[str, Any], cfg: CalibrateConfig) -> float:
    """The objective D: squared tolerance-scaled distance of ``measured`` from the targets."""
    t = cfg.targets
    d = ((measured["r2_trans"] - t.r2_trans) / t.tol_trans) ** 2
    d += ((measured["r2_rot"] - t.r2_rot) / t.tol_rot) ** 2
    if t.joint_excursion_rad is not None:
        d += ((measured["joint_excursion_rad"] - t.joint_excursion_rad) / t.tol_excursion_rad) ** 2
    return float(d) if math.isfinite(d) else PENALTY


def evaluate(dlon: DlonConfig, problem: CalibrateProblem) -> dict[str, Any]:
    """Score one DLON: the stiff-DLO check, then (if it holds) the behaviour and D.

    Returns a JSON-ready dict with ``value``, ``feasible``, ``reason``, ``stdlo`` and, when the
    collection ran, the :func:`behaviour` fields."""
    st_cfg = problem.cfg.stdlo
    st = check_stiff_dlo(dlon, problem.sim, held=problem.held,
                         n_perturbations=st_cfg.n_perturbations,
                         amplitude_rad=st_cfg.amplitude_rad, settle_s=st_cfg.settle_s,
                         tol_m=st_cfg.tol_m, hold_s=st_cfg.hold_s, tol_rad=st_cfg.tol_rad,
                         seed=st_cfg.seed)
    out: dict[str, Any] = {"stdlo": st.summary(), "feasible": st.passed,
                           "reason": "" if st.passed else f"not a stiff DLON: {st.reason}"}
    if st.passed or problem.cfg.evaluate_base and dlon == problem.base:
        try:
            out.update(behaviour(dlon, problem))
        except DivergenceError as exc:
            out.update(feasible=False, reason=f"collection diverged: {exc}")
    if out["feasible"]:
        out["value"] = distance(out, problem.cfg)
    else:
        worst = st.worst_m if math.isfinite(st.worst_m) else 1e3
        out["value"] = PENALTY + math.log10(1.0 + worst / st_cfg.tol_m)
    return out


def trial_seed(seed: int, k: int) -> int:
    """Sampler seed of trial index ``k`` (an independent stream per (seed, k), as fit-maps)."""
    return trial_seeds(seed, "calibrate", k)[0]


def _open_study(url: str, name: str) -> optuna.Study:
    """Create or load the study; trials left RUNNING by a killed run become FAIL (redone)."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    st = storage(url)
    study = optuna.create_study(study_name=name, storage=st, direction="minimize",
                                load_if_exists=True)
    fail_orphans(study)
    return study


def _run_trial(name: str, url: str, problem: CalibrateProblem, k: int) -> None:
    sampler = optuna.samplers.TPESampler(seed=trial_seed(problem.cfg.seed, k), multivariate=True,
                                         n_startup_trials=problem.cfg.n_startup_trials)
    study = optuna.load_study(study_name=name, storage=storage(url), sampler=sampler)
    trial = study.ask()
    trial.set_user_attr("k", k)
    t0 = time.monotonic()
    try:
        params = suggest(trial, problem)
        result = evaluate(candidate(problem.base, params, problem.cfg.name), problem)
    except BaseException:
        study.tell(trial, state=TrialState.FAIL)  # an interrupted trial is redone on resume
        raise
    result["seconds_total"] = round(time.monotonic() - t0, 2)
    for key in ("feasible", "reason", "r2_trans", "r2_rot", "joint_excursion_rad",
                "seconds_total"):
        if key in result:
            trial.set_user_attr(key, result[key])
    trial.set_user_attr("stdlo_worst_m", result["stdlo"]["worst_m"])
    trial.set_user_attr("stdlo_worst_heading_rad", result["stdlo"]["worst_heading_rad"])
    trial.set_user_attr("rounded_params", params)
    study.tell(trial, result["value"])
    log.info("calibrate: trial %d: %s (%.0f s)", trial.number,
             f"R² {result['r2_trans']:.3f} / {result['r2_rot']:.3f}, D = {result['value']:.3g}"
             if result["feasible"] else result["reason"][:120], result["seconds_total"])


def run_trials(study: optuna.Study, url: str, problem: CalibrateProblem,
               progress: Callable[[int, int], None] | None = None) -> int:
    """Run trials until ``cfg.n_trials`` are complete in ``study`` (stored at ``url``); returns
    how many this call ran."""
    n, ran = problem.cfg.n_trials, 0
    while True:
        trials = study.get_trials(deepcopy=False)
        done = sum(t.state == TrialState.COMPLETE for t in trials)
        if progress is not None:
            progress(min(done, n), n)
        if done >= n:
            return ran
        _run_trial(study.study_name, url, problem, done)
        ran += 1


@dataclass
class CalibrateResult:
    """The outcome: the best feasible DLON, its scores, the base DLON's, and the study."""

    dlon: DlonConfig
    best: dict[str, Any]
    base: dict[str, Any] | None
    study: optuna.Study
    problem: CalibrateProblem
    new_trials: int = 0


def _best(study: optuna.Study) -> optuna.trial.FrozenTrial:
    feasible = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if t.user_attrs.get("feasible")]
    if not feasible:
        raise RunError("calibrate: no trial gave a stiff, non-diverging DLON; widen the search "
                       "(stiffer, less drag) or raise the trial budget (--trials); trials.csv "
                       "says why each failed")
    return min(feasible, key=lambda t: (t.value, t.user_attrs["k"]))


def calibrate(problem: CalibrateProblem, folder: Path,
              progress: Callable[[int, int], None] | None = None) -> CalibrateResult:
    """Run (or resume) the calibration in ``folder`` (its ``optuna.db``); the best feasible
    trial's DLON, scored again (the same numbers: everything is seeded), is the result."""
    check_targets(problem)
    folder = Path(folder)
    make_dir(folder)
    check_sqlite(folder / "optuna.db", "calibrate")
    url = sqlite_url(folder / "optuna.db")
    # A second calibrate on the folder would mark this one's running trials as failed.
    with exclusive(folder / ".lock", "calibrate"):
        study = _open_study(url, f"calibrate-{problem.key()[:16]}")
        base = None
        if problem.cfg.evaluate_base:
            base = study.user_attrs.get("base")
            if base is None:
                log.info("calibrate: scoring the base DLON %s on the protocol",
                         problem.base.name)
                base = evaluate(problem.base, problem)
                study.set_user_attr("base", base)
        ran = run_trials(study, url, problem, progress)
        best = _best(study)
        dlon = candidate(problem.base, best.user_attrs["rounded_params"], problem.cfg.name)
        scores = {"number": best.user_attrs["k"], "value": best.value, "params": dict(best.params),
                  "rounded_params": best.user_attrs["rounded_params"],
                  **{k: best.user_attrs.get(k) for k in ("r2_trans", "r2_rot",
                                                         "joint_excursion_rad",
                                                         "stdlo_worst_m",
                                                         "stdlo_worst_heading_rad")}}
    return CalibrateResult(dlon=dlon, best=scores, base=base, study=study, problem=problem,
                           new_trials=ran)


def load_config(targets: str | None, overrides: dict[str, Any]) -> CalibrateConfig:
    """The calibration settings: the file ``targets`` (a shipped NAME:
    dlonid/configs/calibrate/NAME.yaml, or a path; None: the defaults) with dotted
    ``overrides`` (``targets.r2_rot``, ``n_trials``) from the command line.
    Errors (an R² target outside [0, 1], a missing target) are ConfigError."""
    from dlonid.config import load_model, read_yaml, resolve_config_path, set_dotted

    path = resolve_config_path(targets, "calibrate") if targets else Path("(command line)")
    data = read_yaml(path) if targets else {}
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping of keys at the top level")
    set_dotted(data, overrides)
    if "targets" not in data:
        raise InputError("calibrate needs targets: --r2-trans X --r2-rot Y, or --targets FILE "
                         "with a `targets:` section (e.g. dlonid/configs/calibrate/paper3.yaml)")
    return load_model(path, CalibrateConfig, data)

"""What `dlonid calibrate` writes: the calibrated DLON (a valid DLON YAML whose comment header
states the targets, the values reached, the seed and the command), ``metrics.json`` and
``trials.csv``; every file atomically."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml
from optuna.trial import TrialState

from dlonid.atomic import write_csv, write_json, write_text
from dlonid.calibrate import CalibrateResult
from dlonid.config import CalibrateConfig, DlonConfig, Study
from dlonid.paths import check_final_paths
from dlonid.provenance import created_utc
from dlonid.stages import StageOptions

log = logging.getLogger("dlonid.calibrate")

TRIAL_COLUMNS = ("number", "state", "value", "feasible", "r2_trans", "r2_rot",
                 "joint_excursion_rad", "stdlo_worst_m", "stdlo_worst_heading_rad",
                 "seconds_total", "reason")


def _within(value: float | None, target: float, tol: float) -> str:
    if value is None:
        return "not measured"
    return "within" if abs(value - target) <= tol else "outside"


def _vec(v: tuple[float, ...]) -> str:
    return ", ".join(f"{x:g}" for x in v)


def _heading(best: dict[str, Any], tol_rad: float | None) -> str:
    """The header's heading part of the stiff-DLO line (trials before it was recorded: "")."""
    h = best.get("stdlo_worst_heading_rad")
    if h is None:
        return ""
    bound = f" (tolerance {tol_rad:g} rad)" if tol_rad is not None else " (not bounded)"
    return f"; heading {h:.4f} rad{bound}"


def header(result: CalibrateResult, command: str) -> str:
    """The comment block at the top of the calibrated DLON's YAML."""
    p, b = result.problem, result.best
    t, c = p.cfg.targets, p.collect
    lines = [
        f"Calibrated DLON {result.dlon.name}: made by `dlonid calibrate` from {p.base.name}.",
        f"command: {command}",
        f"date: {created_utc()}; seed "
        f"{p.cfg.seed}; best of {len(_complete(result))} trials (trial {b['number']}, "
        f"D = {b['value']:.3g})",
        f"protocol: {c.n_trajectories} trajectories x {c.duration_s:g} s (trim "
        f"{c.trim_s[0]:g}-{c.trim_s[1]:g} s), held terminal {c.held_terminal}, "
        f"u in [{_vec(c.u_low)}] .. [{_vec(c.u_high)}]",
        "rigid-body R² of ydot (as fit-sindy reports it), target -> reached on the protocol:",
        f"  translational {t.r2_trans:g} ± {t.tol_trans:g} -> {b['r2_trans']:.4f} "
        f"({_within(b['r2_trans'], t.r2_trans, t.tol_trans)})",
        f"  rotational    {t.r2_rot:g} ± {t.tol_rot:g} -> {b['r2_rot']:.4f} "
        f"({_within(b['r2_rot'], t.r2_rot, t.tol_rot)})",
    ]
    exc = b["joint_excursion_rad"]
    if t.joint_excursion_rad is not None:
        lines.append(f"  joint excursion {t.joint_excursion_rad:g} ± {t.tol_excursion_rad:g} rad "
                     f"-> {exc:.4f} ({_within(exc, t.joint_excursion_rad, t.tol_excursion_rad)})")
    else:
        lines.append(f"  joint excursion (median peak-to-peak, no target): {exc:.4f} rad")
    if result.base is not None and "r2_trans" in result.base:
        lines.append(f"base {p.base.name} on the same protocol: R² {result.base['r2_trans']:.4f} "
                     f"/ {result.base['r2_rot']:.4f}, joint excursion "
                     f"{result.base['joint_excursion_rad']:.4f} rad")
    s = p.cfg.stdlo
    lines.append(f"stiff DLO: {s.n_perturbations} perturbations of ±{s.amplitude_rad:g} rad "
                 f"settle within {s.tol_m * 1e3:g} mm in {s.settle_s:g} s and stay: worst "
                 f"{b['stdlo_worst_m'] * 1e3:.3f} mm" + _heading(b, s.tol_rad))
    lines.append("parameters: " + ", ".join(f"{k} {v:g}" for k, v in
                                           b["rounded_params"].items()))
    return "".join(f"# {ln}\n" for ln in lines)


def dlon_yaml(result: CalibrateResult, command: str) -> str:
    """The calibrated DLON as YAML (loads as a DlonConfig), with its header."""
    body = yaml.safe_dump(result.dlon.model_dump(mode="json"), sort_keys=False,
                          default_flow_style=None, width=100)
    return header(result, command) + body


def _complete(result: CalibrateResult) -> list:
    return result.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def trials_frame(result: CalibrateResult) -> pd.DataFrame:
    """One row per complete trial in index order: ``number`` is the trial index k (an
    interrupted trial is redone with the same k, so the file does not depend on interruptions),
    value, the measured targets, the reason, the parameters."""
    trials = sorted(_complete(result), key=lambda t: t.user_attrs["k"])
    names = sorted({k for t in trials for k in t.params})
    rows = [[t.user_attrs["k"], t.state.name, None if t.value is None else f"{t.value:.6g}",
             *(t.user_attrs.get(k) for k in TRIAL_COLUMNS[3:]),
             *(t.user_attrs.get("rounded_params", {}).get(n) for n in names)] for t in trials]
    return pd.DataFrame(rows, columns=[*TRIAL_COLUMNS, *names], dtype=object)


def metrics(result: CalibrateResult, command: str) -> dict[str, Any]:
    p = result.problem
    trials = result.study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    seconds = [t.user_attrs["seconds_total"] for t in complete if "seconds_total" in t.user_attrs]
    return {
        "dlon": result.dlon.name, "base": p.base.name, "command": command,
        "study": result.study.study_name, "seed": p.cfg.seed,
        "targets": p.cfg.targets.model_dump(mode="json"), "best": result.best,
        "base_scores": result.base,
        "n_complete": len(complete),
        "n_feasible": sum(bool(t.user_attrs.get("feasible")) for t in complete),
        "n_failed": sum(t.state == TrialState.FAIL for t in trials),
        "new_trials": result.new_trials,
        "trial_seconds_median": sorted(seconds)[len(seconds) // 2] if seconds else None,
        "protocol": p.collect.model_dump(mode="json"),
        "config": p.cfg.model_dump(mode="json"),
    }


def calibrate_files(folder: Path, name: str, out: Path | None = None) -> list[Path]:
    """The files :func:`write_outputs` writes for the calibrated DLON ``name`` (metrics.json
    last), for checking them before anything is run or written."""
    folder = Path(folder)
    return [folder / f"{name}.yaml", *([Path(out)] if out is not None else []),
            folder / "trials.csv", folder / "metrics.json"]


def write_outputs(result: CalibrateResult, folder: Path, command: str,
                  out: Path | None = None) -> Path:
    """Write ``<folder>/<name>.yaml`` (and ``out`` if given), ``trials.csv`` and
    ``metrics.json`` (last). Returns the DLON file in ``folder``."""
    folder = Path(folder)
    check_final_paths(calibrate_files(folder, result.dlon.name, out))
    text = dlon_yaml(result, command)
    path = folder / f"{result.dlon.name}.yaml"
    write_text(path, text)
    if out is not None:
        write_text(Path(out), text)
    write_csv(folder / "trials.csv", trials_frame(result))
    write_json(folder / "metrics.json", metrics(result, command))
    return path


# ----------------------------------------------------------------------------- the stage
@dataclass(frozen=True)
class CalibrateOptions(StageOptions):
    """What ``dlonid calibrate`` takes besides the study.

    Attributes
    ----------
    settings : the calibration settings (:func:`dlonid.calibrate.load_config`: targets,
        search ranges, protocol) [default: the defaults].
    dlon : the base DLON (loaded) [default: the study's].
    out : also write the calibrated DLON here.
    command : the command line recorded in the DLON's header and metrics.json.
    """

    settings: CalibrateConfig | None = None
    dlon: DlonConfig | None = None
    out: Path | None = None
    command: str = "dlonid calibrate"


@dataclass
class CalibrateStageResult:
    """The calibration's outcome (:class:`CalibrateResult`) and the command to record."""

    calibration: CalibrateResult
    command: str
    out: Path | None = None
    path: Path | None = None  # the DLON file write() wrote in the work directory

    def write(self, workdir: Path) -> Path:
        """``WORKDIR/calibrate/``: ``<name>.yaml`` (and ``out``), trials.csv, metrics.json."""
        self.path = write_outputs(self.calibration, Path(workdir) / "calibrate", self.command,
                                  self.out)
        return self.path

    def summary(self) -> str:
        r = self.calibration
        b, t = r.best, r.problem.cfg.targets
        return (f"wrote {self.path}{f' and {self.out}' if self.out else ''}: trial "
                f"{b['number']}, R² {b['r2_trans']:.4f} / {b['r2_rot']:.4f} (targets "
                f"{t.r2_trans:g} / {t.r2_rot:g}), joint excursion "
                f"{b['joint_excursion_rad']:.4f} rad, StDLO worst "
                f"{1e3 * b['stdlo_worst_m']:.2f} mm")


def run_calibrate(study: Study, workdir: Path, options: CalibrateOptions
                  ) -> CalibrateStageResult:
    """Search the base DLON's material for the targets (resuming
    ``WORKDIR/calibrate/optuna.db``) and write ``WORKDIR/calibrate/``."""
    from dlonid.calibrate import CalibrateProblem, calibrate, load_config, protocol_collect
    from dlonid.collect import CollectJob, check_size
    from dlonid.paths import check_output_dir
    from dlonid.progress import progress

    cfg = options.settings if options.settings is not None else load_config(None, {})
    base = options.dlon if options.dlon is not None else study.dlon
    problem = CalibrateProblem(base=base, sim=study.config.sim,
                               collect=protocol_collect(study.config.collect, cfg), cfg=cfg)
    # a trial's collection, refused like collect's before any trial allocates it
    check_size(CollectJob(dlon=base, sim=study.config.sim, collect=problem.collect,
                          seed=cfg.seed), problem.collect.jobs, "calibrate",
               ("protocol.n_trajectories (--n-trajectories)", "protocol.duration_s"))
    folder = check_output_dir(Path(workdir)) / "calibrate"
    # before the first trial, not after an hour of them
    check_final_paths(calibrate_files(folder, cfg.name or f"{base.name}_cal", options.out))
    log.info("calibrating %s for R² %g / %g on %d trajectories x %g s per trial, %d trials, "
             "in %s", base.name, cfg.targets.r2_trans, cfg.targets.r2_rot,
             problem.collect.n_trajectories, problem.collect.duration_s, cfg.n_trials, folder)
    with progress("calibrate trials", quiet=options.quiet) as update:
        calibration = calibrate(problem, folder, progress=update)
    result = CalibrateStageResult(calibration, options.command, options.out)
    result.write(workdir)
    return result

"""The report's installation section (paper §V-A, Table III, Fig. 4): the table, each problem
drawn from above with every model's run, c(y) over time, and one GIF per run.

The drawing reads the run files of ``run-install`` (``install/<problem>.<model>.h5``): the
measured terminal poses ``/y``, the held terminal ``/held``, the events, and the problem's config
(attribute ``problem_config``). The DLON at the start is the problem's DLON at rest at its
initial pose (exactly how Install-DLON starts). The cable's shape during and after the run is
drawn only when the run file records ``/base_pose`` (n, 3) and ``/q`` (n, n_joints); otherwise
the terminals are drawn at their measured poses and the page says the shape is not recorded.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dlonid.report import tables as T
from dlonid.report.artifacts import Artifacts, InstallRecord, install_entries
from dlonid.report.page import Figure, stage_section
from dlonid.report.page import stage_command as _cmd

if TYPE_CHECKING:
    from dlonid.report.figures import InstallPanel
    from dlonid.sim.model import DlonModel
    from dlonid.sim.scene import Scene

log = logging.getLogger("dlonid")

MAX_FRAMES = 80


def _problem_and_dlon(run: InstallRecord, study_dir: Path | None) -> tuple[Any, Any, str]:
    """The run's ProblemConfig and DlonConfig, and where they came from."""
    from dlonid.config import DlonConfig, ProblemConfig, load_dlon, problem_file

    # run-install's rule (dlonid.config.resolve): the problem as the study lists it, against
    # the study's folder; its DLON against the problem file's folder, or the study's
    prov = run.attrs.get("provenance")
    cfg = prov.get("config") if isinstance(prov, dict) else None
    inst = cfg.get("install") if isinstance(cfg, dict) else None
    refs = inst.get("problems") if isinstance(inst, dict) else None
    path = problem_file(run.problem, refs if isinstance(refs, list) else [], study_dir)
    pc = run.attrs.get("problem_config")
    problem, src = None, "the run file"
    if isinstance(pc, dict):
        try:
            problem = ProblemConfig.model_validate(pc)
        except Exception:  # noqa: BLE001 - fall back to the config file
            problem = None
    if problem is None:
        from dlonid.config import load_model

        problem = load_model(path, ProblemConfig)
        src = str(path)
    rec = cfg.get("dlon") if isinstance(cfg, dict) else None
    name = Path(problem.dlon).stem if problem.dlon.endswith((".yaml", ".yml")) else problem.dlon
    # install.dlon_from: study installs every problem with the study's DLON (the recorded one)
    with_study = isinstance(inst, dict) and inst.get("dlon_from") == "study"
    if isinstance(rec, dict) and (with_study or rec.get("name") == name):
        try:
            return problem, DlonConfig.model_validate(rec), src
        except Exception:  # noqa: BLE001
            pass
    dlon, _ = load_dlon(problem.dlon, base=path.parent)
    return problem, dlon, src


def _mated(run: InstallRecord, n: int, n_t: int) -> np.ndarray:
    """(n, n_t) bool: terminal mated at sample k (from the run's mate events)."""
    out = np.zeros((n, n_t), bool)
    for e in run.events:
        if e.get("kind") == "mate" and 0 <= int(e.get("terminal", -1)) < n_t:
            out[int(e.get("k", 0)):, int(e["terminal"])] = True
    return out


def _shape(run: InstallRecord) -> tuple[np.ndarray, np.ndarray] | None:
    a = run.arrays
    if "base_pose" in a and "q" in a and len(a["base_pose"]) == len(a["t"]):
        return np.asarray(a["base_pose"], float), np.asarray(a["q"], float)
    return None


def _label(run: InstallRecord) -> str:
    return T.INSTALL_MODEL_LABELS.get(run.model, run.model)


def _panels(runs: list[InstallRecord], start_base: np.ndarray, start_q: np.ndarray,
            no_shape: list[str]) -> list[InstallPanel]:
    """One :class:`~dlonid.report.figures.InstallPanel` per run (its recorded shape at the
    start and end when the run file has one, else the problem's start); the keys of runs
    without a shape are appended to ``no_shape``."""
    from dlonid.report.figures import InstallPanel

    panels = []
    for run in runs:
        y = np.asarray(run.arrays["y"], float)
        held = np.asarray(run.arrays.get("held", np.full(len(y), -1)), int)
        shape = _shape(run)
        if shape is None:
            no_shape.append(run.key)
        ok = bool(run.attrs.get("finished"))
        panels.append(InstallPanel(
            title=f"{_label(run)}: {'installed' if ok else 'did not finish'}",
            y=y, held=held, start_base=shape[0][0] if shape else start_base,
            start_q=shape[1][0] if shape else start_q,
            end_base=shape[0][-1] if shape else None, end_q=shape[1][-1] if shape else None))
    return panels


def _problem_figures(prob: str, runs: list[InstallRecord], panels: list[InstallPanel],
                     scene: Scene, model: DlonModel, r_clear: float, dlon_name: str
                     ) -> list[Figure]:
    """The problem from above with every run (paper Fig. 4) and c(y) over each run."""
    from dlonid.report.figures import install_c_figure, install_figure, png_bytes

    fig = install_figure(scene, model, panels, r_clear=r_clear,
                         title=f"problem {prob} (DLON {dlon_name})")
    top = Figure(
        f"fig-install-{prob}", f"Problem {prob} from above: workspace (yellow), obstacles "
        "(grey), receptacles and goals (dashed squares) in their terminal's colour, "
        "clearance rings r_o + r_t + r_ε (dotted); the DLON at the start (faded) and at the "
        "end, and each terminal's path (thick while held).", "image/png", png_bytes(fig),
        alt=f"problem {prob}")
    c_runs = {r.model: (np.asarray(r.arrays["t"], float),
                        np.asarray(r.arrays.get("c", np.full(len(r.arrays["t"]), np.nan)),
                                   float)) for r in runs}
    fig = install_c_figure(c_runs, title=f"{prob}: c(y) over the run")
    c = Figure(f"fig-install-c-{prob}", f"Problem {prob}: c(y) over free "
               "terminals at every control sample (positive: violation).",
               "image/png", png_bytes(fig), alt=f"c(y) of {prob}")
    return [top, c]


def _run_animations(prob: str, runs: list[InstallRecord], panels: list[InstallPanel],
                    scene: Scene, model: DlonModel, r_clear: float) -> list[Figure]:
    """One GIF per run (at most :data:`MAX_FRAMES` frames), all on the same axes limits; the
    cable drawn when the run file records its shape."""
    from dlonid.report.animate import Frames, frame_indices, gif_bytes
    from dlonid.report.draw import cable_segments
    from dlonid.report.figures import bounds, install_background

    out = []
    limits = bounds(scene, np.concatenate([p.y[..., :2].reshape(-1, 2) for p in panels]))
    for run, panel in zip(runs, panels, strict=True):
        t = np.asarray(run.arrays["t"], float)
        idx = frame_indices(t.size, MAX_FRAMES)
        shape = _shape(run)
        cables = None
        if shape is not None:
            cables = np.stack([cable_segments(model, shape[0][i], shape[1][i]) for i in idx])
        frames = Frames(t=t[idx], y=panel.y[idx], held=panel.held[idx],
                        mated=_mated(run, t.size, model.n_terminals)[idx],
                        side=model.terminal_size, cables=cables)
        bfig, ax = install_background(
            scene, model, panel.start_base, panel.start_q, limits, r_clear=r_clear,
            title=f"{prob}, {_label(run)}")
        data = gif_bytes(bfig, ax, frames, trail=(t, panel.y[..., :2]))
        out.append(Figure(
            f"anim-install-{prob}-{run.model}", f"Animation of {prob} with the "
            f"{run.model} model ({len(idx)} frames over {t[-1]:.1f} s of simulated time; "
            "the held terminal outlined in red, mated ones dotted white).", "image/gif",
            data, alt=f"animation of {prob} with {run.model}"))
    return out


def install_section(a: Artifacts, study: str, wd: str | None, study_dir: Path | None,
                    gifs: bool = True) -> Any:
    """The installation section: Table III, then per problem its top view with every model's
    run, c(y) over time and (``gifs``) one animation per run; a problem whose config cannot be
    read is named in a note, not drawn."""
    from dlonid.sim.model import sim_model
    from dlonid.sim.scene import problem_scene

    sec = stage_section("install", "Installation in simulation (paper §V-A, Table III, Fig. 4)",
                        a.install is not None, ["run-install"], study, wd)
    if a.install is None:
        return sec
    sec.blocks.append(T.table3(a))
    inst = a.install
    if inst.missing_runs:
        sec.notes.append("Run files missing (metrics only): " + ", ".join(inst.missing_runs)
                         + f"; re-run `{_cmd('run-install', study, wd)}`.")
    by_problem: dict[str, list[InstallRecord]] = {}
    for p, m, _ in install_entries(inst.metrics):
        if f"{p}.{m}" in inst.runs:
            by_problem.setdefault(p, []).append(inst.runs[f"{p}.{m}"])
    no_shape: list[str] = []
    for prob, runs in by_problem.items():
        try:
            problem, dlon, _src = _problem_and_dlon(runs[0], study_dir)
        except Exception as exc:  # noqa: BLE001 - draw what can be drawn, say what cannot
            sec.notes.append(f"{prob}: not drawn ({exc})")
            continue
        model = sim_model(dlon)  # geometry only
        scene = problem_scene(problem)
        r_clear = problem.r_t + problem.r_eps
        panels = _panels(runs, np.asarray(problem.initial_pose, float), model.rest_q, no_shape)
        sec.blocks += _problem_figures(prob, runs, panels, scene, model, r_clear, dlon.name)
        if gifs:
            sec.blocks += _run_animations(prob, runs, panels, scene, model, r_clear)
    if no_shape:
        sec.notes.append("The run files record terminal poses only, not the cable's joint "
                         "angles: the DLON's shape is drawn at the start (rest shape at the "
                         "problem's initial pose) and its terminals at their measured poses "
                         "elsewhere (" + ", ".join(no_shape) + ").")
    return sec


__all__ = ["install_section"]

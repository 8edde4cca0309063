"""What the TM-MPC benchmarks share: one problem of a study, ready for a closed loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlonid.config import ProblemConfig, SimConfig, Study
from dlonid.control.constraints import Clearance
from dlonid.control.run import load_problem
from dlonid.sim.model import DlonModel, build_model, cable_lengths
from dlonid.sim.scene import Scene, problem_scene


@dataclass(frozen=True)
class TmSetup:
    """A problem with its DLON model, scene, clearance geometry, goals and loop timing."""

    problem: ProblemConfig
    model: DlonModel
    scene: Scene
    geom: Clearance
    goals: dict[int, np.ndarray]
    sim_cfg: SimConfig
    dt: float
    n_sub: int

    def mpc_kwargs(self) -> dict:
        """The reach rows' inputs of :class:`~dlonid.control.mpc.TmMpc`."""
        return {"cable": cable_lengths(self.model), "anchors": self.goals}


def tm_setup(study: Study, problem_name: str) -> TmSetup:
    """The study's problem ``problem_name`` as Install-DLON sets it up (install hold force)."""
    cfg = study.config.install
    problem, dlon, _ = load_problem(problem_name, base=study.path.parent)
    sim_cfg = study.config.sim.model_copy(update={"hold_max_force": cfg.hold_max_force})
    model = build_model(dlon, 1 / sim_cfg.rate_hz)
    scene = problem_scene(problem)
    return TmSetup(problem, model, scene, Clearance.from_scene(scene, problem.r_t, problem.r_eps),
                   {r.terminal: np.array(r.goal) for r in scene.receptacles}, sim_cfg,
                   1 / cfg.control_rate_hz, sim_cfg.rate_hz // cfg.control_rate_hz)

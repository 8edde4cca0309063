"""The simulated DLON: geometry (`model`), scene (`scene`), physics (`simulator`)."""

from dlonid.sim.model import DlonModel, build_model, forward_kinematics, sim_model, terminal_poses
from dlonid.sim.scene import Circle, Receptacle, Scene, Workspace, problem_scene
from dlonid.sim.simulator import DlonSim

__all__ = ["Circle", "DlonModel", "DlonSim", "Receptacle", "Scene", "Workspace", "build_model",
           "forward_kinematics", "problem_scene", "sim_model", "terminal_poses"]

"""What surrounds a DLON: the workspace box, obstacles and receptacles (circles in the plane)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dlonid.config import ProblemConfig
from dlonid.errors import ConfigError
from dlonid.se2 import compose
from dlonid.sim.model import DlonModel, forward_kinematics


@dataclass(frozen=True)
class Circle:
    """A static vertical cylinder seen from above: centre (m) and radius (m)."""

    x: float
    y: float
    r: float


@dataclass(frozen=True)
class Receptacle:
    """A receptacle: a static cylinder that terminal ``terminal`` mates into at ``goal``."""

    circle: Circle
    terminal: int
    goal: tuple[float, float, float]  # goal pose of the terminal, world frame (m, m, rad)


@dataclass(frozen=True)
class Workspace:
    """The axis-aligned box in which the robot can grasp and move a terminal (m)."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) points -> (...,) bool, inside the box (boundary included)."""
        xy = np.asarray(xy, dtype=float)
        return (
            (xy[..., 0] >= self.x_min) & (xy[..., 0] <= self.x_max)
            & (xy[..., 1] >= self.y_min) & (xy[..., 1] <= self.y_max)
        )


@dataclass(frozen=True)
class Scene:
    """Everything static around the DLON. An empty scene is the free plane of ``collect``."""

    workspace: Workspace | None = None
    obstacles: tuple[Circle, ...] = field(default_factory=tuple)
    receptacles: tuple[Receptacle, ...] = field(default_factory=tuple)

    @property
    def cylinders(self) -> tuple[Circle, ...]:
        """Every body the DLON collides with: obstacles and receptacles."""
        return self.obstacles + tuple(r.circle for r in self.receptacles)


def problem_scene(problem: ProblemConfig) -> Scene:
    """The static scene of a problem: workspace, obstacles, and receptacles with their goals."""
    w = problem.workspace
    recs = []
    for r in problem.receptacles:
        goal = compose(np.array(r.pose), np.array(r.offset))
        recs.append(Receptacle(Circle(r.pose[0], r.pose[1], r.r), r.terminal,
                               tuple(float(v) for v in goal)))
    return Scene(workspace=Workspace(w.x_min, w.x_max, w.y_min, w.y_max),
                 obstacles=tuple(Circle(o.x, o.y, o.r) for o in problem.obstacles),
                 receptacles=tuple(recs))


def circle_rect_distance(cx: float, cy: float, centre: tuple[float, float], heading: float,
                         half: tuple[float, float]) -> float:
    """Distance from the point (cx, cy) to a rectangle (0 inside it): centre (m), heading
    (rad) of its first axis, half extents along its axes (m). A circle of radius r around the
    point overlaps the rectangle exactly when the distance is below r."""
    c, s = np.cos(heading), np.sin(heading)
    dx, dy = cx - centre[0], cy - centre[1]
    u, v = c * dx + s * dy, -s * dx + c * dy  # the point in the rectangle's frame
    return float(np.hypot(max(abs(u) - half[0], 0.0), max(abs(v) - half[1], 0.0)))


def link_footprints(model: DlonModel, base_pose: np.ndarray, q: np.ndarray
                    ) -> list[tuple[str, tuple[float, float], float, tuple[float, float]]]:
    """Every link seen from above as a rectangle (name, centre, heading, half extents): a
    cable segment its length by its diameter, a terminal its cube's true square."""
    frames = forward_kinematics(model, np.asarray(base_pose, dtype=float), q)
    out = []
    for ln, f in zip(model.links, frames, strict=True):
        c, s = np.cos(f[2]), np.sin(f[2])
        centre = (f[0] + c * ln.com[0] - s * ln.com[1], f[1] + s * ln.com[0] + c * ln.com[1])
        half = ((ln.length / 2, ln.length / 2) if ln.kind == "terminal"
                else (ln.length / 2, ln.radius))
        out.append((ln.name, centre, float(f[2]), half))
    return out


def check_problem(problem: ProblemConfig, model: DlonModel, path: str) -> None:
    """Refuse a problem whose receptacles name missing terminals or whose start pose puts the
    DLON inside an obstacle or receptacle (ConfigError naming the file and field). Each link is
    its true footprint from above (:func:`link_footprints`: a terminal cube's square turned
    by its heading, not a circle inscribed in it)."""
    nt = model.n_terminals
    for i, r in enumerate(problem.receptacles):
        if r.terminal >= nt:
            raise ConfigError(f"{path}: receptacles.{i}.terminal: {r.terminal}, but DLON "
                              f"{model.name!r} has terminals 0..{nt - 1}")
    feet = link_footprints(model, np.array(problem.initial_pose), model.rest_q)
    scene = problem_scene(problem)
    named = [(f"obstacles.{i}", c) for i, c in enumerate(scene.obstacles)]
    named += [(f"receptacles.{i}", r.circle) for i, r in enumerate(scene.receptacles)]
    for field_name, c in named:
        for name, centre, heading, half in feet:
            if circle_rect_distance(c.x, c.y, centre, heading, half) < c.r:
                raise ConfigError(f"{path}: {field_name}: overlaps the DLON's {name} at the "
                                  "start pose (initial_pose); move one of them")

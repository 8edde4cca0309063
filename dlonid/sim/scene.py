"""What surrounds a DLON: the workspace box, obstacles and receptacles (circles in the plane)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dlonid.config import ProblemConfig
from dlonid.errors import ConfigError
from dlonid.se2 import compose
from dlonid.sim.model import DlonModel, cable_lengths, forward_kinematics, terminal_poses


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
    recs = []
    for r in problem.receptacles:
        x, y, th = (float(v) for v in compose(np.array(r.pose), np.array(r.offset)))
        recs.append(Receptacle(Circle(r.pose[0], r.pose[1], r.r), r.terminal, (x, y, th)))
    return Scene(workspace=_workspace(problem),
                 obstacles=tuple(Circle(o.x, o.y, o.r) for o in problem.obstacles),
                 receptacles=tuple(recs))


def _workspace(problem: ProblemConfig) -> Workspace:
    w = problem.workspace
    return Workspace(w.x_min, w.x_max, w.y_min, w.y_max)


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


def terminal_footprint(model: DlonModel, terminal: int, pose: np.ndarray
                       ) -> tuple[tuple[float, float], float, tuple[float, float]]:
    """Terminal ``terminal``'s cube seen from above at ``pose`` (its frame, as in ``y``):
    (centre, heading, half extents), as :func:`link_footprints` gives it."""
    ln = model.links[model.terminal_links[terminal]]
    x, y, th = (float(v) for v in pose)
    c, s = np.cos(th), np.sin(th)
    centre = (x + c * ln.com[0] - s * ln.com[1], y + s * ln.com[0] + c * ln.com[1])
    return centre, th, (ln.length / 2, ln.length / 2)


def rects_overlap(a: tuple[tuple[float, float], float, tuple[float, float]],
                  b: tuple[tuple[float, float], float, tuple[float, float]]) -> bool:
    """Whether two rectangles (centre, heading, half extents) overlap (their interiors meet):
    the separating-axis test on the four edge normals, exact."""
    d = np.subtract(b[0], a[0])
    axes = [np.array([np.cos(h), np.sin(h)]) for h in (a[1], b[1])]
    axes += [np.array([-v[1], v[0]]) for v in axes]

    def radius(r: tuple, axis: np.ndarray) -> float:
        u = np.array([np.cos(r[1]), np.sin(r[1])])
        v = np.array([-u[1], u[0]])
        return r[2][0] * abs(u @ axis) + r[2][1] * abs(v @ axis)

    return all(abs(d @ ax) < radius(a, ax) + radius(b, ax) for ax in axes)


def _check_start(problem: ProblemConfig, model: DlonModel, scene: Scene, w: Workspace,
                 path: str) -> None:
    """The DLON at its start pose: clear of every circle (true footprints) and every terminal
    inside the workspace (where SELECT can grasp it)."""
    feet = link_footprints(model, np.array(problem.initial_pose), model.rest_q)
    named = [(f"obstacles.{i}", c) for i, c in enumerate(scene.obstacles)]
    named += [(f"receptacles.{i}", r.circle) for i, r in enumerate(scene.receptacles)]
    for field_name, c in named:
        for name, centre, heading, half in feet:
            if circle_rect_distance(c.x, c.y, centre, heading, half) < c.r:
                raise ConfigError(f"{path}: {field_name}: overlaps the DLON's {name} at the "
                                  "start pose (initial_pose); move one of them")
    y0 = terminal_poses(model, np.array(problem.initial_pose), model.rest_q)
    for t, ok in enumerate(w.contains(y0[:, :2])):
        if not ok:
            raise ConfigError(f"{path}: initial_pose: terminal {t} starts at ({y0[t, 0]:.4g}, "
                              f"{y0[t, 1]:.4g}), outside the workspace {_box(w)}, "
                              "where it cannot be grasped; move the start or the workspace")


def _box(w: Workspace) -> str:
    return f"x in [{w.x_min:g}, {w.x_max:g}], y in [{w.y_min:g}, {w.y_max:g}]"


def _check_receptacles(scene: Scene, w: Workspace, path: str) -> None:
    """Every receptacle inside the workspace, and no cylinder overlapping a receptacle's."""
    recs = scene.receptacles
    for i, r in enumerate(recs):
        if not w.contains(np.array([r.circle.x, r.circle.y])):
            raise ConfigError(f"{path}: receptacles.{i}.pose: the receptacle at "
                              f"({r.circle.x:g}, {r.circle.y:g}) lies outside the workspace "
                              f"{_box(w)}; move it or the workspace")
        others = [(f"receptacles.{j}", o.circle) for j, o in enumerate(recs) if j < i]
        others += [(f"obstacles.{j}", o) for j, o in enumerate(scene.obstacles)]
        for name, c in others:
            if np.hypot(c.x - r.circle.x, c.y - r.circle.y) < c.r + r.circle.r:
                raise ConfigError(f"{path}: receptacles.{i}: its cylinder overlaps {name}'s; "
                                  "move one of them")


def _check_reach(scene: Scene, model: DlonModel, path: str) -> None:
    """Every two goals no farther apart than the cable between their terminals
    (:func:`~dlonid.sim.model.cable_lengths`, along the tree): otherwise, once one is mated,
    the other cannot reach its goal."""
    cable = cable_lengths(model)
    recs = scene.receptacles
    for i, a in enumerate(recs):
        for j in range(i):
            b = recs[j]
            gap = float(np.hypot(a.goal[0] - b.goal[0], a.goal[1] - b.goal[1]))
            length = float(cable[a.terminal, b.terminal])
            if gap > length:
                raise ConfigError(
                    f"{path}: receptacles.{i}: terminal {a.terminal}'s goal is {gap:.4g} m "
                    f"from terminal {b.terminal}'s (receptacles.{j}), but the cable between "
                    f"them is {length:.4g} m: out of reach once either is mated (the MPC "
                    "keeps mpc.reach_fraction of it); move the goals closer")


def _check_goals(problem: ProblemConfig, model: DlonModel, scene: Scene, w: Workspace,
                 path: str) -> None:
    """Every goal reachable as the controller sees it (:mod:`dlonid.control.constraints`):
    inside the workspace W the MPC keeps terminals in; clear of every obstacle and other
    receptacle by r_o + r_t + r_eps (the held terminal's c_{t,o} <= 0); its cube clear of its
    own receptacle's cylinder and of the other goals' cubes (true footprints)."""
    recs = scene.receptacles
    feet = [terminal_footprint(model, r.terminal, np.array(r.goal)) for r in recs]
    for i, r in enumerate(recs):
        g, t = r.goal, r.terminal
        where = f"terminal {t}'s goal ({g[0]:.4g}, {g[1]:.4g}) (receptacles.{i}.offset)"
        if not w.contains(np.array(g[:2])):
            raise ConfigError(f"{path}: receptacles.{i}.offset: {where} lies outside the "
                              f"workspace {_box(w)} the controller keeps terminals in; change "
                              "the offset, the receptacle's pose or the workspace")
        if circle_rect_distance(r.circle.x, r.circle.y, *feet[i]) < r.circle.r:
            raise ConfigError(f"{path}: receptacles.{i}.offset: {where} puts the cube inside "
                              "its own receptacle's cylinder; change the offset")
        others = [(f"obstacles.{j}", o) for j, o in enumerate(scene.obstacles)]
        others += [(f"receptacles.{j}", o.circle) for j, o in enumerate(recs) if j != i]
        for name, c in others:
            need = c.r + problem.r_t + problem.r_eps
            if np.hypot(c.x - g[0], c.y - g[1]) < need:
                raise ConfigError(f"{path}: {name}: lies over or next to {where}: closer than "
                                  f"r + r_t + r_eps = {need:.4g} m, the clearance the held "
                                  "terminal keeps (c <= 0); move it or the goal")
        for j in range(i):
            if rects_overlap(feet[i], feet[j]):
                raise ConfigError(f"{path}: receptacles.{i}: {where} overlaps terminal "
                                  f"{recs[j].terminal}'s goal (receptacles.{j}); move one")


def check_problem(problem: ProblemConfig, model: DlonModel, path: str) -> None:
    """Refuse (ConfigError naming the file and field) a problem that cannot be installed:
    receptacles naming missing terminals; a start pose that puts the DLON inside an obstacle
    or receptacle or a terminal outside the workspace; a receptacle outside the workspace or
    overlapping another cylinder; a goal outside the workspace, too close to an obstacle or
    another receptacle for the controller's clearance, inside its own receptacle, or
    overlapping another goal; two goals farther apart than the cable between them (both
    mated, the cable would have to stretch). Terminals and links are their true footprints
    from above (:func:`link_footprints`: a cube's square turned by its heading, not a
    circle)."""
    nt = model.n_terminals
    for i, r in enumerate(problem.receptacles):
        if r.terminal >= nt:
            raise ConfigError(f"{path}: receptacles.{i}.terminal: {r.terminal}, but DLON "
                              f"{model.name!r} has terminals 0..{nt - 1}")
    scene, w = problem_scene(problem), _workspace(problem)
    _check_start(problem, model, scene, w, path)
    _check_receptacles(scene, w, path)
    _check_goals(problem, model, scene, w, path)
    _check_reach(scene, model, path)

"""Random installation problems for a DLON (:class:`dlonid.config.suite.ProblemRanges`).

The goal shape is the DLON's rest shape moved by ``move_m``, turned by ``turn_rad`` and with
every branch bent by up to ``bend_rad`` (spread evenly over its joints, within 90 % of their
limits). Every terminal gets a receptacle beside its goal: the cylinder touches neither the
goal's cube (``receptacle_gap_m`` between them, across the cube's side) nor any other goal's
clearance ring. Of the cube's two sides (``receptacle_side``):

- ``travel`` (the paper's design rule for its problems: each receptacle beside its goal, on
  the side away from where its terminal comes from): the side beyond the goal along the
  terminal's straight start-goal travel, so that path meets the cylinder only at its end,
  and the draw is redrawn when a receptacle is closer than r + r_t + r_eps (+5 mm, the
  start's margin) to another terminal's straight start-goal segment: no terminal, held or
  free, has another receptacle's clearance ring across its straight path (the obstacles'
  rule below without its ``path_clearance_m``: with it, 6-terminal cases needed more than
  ``max_problem_attempts`` draws), or when a receptacle's cylinder comes within 1 cm of the
  cable swept from the start shape to the goal shape (:func:`swept_gap`: the installation
  sketched as one linear sweep of the junction pose and the joint angles; the cable caught
  on receptacles was the first cause of stalls once the receptacles sat beyond their goals),
  or when no terminal can be mated first without the cable, settling to its rest shape
  pinned there, leaving another terminal inside a clearance ring (:func:`first_mates`),
  or (``mating_order: whole``, the default) when no order of all the terminals keeps every
  free terminal out of the rings in the cable settled after each mate
  (:func:`dlonid.generate.orders.mating_order`: with the goal shape a bent copy of the rest
  shape, the last free terminals settle near their own goals, inside their own rings, so
  the paper's rule that free terminals stay graspable cannot be kept by any controller);
- ``spread`` (the 2026-12-15 rule): the side farther from the goal shape's junction and the
  other goals, whatever the travel.

Obstacles, in a case with probability ``obstacle_fraction``, are a narrowing
(one cylinder on each side of the junction's straight start-goal path) or a wall (three in a
row beside it), each as close to the path as the rule allows:

    every obstacle is at least r_o + r_t + r_eps + ``path_clearance_m`` from every
    terminal's straight start-goal segment and from every goal,

so each terminal alone has a straight collision-free path to its goal: the obstacles may
press on the cable, never block a terminal. No terminal starts within r + r_t + r_eps (+5 mm)
of a receptacle or an obstacle, so c(y) < 0 when the run starts. The workspace is the box
around the start terminals, the goals and the receptacles plus ``workspace_margin_m``. The
caller validates the result with the problem checks (:func:`dlonid.sim.scene.check_problem`)
and redraws on failure. A rejected draw names the rule that rejected it (:data:`RULES`), so
generation can count them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dlonid.config import DlonConfig
from dlonid.config.suite import ProblemRanges
from dlonid.generate.orders import mating_order, ring_clearance
from dlonid.sim.model import (
    DlonModel,
    base_pose_holding,
    cable_lengths,
    sim_model,
    terminal_poses,
)
from dlonid.sim.scene import circle_rect_distance, link_footprints

#: Decimal places of every drawn number (the file holds exactly what was validated).
DIGITS = 4
#: Goals must be within this fraction of the cable between them (the MPC's reach rows keep
#: the held terminal within ``mpc.reach_fraction`` of every mated terminal).
REACH_FRACTION = 0.99
#: Least margin of c(y) at the start: no terminal begins in a clearance ring, m.
START_MARGIN_M = 0.005
#: Lateral offsets tried for an obstacle beside the path, m (the first that obeys the rule).
LATERAL_M = np.arange(0.05, 0.8, 0.01)
#: The rules a problem draw can fail, in the order they are checked (``Draw.rejected``;
#: ``problem checks`` is the caller's :func:`dlonid.sim.scene.check_problem`).
RULES = ("reach", "receptacle on a path", "receptacle on the swept cable", "obstacles",
         "start clearance", "no first mate", "no mating order", "problem checks")
#: Samples of the start -> goal sweep of the whole DLON (:func:`swept_gap`).
SWEEP_SAMPLES = 24
#: Least distance of a receptacle's cylinder from the swept cable (segments and junction), m.
SWEEP_CLEARANCE_M = 0.01


@dataclass(frozen=True)
class Draw:
    """One problem draw: the config mapping, or None and the rule (:data:`RULES`) it broke."""

    problem: dict[str, Any] | None
    rejected: str = ""


def _r(v: float) -> float:
    return round(float(v), DIGITS)


def terminal_radius(dlon: DlonConfig) -> float:
    """The circumscribed radius r_t of the terminal cube, rounded up to a millimetre, m."""
    return math.ceil(dlon.terminal.size / math.sqrt(2) * 1000) / 1000


def bent_q(model: DlonModel, rng: np.random.Generator, bend_rad: float) -> np.ndarray:
    """(n_joints,) rest angles plus a per-branch bend drawn from ±``bend_rad``, spread evenly
    over the branch's joints and clipped to 90 % of each joint's limit, rad."""
    q = model.rest_q.copy()
    branch_of = [model.links[li].branch for li in model.joint_links]
    for b in range(model.n_terminals):
        joints = [j for j, bb in enumerate(branch_of) if bb == b]
        bend = rng.uniform(-bend_rad, bend_rad) / len(joints)
        for j in joints:
            lim = 0.9 * model.links[model.joint_links[j]].limit
            q[j] = model.rest_q[j] + float(np.clip(bend, -lim, lim))
    return q


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distance from point ``p`` (2,) to each segment a[i]-b[i] ((n, 2) each), m."""
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
    return np.hypot(*(a + t[:, None] * ab - p).T)


def _obstacles(rng: np.random.Generator, ranges: ProblemRanges, start: np.ndarray,
               goals: np.ndarray, junction: tuple[np.ndarray, np.ndarray], need: float
               ) -> tuple[str, list[dict[str, float]]]:
    """A narrowing or a wall beside the junction's path (module docstring's rule)."""
    j0, j1 = junction
    e = (j1 - j0) / max(float(np.hypot(*(j1 - j0))), 1e-9)
    n = np.array([-e[1], e[0]])
    r = rng.uniform(*ranges.obstacle_r)
    kind = "narrowing" if rng.random() < 0.5 else "wall"
    mid = j0 + rng.uniform(0.35, 0.65) * (j1 - j0)

    def ok(c: np.ndarray) -> bool:
        d = min(_segment_distance(c, start, goals).min(), np.hypot(*(goals - c).T).min())
        return bool(d >= r + need + ranges.path_clearance_m)

    def nearest(centres: list[np.ndarray], side: float) -> list[np.ndarray] | None:
        for b in LATERAL_M:
            moved = [c + side * b * n for c in centres]
            if all(ok(c) for c in moved):
                return moved
        return None

    sides = [1.0, -1.0] if kind == "narrowing" else [float(rng.choice([-1.0, 1.0]))]
    row = [mid] if kind == "narrowing" else [mid + k * 2.2 * r * e for k in (-1, 0, 1)]
    out: list[dict[str, float]] = []
    for side in sides:
        placed = nearest(row, side)
        if placed is None:
            return kind, []
        out += [{"x": _r(c[0]), "y": _r(c[1]), "r": _r(r)} for c in placed]
    return kind, out


def _receptacle(goal: np.ndarray, start: np.ndarray, others: np.ndarray,
                junction: np.ndarray, ranges: ProblemRanges, size: float) -> dict[str, Any]:
    """The receptacle beside ``goal`` (3,), the goal of a terminal starting at ``start`` (2,):
    on the side of the cube given by ``ranges.receptacle_side`` (module docstring; ``spread``
    also when the travel is along the cube's side, so neither side is beyond the goal);
    ``offset`` is the goal in the receptacle's frame."""
    d = ranges.receptacle_r + size / 2 + ranges.receptacle_gap_m
    c, s = math.cos(goal[2]), math.sin(goal[2])
    lateral = np.array([-s, c])
    along = float((goal[:2] - start[:2]) @ lateral)
    if ranges.receptacle_side == "travel" and abs(along) > 1e-9:
        best = 1.0 if along > 0 else -1.0
    else:
        near = np.vstack([others[:, :2], junction[None, :2]])
        best = max((1.0, -1.0), key=lambda side: float(
            np.hypot(*(near - (goal[:2] + side * d * lateral)).T).min()))
    pose = goal[:2] + best * d * lateral
    return {"pose": [_r(pose[0]), _r(pose[1]), _r(goal[2])], "r": _r(ranges.receptacle_r),
            "offset": [0.0, _r(-best * d), 0.0]}


def rings_on_paths(recs: list[dict[str, Any]], start: np.ndarray, goals: np.ndarray,
                   need: float, clearance: float) -> list[tuple[int, int]]:
    """(receptacle's terminal, other terminal) pairs where the receptacle is closer than
    r + ``need`` + ``clearance`` to the other terminal's straight start-goal segment.

    Parameters
    ----------
    recs : receptacles (``terminal``, ``pose``, ``r``), m.
    start, goals : (n_t, 2+) start and goal positions, m.
    need : r_t + r_eps, m; ``clearance`` the extra distance (``path_clearance_m``), m.
    """
    out = []
    for rc in recs:
        centre = np.array(rc["pose"][:2], float)
        dist = _segment_distance(centre, start[:, :2], goals[:, :2])
        for t in np.flatnonzero(dist < rc["r"] + need + clearance):
            if int(t) != rc["terminal"]:
                out.append((int(rc["terminal"]), int(t)))
    return out


def _start_clear(start: np.ndarray, recs: list[dict[str, Any]],
                 obstacles: list[dict[str, float]], need: float) -> bool:
    """Every start terminal keeps the controller's clearance r + r_t + r_eps (plus
    ``START_MARGIN_M``) from every receptacle and obstacle: c(y) < 0 when the run starts."""
    circles = [(rc["pose"][0], rc["pose"][1], rc["r"]) for rc in recs]
    circles += [(o["x"], o["y"], o["r"]) for o in obstacles]
    return all(float(np.hypot(*(start - (x, y)).T).min()) >= r + need + START_MARGIN_M
               for x, y, r in circles)


def swept_gap(model: DlonModel, start_pose: np.ndarray, goal_pose: np.ndarray,
              goal_q: np.ndarray, circles: list[tuple[float, float, float]],
              n: int = SWEEP_SAMPLES) -> np.ndarray:
    """(n_circles,) least distance, m, of each circle (x, y, r) from the DLON's cable
    segments (their true footprints; terminal cubes left out: the ring rules cover them) over
    the installation sketched as one sweep: the junction pose and the joint angles moved
    linearly from the start (rest shape at ``start_pose``) to the goal shape (``goal_q`` at
    ``goal_pose``), ``n`` + 1 samples. A receptacle the swept cable runs through catches the
    cable when the terminals are moved there (measured: docs/notes/2026-12-24-random50.md)."""
    out = np.full(len(circles), np.inf)
    segs = [i for i, ln in enumerate(model.links) if ln.kind == "segment"]
    for s in np.linspace(0.0, 1.0, n + 1):
        base = (1 - s) * np.asarray(start_pose, float) + s * np.asarray(goal_pose, float)
        q = (1 - s) * model.rest_q + s * np.asarray(goal_q, float)
        feet = link_footprints(model, base, q)
        for k, (cx, cy, r) in enumerate(circles):
            d = min(circle_rect_distance(cx, cy, *feet[i][1:]) for i in segs) - r
            out[k] = min(out[k], d)
    return out


def first_mates(model: DlonModel, goals: np.ndarray, circles: list[tuple[float, float, float]],
                need: float, margin: float = START_MARGIN_M) -> list[int]:
    """The terminals that can be mated first: with terminal i fixed at its goal and the stiff
    DLON settled to its rest shape (the rest shape pinned at ``goals[i]``, which is where the
    cable relaxes to after the first mate), every other terminal keeps c < -``margin`` from
    every circle (x, y, r; clearance r + ``need``). Where none can, the first mate drags the
    others into clearance rings (their goals lie inside their own receptacles' rings), so the
    free-terminal constraints block every later TM: the deadlock measured on random50
    (docs/notes/2026-12-24-random50.md); the paper's own problems all have one.

    Parameters
    ----------
    goals : (n_t, 3) goal poses (m, m, rad), in terminal order.
    circles : receptacles and obstacles, m; ``need`` = r_t + r_eps, m.
    """
    out = []
    for i in range(model.n_terminals):
        y = terminal_poses(model, base_pose_holding(model, i, goals[i], model.rest_q),
                           model.rest_q)
        others = np.delete(ring_clearance(y, circles, need), i)
        if not others.size or float(others.max()) < -margin:
            out.append(i)
    return out


def draw_problem(rng: np.random.Generator, ranges: ProblemRanges, dlon: DlonConfig,
                 name: str, dlon_ref: str, with_obstacles: bool) -> Draw:
    """One random problem as a config mapping, or the rule (:data:`RULES`) this draw broke
    (the caller redraws).

    Parameters
    ----------
    rng : the case's generator.
    ranges : what to draw from.
    dlon : the DLON; ``dlon_ref`` is how the problem file names it.
    with_obstacles : add a narrowing or a wall.
    """
    model = sim_model(dlon)
    theta0 = rng.uniform(-math.pi, math.pi)
    start_pose = np.array([0.0, 0.0, _r(theta0)])
    phi, dist = rng.uniform(-math.pi, math.pi), rng.uniform(*ranges.move_m)
    goal_pose = np.array([dist * math.cos(phi), dist * math.sin(phi),
                          theta0 + rng.uniform(*ranges.turn_rad)])
    goal_q = bent_q(model, rng, ranges.bend_rad)
    goals = terminal_poses(model, goal_pose, goal_q)
    lengths = cable_lengths(model)
    gap = np.hypot(*(goals[:, None, :2] - goals[None, :, :2]).transpose(2, 0, 1))
    if (gap > REACH_FRACTION * lengths + 1e-9).any():
        return Draw(None, "reach")
    start = terminal_poses(model, start_pose, model.rest_q)
    r_t = terminal_radius(dlon)
    need = r_t + ranges.r_eps
    recs = []
    for t in range(model.n_terminals):
        others = np.delete(goals, t, axis=0)
        recs.append({"terminal": t, **_receptacle(goals[t], start[t], others, goal_pose,
                                                  ranges, dlon.terminal.size)})
    if ranges.receptacle_side == "travel" and rings_on_paths(
            recs, start, goals, need, START_MARGIN_M):
        return Draw(None, "receptacle on a path")
    if ranges.receptacle_side == "travel" and (swept_gap(
            model, start_pose, goal_pose, goal_q,
            [(*rc["pose"][:2], rc["r"]) for rc in recs]) < SWEEP_CLEARANCE_M).any():
        return Draw(None, "receptacle on the swept cable")
    kind, obstacles = "none", list[dict[str, float]]()
    if with_obstacles:
        kind, obstacles = _obstacles(rng, ranges, start[:, :2], goals[:, :2],
                                     (start_pose[:2], goal_pose[:2]), need)
        if not obstacles:
            return Draw(None, "obstacles")
    if not _start_clear(start[:, :2], recs, obstacles, need):
        return Draw(None, "start clearance")
    circles = [(*rc["pose"][:2], rc["r"]) for rc in recs] + [
        (o["x"], o["y"], o["r"]) for o in obstacles]
    if ranges.receptacle_side == "travel" and not first_mates(model, goals, circles, need):
        return Draw(None, "no first mate")
    if (ranges.receptacle_side == "travel" and ranges.mating_order == "whole"
            and mating_order(model, goal_pose, goal_q, goals, circles, need,
                             START_MARGIN_M) is None):
        return Draw(None, "no mating order")
    pts = np.vstack([start[:, :2], goals[:, :2]] + [
        np.array(rc["pose"][:2]) + np.array([[ranges.receptacle_r] * 2, [-ranges.receptacle_r] * 2])
        for rc in recs])
    lo, hi = pts.min(0) - ranges.workspace_margin_m, pts.max(0) + ranges.workspace_margin_m
    return Draw({
        "name": name,
        "description": f"random problem for {dlon.name}: {model.n_terminals} terminals, "
                       f"obstacles: {kind}",
        "dlon": dlon_ref, "initial_pose": [float(v) for v in start_pose],
        "workspace": {"x_min": math.floor(lo[0] * 100) / 100,
                      "x_max": math.ceil(hi[0] * 100) / 100,
                      "y_min": math.floor(lo[1] * 100) / 100,
                      "y_max": math.ceil(hi[1] * 100) / 100},
        "r_t": r_t, "r_eps": _r(ranges.r_eps), "receptacles": recs, "obstacles": obstacles,
    })

"""Constraint values c(y) and workspace membership (paper SIV-A, docs/methods.md#select).

Every obstacle and every receptacle is a circle o (centre p_o, radius r_o). A terminal t is
graspable, and keeps later manipulations feasible, while it stays clear of every circle by

    c_{t,o} = r_{t,o} - ||p_t - p_o||,     r_{t,o} = r_o + r_t + r_eps,

positive meaning violation (the paper writes r - d_0 with d_0 a squared distance; we keep one
unit, metres), and while its position lies in the workspace box W. Receptacles are obstacles for
every terminal, except that the held terminal's own receptacle is excluded while it is held (it
is being inserted there). c(y) is the maximum over the free terminals (neither held nor mated)
and all circles.

Poses are given per terminal, ``y`` of shape (..., n_t, 3) = [x, y, theta] (m, m, rad).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from dlonid.sim.scene import Scene, Workspace


@dataclass(frozen=True)
class Clearance:
    """The circles terminals must keep clear of, and the workspace.

    Attributes
    ----------
    centres : (n_o, 2) circle centres, m.
    r_o : (n_o,) circle radii, m.
    owner : (n_o,) int, the terminal that mates in this receptacle, -1 for an obstacle.
    workspace : the box W (terminal positions).
    r_t : circumscribed terminal radius, m.
    r_eps : grasping clearance r_epsilon, m.
    names : (n_o,) labels (``obstacle 2``, ``receptacle of t1``).
    """

    centres: np.ndarray
    r_o: np.ndarray
    owner: np.ndarray
    workspace: Workspace
    r_t: float
    r_eps: float
    names: tuple[str, ...] = ()

    @classmethod
    def from_scene(cls, scene: Scene, r_t: float, r_eps: float) -> Clearance:
        """Obstacles then receptacles of ``scene`` (which must have a workspace)."""
        if scene.workspace is None:
            raise ValueError("the scene has no workspace box W")
        circles = [(o.x, o.y, o.r, -1, f"obstacle {i}") for i, o in enumerate(scene.obstacles)]
        circles += [(r.circle.x, r.circle.y, r.circle.r, r.terminal,
                     f"receptacle of t{r.terminal}") for r in scene.receptacles]
        arr = np.array([c[:3] for c in circles], float).reshape(-1, 3)
        return cls(centres=arr[:, :2].copy(), r_o=arr[:, 2].copy(),
                   owner=np.array([c[3] for c in circles], int), workspace=scene.workspace,
                   r_t=float(r_t), r_eps=float(r_eps), names=tuple(c[4] for c in circles))

    @property
    def n_circles(self) -> int:
        return len(self.r_o)

    @property
    def r_to(self) -> np.ndarray:
        """(n_o,) safety radii r_{t,o} = r_o + r_t + r_eps, m (the same for every terminal)."""
        return self.r_o + self.r_t + self.r_eps

    def pair_mask(self, n_terminals: int, held: int | None = None) -> np.ndarray:
        """(n_t, n_o) bool: which (terminal, circle) pairs are constrained. All of them, except
        the held terminal with its own receptacle."""
        mask = np.ones((n_terminals, self.n_circles), bool)
        if held is not None:
            mask[held] = self.owner != held
        return mask


def _check_y(y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, float)
    if y.ndim < 2 or y.shape[-1] != 3:
        raise ValueError(f"y must hold one pose per terminal, shape (..., n_t, 3); got {y.shape}")
    return y


def clearances(geom: Clearance, y: np.ndarray, held: int | None = None) -> np.ndarray:
    """c_{t,o} for every terminal and circle: y (..., n_t, 3) -> (..., n_t, n_o), m.

    Pairs that are not constrained (the held terminal and its own receptacle) are -inf."""
    y = _check_y(y)
    d = np.linalg.norm(y[..., :, None, :2] - geom.centres, axis=-1)
    c = geom.r_to - d
    return np.where(geom.pair_mask(y.shape[-2], held), c, -np.inf)


def terminal_clearance(geom: Clearance, y: np.ndarray, held: int | None = None) -> np.ndarray:
    """max_o c_{t,o} per terminal: (..., n_t), m; -inf when there are no circles."""
    c = clearances(geom, y, held)
    if c.shape[-1] == 0:
        return np.full(c.shape[:-1], -np.inf)
    return c.max(axis=-1)


def free_mask(n_terminals: int, held: int | None, mated: Iterable[int]) -> np.ndarray:
    """(n_t,) bool: terminals that are neither held nor mated."""
    free = np.ones(n_terminals, bool)
    free[list(mated)] = False
    if held is not None:
        free[held] = False
    return free


def c_value(geom: Clearance, y: np.ndarray, held: int | None = None,
            mated: Iterable[int] = ()) -> np.ndarray:
    """c(y): the maximum of c_{t,o} over free terminals and circles, (...) m; -inf when no
    terminal is free."""
    y = _check_y(y)
    ct = terminal_clearance(geom, y, held)
    free = free_mask(y.shape[-2], held, mated)
    if not free.any():
        return np.full(ct.shape[:-1], -np.inf)
    return ct[..., free].max(axis=-1)


def workspace_excess(geom: Clearance, y: np.ndarray) -> np.ndarray:
    """How far each terminal is outside W: (..., n_t), m; <= 0 inside (minus the distance to
    the nearest side)."""
    y = _check_y(y)
    w = geom.workspace
    x, yy = y[..., 0], y[..., 1]
    return np.maximum.reduce([w.x_min - x, x - w.x_max, w.y_min - yy, yy - w.y_max])


def in_workspace(geom: Clearance, y: np.ndarray) -> np.ndarray:
    """(..., n_t) bool: the terminal's position lies in W (boundary included)."""
    return workspace_excess(geom, y) <= 0.0


def d_beta(rho: np.ndarray, rho_goal: np.ndarray, beta: float) -> np.ndarray:
    """The paper's SE(2) metric: squared position error + beta * squared chord of the angle
    error, (...) in m^2 for rho, rho_goal (..., 3)."""
    rho, g = np.asarray(rho, float), np.asarray(rho_goal, float)
    dp = rho[..., :2] - g[..., :2]
    dc = np.cos(rho[..., 2]) - np.cos(g[..., 2])
    ds = np.sin(rho[..., 2]) - np.sin(g[..., 2])
    return (dp ** 2).sum(-1) + beta * (dc ** 2 + ds ** 2)

"""Mating orders of a generated problem: can the terminals be mated one by one with every free
terminal graspable after each mate (docs/methods.md#generation, issue #13)?

After a mate the gripper lets go and the stiff DLON settles with the mated terminals fixed at
their goal poses. :func:`pinned_rest` approximates that settled shape as the minimum of the
joint springs' energy 1/2 sum_j k_j (q_j - q_rest_j)^2 over the junction pose and the joint
angles (within their limits), subject to every mated terminal's pose equal to its goal,
started from the goal shape (which satisfies the pins). With one terminal pinned it is the
rest shape pinned there (:func:`dlonid.generate.problem.first_mates`' prediction); with more
the cable bends. Friction, drag and contact are left out (validated against a PyBullet settle
with the same pins: docs/notes/2026-12-24-deadlock.md).

:func:`mating_order` searches the subsets of mated terminals: a set S is *clear* when the shape
settled with S pinned leaves every terminal outside S at c < -margin (every circle, clearance
r + r_t + r_eps), and an order exists when a chain of clear sets, one terminal added at a time,
leads from the empty set to all but one terminal mated (the last terminal then only has to
be graspable in that last settled state, which is what "clear" says). Where none exists the
paper's own rule (a free terminal must stay graspable, c(y) <= 0, at all times) cannot be kept
by any controller after some mate: with a goal shape that is a bent copy of the rest shape the
free terminals settle near their own goals, which lie inside their own receptacles' rings.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from scipy.optimize import Bounds, NonlinearConstraint, least_squares, minimize

from dlonid.se2 import wrap_angle
from dlonid.sim.model import DlonModel, base_pose_holding, forward_kinematics, terminal_poses

#: Relative floor of a joint's stiffness in the energy (a swivel with k = 0 would leave the
#: minimum undetermined along it; the floor keeps it at its goal angle unless moved).
STIFFNESS_FLOOR = 1e-3
#: Solver tolerance (SLSQP ``ftol``) and iteration cap.
FTOL, MAX_ITER = 1e-12, 200
#: Largest pin error (position / DLON length, angle rad) of an accepted minimum; a solve that
#: misses it keeps the goal shape (what the pins allow without moving).
PIN_TOL = 1e-6
#: Weight of the springs in :func:`goal_shape`'s least-squares start (against the pins).
IK_SPRING = 1e-3


def _joint_limits(model: DlonModel) -> np.ndarray:
    """(n_joints,) the joint limits, rad, a little inside (the solvers' bounds)."""
    return 0.999 * np.array([model.links[i].limit for i in model.joint_links], float)


def _energy_weights(model: DlonModel) -> np.ndarray:
    """(n_joints,) joint stiffness relative to the stiffest, floored (:data:`STIFFNESS_FLOOR`)."""
    k = np.array([model.links[i].stiffness for i in model.joint_links], float)
    return np.maximum(k, STIFFNESS_FLOOR * k.max()) / k.max()


def goal_shape(model: DlonModel, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A junction pose (3,) and joint angles (n_joints,) that put every terminal at its goal
    (``goals`` (n_t, 3), m, m, rad) with the least spring energy: the goal shape of a problem
    file, which stores only the goals (a generated draw knows its own). Started from the rest
    shape pinned at a terminal's goal (the first that converges), through a least-squares fit.

    Raises
    ------
    ValueError : no shape within :data:`PIN_TOL` reaches every goal.
    """
    rest, k = model.rest_q, _energy_weights(model)
    goals = np.asarray(goals, float)
    pins = tuple(range(model.n_terminals))
    lim = _joint_limits(model)
    scale = max(model.total_length, 1e-3)
    lo = np.concatenate([np.full(3, -np.inf), rest - lim])
    hi = np.concatenate([np.full(3, np.inf), rest + lim])

    def residual(x: np.ndarray) -> np.ndarray:  # the pins, and a little of the springs
        y = terminal_poses(model, x[:3], x[3:])
        return np.concatenate([(y[:, :2] - goals[:, :2]).ravel() / scale,
                               wrap_angle(y[:, 2] - goals[:, 2]),
                               IK_SPRING * np.sqrt(k) * (x[3:] - rest)])

    x = None
    for t in range(model.n_terminals):  # a least-squares start, then the exact pins
        x0 = np.concatenate([base_pose_holding(model, t, goals[t], rest), rest])
        x1 = least_squares(residual, x0, bounds=(lo, hi), xtol=1e-12, ftol=1e-12).x
        x = _least_energy(model, x1, goals, pins)
        if x is not None:
            break
    if x is None:
        raise ValueError("no shape of the DLON puts every terminal at its goal")
    return x[:3], x[3:]


def _ancestor_joints(model: DlonModel) -> np.ndarray:
    """(n_t, n_joints) bool: joint j lies on the chain from the junction to terminal t."""
    out = np.zeros((model.n_terminals, model.n_joints), bool)
    col = {li: j for j, li in enumerate(model.joint_links)}
    for t, li in enumerate(model.terminal_links):
        i = li
        while i >= 0:
            if i in col:
                out[t, col[i]] = True
            i = model.links[i].parent
    return out


def _pin_jacobian(model: DlonModel, x: np.ndarray, pins: tuple[int, ...],
                  scale: float) -> np.ndarray:
    """(3 len(pins), 3 + n_joints) derivative of the pin errors of :func:`_least_energy`
    (positions / ``scale`` for every pin, then the angles) by the junction pose and joint
    angles: a planar chain, so a joint turns everything beyond it about its own position."""
    frames = forward_kinematics(model, x[:3], x[3:])
    p = frames[list(model.terminal_links), :2][list(pins)]  # (n_p, 2)
    joint_xy = frames[list(model.joint_links), :2]  # (n_j, 2): a joint sits at its frame
    on = _ancestor_joints(model)[list(pins)].astype(float)  # (n_p, n_j)
    n_p, n_j = len(pins), model.n_joints
    J = np.zeros((3 * n_p, 3 + n_j))
    for a in range(n_p):
        r = p[a] - joint_xy  # (n_j, 2)
        J[2 * a, 0] = J[2 * a + 1, 1] = 1.0 / scale
        J[2 * a, 2], J[2 * a + 1, 2] = -(p[a, 1] - x[1]) / scale, (p[a, 0] - x[0]) / scale
        J[2 * a, 3:], J[2 * a + 1, 3:] = -r[:, 1] * on[a] / scale, r[:, 0] * on[a] / scale
        J[2 * n_p + a, 2], J[2 * n_p + a, 3:] = 1.0, on[a]
    return J


def _least_energy(model: DlonModel, x0: np.ndarray, goals: np.ndarray,
                  pins: tuple[int, ...]) -> np.ndarray | None:
    """The (3 + n_joints,) junction pose and joint angles of least spring energy with the
    terminals ``pins`` at their ``goals`` (SLSQP from ``x0``); None when the pins are missed."""
    rest, k = model.rest_q, _energy_weights(model)
    lim = _joint_limits(model)
    target = goals[list(pins)]
    scale = max(model.total_length, 1e-3)

    def energy(x: np.ndarray) -> float:
        return float(0.5 * (k * (x[3:] - rest) ** 2).sum())

    def grad(x: np.ndarray) -> np.ndarray:
        return np.concatenate([np.zeros(3), k * (x[3:] - rest)])

    def pinned_error(x: np.ndarray) -> np.ndarray:
        y = terminal_poses(model, x[:3], x[3:])[list(pins)]
        return np.concatenate([(y[:, :2] - target[:, :2]).ravel() / scale,
                               wrap_angle(y[:, 2] - target[:, 2])])

    def pinned_jac(x: np.ndarray) -> np.ndarray:
        return _pin_jacobian(model, x, pins, scale)

    x0 = np.asarray(x0, float).copy()
    x0[3:] = np.clip(x0[3:], rest - lim, rest + lim)
    inf = np.full(3, np.inf)
    bounds = Bounds(np.concatenate([-inf, rest - lim]), np.concatenate([inf, rest + lim]))
    res = minimize(energy, x0, jac=grad, method="SLSQP", bounds=bounds,
                   constraints=NonlinearConstraint(pinned_error, 0.0, 0.0, jac=pinned_jac),
                   options={"ftol": FTOL, "maxiter": MAX_ITER})
    return res.x if np.abs(pinned_error(res.x)).max() < PIN_TOL else None


def pinned_rest(model: DlonModel, goal_pose: np.ndarray, goal_q: np.ndarray,
                goals: np.ndarray, pinned: tuple[int, ...]) -> np.ndarray:
    """(n_t, 3) terminal poses of the DLON settled with the terminals ``pinned`` fixed at
    their goals (module docstring; the junction pose and joint angles of least spring energy,
    started from the goal shape ``goal_q`` at ``goal_pose``).

    Parameters
    ----------
    model : the DLON.
    goal_pose : (3,) junction pose of the goal shape (m, m, rad); ``goal_q`` (n_joints,) its
        joint angles, rad.
    goals : (n_t, 3) goal poses of the terminals (``terminal_poses`` of the goal shape).
    pinned : the mated terminals.
    """
    if not pinned:
        raise ValueError("pinned_rest needs at least one pinned terminal")
    x0 = np.concatenate([np.asarray(goal_pose, float), np.asarray(goal_q, float)])
    x = _least_energy(model, x0, np.asarray(goals, float), tuple(pinned))
    if x is None:  # the goal shape itself satisfies the pins: keep it
        x = x0
    return terminal_poses(model, x[:3], x[3:])


def ring_clearance(y: np.ndarray, circles: list[tuple[float, float, float]],
                   need: float) -> np.ndarray:
    """(n_t,) max over circles (x, y, r) of c = r + ``need`` - distance, m, per terminal of
    ``y`` (n_t, 2+); -inf without circles."""
    if not circles:
        return np.full(len(y), -np.inf)
    xy = np.array([c[:2] for c in circles], float)
    radius = np.array([c[2] for c in circles], float) + need
    d = np.hypot(*(np.asarray(y, float)[:, None, :2] - xy[None]).transpose(2, 0, 1))
    return (radius[None, :] - d).max(axis=1)


def mating_order(model: DlonModel, goal_pose: np.ndarray, goal_q: np.ndarray,
                 goals: np.ndarray, circles: list[tuple[float, float, float]], need: float,
                 margin: float) -> tuple[int, ...] | None:
    """A mating order of all terminals whose every settled state leaves the free terminals at
    c < -``margin`` (module docstring), or None when there is none.

    Parameters
    ----------
    goal_pose, goal_q : the goal shape (m, m, rad; rad); ``goals`` (n_t, 3) its terminal poses.
    circles : receptacles and obstacles (x, y, r), m; ``need`` = r_t + r_eps, m.
    margin : least distance of a free terminal outside every ring, m.

    Returns
    -------
    The terminals in a feasible order (the lowest-index choice at each step), or None.
    """
    n = model.n_terminals
    if n < 2:
        return tuple(range(n))

    def clear(mated: frozenset[int]) -> bool:
        free = [t for t in range(n) if t not in mated]
        y = pinned_rest(model, goal_pose, goal_q, goals, tuple(sorted(mated)))
        return bool(ring_clearance(y[free], circles, need).max() < -margin)

    # From the last settled state down (all but one mated first: the fewest sets are clear
    # there, so most draws without an order are told after n settles). good[k]: the clear sets
    # of k mated terminals from which one more mate leads to a set of good[k + 1]. The empty
    # set needs no settle (the start: the generator's start clearance rule).
    good: dict[int, set[frozenset[int]]] = {
        n - 1: {frozenset(S) for S in combinations(range(n), n - 1) if clear(frozenset(S))}}
    for k in range(n - 2, 0, -1):
        below = {S - {t} for S in good[k + 1] for t in S}
        good[k] = {S for S in sorted(below, key=sorted) if clear(S)}
    if not good[1]:
        return None
    order: list[int] = []
    mated: frozenset[int] = frozenset()
    for k in range(1, n):
        t = min(t for t in range(n) if t not in mated and mated | {t} in good[k])
        order.append(t)
        mated = mated | {t}
    return (*order, *(t for t in range(n) if t not in mated))


__all__ = ["goal_shape", "mating_order", "pinned_rest", "ring_clearance"]

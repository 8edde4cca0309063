"""Clearance rows only where they can bind (``mpc.circle_slots``; docs/methods.md#the-tm-mpc).

With ``circle_slots = k`` each active terminal has k clearance rows per stage whose circles are
NLP parameters (:func:`~dlonid.control.formulation.formulate`). Before each solve
:func:`assign` fills them with the k circles nearest the terminal's path in the guess; after
it :func:`left_out_binds` checks every circle left out. A row left out that the solution
satisfies does not change the optimum (a convex QP, or a KKT point of the NLP, with it inactive
is one of the full problem too), so when none binds the solution is the full problem's; when
one does, the caller solves the full problem instead. Pure numpy: arrays in, arrays out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlonid.control.constraints import Clearance

# A row left out counts as binding above this (dimensionless, as the rows): the QP solvers'
# own feasibility tolerance is about 1e-8.
BIND_TOL = 1e-9


@dataclass(frozen=True)
class LeftOut:
    """The circles of one terminal without a row in this solve: centres (n, 2), radii (n,)."""

    centres: np.ndarray
    radii: np.ndarray


def assign(geom: Clearance, candidates: list[list[tuple[int, float]]], slots: list[int],
           P: np.ndarray) -> tuple[np.ndarray, list[LeftOut]]:
    """The slot parameters and the circles left out.

    Parameters
    ----------
    geom : the circles' centres.
    candidates : per active terminal, (circle, tightened radius m) of its clearance rows.
    slots : per active terminal, its number of slot rows (<= its candidates).
    P : (N, n_active, 2) the terminals' positions at stages 1..N of the guess, m.

    Returns
    -------
    params : (3 sum(slots),) (x, y, r) of each slot, terminal by terminal, nearest first.
    left_out : per active terminal, the rest.
    """
    params, left = [], []
    for i, cand in enumerate(candidates):
        if not cand:
            left.append(LeftOut(np.zeros((0, 2)), np.zeros(0)))
            continue
        C = geom.centres[[o for o, _ in cand]]
        R = np.array([r for _, r in cand], float)
        d = (np.linalg.norm(P[:, i, None, :] - C[None], axis=-1) - R).min(axis=0)
        order = np.argsort(d, kind="stable")
        take, rest = order[:slots[i]], order[slots[i]:]
        params += [np.column_stack([C[take], R[take]]).ravel()]
        left.append(LeftOut(C[rest], R[rest]))
    return (np.concatenate(params) if params else np.zeros(0)), left


def left_out_binds(left: list[LeftOut], P0: np.ndarray, P1: np.ndarray, S1: np.ndarray,
                   linearised: bool) -> bool:
    """Whether a row left out is violated by the solution.

    Parameters
    ----------
    left : :func:`assign`'s circles left out.
    P0, P1 : (N, n_active, 2) positions at stages 1..N of the guess and of the solution, m.
    S1 : (N, n_active) the solution's slacks.
    linearised : check the rows linearised at the guess (what the RTI's QP saw), else the
        rows themselves (a converged solve).
    """
    for i, lo in enumerate(left):
        if not lo.radii.size:
            continue
        r2 = lo.radii ** 2
        d0 = P0[:, i, None, :] - lo.centres[None]  # (N, n, 2)
        if linearised:
            dp = (P1 - P0)[:, i, None, :]
            row = (r2 - (d0 ** 2).sum(-1) - 2 * (d0 * dp).sum(-1)) / r2
        else:
            row = (r2 - ((P1[:, i, None, :] - lo.centres[None]) ** 2).sum(-1)) / r2
        if np.any(row - S1[:, i, None] > BIND_TOL):
            return True
    return False

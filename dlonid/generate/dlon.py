"""Random DLON trees for a benchmark suite (:class:`dlonid.config.suite.DlonRanges`).

A tree has 3 to 6 (``terminals``) branches; the first two start at the junction, each later
one starts at the junction or, with probability ``from_parent_fraction``, part-way
(``at``) along an earlier branch. Junction branches are spread around the junction (even
spacing plus a jitter of a quarter of the spacing); a side branch leaves its parent at 35-75
degrees to either side. Material is the base DLON's scaled by per-DLON factors (EI, joint
damping, drag; EI also per branch), so a suite stays in the regime its study was tuned for.
A drawn tree whose rest shape puts a terminal cube or a cable closer than ``min_gap_m`` to
another branch is redrawn (:func:`rest_shape_gap`); whether it is a stiff DLO is checked by
the caller (:mod:`dlonid.generate.suite`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dlonid.config import DlonConfig
from dlonid.config.suite import DlonRanges
from dlonid.sim.model import forward_kinematics, sim_model

#: Links at a branch's start left out of the gap check: they meet their neighbours at the
#: junction or at the parent's attachment by construction.
SKIP_LINKS = 2
#: Decimal places of every drawn number: the file holds exactly what was validated.
DIGITS = 4


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _r(v: float) -> float:
    return round(float(v), DIGITS)


def _sig(v: float) -> float:
    """``v`` to 4 significant digits (material constants span decades)."""
    return float(f"{v:.4g}")


def draw_dlon(rng: np.random.Generator, ranges: DlonRanges, base: DlonConfig, name: str
              ) -> dict[str, Any]:
    """One random DLON as a config mapping (validate it with :class:`DlonConfig`).

    Parameters
    ----------
    rng : the case's generator (all randomness comes from it).
    ranges : what to draw from.
    base : the DLON whose junction, terminal, stabiliser and branch-0 material are scaled.
    name : the DLON's name.
    """
    n = int(rng.integers(ranges.terminals[0], ranges.terminals[1] + 1))
    is_side = [False, False] + [bool(rng.random() < ranges.from_parent_fraction)
                                for _ in range(n - 2)]
    n_j = n - sum(is_side)
    spacing = 360.0 / n_j
    start = rng.uniform(-180.0, 180.0)
    junction_headings = iter(sorted(
        ((start + k * spacing + rng.uniform(-spacing / 4, spacing / 4) + 180.0) % 360.0)
        - 180.0 for k in range(n_j)))
    m0 = base.branches[0]
    ei = _log_uniform(rng, *ranges.bending_stiffness_scale) * m0.bending_stiffness
    damping = _log_uniform(rng, *ranges.damping_scale) * m0.damping
    drag = _log_uniform(rng, *ranges.drag_scale)
    branches: list[dict[str, Any]] = []
    for i in range(n):
        length = rng.uniform(*ranges.length_m)
        b: dict[str, Any] = {"name": f"b{i}", "length": _r(length),
                             "links": max(4, int(round(length / ranges.link_length_m))),
                             "bending_stiffness": _sig(ei * _log_uniform(rng, 0.8, 1.25)),
                             "rest_curvature": _r(rng.uniform(*ranges.rest_curvature))}
        if is_side[i]:
            b["parent"] = f"b{int(rng.integers(0, i))}"
            b["at"] = _r(rng.uniform(*ranges.at))
            b["heading_deg"] = _r(rng.choice([-1.0, 1.0]) * rng.uniform(35.0, 75.0))
        else:
            b["heading_deg"] = _r(next(junction_headings))
        branches.append(b)
    defaults = m0.model_dump(include=set(type(m0).model_fields) - {
        "name", "parent", "at", "heading_deg", "length", "links", "bending_stiffness",
        "rest_curvature"})
    defaults["damping"] = _sig(damping)
    return {
        "name": name,
        "description": f"random {n}-terminal DLON ({sum(is_side)} side branch(es)), "
                       f"material scaled from {base.name}",
        "junction": base.junction.model_dump(), "terminal": base.terminal.model_dump(),
        "drag": {"linear": _r(base.drag.linear * drag), "angular": _r(base.drag.angular * drag)},
        "stabiliser": base.stabiliser.model_dump(),
        "defaults": defaults, "branches": branches,
    }


def rest_shape_gap(dlon: DlonConfig) -> float:
    """Least distance at rest between points of different branches, m: every link's centre
    (a cable's, less its radius; a cube's, less its half diagonal) against every other
    branch's, leaving out the first :data:`SKIP_LINKS` links of each branch (they meet at the
    junction or the attachment). Below the suite's ``min_gap_m``: the tree is redrawn."""
    model = sim_model(dlon)
    frames = forward_kinematics(model, np.zeros(3), model.rest_q)
    pts, owner, size = [], [], []
    index_in_branch: dict[int, int] = {}
    for ln, f in zip(model.links, frames, strict=True):
        k = index_in_branch.get(ln.branch, 0)
        index_in_branch[ln.branch] = k + 1
        if k < SKIP_LINKS:
            continue
        c, s = math.cos(f[2]), math.sin(f[2])
        pts.append((f[0] + c * ln.com[0], f[1] + s * ln.com[0]))
        owner.append(ln.branch)
        size.append(ln.length / math.sqrt(2) if ln.kind == "terminal" else ln.radius)
    p, o, r = np.array(pts), np.array(owner), np.array(size)
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1)) - r[:, None] - r[None, :]
    d[o[:, None] == o[None, :]] = np.inf
    return float(d.min())

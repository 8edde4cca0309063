"""Re-place a problem's receptacles so that a free terminal must pass one during a TM.

The design rule (how the paper study's problems on paper3_swivel were made):

0. **Goal** (``--mirror`` for a straight branch, ``--sbend``). A free terminal's path ends
   where the DLON's rest shape puts it once the held terminal is at its goal, and it comes
   nearest its own goal there when the goal lies beyond that point. With the goal's S-bend
   turned the other way (the opposite lateral shift) the goal can lie *on* the path, before
   the landing point: the terminal overshoots its goal, and a receptacle beside it is
   passed during the TM.
1. **Probe.** Install the base problem with the rigid model (its receptacles on the side of
   their goals away from where the terminals travel, the paper3 rule, so no free-terminal
   constraint binds). Record every free terminal's measured path in every TM before its own.
2. **Place.** For each terminal ``t`` named with ``--terminal``, its receptacle stays at the
   same distance from its goal (the cube as clear of the cylinder as before) and the same
   frame heading, and is turned about the goal to the bearing (1° grid) at which its clearance
   ring (r_o + r_t + r_eps) cuts ``--depth`` into t's probe path during one of those TMs, while
   t's position at the end of that TM stays ``--end-clear`` outside the ring (the DLON's rest
   shape fixes where a free terminal lands once the held one is at its goal, so a ring over
   the landing point would make the TM infeasible; a ring over the way there only forces a
   detour). Of the bearings that satisfy both, the one whose cut is nearest ``--depth`` wins
   (ties: nearest the original bearing). A bearing whose problem fails the problem checks
   (:func:`dlonid.sim.scene.check_problem`) is skipped.
3. **Check** (not part of the rule): run the written problem with the models and compare;
   ``bench/scan_problem.py`` shifts the circles to see whether the verdict holds.

So the free terminal's clearance constraint binds for any model that predicts roughly where
the free terminal goes, and models that predict it differently plan different TMs.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/design_problem.py \
        --problem PROBLEM --terminal 0 --out NEW.yaml [--depth 0.005] [--end-clear 0.015]
        [--dlon DLON] [--mirror T | --sbend T SHIFT] [--junction X Y THETA] [--probe PROBE]
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np
import yaml

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dlonid.atomic import write_text  # noqa: E402
from dlonid.config import (  # noqa: E402
    DlonConfig,
    ProblemConfig,
    load_dlon,
    load_problem_config,
    load_study,
)
from dlonid.control.install import install_dlon  # noqa: E402
from dlonid.control.recording import InstallRun  # noqa: E402
from dlonid.errors import ConfigError, InputError, RunError  # noqa: E402
from dlonid.se2 import compose, inverse  # noqa: E402
from dlonid.sim.model import DlonModel, sim_model, terminal_poses  # noqa: E402
from dlonid.sim.scene import check_problem  # noqa: E402


def free_paths(run: InstallRun, t: int) -> list[tuple[int, int, np.ndarray]]:
    """(tm, held, (n, 2) positions of terminal ``t``) for every TM before t's own."""
    out = []
    for k in range(run.n_tms):
        idx = np.flatnonzero(run.tm == k)
        held = int(run.held[idx[0]])
        if held == t:
            break
        out.append((k, held, run.y[idx, t, :2]))
    return out


def place(problem: ProblemConfig, t: int, paths: list[tuple[int, int, np.ndarray]],
          depth: float, end_clear: float, model: DlonModel
          ) -> tuple[ProblemConfig, str] | None:
    """The problem with terminal t's receptacle turned about its goal (module rule, step 2),
    and a line saying where; None when no bearing satisfies the rule."""
    i = next(j for j, r in enumerate(problem.receptacles) if r.terminal == t)
    rec = problem.receptacles[i]
    goal = compose(np.array(rec.pose), np.array(rec.offset))
    d = float(np.hypot(*(np.array(rec.pose[:2]) - goal[:2])))
    phi0 = math.atan2(rec.pose[1] - goal[1], rec.pose[0] - goal[0])
    r_to = rec.r + problem.r_t + problem.r_eps
    best = None
    for deg in range(360):
        phi = math.radians(deg)
        c = goal[:2] + d * np.array([math.cos(phi), math.sin(phi)])
        for k, held, p in paths:
            dist = np.hypot(*(p - c).T)
            cut, end = r_to - dist.min(), dist[-1] - r_to
            if cut < depth or end < end_clear:
                continue
            turn = abs(math.remainder(phi - phi0, 2 * math.pi))
            score = (abs(cut - depth), turn)
            if best is not None and score >= best[0]:
                continue
            th = rec.pose[2]
            dx, dy = goal[0] - c[0], goal[1] - c[1]
            off = [round(math.cos(th) * dx + math.sin(th) * dy, 4),
                   round(-math.sin(th) * dx + math.cos(th) * dy, 4), rec.offset[2]]
            recs = list(problem.receptacles)
            recs[i] = rec.model_copy(update={"pose": (round(float(c[0]), 4),
                                                      round(float(c[1]), 4), th),
                                             "offset": tuple(off)})
            cand = problem.model_copy(update={"receptacles": recs})
            try:
                check_problem(cand, model, "candidate")
            except ConfigError:
                continue
            best = (score, cand, f"terminal {t}: receptacle at bearing {deg} deg about its "
                    f"goal ({phi0 * 180 / math.pi:.0f} before), cuts {cut * 1000:.1f} mm into "
                    f"its path in TM {k} (held {held}), end {end * 1000:.1f} mm outside")
    return None if best is None else (best[1], best[2])


def sbend_goal(model: DlonModel, junction: np.ndarray, t: int, shift: float) -> np.ndarray:
    """Terminal t's pose (m, m, rad) in the DLON's rest shape at junction pose ``junction``
    with branch t S-bent: +a on the first half of its cable joints, -a on the second (so the
    end keeps its rest heading), a solved by bisection so the tip moves ``shift`` m across its
    rest heading (positive: to its left)."""
    rest = terminal_poses(model, junction, model.rest_q)
    joints = [j for j, li in enumerate(model.joint_links)
              if model.links[li].kind == "segment" and model.links[li].branch == t]
    half = len(joints) // 2
    left = np.array([-math.sin(rest[t, 2]), math.cos(rest[t, 2])])

    def pose(a: float) -> np.ndarray:
        q = model.rest_q.copy()
        q[joints[:half]] += a
        q[joints[half:2 * half]] -= a
        return terminal_poses(model, junction, q)[t]

    def excess(a: float) -> float:
        return float((pose(a)[:2] - rest[t, :2]) @ left) - shift

    lo, hi = -0.3, 0.3  # rad per joint, within paper3_swivel's 0.71 rad limits
    if excess(lo) * excess(hi) > 0:
        raise ConfigError(f"--sbend {t} {shift}: no S-bend of +-0.3 rad per joint shifts "
                          "the terminal that far")
    for _ in range(60):
        mid = (lo + hi) / 2
        if (excess(lo) < 0) == (excess(mid) < 0):
            lo = mid
        else:
            hi = mid
    return pose((lo + hi) / 2)


def mirrored_goal(problem: ProblemConfig, t: int, axis: tuple[float, float, float]
                  ) -> np.ndarray:
    """Terminal t's goal reflected across the line through (x, y) at heading theta (``axis``,
    m m rad), heading reflected too: for a straight branch (no rest curvature) whose axis in
    the goal shape is that line, the goal of the opposite S-bend, whatever bend profile made
    the problem's goal."""
    x0, y0, th = axis
    c2, s2 = math.cos(2 * th), math.sin(2 * th)
    rec = next(r for r in problem.receptacles if r.terminal == t)
    g = compose(np.array(rec.pose), np.array(rec.offset))
    dx, dy = g[0] - x0, g[1] - y0
    return np.array([x0 + c2 * dx + s2 * dy, y0 + s2 * dx - c2 * dy,
                     math.remainder(2 * th - g[2], 2 * math.pi)])


def with_goal(problem: ProblemConfig, t: int, goal: np.ndarray) -> ProblemConfig:
    """``problem`` with terminal t's goal at ``goal`` and its receptacle carried along (the
    same offset, so the same place beside the goal)."""
    i = next(j for j, r in enumerate(problem.receptacles) if r.terminal == t)
    rec = problem.receptacles[i]
    pose = compose(goal, inverse(np.array(rec.offset)))
    recs = list(problem.receptacles)
    recs[i] = rec.model_copy(update={"pose": tuple(round(float(v), 4) for v in pose)})
    return problem.model_copy(update={"receptacles": recs})


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="paper")
    ap.add_argument("--problem", required=True, help="the base problem (name or path)")
    ap.add_argument("--dlon", help="install with this DLON (name or path) instead of the "
                    "problem's own; the written problem names it")
    ap.add_argument("--probe", help="the problem whose rigid run gives the paths (name or "
                    "path) [default: --problem]; e.g. the design before a goal was moved")
    ap.add_argument("--terminal", type=int, action="append", required=True,
                    help="terminal whose receptacle is re-placed (repeatable)")
    ap.add_argument("--sbend", nargs=2, action="append", default=[], metavar=("T", "SHIFT"),
                    help="first move terminal T's goal (its receptacle with it) to branch T "
                    "S-bent by SHIFT m at --junction (repeatable); the probe stays the base "
                    "problem unless --probe")
    ap.add_argument("--mirror", type=int, action="append", default=[], metavar="T",
                    help="first reflect terminal T's goal (its receptacle with it) across its "
                    "branch's axis in the goal shape, the line through --junction at the "
                    "branch's heading (a straight branch's opposite S-bend; repeatable)")
    ap.add_argument("--junction", nargs=3, type=float, metavar=("X", "Y", "THETA"),
                    help="the goal shape's junction pose, for --sbend and --mirror (the "
                    "problem's header)")
    ap.add_argument("--depth", type=float, default=0.005, help="cut into the path, m")
    ap.add_argument("--end-clear", type=float, default=0.015,
                    help="end of the TM outside the ring by at least this, m")
    ap.add_argument("--out", required=True, help="the problem file to write")
    ap.add_argument("--name", help="the written problem's name [default: the base's]")
    args = ap.parse_args(argv)
    if (args.sbend or args.mirror) and args.junction is None:
        ap.error("--sbend and --mirror need --junction")
    return args


def moved_goals(problem: ProblemConfig, dlon: DlonConfig, model: DlonModel,
                args: argparse.Namespace) -> ProblemConfig:
    """Step 0 of the rule: the goals ``--mirror`` and ``--sbend`` move (receptacles along)."""
    for t in args.mirror:
        branch = dlon.branches[t]
        if branch.rest_curvature != 0 or branch.parent is not None:
            raise ConfigError(f"--mirror {t}: branch {branch.name} is curved or does not "
                              "start at the junction; use --sbend")
        jx, jy, jth = args.junction
        goal = mirrored_goal(problem, t, (jx, jy, jth + math.radians(branch.heading_deg)))
        problem = with_goal(problem, t, goal)
        print(f"terminal {t}: goal reflected: ({goal[0]:.4f}, {goal[1]:.4f}, {goal[2]:.4f})")
    for t, shift in args.sbend:
        goal = sbend_goal(model, np.array(args.junction), int(t), float(shift))
        problem = with_goal(problem, int(t), goal)
        print(f"terminal {t}: goal of the S-bend {float(shift):+.3f} m: "
              f"({goal[0]:.4f}, {goal[1]:.4f}, {goal[2]:.4f})")
    return problem


def design(args: argparse.Namespace) -> None:
    """Steps 0-2 of the rule for the parsed command line; writes ``--out``."""
    study = load_study(args.study, {})

    def problem_with_dlon(ref: str) -> tuple[ProblemConfig, DlonConfig]:
        problem, dlon, path = load_problem_config(ref, study.path.parent)
        if args.dlon is not None:
            dlon = load_dlon(args.dlon)[0]
            problem = problem.model_copy(update={"dlon": args.dlon})
        check_problem(problem, sim_model(dlon), str(path))
        return problem, dlon

    base, dlon = problem_with_dlon(args.problem)
    model = sim_model(dlon)
    problem = moved_goals(base, dlon, model, args)
    probe_problem = base if args.probe is None else problem_with_dlon(args.probe)[0]
    probe = install_dlon(probe_problem, dlon, study.config.sim, study.config.install, "rigid",
                         study.config.seed)
    print(f"probe (rigid): {probe.metrics()['n_tms']} TMs, held in order "
          f"{[e.terminal for e in probe.events if e.kind == 'grasp']}")
    for t in args.terminal:
        placed = place(problem, t, free_paths(probe, t), args.depth, args.end_clear, model)
        if placed is None:
            raise RunError(f"terminal {t}: no bearing satisfies the rule (cut {args.depth} m, "
                           f"end {args.end_clear} m outside)")
        problem, line = placed
        print(line)
    data = problem.model_dump(mode="json")
    if args.name:
        data["name"] = args.name
    write_text(args.out, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    print(f"wrote {args.out}")


def main() -> None:
    args = parse_args()
    try:
        design(args)
    except (InputError, RunError) as exc:  # bad input 2, a failure while running 1
        print(f"design_problem: {exc}", file=sys.stderr)
        raise SystemExit(2 if isinstance(exc, InputError) else 1) from None


if __name__ == "__main__":
    main()

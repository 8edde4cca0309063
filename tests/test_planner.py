"""Planners (docs/methods.md#planners): the paper's SELECT unchanged, stall detection on a real
run, the stall_aware planner's memory of failed (terminal, start state) pairs and its
"infeasible order" verdict."""

from __future__ import annotations

import numpy as np
import pytest

from dlonid.config import InstallConfig, SimConfig, StallConfig
from dlonid.control import planners
from dlonid.control.constraints import Clearance
from dlonid.control.install import install_dlon
from dlonid.control.run import load_problem
from dlonid.control.stall import StallDetector
from dlonid.errors import ConfigError
from dlonid.report import tables as T
from dlonid.report.artifacts import Artifacts, InstallArtifacts
from dlonid.sim.model import sim_model, terminal_poses
from dlonid.sim.scene import problem_scene

from .conftest import ROOT

PROBLEMS = ROOT / "dlonid" / "configs" / "problems"


# The simulator as it was before 2026-12-15 (joint friction by velocity motors, the mate at the
# gripper's force, no pivot lag limit): main's runs of that date are reproduced bit for bit.
SIM_BEFORE = SimConfig(joint_friction="motors", mate_force_factor=1.0, hold_max_lag_m=0.0,
                       hold_max_lag_rad=0.0)


def _run(name: str, model: str = "rigid", sim: SimConfig | None = None, **cfg):
    problem, dlon, _ = load_problem(str(PROBLEMS / f"{name}.yaml"))
    return install_dlon(problem, dlon, sim or SimConfig(), InstallConfig(**cfg), model)


def _kinds(run) -> list[tuple[str, int]]:
    return [(e.kind, e.terminal) for e in run.events if e.kind not in ("grasp", "release",
                                                                         "settled")]


def test_the_paper_planner_gives_mains_table3_on_the_smoke_problem():
    # Recorded on main at dbfd9ca (before planners existed) with the smoke study's install
    # settings: `dlonid run-install --study smoke`, tiny.rigid (docs/notes/2026-12-15-planner.md),
    # with that day's simulator.
    m = _run("tiny", sim=SIM_BEFORE, N_bar=600, max_tms=6).metrics()
    got = {k: m[k] for k in ("finished", "max_c_between", "final_c", "max_c_all", "n_tms",
                             "n_mated", "time_s", "n_solves", "max_release_drift_m")}
    assert got == {"finished": True, "max_c_between": -0.077298, "final_c": -0.266715,
                   "max_c_all": -0.076656, "n_tms": 3, "n_mated": 3, "time_s": 18.633333,
                   "n_solves": m["n_solves"], "max_release_drift_m": m["max_release_drift_m"]}
    assert m["planner"] == "paper" and m["n_stalls"] == 0 and m["n_skips"] == 0
    assert m["verdict"] == "installed"


def test_a_stall_ends_the_tm_and_another_terminal_is_taken():
    run = _run("paper3_blocked", planner="stall_aware", N_bar=300, max_tms=2)
    kinds = _kinds(run)
    # terminal 2 (next to the obstacle) is SELECT's first choice and stalls; it is not taken
    # again from the state its own TM left, terminal 1 is
    assert kinds[:4] == [("select", 2), ("stall", 2), ("skip", 2), ("select", 1)], kinds
    stall = next(e for e in run.events if e.kind == "stall")
    assert stall.t < 4.0 and "TM ended" in stall.detail  # not N_bar = 10 s
    held2 = run.y[(run.held == 2), 2, :2]
    assert np.hypot(*(held2[-1] - held2[0])) < 0.06  # it had really stopped short
    m = run.metrics()
    assert m["n_stalls"] == 1 and m["n_skips"] == 1 and m["planner"] == "stall_aware"


def test_the_paper_planner_logs_a_stall_but_runs_the_tm_to_n_bar():
    run = _run("paper3_blocked", N_bar=150, max_tms=1)
    kinds = _kinds(run)
    assert kinds == [("select", 2), ("stall", 2), ("give_up", 2), ("stop", -1)], kinds
    assert "the TM goes on" in next(e for e in run.events if e.kind == "stall").detail
    assert run.metrics()["verdict"] == "TM limit"


@pytest.fixture(scope="module")
def infeasible():
    # 5 steps per TM: none reaches its goal; each moves the cable by about 13 mm (measured),
    # within a same_state_m of 5 cm
    # within a same_state_m of 5 cm; one give-up rules a terminal out
    return _run("tiny", planner="stall_aware", N_bar=5, max_tms=12,
                stall=StallConfig(same_state_m=0.05, max_give_ups=1))


def test_every_terminal_failing_from_one_state_is_an_infeasible_order_verdict(infeasible):
    run = infeasible
    m = run.metrics()
    assert not run.finished and m["verdict"] == "infeasible order", run.reason
    assert run.reason.startswith("infeasible order: every graspable terminal (")
    # skips: 1 at the second choice, 2 at the third, all 3 at the last
    assert m["n_tms"] == 3 and m["n_give_ups"] == 3 and m["n_skips"] == 1 + 2 + 3
    selected = [e.terminal for e in run.events if e.kind == "select"]
    assert sorted(selected) == [0, 1, 2]  # each tried once, none twice
    # the paper's planner repeats them until the TM limit instead
    paper = _run("tiny", N_bar=5, max_tms=4).metrics()
    assert paper["n_tms"] == 4 and paper["verdict"] == "TM limit"


def test_the_report_shows_the_verdict_and_the_planner_columns(infeasible, tmp_path):
    m = infeasible.metrics()
    a = Artifacts(tmp_path, None, None, None, None, InstallArtifacts(
        metrics={"tiny": {"rigid": m}}))
    table = T.table3(a)
    head = [c.label for c in table.columns]
    (row,) = table.rows
    cells = dict(zip(head, row, strict=True))
    assert cells["Result"].text == "did not finish"
    assert cells["verdict"].text == "infeasible order" and "dnf" in cells["verdict"].cls
    assert cells["verdict"].title.startswith("infeasible order: every graspable terminal")
    assert cells["planner"].text == "stall_aware"
    assert (cells["stalls"].text, cells["skips"].text) == ("0", "6")


@pytest.fixture(scope="module")
def blocked():
    problem, dlon, _ = load_problem(str(PROBLEMS / "paper3_blocked.yaml"))
    model = sim_model(dlon)
    geom = Clearance.from_scene(problem_scene(problem), problem.r_t, problem.r_eps)
    y0 = terminal_poses(model, np.array(problem.initial_pose), model.rest_q)
    return geom, y0


def test_the_stall_aware_planner_does_not_repeat_a_failed_pair(blocked):
    geom, y0 = blocked
    p = planners.get("stall_aware").build(StallConfig(same_state_m=0.01))
    p.reset(geom, [0, 1, 2])
    paper = planners.get("paper").build(StallConfig())
    paper.reset(geom, [0, 1, 2])
    first = p.choose(y0, ())
    assert first.terminal == paper.choose(y0, ()).terminal == 2 and not first.skipped
    p.tm_ended(2, y0, (), "stall")
    moved = y0.copy()
    moved[:, 0] += 0.03  # its own TM pushed the cable 3 cm: still the state it failed from
    again = p.choose(moved, ())
    assert again.terminal != 2 and again.skipped[0][0] == 2
    assert paper.choose(y0, ()).terminal == 2  # stateless: the same choice again
    p.tm_ended(again.terminal, moved, (), "give_up")
    # a TM given up (no stall) is tried once more from the same state (max_give_ups = 2) ...
    near = y0 + [0.005, 0.0, 0.0]  # within same_state_m of where terminal 2 stalled
    retry = p.choose(near, ())
    assert retry.terminal == again.terminal and retry.skipped[0][0] == 2
    p.tm_ended(again.terminal, near, (), "give_up")
    # ... not a third time; terminal 2 is tried again once the state is a new one (another
    # terminal has been manipulated since), but not from (close to) where it stalled
    third = ({0, 1, 2} - {2, again.terminal}).pop()
    assert p.choose(near, ()).terminal == third
    far = y0.copy()
    far[:, 0] -= 0.05
    assert p.choose(far, ()).terminal == 2
    assert p.choose(y0, (1,)).terminal == 2  # another mated set is another state


def test_the_stall_detector_compares_the_motion_with_the_command():
    d = StallDetector(window=10, dt=0.1, ratio=0.25, min_command_m=0.03)
    d.reset(np.zeros(2))
    u = np.array([0.05, 0.0, 0.0])
    checks = [d.update(u, np.array([0.005 * (k + 1), 0.0])) for k in range(10)]
    assert all(c is None for c in checks)  # followed: 50 mm of 50 mm
    d.reset(np.zeros(2))
    checks = [d.update(u, np.array([0.001 * (k + 1), 0.0])) for k in range(10)]
    assert checks[-1] is not None and checks[:-1] == [None] * 9  # a full window first
    assert checks[-1].commanded_m == pytest.approx(0.05) and checks[-1].followed_m < 0.0125
    d.reset(np.zeros(2))
    slow = [d.update(u / 10, np.zeros(2)) for _ in range(10)]
    assert slow == [None] * 10  # 5 mm commanded: the approach near the goal, never a stall


def test_an_unknown_planner_is_refused_naming_the_registered_ones():
    with pytest.raises(ValueError, match="unknown planner 'greedy'.*paper, stall_aware"):
        InstallConfig(planner="greedy")
    with pytest.raises(ConfigError, match="registered: paper, stall_aware"):
        planners.get("greedy")


def _cycle(geom, y0, max_failures: int, n_choices: int = 20):
    """Drive stall_aware through failing TMs whose every TM moves the cable 5 cm (a new
    state each time, as on star5_stretch); returns the chosen terminals and the last Choice."""
    p = planners.get("stall_aware").build(StallConfig(same_state_m=0.01,
                                                      max_failures=max_failures))
    p.reset(geom, [0, 1, 2])
    chosen, y = [], y0.copy()
    for k in range(n_choices):
        c = p.choose(y, ())
        if c.terminal is None:
            return chosen, c
        chosen.append(c.terminal)
        outcome = "stall" if k % 2 else "give_up"
        p.tm_ended(c.terminal, y, (), outcome, y_end=y)
        y = y.copy()
        y[:, 0] += 0.05  # each TM leaves the cable 5 cm from every earlier state
    return chosen, None


def test_stall_aware_ends_a_cycle_between_terminals_in_a_verdict(blocked):
    geom, y0 = blocked
    chosen, last = _cycle(geom, y0, max_failures=2)
    # every terminal fails twice with nothing mated, then the verdict (not the TM limit)
    assert sorted(chosen) == [0, 0, 1, 1, 2, 2], chosen
    assert last is not None and last.verdict.startswith("infeasible order")
    assert all("failed TMs with this mated set" in why for _, why in last.skipped)
    # without the bound (the planner of docs/notes/2026-12-15-planner.md) it cycles on
    unbounded, last = _cycle(geom, y0, max_failures=100)
    assert last is None and len(unbounded) == 20


def test_the_bound_on_failures_is_per_mated_set(blocked):
    geom, y0 = blocked
    p = planners.get("stall_aware").build(StallConfig(max_failures=1))
    p.reset(geom, [0, 1, 2])
    t = p.choose(y0, ()).terminal
    p.tm_ended(t, y0, (), "give_up")
    far = y0.copy()
    far[:, 0] += 0.2
    assert p.choose(far, ()).terminal != t  # ruled out with nothing mated, from anywhere
    other = ({0, 1, 2} - {t}).pop()
    assert p.choose(far, (other,)).terminal == t  # a mate since: tried again


def _geom(circles):
    from dlonid.sim.scene import Workspace

    arr = np.array(circles, float).reshape(-1, 3)
    return Clearance(centres=arr[:, :2], r_o=arr[:, 2], owner=np.full(len(arr), -1),
                     workspace=Workspace(-1.0, 1.0, -1.0, 1.0), r_t=0.01, r_eps=0.005)


def test_the_via_point_is_beside_the_path_away_from_the_hook():
    from dlonid.control.detour import via_point

    # terminal 0 goes from (0, 0) to (0.4, 0); it stalled at x = 0.1 with its cable trailing
    # to terminal 1 at (-0.2, 0.05), past a cylinder just above that segment
    y = np.array([[0.1, 0.0, 0.0], [-0.2, 0.05, 0.0]])
    now = np.array([[0.0, 0.0, 0.0], [-0.2, 0.05, 0.0]])
    goal = np.array([0.4, 0.0, 0.3])
    hook_above = _geom([(-0.05, 0.09, 0.02)])
    v = via_point(hook_above, y, now, 0, goal, (), {}, None, 0.08)
    assert v is not None and v[0] == pytest.approx(0.1) and v[1] == pytest.approx(-0.08)
    assert v[2] == pytest.approx(0.3)  # the goal's orientation
    # the second detour goes to the other side; a hook below, to the side above
    assert via_point(hook_above, y, now, 0, goal, (), {}, None, 0.08, side=1)[1] > 0
    below = _geom([(-0.05, -0.03, 0.02)])
    assert via_point(below, y, now, 0, goal, (), {}, None, 0.08)[1] == pytest.approx(0.08)
    # nothing near the cable and nothing mated: no detour (nothing to go around)
    assert via_point(_geom([(0.5, 0.8, 0.02)]), y, now, 0, goal, (), {}, None, 0.08) is None
    # mated terminal 1 below the path, no cylinder: away from it (slackens that branch) ...
    anchors = {1: np.array([0.1, -0.3, 0.0])}
    reach = np.full((2, 2), 0.5)
    v = via_point(_geom([]), y, now, 0, goal, (1,), anchors, reach, 0.08)
    assert v is not None and v[1] > 0
    # ... but never beyond the reach bound: shortened toward the line, else none at all
    short = np.full((2, 2), 0.32)
    v = via_point(_geom([]), y, now, 0, goal, (1,), anchors, short, 0.08)
    assert v is not None and 0 < v[1] < 0.08
    assert via_point(_geom([]), y, now, 0, goal, (1,), anchors, np.full((2, 2), 0.29),
                     0.08) is None


def test_the_detour_planner_retries_a_stalled_terminal_through_a_via(blocked):
    geom, y0 = blocked
    p = planners.get("detour").build(StallConfig())
    goals = {t: y0[t] + [0.3, 0.0, 0.0] for t in range(3)}
    p.reset(geom, [0, 1, 2], goals=goals)
    first = p.choose(y0, ())
    assert first.via is None
    stalled = y0.copy()
    stalled[first.terminal, 0] += 0.02
    p.tm_ended(first.terminal, y0, (), "stall", y_end=stalled)
    again = p.choose(y0, ())
    assert again.terminal == first.terminal and again.via is not None
    p.tm_ended(again.terminal, y0, (), "stall", y_end=stalled)
    # two failures with this mated set (max_failures): passed over, no second detour
    third = p.choose(y0, ())
    assert third.terminal != first.terminal and third.via is None
    assert third.skipped[0][0] == first.terminal


def test_the_detour_goes_around_the_obstacle_and_on_toward_the_goal():
    # paper3_blocked: terminal 2 stalls against the obstacle beside its start (as above);
    # detour grasps it again with a via pose beside its path, away from the obstacle
    run = _run("paper3_blocked", planner="detour", N_bar=300, max_tms=2)
    kinds = _kinds(run)
    assert kinds[:5] == [("select", 2), ("stall", 2), ("select", 2), ("via", 2),
                         ("via_reached", 2)], kinds
    via = next(e for e in run.events if e.kind == "via")
    reached = next(e for e in run.events if e.kind == "via_reached")
    problem, _, _ = load_problem(str(PROBLEMS / "paper3_blocked.yaml"))
    obstacle = np.array([problem.obstacles[0].x, problem.obstacles[0].y])
    k0 = next(e.k for e in run.events if e.kind == "select" and e.t >= via.t)
    start, at_via = run.y[k0, 2, :2], run.y[reached.k, 2, :2]
    # the via is farther from the obstacle than where the second TM started ...
    assert np.hypot(*(at_via - obstacle)) > np.hypot(*(start - obstacle)) + 0.03
    # ... and after it the terminal moves on without stalling again within N_bar
    assert ("stall", 2) not in kinds[2:] and run.metrics()["n_detours"] == 1


def test_a_given_up_tm_that_approached_its_goal_is_not_a_failure(blocked):
    geom, y0 = blocked
    p = planners.get("stall_aware").build(StallConfig(max_failures=1, progress_m=0.02))
    t = planners.get("paper").build(None)
    t.reset(geom, [0, 1, 2])
    first = t.choose(y0, ()).terminal
    goals = {k: y0[k] + [0.5, 0.0, 0.0] for k in range(3)}
    p.reset(geom, [0, 1, 2], goals=goals)
    assert p.choose(y0, ()).terminal == first
    closer = y0.copy()
    closer[first, 0] += 0.05  # 5 cm toward its goal, then given up at N_bar
    p.tm_ended(first, y0, (), "give_up", y_end=closer)
    assert p.choose(y0, ()).terminal == first  # progress: tried again, even from here
    # the cable relaxed back to y0; the next TM regains the same 5 cm: no new record, a repeat
    p.tm_ended(first, y0, (), "give_up", y_end=closer)
    assert p.choose(y0, ()).terminal != first  # a failure (max_failures = 1)

"""Mating orders of generated problems (dlonid/generate/orders.py): the settled shape with
terminals pinned, and the whole-order rule of the generator (issue #13)."""

from __future__ import annotations

import numpy as np
import pytest

from dlonid.config import SimConfig, load_dlon, load_model
from dlonid.config.suite import SuiteConfig
from dlonid.control.run import load_problem
from dlonid.generate import orders
from dlonid.generate.problem import START_MARGIN_M, bent_q, first_mates
from dlonid.generate.suite import generate_case
from dlonid.sim.model import base_pose_holding, sim_model, terminal_poses
from dlonid.sim.scene import problem_scene
from dlonid.sim.simulator import DlonSim

from .conftest import CONFIGS


def _paper3_goal_shape(seed: int = 3, bend: float = 0.5):
    model = sim_model(load_dlon("paper3")[0])
    q = bent_q(model, np.random.default_rng(seed), bend)
    pose = np.array([0.2, -0.1, 0.4])
    return model, pose, q, terminal_poses(model, pose, q)


def test_one_pin_settles_to_the_rest_shape_pinned_there():
    """With one terminal fixed the springs relax fully: the rest shape pinned at its goal
    (first_mates' prediction)."""
    model, pose, q, goals = _paper3_goal_shape()
    for t in range(model.n_terminals):
        y = orders.pinned_rest(model, pose, q, goals, (t,))
        expect = terminal_poses(model, base_pose_holding(model, t, goals[t], model.rest_q),
                                model.rest_q)
        assert np.abs(y[:, :2] - expect[:, :2]).max() < 1e-5


def test_the_goal_shape_is_recovered_from_the_goals_alone():
    model, _, _, goals = _paper3_goal_shape()
    gp, gq = orders.goal_shape(model, goals)
    assert np.abs(terminal_poses(model, gp, gq)[:, :2] - goals[:, :2]).max() < 1e-5
    y = orders.pinned_rest(model, gp, gq, goals, tuple(range(model.n_terminals)))
    assert np.abs(y[:, :2] - goals[:, :2]).max() < 1e-5


def test_the_settle_with_two_pins_matches_a_pybullet_settle():
    """The least-energy shape with two terminals mated is where PyBullet's DLON settles (10 s,
    no obstacles; friction and drag are not in the approximation), and it is neither the
    goal shape nor the rest shape."""
    model, pose, q, goals = _paper3_goal_shape()
    sim_cfg = SimConfig()
    pins = (0, 1)
    y = orders.pinned_rest(model, pose, q, goals, pins)
    sim = DlonSim(sim_model(load_dlon("paper3")[0], sim_cfg), sim_cfg)
    with sim:
        sim.reset(base_pose=pose, q=q)
        for t in pins:
            sim.mate(t, goals[t])
        sim.step(None, int(10 * sim_cfg.rate_hz))
        yb = sim.terminal_poses()
    assert np.hypot(*(y[2, :2] - yb[2, :2])) < 0.003
    assert np.hypot(*(y[2, :2] - goals[2, :2])) > 0.01  # the free terminal moved


@pytest.mark.parametrize("name", ["easy", "rotated", "obstacles", "wall"])
def test_the_paper_problems_have_a_mating_order(name):
    """The paper's problems keep every free terminal clear after every mate of some order:
    the rule does not reject the paper's own design."""
    problem, dlon, _ = load_problem(name)
    model, scene = sim_model(dlon), problem_scene(problem)
    goals = np.array([next(r.goal for r in scene.receptacles if r.terminal == t)
                      for t in range(model.n_terminals)])
    circles = [(r.circle.x, r.circle.y, r.circle.r) for r in scene.receptacles]
    circles += [(o.x, o.y, o.r) for o in scene.obstacles]
    gp, gq = orders.goal_shape(model, goals)
    assert orders.mating_order(model, gp, gq, goals, circles, problem.r_t + problem.r_eps,
                               START_MARGIN_M) is not None


def test_a_goal_at_its_rest_shape_has_no_order():
    """Analytic: goals exactly the rest shape moved, each receptacle beside its goal. Any
    pinned set settles to the goal shape itself, so every free terminal sits at its goal,
    inside its own receptacle's ring (goal 54.5 mm from the centre, ring 72 mm): no order,
    and no first mate either."""
    model = sim_model(load_dlon("paper3")[0])
    pose = np.array([0.1, 0.0, 0.3])
    goals = terminal_poses(model, pose, model.rest_q)
    circles = [(g[0] - 0.0545 * np.sin(g[2]), g[1] + 0.0545 * np.cos(g[2]), 0.02) for g in goals]
    need = 0.03 + 0.022
    assert orders.mating_order(model, pose, model.rest_q, goals, circles, need,
                               START_MARGIN_M) is None
    assert first_mates(model, goals, circles, need) == []


def _order_of(case) -> tuple[int, ...] | None:
    from dlonid.config import DlonConfig, ProblemConfig

    problem = ProblemConfig.model_validate(case.problem)
    model = sim_model(DlonConfig.model_validate(case.dlon))
    scene = problem_scene(problem)
    goals = np.array([next(r.goal for r in scene.receptacles if r.terminal == t)
                      for t in range(model.n_terminals)])
    circles = [(r.circle.x, r.circle.y, r.circle.r) for r in scene.receptacles]
    circles += [(o.x, o.y, o.r) for o in scene.obstacles]
    gp, gq = orders.goal_shape(model, goals)
    return orders.mating_order(model, gp, gq, goals, circles, problem.r_t + problem.r_eps,
                               START_MARGIN_M)


def test_generated_cases_have_a_whole_order_and_the_first_mate_rule_alone_does_not():
    """random50's draws (3-terminal ones: cheap) under the first-mate rule (random50's own
    setting) often have no order of all terminals; under the whole-order rule every case has
    one, and the rejections are counted in the case's info."""
    picks = [4, 5]  # random50's c004 and c005 are 3-terminal cases without an order
    r50 = load_model(CONFIGS / "suite" / "random50.yaml", SuiteConfig)
    suite = r50.model_copy(update={"stdlo": None, "problem": r50.problem.model_copy(
        update={"mating_order": "whole"})})
    base = load_dlon("paper3")[0]
    first = suite.model_copy(update={"problem": suite.problem.model_copy(
        update={"mating_order": "first"})})
    no_order = 0
    for i in picks:
        old = generate_case(first, base, SimConfig(), i)
        no_order += _order_of(old) is None
        new = generate_case(suite, base, SimConfig(), i)
        assert _order_of(new) is not None, new.name
        if _order_of(old) is None:
            assert new.info["problem_rejected"].get("no mating order", 0) > 0
    assert no_order > 0

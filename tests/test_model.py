"""DLON geometry: tree construction and planar forward kinematics (checked against PyBullet)."""

import math

import numpy as np
import pytest

from dlonid.config import SimConfig
from dlonid.sim.model import (
    base_pose_holding,
    build_model,
    forward_kinematics,
    sim_model,
    terminal_poses,
)
from dlonid.sim.simulator import DlonSim


def test_paper_model_structure(paper_model, paper_dlon):
    m = paper_model
    assert m.n_terminals == 3
    assert m.n_joints == sum(b.links for b in paper_dlon.branches) == 30
    assert len(m.links) == m.n_joints + m.n_terminals
    assert all(m.links[i].kind == "terminal" for i in m.terminal_links)
    assert all(m.links[i].parent < i for i in range(len(m.links)))


def test_straight_branch_fk_analytic(paper_model, paper_dlon):
    # Branch b heads along +x from the junction: terminal 1 sits at length + size/2.
    y = terminal_poses(paper_model, np.zeros(3), np.zeros(paper_model.n_joints))
    b = paper_dlon.branches[1]
    np.testing.assert_allclose(y[1], [b.length + paper_dlon.terminal.size / 2, 0, 0],
                               atol=1e-12)
    np.testing.assert_allclose(y[0], [-(0.30 + 0.0225), 0, math.pi], atol=1e-12)


def test_rest_curvature_bends(paper_model):
    # Branch c has rest curvature 1/m: its tip heading turns by kappa * (length - one link).
    y = terminal_poses(paper_model, np.zeros(3), paper_model.rest_q)
    c = paper_model.links[paper_model.joint_links[20]]
    expected = math.pi / 2 + 1.0 * (0.20 - c.length)
    assert y[2, 2] == pytest.approx(expected, abs=1e-12)


def test_branch_part_way_along_another(tree_dlon):
    m = build_model(tree_dlon, 1 / 240)
    side_first = next(ln for ln in m.links if ln.name == "side_0")
    parent = m.links[side_first.parent]
    assert parent.name == "trunk_5"  # at 0.5 of 12 links: after the 6th link
    assert m.n_terminals == 4


def test_inertia_floor(paper_model, paper_dlon):
    k_max = max(b.bending_stiffness / (b.length / b.links) for b in paper_dlon.branches)
    floor = paper_dlon.stabiliser.spring_factor * k_max / 240**2
    assert all(min(ln.inertia) >= floor - 1e-15 for ln in paper_model.links)


def test_base_pose_holding_places_terminal(paper_model):
    target = np.array([0.1, -0.2, 0.7])
    q = paper_model.rest_q
    base = base_pose_holding(paper_model, 2, target, q)
    np.testing.assert_allclose(terminal_poses(paper_model, base, q)[2], target, atol=1e-12)


@pytest.mark.parametrize("dlon", ["paper_dlon", "tree_dlon"])
def test_fk_matches_pybullet(request, dlon, sim_cfg):
    m = build_model(request.getfixturevalue(dlon), 1 / 240)
    rng = np.random.default_rng(0)
    q = m.rest_q + rng.uniform(-0.2, 0.2, m.n_joints)
    base = np.array([0.05, -0.1, 0.4])
    with DlonSim(m, sim_cfg) as sim:
        y = sim.reset(base_pose=base, q=q)
        frames = forward_kinematics(m, base, q)
        # measured (paper3 / tree4): 4.8e-9 / 1.1e-8 m and 4.0e-8 / 5.9e-8 rad, PyBullet's
        # float32 link states; tolerances ~10x the larger
        np.testing.assert_allclose(y[:, :2], frames[list(m.terminal_links), :2], atol=1e-7)
        d = (y[:, 2] - frames[list(m.terminal_links), 2] + np.pi) % (2 * np.pi) - np.pi
        np.testing.assert_allclose(d, 0, atol=5e-7)


def test_sim_model_takes_dt_from_the_sim_config(paper_dlon):
    """sim_model is build_model at dt = 1 / sim.rate_hz (the inertia floor grows with dt);
    without a sim config, the default physics rate."""
    fast, slow = sim_model(paper_dlon, SimConfig(rate_hz=1000)), sim_model(paper_dlon,
                                                                           SimConfig(rate_hz=60))
    assert fast == build_model(paper_dlon, 1 / 1000) and slow == build_model(paper_dlon, 1 / 60)
    assert fast != slow
    assert sim_model(paper_dlon) == build_model(paper_dlon, 1 / SimConfig().rate_hz)

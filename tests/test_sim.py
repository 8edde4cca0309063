"""The simulated DLON behaves like a stiff DLO (docs/methods.md#simulator), deterministically."""

import numpy as np
import pytest

from dlonid.config import DlonConfig, SimConfig
from dlonid.errors import DivergenceError, InputError
from dlonid.se2 import compose, relative
from dlonid.sim.model import build_model
from dlonid.sim.scene import Circle, Scene
from dlonid.sim.simulator import DlonSim

RATE = 240


def _sim(dlon, sim_cfg, scene=None) -> DlonSim:
    return DlonSim(build_model(dlon, 1 / sim_cfg.rate_hz), sim_cfg, scene)


@pytest.mark.parametrize("dlon", ["paper_dlon", "tree_dlon"])
def test_returns_to_same_equilibrium(request, dlon, sim_cfg):
    """From random joint perturbations, with the held terminal fixed, the free terminals come
    back to the equilibrium within 1 mm (the stiff-DLO property). paper3 relaxes with a time
    constant of about 4 s (drag against bending stiffness), so it is given 30 s."""
    with _sim(request.getfixturevalue(dlon), sim_cfg) as sim:
        m = sim.model
        sim.reset(hold=0)
        sim.step(None, 2 * RATE)
        y_eq = sim.observe()
        rng = np.random.default_rng(11)
        for _ in range(3):
            q = m.rest_q + rng.uniform(-0.15, 0.15, m.n_joints)
            y_start = sim.reset(q=q, hold=0, hold_pose=y_eq[0])
            assert np.hypot(*(y_start[1:, :2] - y_eq[1:, :2]).T).max() > 0.01  # really moved
            sim.step(None, 30 * RATE)
            y = sim.observe()
            err = np.hypot(*(y[1:, :2] - y_eq[1:, :2]).T)
            assert err.max() < 1e-3, err


def test_slow_translation_is_almost_rigid(paper_dlon, sim_cfg):
    """Slow pure translation moves the free terminals with the held one: during the motion
    they lag by a few percent of the distance (drag), and once it stops they come to rest
    displaced exactly as the held terminal (within 1 mm and 5 mrad)."""
    with _sim(paper_dlon, sim_cfg) as sim:
        y0 = sim.reset(hold=0)
        sim.step(np.array([0.01, 0.005, 0.0]), 10 * RATE)
        y = sim.observe()
        moved = y - y0
        # the held terminal's constraint (led by hold_lead) tracks u: measured 6e-9 m; 1e-7
        np.testing.assert_allclose(moved[0, :2], [0.1, 0.05], atol=1e-7)
        lag = np.hypot(*(moved[1:, :2] - moved[0, :2]).T)
        assert lag.max() < 0.1 * np.hypot(0.1, 0.05)
        sim.step(None, 30 * RATE)
        moved = sim.observe() - y0
        np.testing.assert_allclose(moved[1:, :2], np.broadcast_to(moved[0, :2], (2, 2)),
                                   atol=1e-3)
        np.testing.assert_allclose(moved[1:, 2], 0.0, atol=5e-3)


def test_held_terminal_follows_u(paper_dlon, sim_cfg):
    u = np.array([0.03, -0.02, 0.2])
    with _sim(paper_dlon, sim_cfg) as sim:
        y0 = sim.reset(hold=1)
        sim.step(u, 3 * RATE)
        y = sim.observe()
        expected = y0[1] + 3.0 * u
        # measured 2.6e-7 m and 3.5e-8 rad after 3 s; tolerances ~10x that
        np.testing.assert_allclose(y[1, :2], expected[:2], atol=3e-6)
        assert abs(y[1, 2] - expected[2]) < 5e-7
        np.testing.assert_allclose(sim.held_reference, expected, atol=1e-9)


def test_mated_terminal_stays_put(paper_dlon, sim_cfg):
    with _sim(paper_dlon, sim_cfg) as sim:
        y0 = sim.reset(hold=0)
        sim.mate(2)
        sim.step(np.array([0.02, 0.01, 0.1]), 2 * RATE)
        y = sim.observe()
        # measured 7.8e-8 m and 4e-16 rad while the cable is dragged for 2 s; ~10x that
        assert np.hypot(*(y[2, :2] - y0[2, :2])) < 1e-6
        assert abs(y[2, 2] - y0[2, 2]) < 1e-9
        assert sim.mated == (2,)
        with pytest.raises(Exception, match="mated"):
            sim.release()
            sim.grasp(2)


def test_rotation_is_not_rigid_but_bounded(paper_dlon, sim_cfg):
    """Fast rotation bends the DLON (drag), so the free terminals lag a rigid body — the
    residual the paper models — but stay near it."""
    with _sim(paper_dlon, sim_cfg) as sim:
        y0 = sim.reset(hold=0)
        sim.step(np.array([0.0, 0.0, 0.15]), 3 * RATE)
        y = sim.observe()
    rigid = compose(y[0], relative(y0[0], y0[1:]))
    dev = np.hypot(*(y[1:, :2] - rigid[:, :2]).T)
    assert 0.005 < dev.max() < 0.3


def test_obstacle_blocks_the_dlon(paper_dlon, sim_cfg):
    with _sim(paper_dlon, sim_cfg) as free:
        y0 = free.reset(hold=0)
    obstacle = Circle(float(y0[1, 0]) + 0.06, float(y0[1, 1]), 0.02)
    with _sim(paper_dlon, sim_cfg, Scene(obstacles=(obstacle,))) as sim:
        sim.reset(hold=0)
        closest = np.inf
        for _ in range(20):
            sim.step(np.array([0.05, 0.0, 0.0]), RATE // 10)
            y = sim.observe()
            closest = min(closest, np.hypot(y[1, 0] - obstacle.x, y[1, 1] - obstacle.y))
    # the cube (half side 22.5 mm) may not pass through the cylinder: at most 3 mm penetration
    assert closest > obstacle.r + paper_dlon.terminal.size / 2 - 3e-3


def test_same_inputs_bit_identical(paper_dlon, sim_cfg):
    u = np.array([0.02, -0.03, 0.25])

    def run(sim):
        sim.reset(hold=0)
        out = []
        for _ in range(30):
            sim.step(u, 8)
            out.append(np.concatenate([sim.observe().ravel(), sim.joint_angles()]))
        return np.array(out)

    with _sim(paper_dlon, sim_cfg) as a, _sim(paper_dlon, sim_cfg) as b:
        first = run(a)
        run(a)  # history in the same client must not matter
        again = run(a)
        other = run(b)
    assert np.array_equal(first, again) and np.array_equal(first, other)


def test_divergence_is_detected(paper_dlon):
    d = paper_dlon.model_dump()
    d["stabiliser"] = {"spring_factor": 0.0, "damping_factor": 0.0}
    for b in d["branches"]:
        b["bending_stiffness"] = 5.0
    unstable = DlonConfig.model_validate(d)
    with _sim(unstable, SimConfig()) as sim:
        rng = np.random.default_rng(0)
        sim.reset(q=sim.model.rest_q + rng.uniform(-0.1, 0.1, sim.model.n_joints), hold=0)
        with pytest.raises(DivergenceError, match="diverged"):
            sim.step(None, 2 * RATE)
            sim.observe()


def test_measurement_noise(paper_dlon, sim_cfg):
    with _sim(paper_dlon, sim_cfg) as sim:
        y = sim.reset(hold=0)
        rng = np.random.default_rng(0)
        noisy = np.array([sim.observe(rng, pos_std=1e-3, rot_std=2e-3) - y for _ in range(400)])
    assert noisy[..., :2].std() == pytest.approx(1e-3, rel=0.1)
    assert noisy[..., 2].std() == pytest.approx(2e-3, rel=0.1)


def test_bad_arguments(paper_dlon, sim_cfg):
    with _sim(paper_dlon, sim_cfg) as sim:
        with pytest.raises(InputError):
            sim.reset(q=np.zeros(3))
        sim.reset()
        with pytest.raises(InputError, match="no terminal 7"):
            sim.grasp(7)


def test_full_hold_force_against_a_wall_is_stable(paper_dlon):
    """At the default 200 N a held terminal driven into a wall of cylinders for 8 s stays
    outside them and the simulation does not diverge."""
    cfg = SimConfig(hold_max_force=200.0)
    with _sim(paper_dlon, cfg) as free:
        y0 = free.reset()
    wall = tuple(Circle(float(y0[1, 0]) + 0.08, float(y0[1, 1]) + dy, 0.045)
                 for dy in (-0.1, 0.0, 0.1))
    with _sim(paper_dlon, cfg, Scene(obstacles=wall)) as sim:
        sim.reset()
        sim.grasp(1)
        ys = []
        for _ in range(8 * 30):
            sim.step(np.array([0.05, 0.0, 0.0]), RATE // 30)
            ys.append(sim.observe())  # raises DivergenceError if the DLON flew apart
    ys = np.array(ys)
    d = np.hypot(ys[:, 1, 0] - wall[1].x, ys[:, 1, 1] - wall[1].y)
    assert d.min() > 0.045 + paper_dlon.terminal.size / 2 - 3e-3


# (mated, held, u): pulled straight away along the a-b line, diagonally across it, turning,
# and around the 90-degree corner of branch c (which once diverged at 50 N).
TAUT_PULLS = [(0, 1, (0.05, 0.05, 0.0)), (0, 1, (0.0, 0.05, 0.15)), (1, 2, (0.0, 0.05, 0.0)),
              (2, 0, (-0.05, -0.05, 0.1))]


@pytest.mark.parametrize("force", [20.0, 100.0, 200.0])
@pytest.mark.parametrize("mated,held,u", TAUT_PULLS)
def test_pulling_a_taut_cable_from_a_mated_terminal(paper_dlon, force, mated, held, u):
    """The gripper pulls a terminal away from a mated one far beyond the cable's reach for
    12 s. Up to 200 N the simulation stays finite and bounded (docs/methods.md#gripper-force):
    the gripper stalls at its force limit, its pivot stays within hold_max_lag_m (+ the
    8-step check interval) of the held terminal, the mated terminal stays within 10 mm of its
    goal and no joint spins."""
    cfg = SimConfig(hold_max_force=force)
    with _sim(paper_dlon, cfg) as sim:
        sim.reset()
        sim.mate(mated)
        goal = sim.observe()[mated]
        sim.grasp(held)
        qd_max = 0.0
        for _ in range(12 * 30):
            sim.step(np.array(u), RATE // 30)
            y = sim.observe()
            qd_max = max(qd_max, float(np.abs([s[1] for s in sim._states]).max()))
        assert np.all(np.isfinite(y))
        assert np.hypot(*(y[mated, :2] - goal[:2])) < 0.010
        assert np.hypot(*(sim.held_reference[:2] - y[held, :2])) < cfg.hold_max_lag_m + 0.008
        assert qd_max < 20.0


@pytest.mark.parametrize("force", [400.0, 1000.0])
def test_a_gripper_beyond_the_stable_range_diverges_cleanly(paper_dlon, force):
    """Above 200 N some taut pulls still make PyBullet diverge: the user gets finite poses or
    a DivergenceError, never NaN poses."""
    with _sim(paper_dlon, SimConfig(hold_max_force=force)) as sim:
        sim.reset()
        sim.mate(2)
        sim.grasp(0)
        try:
            for _ in range(5 * 30):
                sim.step(np.array([-0.05, -0.05, 0.1]), RATE // 30)
                y = sim.observe()
        except DivergenceError as exc:
            assert "diverged" in str(exc)
            return
        assert np.all(np.isfinite(y))


def test_equal_mate_and_gripper_limits_drag_the_mated_terminal(paper_dlon):
    """mate_force_factor 1 (the model before 2026-12-15): the taut pull drags the mated
    terminal out by centimetres even at 20 N; the default factor holds it."""
    drift = {}
    for factor in (1.0, 10.0):
        with _sim(paper_dlon, SimConfig(hold_max_force=20.0, mate_force_factor=factor)) as sim:
            y0 = sim.reset()
            sim.mate(0)
            sim.grasp(1)
            sim.step(np.array([0.05, 0.05, 0.0]), 8 * RATE)
            drift[factor] = float(np.hypot(*(sim.observe()[0, :2] - y0[0, :2])))
    assert drift[1.0] > 0.02 and drift[10.0] < 0.002, drift


def _kick(sim: DlonSim, speed: float = 1e4) -> None:
    """Set one joint of the real PyBullet body to an absurd speed (what a blown-up step
    leaves), through PyBullet itself."""
    sim._p.resetJointState(sim._body, sim._joints[2], 0.1, targetVelocity=speed)


def test_a_real_divergence_is_detected_not_recorded(paper_dlon, sim_cfg):
    """A joint moving at 10^4 rad/s in PyBullet is reported as DivergenceError by the next
    step (and the links flying apart by observe), never returned as poses."""
    with _sim(paper_dlon, sim_cfg) as sim:
        sim.reset(hold=0)
        sim.step(None, 10)
        _kick(sim)
        with pytest.raises(DivergenceError, match="diverged"):
            sim.step(None, 1)
    with _sim(paper_dlon, sim_cfg) as sim:  # links flown apart: caught by observe
        sim.reset(hold=0)
        sim._p.resetBasePositionAndOrientation(sim._body, [0.0, 0.0, 0.5], [0, 0, 0, 1])
        with pytest.raises(DivergenceError, match="flew apart"):
            sim.observe()


def test_install_run_reports_a_divergence_as_did_not_finish(monkeypatch):
    """A divergence in the middle of Install-DLON (induced in PyBullet 1 s into the first
    terminal manipulation) ends the run as "did not finish" with the reason, and everything
    recorded up to it is finite; Table III shows it as "did not finish"."""
    from dlonid.config import InstallConfig
    from dlonid.control.install import install_dlon
    from dlonid.control.run import load_problem
    from dlonid.report import tables as T
    from dlonid.report.artifacts import Artifacts, InstallArtifacts

    step = DlonSim.step

    def step_then_kick(self, u=None, n=1):
        step(self, u, n)
        if self.held is not None and self.time >= 1.0 and not getattr(self, "_kicked", 0):
            self._kicked = 1
            _kick(self)

    monkeypatch.setattr(DlonSim, "step", step_then_kick)
    problem, dlon, _ = load_problem("tiny")
    run = install_dlon(problem, dlon, SimConfig(), InstallConfig(N_bar=600, max_tms=6),
                       "composite")
    m = run.metrics()
    assert not run.finished and m["finished"] is False
    assert run.reason.startswith("simulation failed") and "diverged" in run.reason
    assert [e.kind for e in run.events][-1] == "stop"
    assert 1.0 <= run.t[-1] < 1.2  # recorded up to the divergence, not beyond
    for name in ("t", "y", "u", "base_pose", "q"):
        assert np.all(np.isfinite(getattr(run, name))), name
    a = Artifacts(workdir=None, collect=None, maps=None, sindy=None, composite=None,
                  install=InstallArtifacts(metrics={"tiny": {"composite": m}}))
    row = T.table3(a).rows[0]
    assert row[6].text == "did not finish" and "diverged" in row[6].title


def test_pybullet_numbers_the_links_as_the_model_does_with_side_branches(tree_dlon, sim_cfg):
    # a branch part-way along the *first* branch: built branch by branch it came after every
    # other branch, while PyBullet numbers links depth first (it then came right after its
    # parent branch), so terminals were read and held on the wrong links
    data = tree_dlon.model_dump()
    side = next(b for b in data["branches"] if b["parent"])
    data["branches"] = [data["branches"][0]] + [b for b in data["branches"][1:]
                                                if b is not side] + [side]
    dlon = DlonConfig.model_validate(data)
    with _sim(dlon, sim_cfg) as sim:
        m = sim.model
        sim.reset()
        pb, body, client = sim._pb, sim._body, sim._p._client
        parents = [pb.getJointInfo(body, i, physicsClientId=client)[16]
                   for i in range(len(m.links))]
        assert parents == [ln.parent for ln in m.links]
        # a held terminal with u = 0 stays where it is, and so does the rest of the DLON
        for t in range(m.n_terminals):
            y0 = sim.reset()
            sim.grasp(t)
            sim.step(np.zeros(3), RATE // 2)
            moved = np.hypot(*(sim.observe()[:, :2] - y0[:, :2]).T)
            sim.release()
            assert moved.max() < 1e-3, (t, moved)

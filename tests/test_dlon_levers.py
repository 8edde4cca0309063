"""The soft lead (Branch.tip) and terminal drag (terminal.drag) of a DLON (issue #11): schema,
model, simulator, `dlonid show`, and what they do to the stiff-DLO check's heading."""

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import DlonConfig, load_dlon
from dlonid.config.study import config_sha256
from dlonid.sim.model import sim_model, terminal_poses
from dlonid.sim.simulator import DlonSim
from dlonid.stiffness import check_stiff_dlo

from .conftest import CONFIGS


def _with(dlon: DlonConfig, *, tip: dict | None = None, drag: dict | None = None
          ) -> DlonConfig:
    d = dlon.model_dump()
    for b in d["branches"][1:]:
        if tip is not None:
            b["tip"] = tip
    if drag is not None:
        d["terminal"]["drag"] = drag
    return DlonConfig.model_validate(d)


# ----------------------------------------------------------------------------- schema
@pytest.mark.parametrize("change, field", [
    ({"tip": {"links": 11, "bending_stiffness_scale": 0.1}}, "tip.links"),
    ({"tip": {"links": 1, "bending_stiffness_scale": 0.0}}, "bending_stiffness_scale"),
    ({"tip": {"links": 1, "bending_stiffness_scale": 2.0}}, "bending_stiffness_scale"),
    ({"tip": {"links": 0, "bending_stiffness_scale": 0.1}}, "links"),
    ({"tip": {"links": 1, "scale": 0.1}}, "scale"),
    ({"terminal": {"size": 0.045, "mass": 0.02, "drag": {"angular": -1.0}}}, "angular"),
    ({"terminal": {"size": 0.045, "mass": 0.02, "drag": {"torque": 1.0}}}, "torque"),
])
def test_bad_lever_exits_2_naming_the_field(tmp_path, change, field):
    d = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
    if "tip" in change:
        d["defaults"].update(change)
    else:
        d.update(change)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d))
    r = CliRunner().invoke(cli, ["show", "--dlon", str(path), "--out",
                                 str(tmp_path / "x.png")])
    assert r.exit_code == 2, r.output
    assert field in r.output and "Traceback" not in r.output


def test_a_dlon_without_levers_dumps_and_hashes_as_before(paper_dlon):
    """The new fields are absent from the dump when unset, so the cached stages of every
    existing study stay valid."""
    d = paper_dlon.model_dump(mode="json")
    assert "tip" not in d["branches"][0] and "drag" not in d["terminal"]
    assert config_sha256(d) == config_sha256(DlonConfig.model_validate(d).model_dump(
        mode="json"))
    with_tip = _with(paper_dlon, tip={"links": 2, "bending_stiffness_scale": 0.1})
    assert with_tip.model_dump()["branches"][1]["tip"]["links"] == 2


# ----------------------------------------------------------------------------- model
def test_soft_lead_softens_the_last_joints_only(paper_dlon, sim_cfg):
    base = sim_model(paper_dlon, sim_cfg)
    soft = sim_model(_with(paper_dlon, tip={"links": 2, "bending_stiffness_scale": 0.1}),
                     sim_cfg)
    k0 = [base.links[i].stiffness for i in base.joint_links]
    k1 = [soft.links[i].stiffness for i in soft.joint_links]
    lead = [soft.links[i].lead for i in soft.joint_links]
    # branch a (joints 0-9) untouched; the last two joints of b (18, 19) and c (28, 29) x 0.1
    assert lead == [False] * 18 + [True] * 2 + [False] * 8 + [True] * 2
    np.testing.assert_allclose(np.array(k1), np.array(k0) * np.where(lead, 0.1, 1.0))
    assert [ln.inertia for ln in soft.links] == [ln.inertia for ln in base.links]


def test_terminal_drag_raises_the_terminal_inertia_floor(paper_dlon, sim_cfg):
    m = sim_model(_with(paper_dlon, drag={"linear": 0.0, "angular": 0.05}), sim_cfg)
    floor = paper_dlon.stabiliser.damping_factor * 0.05 / sim_cfg.rate_hz
    assert m.terminal_drag == (0.0, 0.05)
    for i in m.terminal_links:
        assert min(m.links[i].inertia) == pytest.approx(floor)


# ----------------------------------------------------------------------------- simulator
@pytest.mark.parametrize("drag, u", [
    ({"linear": 0.0, "angular": 0.05}, [0.0, 0.0, 0.15]),     # the heading lags a rotation
    ({"linear": 0.5, "angular": 0.0}, [0.035, 0.035, 0.0]),   # the position lags a pull
])
def test_terminal_drag_slows_the_free_terminals(drag, u, sim_cfg):
    """After 1 s of u from rest, how far each free terminal has moved (position for a pull,
    heading for a rotation): less with the drag (a sign error in the applied force or torque
    would make it more)."""
    dlon, _ = load_dlon(CONFIGS / "dlon" / "paper3_cal.yaml")
    tip = {"links": 1, "bending_stiffness_scale": 0.05}
    u = np.array(u)
    moved = {}
    for name, d in (("free", None), ("drag", drag)):
        with DlonSim(sim_model(_with(dlon, tip=tip, drag=d), sim_cfg), sim_cfg) as sim:
            y0 = sim.reset(hold=0)
            sim.step(u, sim_cfg.rate_hz)  # 1 s
            dy = sim.observe()[1:] - y0[1:]
        # a pull: the displacement across each terminal's branch (along it the cable is rigid)
        th = y0[1:, 2]
        across = -np.sin(th) * dy[:, 0] + np.cos(th) * dy[:, 1]
        moved[name] = np.abs(dy[:, 2]) if u[2] else np.abs(across)
    assert np.all(moved["drag"] < 0.97 * moved["free"]), moved


# ----------------------------------------------------------------------------- stiff-DLO heading
def test_heading_is_reported_and_bounded_only_when_asked(sim_cfg):
    dlon, _ = load_dlon(CONFIGS / "dlon" / "paper3_cal.yaml")
    r = check_stiff_dlo(dlon, sim_cfg, n_perturbations=2, seed=0)
    assert r.passed and r.heading_deviations_rad.shape == (2,)
    assert 0.0 < r.worst_heading_rad < 0.01
    assert r.summary()["worst_heading_rad"] == r.worst_heading_rad
    tight = check_stiff_dlo(dlon, sim_cfg, n_perturbations=2, seed=0,
                            tol_rad=r.worst_heading_rad / 2)
    assert not tight.passed and "heading" in tight.reason
    np.testing.assert_array_equal(tight.curves_m, r.curves_m)


def test_show_lists_the_levers(tmp_path):
    d = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
    d["branches"][1]["tip"] = {"links": 2, "bending_stiffness_scale": 0.05}
    d["terminal"]["drag"] = {"linear": 0.1, "angular": 0.02}
    path = tmp_path / "lead.yaml"
    path.write_text(yaml.safe_dump(d))
    r = CliRunner().invoke(cli, ["show", "--dlon", str(path), "--out", str(tmp_path / "x.png")])
    assert r.exit_code == 0, r.output
    assert "branch b: soft lead of its last 2 link(s)" in r.output
    assert "terminal drag: 0.1 N s/m, 0.02 N m s/rad" in r.output
    assert (tmp_path / "x.png").stat().st_size > 1000




# ----------------------------------------------------------------------------- swivel
def _swivelled(dlon: DlonConfig, k: float, c_t: float) -> DlonConfig:
    d = dlon.model_dump()
    for b in d["branches"][1:]:
        b["swivel"] = {"stiffness": k, "damping": 0.0}
    d["terminal"]["drag"] = {"linear": 0.0, "angular": c_t}
    return DlonConfig.model_validate(d)


@pytest.mark.parametrize("swivel, field", [
    ({"stiffness": 0.0}, "stiffness"),
    ({"stiffness": 0.01, "limit_deg": 200}, "limit_deg"),
    ({"stiffness": 0.01, "spring": 1}, "spring"),
])
def test_bad_swivel_exits_2_naming_the_field(tmp_path, swivel, field):
    d = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
    d["branches"][2]["swivel"] = swivel
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d))
    r = CliRunner().invoke(cli, ["show", "--dlon", str(path), "--out", str(tmp_path / "x.png")])
    assert r.exit_code == 2, r.output
    assert field in r.output and "Traceback" not in r.output


def test_swivel_adds_one_joint_at_the_terminal_centre(paper_dlon, sim_cfg):
    base = sim_model(paper_dlon, sim_cfg)
    m = sim_model(_swivelled(paper_dlon, 0.002, 0.0), sim_cfg)
    assert m.n_joints == base.n_joints + 2
    assert [m.joint_names[i] for i in (20, 31)] == ["q_b_swivel", "q_c_swivel"]
    # a swivel angle turns the cube about its own centre: its position does not move
    q = m.rest_q.copy()
    q[20] += 0.5
    y0, y1 = terminal_poses(m, np.zeros(3), m.rest_q), terminal_poses(m, np.zeros(3), q)
    np.testing.assert_allclose(y1[:, :2], y0[:, :2], atol=1e-12)
    assert y1[1, 2] - y0[1, 2] == pytest.approx(0.5)


def test_a_slow_swivel_passes_on_position_and_fails_a_heading_tolerance(sim_cfg):
    """A dragging connector on a soft swivel (time constant c / k = 5 s) leaves its centre in
    place, so the paper's position rule passes, while its heading is still off after 10 s:
    what the heading tolerance is for."""
    dlon, _ = load_dlon(CONFIGS / "dlon" / "paper3_cal.yaml")
    d = _swivelled(_scaled(dlon, 1.5), 0.002, 0.01)
    r = check_stiff_dlo(d, sim_cfg, n_perturbations=2, seed=0)
    assert r.passed, r.reason
    assert r.worst_heading_rad > 0.01          # measured 0.03-0.05 rad
    strict = check_stiff_dlo(d, sim_cfg, n_perturbations=2, seed=0, tol_rad=0.01)
    assert not strict.passed and "heading" in strict.reason


def _scaled(dlon: DlonConfig, factor: float) -> DlonConfig:
    d = dlon.model_dump()
    for b in d["branches"]:
        b["bending_stiffness"] *= factor
    return DlonConfig.model_validate(d)

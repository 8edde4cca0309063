"""The stiff-DLO property (dlonid.stiffness): a unique stable state for fixed terminal poses.

The paper's definition as issue #11 states it: from random joint perturbations of ±0.15 rad with
the held terminal fixed, every free terminal returns to within 2 mm of the same equilibrium
within 10 s (and stays within it for 5 s more). Measured here (3 perturbations, seed 0): tree4
settles in 1.3–2.0 s; paper3 (a relaxation time of about 4 s) is still 6–13 mm away after 10 s
and within 0.15 mm after 30 s, so it meets the property only with 30 s; a floppy paper3
(EI × 1e-4) has barely moved back (84–234 mm) after 10 s.
"""


import numpy as np
import pytest

from dlonid.calibrate import candidate
from dlonid.config import DlonConfig, load_dlon
from dlonid.errors import InputError
from dlonid.stiffness import check_stiff_dlo

from .conftest import CONFIGS

#: Shipped DLONs that meet the paper's definition (10 s, 2 mm).
STIFF = ["tree4", "paper3_cal", "star5", "paper3_swivel"]
#: Shipped DLONs that settle within 2 mm only in 30 s (relaxation times of about 4 s).
SLOW = ["paper3", "paper3_cal30"]


def _scaled(dlon: DlonConfig, factor: float) -> DlonConfig:
    d = dlon.model_dump()
    for b in d["branches"]:
        b["bending_stiffness"] *= factor
    return DlonConfig.model_validate(d)


def test_every_shipped_dlon_is_listed():
    shipped = sorted(p.stem for p in (CONFIGS / "dlon").glob("*.yaml"))
    assert shipped == sorted([*STIFF, *SLOW])


@pytest.mark.parametrize("name", STIFF)
def test_shipped_dlon_is_stiff(name, sim_cfg):
    dlon, _ = load_dlon(CONFIGS / "dlon" / f"{name}.yaml")
    r = check_stiff_dlo(dlon, sim_cfg, n_perturbations=3, seed=0)
    assert r.passed, r.reason
    assert r.reason == ""
    assert (r.initial_deviations_m > 0.02).all()  # the perturbations really moved the DLON
    assert (r.deviations_m < 0.002).all()
    assert np.all(r.settle_times_s <= 10.0)
    assert r.equilibrium_drift_m < 1e-4
    assert r.equilibrium.shape == (dlon.n_terminals, 3)


@pytest.mark.parametrize("name", SLOW)
def test_slow_dlon_needs_30_s(name, sim_cfg):
    """paper3 (and paper3_cal30, calibrated under a 30 s settle) relax with time constants of
    seconds: not StDLOs by the 10 s definition, StDLOs with 30 s."""
    dlon, _ = load_dlon(CONFIGS / "dlon" / f"{name}.yaml")
    r10 = check_stiff_dlo(dlon, sim_cfg, seed=0)
    assert not r10.passed and "after 10 s" in r10.reason
    r30 = check_stiff_dlo(dlon, sim_cfg, seed=0, settle_s=30.0)
    assert r30.passed, r30.reason
    assert np.all((r30.settle_times_s > 10.0) & (r30.settle_times_s < 30.0))
    n = r10.curves_m.shape[1]  # 0-15 s: 10 s and the 5 s it must stay within 2 mm
    np.testing.assert_allclose(r30.curves_m[:, :n], r10.curves_m, rtol=1e-9)


def test_paper3_is_6_to_13_mm_off_after_10_s(paper_dlon, sim_cfg):
    r = check_stiff_dlo(paper_dlon, sim_cfg, seed=0)
    assert 0.005 < r.worst_m < 0.015


def test_an_oscillation_passing_the_equilibrium_at_10_s_fails(paper_dlon, sim_cfg):
    """A lightly damped candidate of the first calibration (drag 0.42): within the 2 mm
    tolerance at 10 s (0.09-0.2 mm with the velocity-motor friction it was found with, 0.5-0.9 mm
    with the torque friction), but swinging through it, 3-11 mm over 10-15 s. It does not
    settle."""
    params = {"stiffness_scale": 1.443, "damping_scale": 0.1611, "drag_linear": 0.4196,
              "drag_angular": 0.5459, "friction_scale": 0.3119, "joint_limit_deg": 48.29,
              "stiffness_ratio.b": 0.294, "stiffness_ratio.c": 0.8266}
    r = check_stiff_dlo(candidate(paper_dlon, params), sim_cfg, seed=0)
    assert (r.deviation_at(10.0) < 0.001).all()
    assert not r.passed and r.worst_m > 0.002
    assert not np.any(r.settle_times_s <= 10.0)  # later, or NaN: not back by the end
    assert check_stiff_dlo(candidate(paper_dlon, params), sim_cfg, seed=0, hold_s=0.0).passed


def test_floppy_dlon_fails(paper_dlon, sim_cfg):
    r = check_stiff_dlo(_scaled(paper_dlon, 1e-4), sim_cfg, seed=0)
    assert not r.passed
    assert "mm from the equilibrium" in r.reason
    assert r.worst_m > 0.05
    assert np.isnan(r.settle_times_s).all()
    assert r.summary()["passed"] is False


def test_divergence_fails_with_reason(paper_dlon, sim_cfg):
    d = paper_dlon.model_dump()
    d["stabiliser"] = {"spring_factor": 0.0, "damping_factor": 0.0}
    d["drag"] = {"linear": 0.0, "angular": 0.0}
    for b in d["branches"]:
        b["bending_stiffness"] = 50.0
    r = check_stiff_dlo(DlonConfig.model_validate(d), sim_cfg, n_perturbations=1, seed=0)
    assert not r.passed
    assert r.reason.startswith("diverged")
    assert r.worst_m == np.inf


def test_paper3_swivel_is_stiff_by_position_and_slow_by_heading(sim_cfg):
    """The paper study's DLON (2026-12-15): its swivelling connectors' headings relax with a
    time constant of seconds without moving their centres, so it is a stiff DLON by the
    paper's (position) definition while a heading is still off by a few hundredths of a
    radian after 10 s (docs/notes/2026-12-15-regime.md)."""
    dlon, _ = load_dlon(CONFIGS / "dlon" / "paper3_swivel.yaml")
    r = check_stiff_dlo(dlon, sim_cfg, n_perturbations=3, seed=0)
    assert r.passed and r.worst_m < 0.002
    assert 0.005 < r.worst_heading_rad < 0.2
    assert not check_stiff_dlo(dlon, sim_cfg, n_perturbations=3, seed=0, tol_rad=0.005).passed


def test_bad_arguments(paper_dlon, sim_cfg):
    with pytest.raises(InputError):
        check_stiff_dlo(paper_dlon, sim_cfg, tol_m=0.0)
    with pytest.raises(InputError):
        check_stiff_dlo(paper_dlon, sim_cfg, tol_rad=0.0)
    with pytest.raises(InputError):
        check_stiff_dlo(paper_dlon, sim_cfg, held=3)

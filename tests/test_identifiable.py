"""What makes the rigid-body term identifiable from the SINDy coefficients (issue #11 item 5):
the paper's protocol (one initial pose, constant u) makes the library rank-deficient; a spread
of initial poses or piecewise-constant u does not; the centred estimate reads C through
constant-offset substitutes; collect's protocol options are validated and seeded."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.collect import CollectJob, simulate_trajectory, trajectory_seed
from dlonid.config import CollectConfig, SimConfig, SindyConfig, load_study
from dlonid.dataset import read_dataset
from dlonid.protocol import protocol_draws
from dlonid.sindy.fit import fit_sindy, library_inputs
from dlonid.sindy.library import feature_index, polynomial_powers, recentre_matrix, theta
from dlonid.sindy.rigid import extract_rigid_body, free_terminals
from dlonid.sindy.synthetic import synthetic_dataset
from dlonid.stiffness import check_stiff_dlo

from .conftest import write_study

TIGHT = {"lam_range": (1e-7, 1e-5), "threshold_range": (1e-3, 1e-2)}


def _confound_conditioning(ds) -> float:
    """σ_min / σ_max of Θ's columns [v_y, ω_z, θ_h v_y, y_h ω_z] (held terminal h): ~0 when
    θ_h v_y − y_h ω_z is a combination of v_y and ω_z on every sample."""
    m = 3 * ds.n_terminals
    h = ds.held_terminal
    powers = polynomial_powers(m + 3, 2)
    cols = [feature_index(powers, e) for e in ({m + 1: 1}, {m + 2: 1},
                                               {3 * h + 2: 1, m + 1: 1},
                                               {3 * h + 1: 1, m + 2: 1})]
    X = theta(library_inputs(ds), powers).reshape(-1, powers.shape[0])[:, cols]
    X = X / np.linalg.norm(X, axis=0)
    s = np.linalg.svd(X, compute_uv=False)
    return float(s[-1] / s[0])


def test_paper_protocol_is_rank_deficient_and_the_candidates_are_not():
    paper, _ = synthetic_dataset(3, 1, same_start=True, n_trajectories=20, seed=3)
    spread, _ = synthetic_dataset(3, 1, n_trajectories=20, seed=3)
    segments, _ = synthetic_dataset(3, 1, same_start=True, u_segments=3, n_trajectories=20,
                                    seed=3)
    assert _confound_conditioning(paper) < 1e-9
    assert _confound_conditioning(spread) > 1e-3
    assert _confound_conditioning(segments) > 1e-3


@pytest.mark.parametrize("kw", [{}, {"same_start": True, "u_segments": 3}])
def test_identifiable_protocol_coefficient_C_equals_projection(kw):
    """Zero residual: the projection of f_s on f_rb is C itself, and so must the coefficient
    estimates be (both 'pattern' and 'centred')."""
    C = np.linspace(0.6, 0.9, 9)
    powers = polynomial_powers(12, 2)
    ds, truth = synthetic_dataset(3, 1, C, np.zeros((powers.shape[0], 9)), n_trajectories=40,
                                  seed=5, **kw)
    r = fit_sindy(ds, SindyConfig(n_trials=4, **TIGHT), seed=0)
    free = [i for i in range(9) if i // 3 in free_terminals(3, 1)]
    proj = r.rigid.C_estimates["projection"][free]
    assert np.allclose(proj, truth.C[free], rtol=1e-3)
    for name in ("pattern", "centred", "per_terminal"):
        assert np.max(np.abs(r.rigid.C_estimates[name][free] - proj)) < 1e-3, name
    rb = r.metrics["rigid_body"]
    assert rb["C_headline"] == "per_terminal"
    assert rb["C"] == rb["C_estimates"]["per_terminal"]


def test_per_terminal_estimate_reads_through_another_terminals_substitute():
    """Rigid motion (C = 1, no residual) of three terminals from one start with u in three
    segments (so the held pose does not alias v and ω): p_2 − p_h is a fixed linear map of
    p_1 − p_h, so a Ξ that carries x2's (y_h − y_2) ω_z on terminal 1's features is the same
    function; 'pattern' and 'centred' read far from 1, 'per_terminal' (a refit that cannot use
    terminal 1's features for terminal 2) reads 1."""
    from dlonid.sindy.optimizer import make_optimizer
    from dlonid.sindy.per_terminal import fit_per_terminal, terminal_features

    powers = polynomial_powers(12, 2)
    ds, truth = synthetic_dataset(3, 0, np.ones(9), np.zeros((powers.shape[0], 9)),
                                  same_start=True, u_segments=3, n_trajectories=12, seed=4)
    # offsets of terminals 1 and 2 from the held one (rigid: the same map on every sample)
    d1 = ds.y[..., 3:5] - ds.y[..., 0:2]
    d2 = ds.y[..., 6:8] - ds.y[..., 0:2]
    A = np.linalg.lstsq(d1.reshape(-1, 2), d2.reshape(-1, 2), rcond=None)[0]  # d2 = d1 A
    assert np.allclose(d1 @ A, d2, atol=1e-9)
    Xi = truth.Xi.copy()
    wz = 11
    # x2' = vx − (y2 − y0) wz; (y2 − y0) = A[0,1] (x1 − x0) + A[1,1] (y1 − y0)
    for e in ({1: 1, wz: 1}, {7: 1, wz: 1}):
        Xi[feature_index(powers, e), 6] = 0.0
    for col, coef in ((3, -A[0, 1]), (0, A[0, 1]), (4, -A[1, 1]), (1, A[1, 1])):
        Xi[feature_index(powers, {col: 1, wz: 1}), 6] += coef
    z = library_inputs(ds)
    assert np.allclose(theta(z, powers) @ Xi, theta(z, powers) @ truth.Xi, atol=1e-9)
    Xi_t = fit_per_terminal(ds.subset("train"), powers,
                            lambda: make_optimizer("stlasso", 1e-7, 1e-3))
    assert not np.any(Xi_t[np.setdiff1d(np.arange(powers.shape[0]),
                                        terminal_features(powers, 3, 0, 2)), 6:9])
    rb = extract_rigid_body(Xi, powers, 3, 0, ds.y, ds.u, ds.ydot, headline="per_terminal",
                            Xi_terminal=Xi_t)
    # pattern: (1 [v_x] + A[1,1] [y_h ω_z] − 0 [y_2 ω_z]) / 3
    assert rb.C_estimates["pattern"][6] == pytest.approx((1 + A[1, 1]) / 3, abs=1e-9)
    assert abs(rb.C_estimates["pattern"][6] - 1) > 0.1
    assert abs(rb.C_estimates["centred"][6] - 1) > 0.1
    assert rb.C_estimates["per_terminal"][6] == pytest.approx(1.0, abs=1e-3)
    assert rb.C_estimates["projection"][6] == pytest.approx(1.0, abs=1e-6)


def test_centred_estimate_reads_through_a_constant_offset_substitute():
    """θ_t − θ_h ≡ φ_t on every sample (rigid motion from one start): a Ξ that carries θ̇_t on
    (θ_t ω_z − θ_h ω_z) / φ_t is the same function; 'pattern' reads 0, 'centred' reads 1."""
    powers = polynomial_powers(12, 2)
    ds, truth = synthetic_dataset(3, 1, np.ones(9), np.zeros((powers.shape[0], 9)),
                                  same_start=True, n_trajectories=10, seed=2)
    Xi = truth.Xi.copy()
    wz = feature_index(powers, {11: 1})
    for t in (0, 2):
        phi = float(ds.y[0, 0, 3 * t + 2] - ds.y[0, 0, 5])
        Xi[wz, 3 * t + 2] = 0.0
        Xi[feature_index(powers, {3 * t + 2: 1, 11: 1}), 3 * t + 2] += 1 / phi
        Xi[feature_index(powers, {5: 1, 11: 1}), 3 * t + 2] -= 1 / phi
    z = library_inputs(ds)
    assert np.allclose(theta(z, powers) @ Xi, theta(z, powers) @ truth.Xi, atol=1e-9)
    rb = extract_rigid_body(Xi, powers, 3, 1, ds.y, ds.u, ds.ydot, headline="centred")
    for i in (2, 8):
        assert rb.C_estimates["pattern"][i] == 0.0
        assert rb.C_estimates["centred"][i] == pytest.approx(1.0, abs=1e-6)
        assert rb.C_estimates["projection"][i] == pytest.approx(1.0, abs=1e-6)
    assert np.array_equal(rb.C, rb.C_estimates["centred"])


def test_recentre_matrix_is_the_same_function():
    powers = polynomial_powers(5, 3)
    rng = np.random.default_rng(0)
    c, z = rng.normal(size=5), rng.normal(size=(20, 5))
    T = recentre_matrix(powers, c)
    assert np.allclose(theta(z, powers), theta(z - c, powers) @ T, atol=1e-12)
    with pytest.raises(ValueError, match="full polynomial library"):
        recentre_matrix(powers[1:], c)  # no bias feature


# ----------------------------------------------------------------------------- collect
def test_protocol_draws_paper_protocol_draws_nothing():
    c = CollectConfig(n_trajectories=3, duration_s=4.0, trim_s=(0.5, 1.0),
                      initial_pose_spread=(0, 0, 0), u_segment_s=0.0)
    u0 = np.array([0.01, -0.02, 0.1])
    base, steps = protocol_draws(c, 123, u0, 960, 240)
    assert np.array_equal(base, np.zeros(3)) and steps.shape == (960, 3)
    assert np.all(steps == u0)


def test_protocol_draws_seeded_within_bounds_and_segmented():
    c = CollectConfig(n_trajectories=3, duration_s=4.0, trim_s=(0.5, 1.0),
                      initial_pose=(0.1, 0.2, 0.3), initial_pose_spread=(0.05, 0.1, 1.0),
                      u_segment_s=1.0)
    u0 = np.array([0.01, -0.02, 0.1])
    base, steps = protocol_draws(c, 7, u0, 960, 240)
    again = protocol_draws(c, 7, u0, 960, 240)
    assert np.array_equal(base, again[0]) and np.array_equal(steps, again[1])
    assert np.all(np.abs(base - [0.1, 0.2, 0.3]) <= [0.05, 0.1, 1.0])
    assert not np.array_equal(base, protocol_draws(c, 8, u0, 960, 240)[0])
    segs = steps[::240]
    assert segs.shape == (4, 3) and np.array_equal(segs[0], u0)
    assert np.all(steps == np.repeat(segs, 240, axis=0))
    assert np.all((segs >= c.u_low) & (segs <= c.u_high))
    assert len({tuple(s) for s in segs}) == 4


def test_paper_protocol_trajectory_unchanged_by_the_new_options(paper_dlon):
    """Spread 0 and no segments: the same arrays as before the options existed (u is still the
    3-vector of the trajectory's first draw)."""
    c = CollectConfig(n_trajectories=3, duration_s=1.5, trim_s=(0.2, 0.4), end_margin_s=0.25)
    r = simulate_trajectory(CollectJob(paper_dlon, SimConfig(), c, 4), 1)
    rng = np.random.default_rng(trajectory_seed(4, 1))
    assert np.array_equal(r["u"], rng.uniform(np.array(c.u_low), np.array(c.u_high)))


def test_segmented_trajectory_stores_u_per_sample(paper_dlon):
    c = CollectConfig(n_trajectories=3, duration_s=3.0, trim_s=(0.2, 0.4), end_margin_s=0.25,
                      u_segment_s=1.0, initial_pose_spread=(0.05, 0.05, 0.5))
    job = CollectJob(paper_dlon, SimConfig(), c, 4)
    r = simulate_trajectory(job, 0)
    assert r["u"].shape == r["y"][:, :3].shape
    # the held terminal's filtered rate follows the filtered u, across the switches too
    assert np.abs(r["ydot"][:, :3] - r["u"]).max() < 0.1 * np.abs(r["u"]).max()
    assert np.array_equal(r["y"], simulate_trajectory(job, 0)["y"])


@pytest.mark.parametrize(("key", "value", "field"), [
    ("u_segment_s", -1.0, "collect.u_segment_s"),
    ("u_segment_s", 0.05, "collect"),   # shorter than the filter's period
    ("initial_pose_spread", [0.1, -0.1, 0.0], "collect.initial_pose_spread"),
    ("initial_pose_spread", [0.1, 0.1], "collect.initial_pose_spread"),
    ("initial_pose_spread", [0.1, 0.1, ".nan"], "collect.initial_pose_spread"),
])
def test_bad_protocol_values_exit_2_naming_the_field(tmp_path, key, value, field):
    p = write_study(tmp_path)
    d = yaml.safe_load(p.read_text())
    d["collect"][key] = value
    p.write_text(yaml.safe_dump(d).replace("'.nan'", ".nan"))
    r = CliRunner().invoke(cli, ["collect", "--study", str(p), "--workdir",
                                 str(tmp_path / "w")], catch_exceptions=False)
    assert r.exit_code == 2, r.output
    assert field in r.output and "Traceback" not in r.output
    if key == "u_segment_s" and value > 0:
        assert "u_segment_s" in r.output and "cutoff_hz" in r.output
    assert not (tmp_path / "w" / "dataset.h5").exists()


def test_collect_records_protocol_and_stiff_check_same_bytes(tmp_path):
    p = write_study(tmp_path, initial_pose_spread=[0.05, 0.05, 0.5], u_segment_s=0.5)
    out = []
    for w in ("a", "b"):
        r = CliRunner().invoke(cli, ["-q", "collect", "--study", str(p), "--workdir",
                                     str(tmp_path / w)], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        out.append(read_dataset(tmp_path / w / "dataset.h5"))
    for name in ("y", "ydot", "u", "x"):
        assert np.array_equal(getattr(out[0], name), getattr(out[1], name)), name
    js = json.loads((tmp_path / "a" / "collect.json").read_text())
    assert js["protocol"] == {"initial_pose_spread": [0.05, 0.05, 0.5], "u_segment_s": 0.5,
                              "paper": False}
    study = load_study(p)
    direct = check_stiff_dlo(study.dlon, study.config.sim, held=0, seed=3)
    st = js["stiff_dlo"]
    assert (st["passed"], st["reason"], st["seed"]) == (direct.passed, direct.reason, 3)
    assert st["worst_m"] == direct.worst_m and st["held"] == 0
    assert js["stiff_dlo"] == json.loads((tmp_path / "b" / "collect.json").read_text())[
        "stiff_dlo"]
    # the u of a trajectory changes within it
    assert np.ptp(out[0].u[0], axis=0).max() > 0
    assert study.config.collect.u_segment_s == 0.5

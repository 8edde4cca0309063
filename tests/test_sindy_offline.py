"""The offline SINDy model as a closed-loop baseline: its B is f_s's input Jacobian at u = 0,
it runs in run-install through the registry, needs fit-sindy's artifact, and shows in Table
III with its registry label and no paper value."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.models import registry
from dlonid.models.rigid import B_rb
from dlonid.models.sindy_offline import SindyOfflineModel, _example
from dlonid.sindy.library import polynomial_powers
from dlonid.sindy.model import SindyModel

from .conftest import CONFIGS

SMOKE = str(CONFIGS / "study" / "smoke.yaml")


def _run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_B_is_the_input_jacobian_of_f_s_at_rest():
    rng = np.random.default_rng(3)
    fitted = _example(3, 0, rng)  # a dense random degree-2 model: u^2 and y u terms
    m = SindyOfflineModel(fitted, 3, 0)
    assert m.alpha_ == 0.0
    y = rng.normal(0, 0.3, (5, 9))
    h = 1e-3  # f_s is quadratic in u: the central difference is exact up to round-off
    J = np.stack([(fitted.predict_ydot(y, h * e) - fitted.predict_ydot(y, -h * e)) / (2 * h)
                  for e in np.eye(3)], axis=-1)
    B = m.B(y)
    np.testing.assert_allclose(B[:, 3:], J[:, 3:], rtol=1e-7, atol=1e-9)  # free terminals
    np.testing.assert_array_equal(B[:, :3], np.broadcast_to(np.eye(3), (5, 3, 3)))  # held


def test_a_control_affine_f_s_is_reproduced_up_to_its_drift():
    # degree 2 restricted to features with at most one power of u: f_s = f(y, 0) + B(y) u
    powers = polynomial_powers(12, 2)
    keep = powers[:, 9:].sum(axis=1) <= 1
    rng = np.random.default_rng(4)
    Xi = rng.normal(size=(int(keep.sum()), 9))
    fitted = SindyModel(Xi=Xi, powers=powers[keep], output_names=tuple("abcdefghi"),
                        input_names=("vx", "vy", "wz"), held_terminal=1, dt=1 / 30)
    m = SindyOfflineModel(fitted, 3, 1)
    y, u = rng.normal(size=(4, 9)), rng.uniform(-0.05, 0.05, (4, 3))
    free = [0, 1, 2, 6, 7, 8]
    want = fitted.predict_ydot(y, u) - fitted.predict_ydot(y, np.zeros(3))
    np.testing.assert_allclose(m.predict_ydot(y, u)[:, free], want[:, free], atol=1e-12)


def test_another_held_terminal_is_the_rigid_body_and_says_so():
    m = SindyOfflineModel(_example(3, 0, np.random.default_rng(5)), 3, 0)
    m.reset(held=2, mated=[0])
    y = np.random.default_rng(6).normal(size=9)
    assert m.alpha_ == 1.0 and m.n_params == 0
    np.testing.assert_array_equal(m.B(y), B_rb(y, 2, [0]))


def test_it_is_registered_with_its_artifact():
    spec = registry.get("sindy")
    assert spec.needs == {"artifact"} and spec.files == ("sindy/model.json",)
    assert registry.installable()[-1] == "sindy"


@pytest.fixture(scope="module")
def sindy_workdir(smoke_dataset, tmp_path_factory):
    w = tmp_path_factory.mktemp("sindy_offline")
    shutil.copy(smoke_dataset, w / "dataset.h5")
    r = _run("-q", "fit-sindy", "--study", SMOKE, "--workdir", w)
    assert r.exit_code == 0, r.output
    return w


def test_run_install_needs_fit_sindy(tmp_path):
    r = _run("-q", "run-install", "--study", SMOKE, "--workdir", tmp_path, "--model", "sindy")
    assert r.exit_code == 2, r.output
    assert "fit-sindy" in r.output and "no finished fit" in r.output
    assert not (tmp_path / "install").exists() or not any((tmp_path / "install").iterdir())


def test_sindy_baseline_end_to_end_on_the_smoke_study(sindy_workdir):
    """run-install with the registered model alone (nothing else names it), Table III
    shows it with its label and the paper's 'no value' marker, a re-run keeps it, and a
    re-fit SINDy model (another artifact) redoes it."""
    import h5py

    from dlonid.report import tables as T
    from dlonid.report.artifacts import load_artifacts

    w = sindy_workdir
    r = _run("-q", "run-install", "--study", SMOKE, "--workdir", w, "--model", "sindy",
             "--model", "rigid")
    assert r.exit_code == 0, r.output
    metrics = json.loads((w / "install" / "metrics.json").read_text())
    run = metrics["tiny"]["sindy"]
    assert run["n_tms"] >= 1 and run["n_solves"] > 0, run
    with h5py.File(w / "install" / "tiny.sindy.h5") as f:
        held, alpha, phase = f["held"][()], f["alpha"][()], f["phase"][()]
        sha = f.attrs["artifact_sha256"]
        fitted_held = json.loads((w / "sindy" / "model.json").read_text())["held_terminal"]
    ctl = phase == 1
    # the SINDy B while its fitted terminal is held, the rigid body otherwise (recorded)
    np.testing.assert_array_equal(alpha[ctl], np.where(held[ctl] == fitted_held, 0.0, 1.0))
    assert len(sha) == 64

    table = T.table3(load_artifacts(w, SMOKE))
    rows = {(row[0].text, row[1].value): row for row in table.rows}
    row = rows["tiny", "sindy"]
    assert row[1].text == registry.get("sindy").label
    assert row[3].text == T.MISSING and row[5].text == T.MISSING  # no paper value

    r = _run("run-install", "--study", SMOKE, "--workdir", w, "--model", "sindy")
    assert r.exit_code == 0 and "keeping 1 finished run" in r.output, r.output
    model = json.loads((w / "sindy" / "model.json").read_text())
    model["Xi"] = [[0.0 for _ in row] for row in model["Xi"]]  # another fit: f_s = 0
    (w / "sindy" / "model.json").write_text(json.dumps(model))
    r = _run("run-install", "--study", SMOKE, "--workdir", w, "--model", "sindy")
    assert r.exit_code == 0 and "keeping" not in r.output, r.output
    with h5py.File(w / "install" / "tiny.sindy.h5") as f:
        assert f.attrs["artifact_sha256"] != sha

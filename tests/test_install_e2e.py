"""End to end: Install-DLON on the smoke study's problem completes with both models."""

import json

import h5py
import numpy as np
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import InstallConfig
from dlonid.control.constraints import d_beta


def test_smoke_installation_completes(tmp_path):
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir",
                                 str(tmp_path)], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    metrics = json.loads((tmp_path / "install" / "metrics.json").read_text())
    problems = [k for k, v in metrics.items() if isinstance(v, dict) and "composite" in v]
    assert problems
    for p in problems:
        for model in ("rigid", "composite"):
            run = metrics[p][model]
            assert run["finished"] is True, (p, model, run)
            # one TM per receptacle (3): no terminal needed a second attempt
            assert run["n_tms"] == run["n_mated"] == 3 and run["solver_failures"] == 0
            with h5py.File(tmp_path / "install" / f"{p}.{model}.h5") as f:
                y_end = f["y"][-1]
                goals = {int(t): g for t, g in json.loads(f.attrs["goals"]).items()}
            cfg = InstallConfig()
            for t, g in goals.items():  # every terminal sits at its goal (the mate test)
                assert d_beta(y_end[t], np.array(g), cfg.mpc.beta) < cfg.eps_g, (p, model, t)
        assert metrics[p]["composite"]["max_c_all"] < 0  # no violation at any step

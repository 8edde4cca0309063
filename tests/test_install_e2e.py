"""End to end: Install-DLON on the smoke study's problem completes with both models."""

import json

from click.testing import CliRunner

from dlonid.cli import cli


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
            assert run["n_tms"] >= 1 and run["solver_failures"] == 0
        assert metrics[p]["composite"]["max_c_all"] < 0  # no violation at any step
    assert list((tmp_path / "install").glob("*.h5"))

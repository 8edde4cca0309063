"""The paper's four problems (dlonid/configs/problems easy, rotated, obstacles, wall) with the
rigid and the composite model on paper3, as `dlonid run-install --study stiff` runs them: what
Table III showed before the paper study moved to paper3_swivel (its Table III:
docs/notes/2026-12-15-make-all-paper3-swivel.md).

Slow (`make test-slow`): eight Install-DLON runs, about 10 s of simulation here.

Measured at 1a15064 (max c between TMs / final c / max c over all steps, m; all installed, 3 TMs,
no solver failure):

=========  ==========================  ==========================
problem    rigid                       composite
=========  ==========================  ==========================
easy       -0.086 / -0.267 / -0.080    -0.086 / -0.267 / -0.080
rotated    -0.038 / -0.038 / -0.038    -0.038 / -0.038 / -0.038
obstacles  -0.063 / -0.150 / +0.0050   -0.062 / -0.150 / -0.0008
wall       -0.006 / -0.199 / -0.006    -0.006 / -0.199 / -0.006
=========  ==========================  ==========================

The paper's key result reproduced: on ``obstacles`` the rigid model violates a clearance during
a terminal manipulation (max c over all steps > 0) and the composite does not. Unlike the
paper, our rigid model still finishes ``obstacles`` (the paper: "did not finish"), and the
between-TM values are negative everywhere (the paper has positive ones on ``wall``).
"""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from dlonid.cli import cli

PROBLEMS = ("easy", "rotated", "obstacles", "wall")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def table3(tmp_path_factory) -> dict:
    w = tmp_path_factory.mktemp("paper")
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "stiff", "--workdir", str(w),
                                 "--model", "rigid", "--model", "composite"],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return json.loads((w / "install" / "metrics.json").read_text())


@pytest.mark.parametrize("problem", PROBLEMS)
def test_the_composite_installs_every_paper_problem_without_a_violation(table3, problem):
    e = table3[problem]["composite"]
    assert e["finished"] is True and e["n_tms"] == e["n_mated"] == 3, e
    assert e["solver_failures"] == 0
    assert e["max_c_all"] < 0, e          # at every control sample, during TMs too
    assert e["max_c_between"] < 0 and e["final_c"] < 0
    assert e["final_c"] <= e["max_c_between"]


@pytest.mark.parametrize("problem", PROBLEMS)
def test_the_rigid_model_on_the_paper_problems(table3, problem):
    e = table3[problem]["rigid"]
    assert e["finished"] is True and e["n_tms"] == 3, e  # measured: it finishes all four
    assert e["max_c_between"] < 0 and e["final_c"] < 0
    if problem == "obstacles":  # Table III's key result: the rigid model violates here
        assert e["max_c_all"] > 0, e
        assert e["max_c_all"] > table3[problem]["composite"]["max_c_all"]
    else:
        assert e["max_c_all"] < 0, e

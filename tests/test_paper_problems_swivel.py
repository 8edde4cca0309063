"""The paper study's four problems on paper3_swivel (dlonid/configs/problems/paper3_swivel_*.yaml,
docs/notes/2026-12-24-problems-swivel.md): they carry the paper's names (Table III matches rows
by the problem's ``name``), validate with the study's DLON, and ``rotated`` makes a free
terminal's clearance constraint bind. The stiff study keeps the paper3 problems
(tests/test_paper_problems.py).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from dlonid import paper
from dlonid.cli import cli
from dlonid.config import load_study
from dlonid.control.install import install_dlon
from dlonid.control.run import load_problem, study_problem

FILES = {"easy": "paper3_swivel_easy", "rotated": "paper3_swivel_rotated",
         "obstacles": "paper3_swivel_obstacles", "wall": "paper3_swivel_wall"}


@pytest.mark.parametrize("study", ["paper", "paper_identifiable"])
def test_the_paper_studies_install_their_own_problems_under_the_papers_names(study):
    s = load_study(study)
    assert s.config.install.problems == list(FILES.values())
    names = []
    for ref in s.config.install.problems:
        problem, dlon, path = study_problem(s, ref)  # runs the problem checks
        assert path.stem == ref and dlon.name == s.dlon.name == "paper3_swivel"
        names.append(problem.name)
    assert names == list(paper.TABLE3)  # the rows the report sets beside the paper's


def test_the_new_problems_validate_with_their_own_dlon():
    for name, ref in FILES.items():
        problem, dlon, _ = load_problem(ref)  # the problem checks (scene.check_problem)
        assert problem.name == name and problem.dlon == dlon.name == "paper3_swivel"
        assert len(problem.receptacles) == 3


def test_the_stiff_study_keeps_the_paper3_problems():
    s = load_study("stiff")
    assert s.config.install.problems == ["easy", "rotated", "obstacles", "wall"]
    assert {load_problem(p)[1].name for p in s.config.install.problems} == {"paper3"}


def _first_tms(ref: str, model: str, n_tms: int, n_bar: int):
    s = load_study("paper")
    problem, dlon, _ = study_problem(s, ref)
    inst = s.config.install.model_copy(update={"max_tms": n_tms, "N_bar": n_bar})
    return install_dlon(problem, dlon, s.config.sim, inst, model, s.config.seed)


# (problem, the designed TM, its held terminal, the free terminal whose constraint binds)
DESIGNED = [("paper3_swivel_easy", 0, 1, 2), ("paper3_swivel_rotated", 1, 2, 0)]


@pytest.mark.parametrize(("ref", "tm", "held", "free"), DESIGNED)
def test_the_designed_tm_makes_a_free_terminals_clearance_bind(ref, tm, held, free):
    """The designed TM (easy: the first, t1 carried, t2 overshooting its goal; rotated: the
    second, t2 held, t0 swung round the mated t1) with the rigid and the paper's composite
    model. The models differ only in what they predict for free terminals (the held one's
    rows are the identity in both), so the runs part exactly when a free terminal's
    constraint binds. N_bar 600 cuts a TM short; the steps before are those of the full run.
    With the paper3 layouts on paper3_swivel both runs were equal to the printed digits."""
    runs = {m: _first_tms(ref, m, tm + 1, 600) for m in ("rigid", "composite")}
    a, b = runs["rigid"], runs["composite"]
    assert int(a.held[a.tm == tm][0]) == held
    n0 = int((a.tm < tm).sum())
    assert np.allclose(a.y[:n0], b.y[:n0], atol=1e-6)  # the TMs before: nothing binds
    n = min(len(a.y), len(b.y))
    assert np.abs(a.y[n0:n, free, :2] - b.y[n0:n, free, :2]).max() > 0.002
    assert np.nanmax(a.c_terminal[a.tm == tm, free]) > -0.002  # pressed against a ring


@pytest.mark.slow
def test_table_iii_of_the_paper_study_tells_the_models_apart(tmp_path):
    """run-install of the paper study with the rigid and the composite model (8 runs, about
    1 CPU-min here): the composite finishes all four problems, and the two models' Table III
    entries differ in all four (issue #11: in at least 3; measured at 40b55a3, the note)."""
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "paper", "--workdir",
                                 str(tmp_path), "--model", "rigid", "--model", "composite"],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "install" / "metrics.json").read_text())
    for prob in FILES:
        assert m[prob]["composite"]["finished"] is True, m[prob]["composite"]
    keys = ("n_tms", "max_c_all", "max_c_between", "final_c")
    differ = {p for p in FILES
              if any(m[p]["rigid"][k] != m[p]["composite"][k] for k in keys)}
    assert differ == set(FILES), {p: m[p] for p in FILES}

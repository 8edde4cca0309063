"""Heavy libraries are imported only by the commands that use them.

Every `make` stage is a new interpreter, and `make` itself runs `dlonid config-hash` on each
call: a library imported where it is not needed costs its import time at every start-up
(PySINDy + scikit-learn ~2 s CPU, torch ~1.5 s, scipy.linalg ~0.2 s). Each case runs in a fresh
interpreter and lists which of HEAVY ended up in ``sys.modules``; it checks presence, not time.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("torch", "pybullet", "casadi", "optuna", "pandas", "scipy", "sklearn", "pysindy",
         "matplotlib", "h5py")


def loaded_after(code: str) -> set[str]:
    """The HEAVY modules loaded by running ``code`` in a fresh interpreter."""
    probe = (f"import sys, json\n{code}\n"
             f"print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, check=True, env={"PYTHONPATH": str(ROOT),
                                                    "OPENBLAS_NUM_THREADS": "1"})
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def cli(*args: str) -> str:
    return ("from click.testing import CliRunner\nfrom dlonid.cli import cli\n"
            f"r = CliRunner().invoke(cli, {list(args)!r})\nassert r.exit_code == 0, r.output")


def test_help_and_config_hash_import_no_heavy_library(tmp_path) -> None:
    assert loaded_after(cli("--help")) == set()
    assert loaded_after(cli("-q", "config-hash", "--study", "smoke", "--workdir",
                            str(tmp_path))) == set()


@pytest.mark.parametrize(("module", "unneeded"), [
    # the report reads fitted SINDy models and the rigid-body term, never the optimizer
    ("dlonid.report.stage", {"pysindy", "sklearn", "torch", "optuna", "casadi", "pybullet"}),
    ("dlonid.evaluate.stage", {"pysindy", "sklearn", "torch", "optuna"}),
    ("dlonid.regime", {"pysindy", "sklearn", "torch", "optuna"}),
    ("dlonid.sindy", {"pysindy", "sklearn"}),
])
def test_stage_modules_leave_out_what_they_do_not_use(module: str, unneeded: set[str]) -> None:
    assert loaded_after(f"import {module}") & unneeded == set()


def test_sindy_stlasso_still_reachable_from_the_package() -> None:
    assert "pysindy" in loaded_after("from dlonid.sindy import STLasso\nassert STLasso")

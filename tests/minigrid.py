"""The one small grid file the benchmark and robustness tests share: a suite or a sweep beside
a study whose TMs are cut to 1.5 s and two per run, so each run takes a few seconds."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner, Result

from dlonid.cli import cli

from .conftest import CONFIGS

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "SOURCE_DATE_EPOCH": "1700000000"}
#: the CLI option that names a grid file of each kind
OPTION = {"suite": "--suite", "robustness": "--sweep"}


def mini_grid(folder: Path, kind: str, **update: Any) -> Path:
    """Write ``folder/mini_study.yaml`` (the smoke study, ``N_bar=45``, ``max_tms=2``) and
    ``folder/mini.yaml``: the shipped ``tiny`` file of ``kind`` (``suite`` or ``robustness``)
    named ``mini``, on that study, with ``update`` applied to its top-level keys.

    Returns the path of the grid file."""
    folder.mkdir(parents=True, exist_ok=True)
    study = yaml.safe_load((CONFIGS / "study" / "smoke.yaml").read_text())
    study.update(name="mini")
    study["install"].update(N_bar=45, max_tms=2)
    (folder / "mini_study.yaml").write_text(yaml.safe_dump(study))
    grid = yaml.safe_load((CONFIGS / kind / "tiny.yaml").read_text())
    grid.update({"name": "mini", "study": "mini_study.yaml", **update})
    path = folder / "mini.yaml"
    path.write_text(yaml.safe_dump(grid))
    return path


def run_grid(command: str, kind: str, grid: Path, workdir: Path, *args: str) -> Result:
    """``dlonid -q COMMAND --suite|--sweep GRID --workdir WORKDIR ARGS`` in-process."""
    return CliRunner().invoke(cli, ["-q", command, OPTION[kind], str(grid), "--workdir",
                                    str(workdir), *args])


def same_tables_local_and_dask(command: str, kind: str, grid: Path, local: Path, dask: Path,
                               tables: tuple[str, ...]) -> None:
    """Run ``grid`` on local processes into ``local`` and on a 2-worker local Dask cluster
    into ``dask`` (skipped without ``distributed``); assert both exit 0 and ``tables`` are
    the same bytes."""
    pytest.importorskip("distributed")
    for wd, args in ((local, ()), (dask, ("--executor", "dask", "--jobs", "2"))):
        res = run_grid(command, kind, grid, wd, *args)
        assert res.exit_code == 0, res.output
    for name in tables:
        assert (local / name).read_bytes() == (dask / name).read_bytes(), name


def interrupted_then_resumed(command: str, kind: str, grid: Path, ref: Path, wd: Path,
                             n_runs: int, tables: tuple[str, ...]) -> dict[str, int]:
    """Run ``grid`` into ``ref``; run it into ``wd`` as a subprocess, SIGINT it once a run
    file exists under ``wd/runs/``, then re-run it. Assert exit 130 without a traceback or
    ``metrics.json``, then a re-run that keeps every finished run file untouched, runs the
    rest and ends with ``tables`` equal to the reference's bytes.

    Returns the run files finished before the interrupt (name -> mtime in ns)."""
    assert run_grid(command, kind, grid, ref).exit_code == 0
    cmd = [sys.executable, "-m", "dlonid.cli", command, OPTION[kind], str(grid),
           "--workdir", str(wd)]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    runs = wd / "runs"
    deadline = time.monotonic() + 300
    while (not runs.is_dir() or not any(runs.glob("*.h5"))) and \
            time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and not (wd / "metrics.json").exists()
    done = {p.name: p.stat().st_mtime_ns for p in runs.glob("*.h5")}
    assert 1 <= len(done) < n_runs
    rerun = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert f"keeping {len(done)} finished run(s), running {n_runs - len(done)}" in rerun.stderr
    for name, mtime in done.items():  # not run again
        assert (runs / name).stat().st_mtime_ns == mtime
    for name in tables:
        assert (wd / name).read_bytes() == (ref / name).read_bytes(), name
    return done

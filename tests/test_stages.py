"""The stage protocol (dlonid/stages.py): every listed stage has the one shape, and a stage
called as a library function writes what its command writes."""

from __future__ import annotations

import dataclasses
import inspect
import json
import shutil
import typing
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from dlonid import stages, stamps
from dlonid.cli import cli
from dlonid.config import Study, load_study

from .conftest import CONFIGS

SMOKE = CONFIGS / "study" / "smoke.yaml"


@pytest.mark.parametrize("stage", stages.STAGES, ids=lambda s: s.name)
def test_every_stage_has_the_shape(stage):
    fn = stage.run_function()
    assert fn.__name__.startswith("run_")
    assert list(inspect.signature(fn).parameters) == ["study", "workdir", "options"]
    hints = typing.get_type_hints(fn)
    opts = stage.options_type()
    assert hints["study"] is Study and hints["workdir"] is Path and hints["options"] is opts
    # options: a frozen dataclass of the shared StageOptions, every field with a default
    assert dataclasses.is_dataclass(opts) and issubclass(opts, stages.StageOptions)
    assert opts.__dataclass_params__.frozen
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts().quiet = True  # type: ignore[misc]
    result = hints["return"]
    assert callable(getattr(result, "write", None)) and callable(getattr(result, "summary", None))
    assert list(inspect.signature(result.write).parameters) == ["self", "workdir"]
    assert typing.get_type_hints(result.summary)["return"] is str
    assert stage.command in cli.commands  # the stage's command exists


def test_one_list_of_stages():
    names = [s.name for s in stages.STAGES]
    assert len(set(names)) == len(names)
    assert tuple(s for s in stages.STAGES if s.stamped) == stamps.STAGES  # the same objects
    assert {"calibrate", "report"} <= set(names) - set(stamps.STAGE_NAMES)
    assert stages.get("fit-sindy").artifact == "sindy/metrics.json"
    with pytest.raises(KeyError, match="stages: collect"):
        stages.get("nope")


def _same_files(a: Path, b: Path) -> int:
    """Every artifact under ``a`` is under ``b`` with the same content: CSV/text bytes, JSON
    and HDF5 attributes without wall-clock times and with the folder's own path masked, HDF5
    arrays equal. Returns the number of files compared."""
    def norm(x, root):
        if isinstance(x, dict):
            return {k: norm(v, root) for k, v in x.items()
                    if k not in ("created_utc", "wall_time_s", "time_s", "s_per_trial",
                                 "validation_cache_s")}
        if isinstance(x, list):
            return [norm(v, root) for v in x]
        return x.replace(str(root), "<WD>") if isinstance(x, str) else x

    n = 0
    for fa in sorted(p for p in a.rglob("*") if p.is_file()):
        rel = fa.relative_to(a)
        if any(part.startswith(".") for part in rel.parts) or fa.suffix == ".db":
            continue
        fb = b / rel
        assert fb.is_file(), rel
        n += 1
        if fa.suffix == ".json":
            assert norm(json.loads(fa.read_text()), a) == norm(json.loads(fb.read_text()), b), rel
        elif fa.suffix == ".h5":
            with h5py.File(fa) as x, h5py.File(fb) as y:
                assert sorted(x) == sorted(y), rel
                for k in x:
                    if isinstance(x[k], h5py.Dataset):
                        assert np.array_equal(x[k][()], y[k][()]), (rel, k)
                ax = {k: norm(json.loads(v), a) if k in ("config", "provenance") else v
                      for k, v in x.attrs.items() if k != "created_utc"}
                ay = {k: norm(json.loads(v), b) if k in ("config", "provenance") else v
                      for k, v in y.attrs.items() if k != "created_utc"}
                assert ax.keys() == ay.keys(), rel
                for k in ax:
                    assert np.array_equal(np.asarray(ax[k], dtype=object),
                                          np.asarray(ay[k], dtype=object)), (rel, k)
        else:
            assert fa.read_bytes() == fb.read_bytes(), rel
    return n


def test_collect_as_a_library_function_writes_what_the_command_writes(tmp_path, tiny_study):
    r = CliRunner().invoke(cli, ["-q", "collect", "--study", str(tiny_study), "--workdir",
                                 str(tmp_path / "cli")])
    assert r.exit_code == 0, r.output
    from dlonid.collect import CollectOptions, run_collect

    result = run_collect(load_study(tiny_study), tmp_path / "lib", CollectOptions(quiet=True))
    assert result.path == tmp_path / "lib" / "dataset.h5"
    assert result.summary().startswith(f"wrote {result.path}: 4 trajectories x ")
    assert not (tmp_path / "lib" / ".collect-partial").exists()  # the resume store is gone
    assert _same_files(tmp_path / "cli", tmp_path / "lib") == 2  # dataset.h5, collect.json


def test_fit_sindy_and_eval_composite_as_library_functions(tmp_path, smoke_dataset):
    """fit-sindy then eval-composite (which reads fit-sindy's model) on the smoke dataset:
    the library calls write the same files as the commands."""
    from dlonid.evaluate.stage import EvalCompositeOptions, run_eval_composite
    from dlonid.sindy.stage import FitSindyOptions, run_fit_sindy

    for name in ("cli", "lib"):
        (tmp_path / name).mkdir()
        shutil.copy(smoke_dataset, tmp_path / name / "dataset.h5")
    for command in ("fit-sindy", "eval-composite"):
        r = CliRunner().invoke(cli, ["-q", command, "--study", str(SMOKE), "--workdir",
                                     str(tmp_path / "cli")])
        assert r.exit_code == 0, r.output
    study = load_study(SMOKE)
    sindy = run_fit_sindy(study, tmp_path / "lib", FitSindyOptions(quiet=True))
    ev = run_eval_composite(study, tmp_path / "lib", EvalCompositeOptions(quiet=True))
    assert isinstance(sindy, stages.StageResult) and isinstance(ev, stages.StageResult)
    assert sindy.path == tmp_path / "lib" / "sindy" / "metrics.json"
    assert "sindy" in ev.evaluation.models
    assert ev.summary().startswith(f"wrote {ev.path}: ")
    assert _same_files(tmp_path / "cli", tmp_path / "lib") >= 12


def test_a_missing_input_names_the_command_as_the_command_line_gave_it(tmp_path):
    from dlonid.errors import MissingArtifactError
    from dlonid.evaluate.stage import EvalCompositeOptions, run_eval_composite

    opts = EvalCompositeOptions(study_arg="my study", workdir_arg=tmp_path)
    with pytest.raises(MissingArtifactError, match="dlonid collect --study 'my study' "
                       "--workdir"):
        run_eval_composite(load_study(SMOKE), tmp_path, opts)

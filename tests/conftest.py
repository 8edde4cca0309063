"""Shared fixtures: the shipped DLONs, a tiny study file, and a quiet physics config."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from dlonid.config import DlonConfig, SimConfig, load_model
from dlonid.sim.model import build_model

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "dlonid" / "configs"


@pytest.fixture(scope="session")
def paper_dlon() -> DlonConfig:
    return load_model(CONFIGS / "dlon" / "paper3.yaml", DlonConfig)


@pytest.fixture(scope="session")
def tree_dlon() -> DlonConfig:
    return load_model(CONFIGS / "dlon" / "tree4.yaml", DlonConfig)


@pytest.fixture(scope="session")
def sim_cfg() -> SimConfig:
    return SimConfig()


@pytest.fixture(scope="session")
def paper_model(paper_dlon, sim_cfg):
    return build_model(paper_dlon, 1.0 / sim_cfg.rate_hz)


def write_study(folder: Path, name: str = "tiny", dlon: str | Path = "paper3",
                **collect) -> Path:
    """A study file for fast tests: a few short trajectories."""
    c = {"n_trajectories": 4, "duration_s": 2.0, "trim_s": [0.2, 0.5], "end_margin_s": 0.25,
         "jobs": 1}
    c.update(collect)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"name": name, "seed": 3, "dlon": str(dlon), "collect": c}))
    return path


@pytest.fixture()
def tiny_study(tmp_path) -> Path:
    return write_study(tmp_path)


@pytest.fixture(scope="session")
def smoke_dataset(tmp_path_factory) -> Path:
    """The smoke study's dataset (dlonid/configs/study/smoke.yaml), made once per test session by
    `dlonid collect` into a temporary folder: tests never read or write data/ (~8 s)."""
    from click.testing import CliRunner

    from dlonid.cli import cli

    work = tmp_path_factory.mktemp("smoke")
    r = CliRunner().invoke(cli, ["-q", "collect", "--study", str(CONFIGS / "study" /
                                                                  "smoke.yaml"),
                                 "--workdir", str(work)])
    if r.exit_code != 0:
        raise RuntimeError(f"collecting the smoke dataset failed:\n{r.output}")
    return work / "dataset.h5"

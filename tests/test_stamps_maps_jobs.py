"""fit-maps' workers: jobs 1 and 2 give the same trials, so the same stamp; 3 or more would run
trials of one study at once (a timing-dependent result) and are refused with exit 2."""

from __future__ import annotations

import copy

import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import MapsConfig, load_study
from dlonid.errors import ConfigError
from dlonid.maps.fit import tune_both
from dlonid.stamps import config_part


def _part(jobs: int) -> dict:
    resolved = copy.deepcopy(load_study("smoke").resolved())
    resolved["maps"]["jobs"] = jobs
    return config_part(resolved, "fit-maps")


def test_maps_jobs_1_and_2_share_the_stage_part() -> None:
    assert _part(1) == _part(2)
    assert "jobs" not in _part(2)["maps"]


@pytest.mark.parametrize("jobs", [3, 8])
def test_more_than_two_workers_are_refused_by_the_config(jobs: int) -> None:
    with pytest.raises(ConfigError, match="at most 2 workers"):
        load_study("smoke", {"maps.jobs": jobs})
    with pytest.raises(ValueError, match="depend on timing"):
        MapsConfig(jobs=jobs)


def test_more_than_two_workers_are_refused_by_tune_both() -> None:
    # the check comes before any study is touched: no tasks needed
    with pytest.raises(ConfigError, match="at most 2"):
        tune_both({}, MapsConfig(), jobs=3)


def test_fit_maps_jobs_3_exits_2_with_the_reason(tmp_path) -> None:
    res = CliRunner().invoke(cli, ["fit-maps", "--study", "smoke", "--workdir", str(tmp_path),
                                   "--jobs", "3"])
    assert res.exit_code == 2, res.output
    assert "at most 2 workers" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "maps").exists()
